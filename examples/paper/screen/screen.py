"""The screen of what makes a friction optimum (issue #22 item 4): one row per combination of
the model's ingredients (rotation, normal-force cap, Mindlin stiffness, mutual induction) from
a sweep of screen_cap.toml and screen_nocap.toml, and one figure.

    python examples/paper/screen/screen.py sweeps/screen -o examples/paper/results
    python examples/paper/screen/screen.py examples/paper/results/screen_results.csv sweeps/chunk3 \
        -o examples/paper/results

Each source is a sweep directory or a table of runs (``screen_results.csv``, written by an
earlier call): a chunk committed as its table adds to the next chunk's sweep without its run
directories, which a new machine does not have. A run (its ``key``) in a later source
replaces the same run in an earlier one.

Per combination, over friction coefficients mu (seeds are replicates; every error is the
between-seed standard error, 2 seeds unless the row says otherwise):
- ``optimum``: whether the curve of the plate stress has an interior maximum above both ends of
  the grid by more than twice the error of each difference (sqrt(se_max^2 + se_end^2));
- ``flat_within_5pct``: whether the curve is flat, by the equivalence test of every mu against
  the lowest (TOST, margin +-5 %, 90 % intervals: "equivalent", "different" or "undecided"),
  with the widest interval of a change (``flat_widest_90ci``), in each component;
- its size (the maximum over the larger end, relative) and position (the vertex of the parabola
  through the largest mean and its neighbours, with its bootstrap interval over seeds:
  ``mrlammps.studies.verdicts.locate_optimum``), the same for tau_xz and eq. 13 (``tau_paper``);
- the rise from mu 0.5 to the maximum, the tangential (friction) share of the plate stress at
  the lowest and the largest mu, the fraction of contacts at the cap, the 99th-percentile
  overlap, the chain thickness and dip angle (after ``mrlammps analyze``), the runs and seeds.
Rows with a run that did not complete say so; nothing is averaged over a field or a
combination.
"""

from __future__ import annotations

import argparse
import math
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from mrlammps.record.run_record import RunRecord  # noqa: E402
from mrlammps.studies.manifest import RUNS  # noqa: E402
from mrlammps.studies.table import collect  # noqa: E402
from mrlammps.studies.verdicts import equivalence_to_reference, locate_optimum  # noqa: E402

MU = "friction.mu"
SEED = "system.seed"
FACTORS = ("kinetics.rotation", "kinetics.normal_force_cap", "kinetics.mindlin_stiffness", "field.mutual_induction",
           "kinetics.rotational_drag_factor")
# A factor a table of runs does not state (a chunk from before it was varied) is at its
# schema default there; a missing cap is "no cap" and stays so.
FACTOR_DEFAULTS = {"kinetics.rotational_drag_factor": 1.0}
COMPONENTS = {"plate": "tau_plate_total_Pa", "xz": "tau_xz_total_Pa", "paper": "tau_paper_total_Pa"}
CONDITIONS_FIELDS = ("system.n_particles", "field.H_kA_per_m", "shear.rate_per_s", "system.volume_fraction",
                     "field.magnetization", "run.time_s")
TWO_SIGMA = 2.0
# "Flat": every mu within this relative margin of the lowest mu, by two one-sided tests at
# 5 % each (90 % Fieller intervals, mrlammps.studies.verdicts.equivalence_to_reference): the
# screen's stated margin, as claim 1's ("no dependence on mu") in results/claims.csv.
FLAT_MARGIN = 0.05


def combination_label(row) -> str:
    cap = row["kinetics.normal_force_cap"]
    parts = [f"rotation {row['kinetics.rotation']}",
             "no cap" if cap is None or (isinstance(cap, float) and math.isnan(cap)) else
             f"cap {cap:g}, k_t {row['kinetics.mindlin_stiffness']}",
             "induction" if bool(row["field.mutual_induction"]) else "no induction"]
    drag = row.get("kinetics.rotational_drag_factor", 1.0)
    if drag is not None and not (isinstance(drag, float) and math.isnan(drag)) and float(drag) != 1.0:
        parts.insert(1, f"rotational drag x{float(drag):g}")
    return ", ".join(parts)


def seed_groups(g: pd.DataFrame, column: str) -> dict[float, np.ndarray]:
    return {float(mu): sub[column].dropna().to_numpy(float) for mu, sub in g.groupby(MU)}


def mean_se(v: np.ndarray) -> tuple[float, float]:
    return (float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v))) if len(v) >= 2 else math.nan)


def interior_maximum(groups: dict[float, np.ndarray]) -> dict:
    """The largest interior mean against both ends: above each by more than TWO_SIGMA x the
    error of the difference; its size relative to the larger end; where it is."""
    mus = sorted(groups)
    stats = {m: mean_se(groups[m]) for m in mus}
    inner = mus[1:-1]
    best = max(inner, key=lambda m: stats[m][0])
    (mb, sb), (ml, sl), (mr, sr) = stats[best], stats[mus[0]], stats[mus[-1]]
    gaps = [(mb - ml) / math.hypot(sb, sl), (mb - mr) / math.hypot(sb, sr)]
    found = all(np.isfinite(gaps)) and min(gaps) > TWO_SIGMA
    try:
        loc, _ = locate_optimum(mus, [groups[m] for m in mus], n_boot=2000)
        x, lo, hi, p_in = loc.x, loc.lower, loc.upper, loc.p_interior
    except ValueError:
        x = lo = hi = p_in = math.nan
    flat = equivalence_to_reference({m: groups[m] for m in mus}, mus[0], FLAT_MARGIN)
    widest = max((c for c in flat.changes.values()), key=lambda c: max(abs(c.lower), abs(c.upper)))
    return {"optimum": bool(found), "best_mu": best, "size": mb / max(ml, mr) - 1,
            "gap_sigma": min(gaps), "x": x, "x_lo": lo, "x_hi": hi, "p_interior": p_in,
            "rise_from_lowest": mb / ml - 1,
            # no dependence on mu: "equivalent" (every mu within the margin), "different"
            # (one outside it), "undecided"; with the widest 90 % interval of a change
            "flat_within_5pct": flat.verdict, "flat_widest_90ci": f"[{widest.lower:+.3f}, {widest.upper:+.3f}]"}


def single_run_maximum(g: pd.DataFrame) -> str:
    """One seed: whether the largest interior value stands above both ends by more than
    TWO_SIGMA x the within-run (blocked) errors of the difference, said as a first look; a
    within-run error leaves out the spread between initial configurations, so this is never
    the verdict (``optimum``)."""
    by_mu = g.groupby(MU)[["tau_plate_total_Pa", "tau_plate_total_Pa_sem"]].mean()
    mus = list(by_mu.index)
    best = max(mus[1:-1], key=lambda m: by_mu.loc[m, "tau_plate_total_Pa"])
    gaps = [(by_mu.loc[best, "tau_plate_total_Pa"] - by_mu.loc[e, "tau_plate_total_Pa"])
            / math.hypot(by_mu.loc[best, "tau_plate_total_Pa_sem"], by_mu.loc[e, "tau_plate_total_Pa_sem"])
            for e in (mus[0], mus[-1])]
    above = np.isfinite(gaps).all() and min(gaps) > TWO_SIGMA
    return (f"{'yes' if above else 'no'} (mu {best:g} against the ends: {min(gaps):.2g} within-run sigma, "
            "1 seed)")


def with_factors(table: pd.DataFrame) -> pd.DataFrame:
    """``table`` with a column for every factor (FACTOR_DEFAULTS where a table does not state
    one, None for the others: no cap)."""
    table = table.copy()
    for f in FACTORS:
        if f not in table.columns:
            table[f] = FACTOR_DEFAULTS.get(f)
        elif f in FACTOR_DEFAULTS:
            table[f] = table[f].fillna(FACTOR_DEFAULTS[f])
    return table


def screen_rows(table: pd.DataFrame) -> pd.DataFrame:
    table = with_factors(table)
    done = table[table["status"] == "completed"].copy()
    done["kinetics.normal_force_cap"] = done["kinetics.normal_force_cap"].astype(float)
    rows = []
    keys = list(FACTORS)
    for key, g in done.groupby(keys, dropna=False):
        row = dict(zip(keys, key))
        all_runs = table
        for k, v in zip(keys, key):
            all_runs = all_runs[(all_runs[k].astype(str) == str(v)) | (all_runs[k].isna() & pd.isna(v))]
        row["combination"] = combination_label(row)
        mus = sorted(g[MU].unique())
        row["mu"] = "/".join(f"{m:g}" for m in mus)
        row["runs"] = f"{len(g)} of {len(all_runs)} completed"
        row["seeds"] = int(g.groupby(MU)[SEED].nunique().min())
        means = g.groupby(MU)["tau_plate_total_Pa"].mean()
        row["tau_plate_Pa_by_mu"] = " ".join(f"{m:g}:{means[m]:.4g}" for m in mus)
        if len(mus) >= 2:
            row["ratio_largest_to_lowest_mu"] = float(means[mus[-1]] / means[mus[0]])
        if len(mus) < 3 or row["seeds"] < 2:
            # a first look (one seed, or two mu values): the curve and the ingredients' numbers,
            # no verdict: an optimum is called only against between-seed errors
            row["optimum"] = (f"undecided: {row['seeds']} seed(s) per mu" if row["seeds"] < 2
                              else f"undecided: {len(mus)} mu values")
            if len(mus) >= 3 and "tau_plate_total_Pa_sem" in g.columns:
                row["single_run_interior_maximum"] = single_run_maximum(g)
        else:
            for name, column in COMPONENTS.items():
                if column not in g.columns:
                    continue
                r = interior_maximum(seed_groups(g, column))
                prefix = "" if name == "plate" else f"{name}_"
                row.update({f"{prefix}{k}": v for k, v in r.items()})
        lo, hi = g[g[MU] == mus[0]], g[g[MU] == mus[-1]]
        share = g["tau_plate_tangential_Pa"] / g["tau_plate_total_Pa"] if "tau_plate_tangential_Pa" in g else None
        if share is not None:
            row["tangential_share_lowest_mu"] = float(share[g[MU] == mus[0]].mean())
            row["tangential_share_largest_mu"] = float(share[g[MU] == mus[-1]].mean())
        for column, name in (("contacts_at_cap_fraction", "cap_fraction"), ("overlap_p99_d", "overlap_p99_d"),
                             ("max_overlap_d", "max_overlap_d"), ("structure_thickness_d", "thickness_d"),
                             ("structure_mean_abs_dip_deg", "dip_deg")):
            if column in g.columns:
                row[f"{name}_lowest_mu"] = float(lo[column].mean())
                row[f"{name}_largest_mu"] = float(hi[column].mean())
        rows.append(row)
    return pd.DataFrame(rows)


def conditions(table: pd.DataFrame) -> str:
    parts = []
    for f in CONDITIONS_FIELDS:
        if f in table.columns and table[f].nunique() == 1:
            parts.append(f"{f.split('.')[-1]} = {table[f].iloc[0]}")
    return ", ".join(parts)


def with_run_conditions(table: pd.DataFrame, sweep_dir: Path) -> pd.DataFrame:
    """The factors and conditions (FACTORS, CONDITIONS_FIELDS) that the sweep's table leaves
    out (the matrices' base, not their axes or [set]) as columns, read from each started
    run's resolved scene: a chunk that does not vary a factor still says its value, and its
    runs join the same combination as those of a chunk that did."""
    table = table.copy()
    for f in (*FACTORS, *CONDITIONS_FIELDS):
        if f in table.columns:
            continue
        section, _, key = f.partition(".")
        # every run that has its resolved scene (a failed one too: it counts among its combination's runs)
        table[f] = [(RunRecord(sweep_dir / RUNS / k).scene_data.get(section) or {}).get(key) for k in table["key"]]
    return table


def figure(table: pd.DataFrame, out: Path) -> Path:
    table = with_factors(table)
    done = table[table["status"] == "completed"].copy()
    done["kinetics.normal_force_cap"] = done["kinetics.normal_force_cap"].astype(float)
    groups = list(done.groupby(list(FACTORS), dropna=False))
    ncol = 4
    nrow = max(1, math.ceil(len(groups) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False)
    for ax, (key, g) in zip(axes.flat, groups):
        label = combination_label(dict(zip(FACTORS, key)))
        for name, column, style in (("tau_plate", "tau_plate_total_Pa", "o-"), ("tau_xz", "tau_xz_total_Pa", "s--")):
            stats = g.groupby(MU)[column].agg(["mean", "std", "count"]).reset_index()
            error, kind = stats["std"] / np.sqrt(stats["count"]), "between-seed SE"
            if int(stats["count"].max()) < 2 and f"{column}_sem" in g.columns:  # one seed: its blocked error
                error, kind = g.groupby(MU)[f"{column}_sem"].mean().to_numpy(), "within-run SE"
            ax.errorbar(stats[MU], stats["mean"], yerr=error, fmt=style, capsize=3, ms=4,
                        label=f"{name} ({int(stats['count'].min())}-{int(stats['count'].max())} seeds; {kind})")
        ax.set_title(label, fontsize=8)
        ax.set_xlabel("friction coefficient mu")
        ax.set_ylabel("shear stress (Pa)")
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(groups):]:
        ax.set_visible(False)
    caption = (f"The screen of issue #22: {conditions(done)} (strain = rate x time); Froehlich-Kennelly chi0 = 10.5; averaged over the "
               "second half of each run; error bars: between-seed standard errors (with one seed: the run's own "
               "blocked standard error, named in the legend; no verdict rests on it); one panel per combination.")
    fig.text(0.01, 0.005, textwrap.fill(caption, int(fig.get_figwidth() * 16)), fontsize=7, va="bottom")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out


def runs_table(sources: list[str | Path]) -> pd.DataFrame:
    """One row per run from ``sources`` (sweep directories or CSV tables of runs, in order):
    a run in a later source replaces the same run (its ``key``) in an earlier one."""
    tables = []
    for source in map(Path, sources):
        if source.is_dir():
            tables.append(with_run_conditions(collect(source), source))
        elif source.suffix == ".csv" and source.is_file():
            tables.append(pd.read_csv(source))
        else:
            raise SystemExit(f"error: {source}: neither a sweep directory nor a CSV table of runs")
    table = with_factors(pd.concat(tables, ignore_index=True, sort=False))
    table = table.drop_duplicates("key", keep="last").reset_index(drop=True)
    return without_rerun_failures(table)


def without_rerun_failures(table: pd.DataFrame) -> pd.DataFrame:
    """A failed run that a later row ran again under the same conditions (a retry matrix on a
    newer engine: another key) is dropped; the completed rerun names it (``reruns_failed_key``).
    The same conditions: the same combination, mu, seed and value of every scene field (a
    dotted column) that both rows have."""
    fields = [c for c in table.columns if "." in c]
    drop, reruns = [], {}
    done = table[table["status"] == "completed"]
    for i, failed in table[table["status"] == "failed"].iterrows():
        for j, again in done.loc[done.index > i].iterrows():
            same = all(pd.isna(failed[f]) or pd.isna(again[f]) or failed[f] == again[f] for f in fields)
            if same and failed.get("combination") == again.get("combination") and not pd.isna(failed[MU]) \
                    and not pd.isna(failed[SEED]):
                drop.append(i)
                reruns[j] = f"{reruns[j]} {failed['key']}" if j in reruns else failed["key"]  # every failure it reran
                break
    out = table.copy()
    if reruns:
        out["reruns_failed_key"] = pd.Series(reruns, dtype=object)
    return out.drop(index=drop).reset_index(drop=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sources", nargs="+",
                    help="sweep directories or tables of runs (an earlier screen_results.csv), in order")
    ap.add_argument("-o", "--output", default="examples/paper/results")
    args = ap.parse_args()
    table = runs_table(args.sources)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    rows = screen_rows(table)
    rows.to_csv(out / "screen.csv", index=False)
    table.to_csv(out / "screen_results.csv", index=False)
    figure(table, out / "figures" / "screen.png" if (out / "figures").is_dir() else out / "screen.png")
    shown = [c for c in ("combination", "runs", "optimum", "tau_plate_Pa_by_mu", "single_run_interior_maximum", "size", "x", "x_lo", "x_hi", "rise_from_lowest",
                         "tangential_share_largest_mu", "cap_fraction_largest_mu") if c in rows.columns]
    print(rows[shown].to_string(index=False, float_format=lambda v: f"{v:.3g}"))


if __name__ == "__main__":
    main()
