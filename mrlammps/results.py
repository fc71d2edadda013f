"""Steady-state statistics of a run's time series, and the run summary.

Samples of a sheared suspension are correlated in time, so the naive standard error
sigma / sqrt(n) is too small. We use the blocking transformation (Flyvbjerg & Petersen
1989): average neighbouring samples pairwise again and again; the standard error of the
block means rises until the blocks are longer than the correlation time, then plateaus.
We report the largest estimate over levels that keep at least MIN_BLOCKS blocks.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

MIN_BLOCKS = 8


def blocked_standard_error(values) -> tuple[float, int]:
    """(standard error of the mean, number of blocks at the chosen level)."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n < 2:
        return float("nan"), n
    best, best_blocks = np.std(x, ddof=1) / math.sqrt(n), n
    while len(x) >= 2 * MIN_BLOCKS:
        x = 0.5 * (x[: len(x) // 2 * 2 : 2] + x[1 : len(x) // 2 * 2 : 2])
        sem = np.std(x, ddof=1) / math.sqrt(len(x))
        if sem > best:
            best, best_blocks = sem, len(x)
    return float(best), best_blocks


def steady_state(frame: pd.DataFrame, start_s: float) -> dict[str, dict[str, float]]:
    """Mean and blocked standard error of every observable over time >= start_s."""
    window = frame[frame["time_s"] >= start_s]
    out: dict[str, dict[str, float]] = {}
    for col in frame.columns:
        if col in ("step", "time_s", "strain"):
            continue
        sem, blocks = blocked_standard_error(window[col])
        out[col] = {
            "mean": float(window[col].mean()) if len(window) else float("nan"),
            "sem": sem,
            "n_samples": int(len(window)),
            "n_blocks": int(blocks),
        }
    return out


def headline(stats: dict[str, dict[str, float]]) -> dict[str, Any]:
    """The numbers printed at the end of a run."""
    key = "tau_plate_total_Pa"
    if key not in stats:
        return {}
    return {"tau_plate_Pa": stats[key]["mean"], "tau_plate_sem_Pa": stats[key]["sem"]}


def read_timeseries(run_dir: str | Path) -> pd.DataFrame:
    run_dir = Path(run_dir)
    parquet = run_dir / "timeseries.parquet"
    if parquet.exists():
        return pd.read_parquet(parquet)
    return pd.read_csv(run_dir / "timeseries.csv")


def format_table(stats: dict[str, dict[str, float]], contributions: list[str]) -> str:
    """A short plain-text table of the steady-state shear stresses, Pa."""
    lines = [f"{'shear stress (Pa)':<22}" + "".join(f"{c:>22}" for c in [*contributions, "total"])]
    for kind, label in (("plate", "tau_plate (headline)"), ("xz", "-W_xz (LAMMPS pxz)"), ("paper", "tau_paper (eq. 13)")):
        cells = []
        for c in [*contributions, "total"]:
            s = stats.get(f"tau_{kind}_{c}_Pa")
            cells.append(f"{s['mean']:>12.4g} ± {s['sem']:<7.2g}" if s else f"{'-':>22}")
        lines.append(f"{label:<22}" + "".join(f"{c:>22}" for c in cells))
    return "\n".join(lines)
