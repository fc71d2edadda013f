"""Paired validation of a fast setting against the reference settings (issue 11).

    python bench/paired_validation.py REF_SWEEP FAST_SWEEP [--observable tau_plate_total_Pa] [--csv out.csv]
    python bench/paired_validation.py SWEEP --setting material.youngs_modulus_Pa --reference-value 1e9

The second form pairs the runs of one sweep whose matrix varies the setting beside the seed
(bench/soft_contacts_long.toml): the reference is the value given, the fast run the other.

Both sweeps run the same scenes except for the setting under test, over the same seeds, so
each pair starts from the same initial configuration. Per seed: the two steady-state means
(statistics.steady_mean over the averaging window) and their paired difference from the
difference series (statistics.paired_series_difference: the fast run's series interpolated
onto the reference's sample times). Over the seeds: the mean paired difference with two
errors, the within-run one (the per-seed errors combined) and the between-seed one (the
spread of the seeds' differences); the larger is used. Acceptance (issue 11):
|difference| <= 1 % of the reference mean and within 2 standard errors, with the standard
error itself <= 0.5 % (issue #23: a test that cannot resolve 1 % decides nothing). The wall times give
the speed-up of the pair (same machine, same load conditions only if run side by side).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from mrlammps.record.statistics import paired_series_difference, steady_mean


def runs_by_seed(sweep: Path, setting: str | None = None, value: float | None = None,
                 other: bool = False) -> dict[int, Path]:
    """The completed runs of ``sweep`` by seed; with ``setting``: only those whose value of it
    (the sweep's results.csv) is ``value`` (``other``: is not)."""
    keys = None
    if setting is not None:
        table = pd.read_csv(sweep / "results.csv")
        if setting not in table:
            raise SystemExit(f"error: {sweep / 'results.csv'} has no column {setting!r}")
        match = (table[setting].astype(float) - value).abs() <= 1e-9 * abs(value)
        keys = set(table.loc[match != other, "key"])
    out = {}
    for run in sorted((sweep / "runs").iterdir()):
        if keys is not None and run.name not in keys:
            continue
        summary = run / "summary.json"
        if summary.exists() and json.loads(summary.read_text()).get("status") == "completed":
            seed = json.loads(summary.read_text())["provenance"]["seed"]
            out[int(seed)] = run
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reference", type=Path)
    ap.add_argument("fast", type=Path, nargs="?", help="default: the reference sweep, split by --setting")
    ap.add_argument("--setting", help="the matrix field that differs between the pair (one sweep)")
    ap.add_argument("--reference-value", type=float, help="its value in the reference runs")
    ap.add_argument("--observable", default="tau_plate_total_Pa")
    ap.add_argument("--csv", type=Path)
    args = ap.parse_args()
    if args.fast is None:
        if args.setting is None or args.reference_value is None:
            raise SystemExit("error: one sweep needs --setting and --reference-value to split its runs")
        ref = runs_by_seed(args.reference, args.setting, args.reference_value)
        fast = runs_by_seed(args.reference, args.setting, args.reference_value, other=True)
    else:
        ref, fast = runs_by_seed(args.reference), runs_by_seed(args.fast)
    seeds = sorted(set(ref) & set(fast))
    if not seeds:
        raise SystemExit("error: no seed completed in both sweeps")
    rows = []
    for seed in seeds:
        sa, sb = (json.loads((d / "summary.json").read_text()) for d in (ref[seed], fast[seed]))
        ta, tb = (pd.read_csv(d / "timeseries.csv") for d in (ref[seed], fast[seed]))
        start = sa["averaging_window_s"][0]
        y = args.observable
        ma = steady_mean(ta.loc[ta["time_s"] >= start, y])
        mb = steady_mean(tb.loc[tb["time_s"] >= start, y])
        d = paired_series_difference(tb["time_s"], tb[y], ta["time_s"], ta[y], start)
        rows.append({
            "seed": seed, "reference_mean": ma.mean, "reference_sem": ma.sem, "fast_mean": mb.mean,
            "fast_sem": mb.sem, "paired_difference": d.mean if d else math.nan,
            "paired_difference_sem": d.sem if d else math.nan,
            "paired_n_eff": d.n_eff if d else math.nan,
            "reference_wall_s": sa["provenance"]["wall_s"], "fast_wall_s": sb["provenance"]["wall_s"],
            "reference_steps": sa["provenance"]["steps"], "fast_steps": sb["provenance"]["steps"],
            "fast_ranks": sb["provenance"].get("mpi_ranks", 1),
        })
    table = pd.DataFrame(rows)
    k = len(table)
    diff = table["paired_difference"].mean()
    within = math.sqrt((table["paired_difference_sem"] ** 2).sum()) / k
    between = table["paired_difference"].std(ddof=1) / math.sqrt(k) if k > 1 else math.nan
    err = max(within, between) if math.isfinite(between) else within
    ref_mean = table["reference_mean"].mean()
    rel = 100 * diff / ref_mean
    rel_err = 100 * err / ref_mean
    ok = abs(rel) <= 1.0 and abs(diff) <= 2 * err and rel_err <= 0.5
    pd.set_option("display.width", 200)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print(f"\n{args.observable}: reference {ref_mean:.4g} Pa over {k} seeds; mean paired difference "
          f"(fast - reference) {diff:+.3g} Pa = {rel:+.2f} % ± {100 * err / ref_mean:.2f} % "
          f"(within-run {within:.3g} Pa, between-seed {between:.3g} Pa)")
    print(f"steps: {table['reference_steps'].mean():.0f} -> {table['fast_steps'].mean():.0f} "
          f"({table['reference_steps'].mean() / table['fast_steps'].mean():.2f}x fewer)")
    print("acceptance (|difference| <= 1 % and within 2 standard errors, standard error <= 0.5 %):",
          "PASS" if ok else ("FAIL" if rel_err <= 0.5 else f"UNDECIDED (standard error {rel_err:.2f} % > 0.5 %)"))
    if args.csv:
        table.to_csv(args.csv, index=False)


if __name__ == "__main__":
    main()
