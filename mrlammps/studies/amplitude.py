"""An amplitude sweep of oscillatory runs: G'(gamma0), G''(gamma0) and the end of the
linear range (amplitude_sweep.csv / .png)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pandas as pd

from mrlammps.analyses.oscillatory import (
    DEFAULT_STRESS,
    LINEAR_FRACTION,
    OscillatoryError,
    analyze_oscillatory,
    linear_range_end,
)
from mrlammps.analyses.plots import (
    Split,
    caption_conditions,
    condition,
    fixed_conditions,
    save_figure,
    split_runs,
    subplots,
)
from mrlammps.studies.manifest import RUNS, zipped_groups
from mrlammps.studies.table import collect, run_status

SWEEP_FILE = "amplitude_sweep.csv"


SWEEP_PLOT = "amplitude_sweep.png"


AMPLITUDE = "shear.strain_amplitude"


def amplitude_sweep(sweep_dir: str | Path, column: str = DEFAULT_STRESS, discard_periods: int = 1,
                    fraction: float = LINEAR_FRACTION) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every completed oscillatory run of a sweep analysed (analyze_oscillatory), G'(gamma0)
    and G''(gamma0) tabulated in amplitude_sweep.csv and plotted in amplitude_sweep.png, and
    the end of the linear range (linear_range_end). Seeds are averaged as replicates; every
    other field that varies (a field H, a friction coefficient) gets its own rows, curves and
    linear range (``mrlammps.analyses.plots.split_runs``), never an average. Returns (the
    table, one row of linear range per group)."""

    sweep_dir = Path(sweep_dir)
    rows = []
    for run_dir in sorted((sweep_dir / RUNS).iterdir()):
        if run_status(run_dir) != "completed":
            continue
        try:
            row = analyze_oscillatory(run_dir, column, discard_periods)
        except OscillatoryError:
            continue
        row["run"] = run_dir.name
        rows.append(row)
    if not rows:
        raise OscillatoryError(f"{sweep_dir}: no completed oscillatory run with a whole period to analyse")
    runs = pd.DataFrame(rows)
    fields = collect(sweep_dir)
    fields = fields[[c for c in fields.columns if "." in c and c != AMPLITUDE] + ["key"]]
    runs = runs.merge(fields, left_on="run", right_on="key", how="left").drop(columns="key")
    rule = split_runs(runs.rename(columns={"strain_amplitude": AMPLITUDE}), AMPLITUDE,
                      zipped=zipped_groups(sweep_dir))
    groups = rule.split
    # seeds are replicates: average them per amplitude (between-seed spread when several)
    by = runs.groupby(groups + ["strain_amplitude"], dropna=False)
    agg = by.agg(G1_Pa=("G1_Pa", "mean"), G2_Pa=("G2_Pa", "mean"), runs=("run", "count"),
                 G1_within_sem_Pa=("G1_sem_Pa", lambda s: float(np.sqrt((s**2).sum())) / len(s)),
                 G2_within_sem_Pa=("G2_sem_Pa", lambda s: float(np.sqrt((s**2).sum())) / len(s)),
                 frequency_Hz=("frequency_Hz", "first")).reset_index()
    spread = by[["G1_Pa", "G2_Pa"]].sem(ddof=1).reset_index(drop=True)
    agg["G1_sem_Pa"] = np.where(agg["runs"] > 1, spread["G1_Pa"], agg["G1_within_sem_Pa"])
    agg["G2_sem_Pa"] = np.where(agg["runs"] > 1, spread["G2_Pa"], agg["G2_within_sem_Pa"])
    agg["error_source"] = np.where(agg["runs"] > 1, "between seeds", "within run (between periods)")
    linear_rows = []
    for key, g in (agg.groupby(groups, dropna=False, sort=True) if groups else [((), agg)]):
        where = dict(zip(groups, key if isinstance(key, tuple) else (key,)))
        linear_rows.append({**where, **linear_range_end(g["strain_amplitude"], g["G1_Pa"], fraction)})
    linear = pd.DataFrame(linear_rows)
    agg.to_csv(sweep_dir / SWEEP_FILE, index=False)
    caption = sweep_caption(agg, [sweep_dir / RUNS / r for r in runs["run"]], column, rule)
    _sweep_plot(agg, linear, groups, sweep_dir / SWEEP_PLOT, caption)
    return agg, linear


# What an amplitude sweep's caption states when fixed (the steady rate and run time are not
# conditions of an oscillatory run: its frequency and periods are).
SWEEP_CAPTION_FIELDS = ("system.n_particles", "system.volume_fraction", "field.H_kA_per_m", "field.magnetization",
                        "friction.mu", "kinetics.rotation", "material.preset", "fluid.viscosity_Pa_s", "shear.periods")


def sweep_caption(agg: pd.DataFrame, run_dirs: list[Path], column: str, rule: Split | None = None) -> str:
    """The amplitude sweep's conditions (those every run shares), what was averaged (``rule``:
    how the runs were split, ``split_runs``), what the curves are and what the error bars are."""

    fixed = fixed_conditions(run_dirs)
    split = rule.split if rule else []
    shown = ", ".join(condition(k, v) for k, v in
                      caption_conditions(fixed, skip=[*split, AMPLITUDE, "shear.frequency_Hz"], first=SWEEP_CAPTION_FIELDS).items())
    seeds = f"{int(agg['runs'].min())}" + (f"-{int(agg['runs'].max())}" if agg["runs"].nunique() > 1 else "")
    sources = sorted(set(agg["error_source"])) if "error_source" in agg else \
        ["between seeds, or within the run (between periods) for a single run"]
    bars = " / ".join(f"standard error {s}" for s in sources)
    curves = f"; one curve pair per {', '.join(split)}" if split else ""
    averaged = f"; {rule.caption()}" if rule else ""
    return (f"fixed: {shown or '-'}; first harmonic of {column} at f = {agg['frequency_Hz'].iloc[0]:g} Hz, "
            f"{seeds} run(s) per amplitude{averaged}{curves}; error bars: {bars}")


def _sweep_plot(agg: pd.DataFrame, linear: pd.DataFrame, groups: list[str], out_png: Path, caption: str) -> Path:
    fig, ax = subplots(figsize=(6.4, 4.8))
    parts = agg.groupby(groups, dropna=False, sort=True) if groups else [((), agg)]
    for k, ((key, g), (_, lin)) in enumerate(zip(parts, linear.iterrows())):
        where = dict(zip(groups, key if isinstance(key, tuple) else (key,)))
        name = ", ".join(condition(f, v) for f, v in where.items())
        suffix = f" ({name})" if name else ""
        color = f"C{k}"
        g = g.sort_values("strain_amplitude")
        ax.errorbar(g["strain_amplitude"], g["G1_Pa"], yerr=g["G1_sem_Pa"], marker="o", capsize=3, color=color,
                    label="G'" + suffix)
        ax.errorbar(g["strain_amplitude"], g["G2_Pa"], yerr=g["G2_sem_Pa"], marker="s", capsize=3, color=color,
                    ls="--", mfc="none", label="G''" + suffix)
        ax.axhline(lin["fraction"] * lin["plateau_G1_Pa"], color=color, ls=":", lw=0.8,
                   label=f"{lin['fraction']:.0%} of the G' plateau{suffix}")
        if lin["gamma_end"] is not None and pd.notna(lin["gamma_end"]):
            ax.axvline(lin["gamma_end"], color=color, ls="-.", lw=0.8,
                       label=f"end of linear range {lin['gamma_end']:g}{suffix}")
    ax.set_xscale("log")
    if (agg[["G1_Pa", "G2_Pa"]] > 0).all().all():
        ax.set_yscale("log")
    ax.set_xlabel("strain amplitude gamma0")
    ax.set_ylabel("modulus (Pa)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    lines = textwrap.wrap(caption, width=int(6.4 * 72 / 4.6))  # the figure's width in 8 pt characters
    fig.text(0.01, 0.01, "\n".join(lines), fontsize=8, va="bottom")
    return save_figure(fig, out_png, caption_lines=len(lines))
