"""What the adaptive step's start and its overlap ratchet cost (issue #23, lever 4).

    python bench/step_history.py SWEEP [SWEEP ...] [--window 20]

From the time series of completed runs (no simulation): (1) the steps the first three sample
intervals took beyond what the fourth interval's dt would have needed, the most that starting
the adaptive step from an estimate instead of the a-priori bound could save; (2) the steps a
contact bound from the largest overlap of the last ``--window`` samples (instead of the whole
run's) would have needed, estimated with the Hertz scaling dt ~ overlap^(-1/2) and never above
the run's largest dt (the other bounds). Both as a fraction of the run's steps.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd


def step_history(run: Path, window: int) -> dict[str, float] | None:
    try:
        summary = json.loads((run / "summary.json").read_text())
        series = pd.read_csv(run / "timeseries.csv")
    except (OSError, ValueError):
        return None
    if summary.get("status") != "completed" or "dt_s" not in series or len(series) < 10:
        return None
    steps, time, dt = (series[c].to_numpy(float) for c in ("step", "time_s", "dt_s"))
    start_extra = sum((steps[k] - steps[k - 1]) - (time[k] - time[k - 1]) / dt[4] for k in range(1, 4))
    overlap = series["max_overlap_d"].to_numpy(float)[1:]
    run_max = np.maximum.accumulate(overlap)
    recent = np.array([overlap[max(0, i - window + 1):i + 1].max() for i in range(len(overlap))])
    windowed_dt = np.minimum(dt[1:] * np.sqrt(run_max / recent), dt[1:].max())
    return {"run": run.name, "steps": steps[-1], "start_extra_fraction": start_extra / steps[-1],
            "windowed_steps_ratio": float((1 / windowed_dt).sum() / (1 / dt[1:]).sum())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweeps", nargs="+", type=Path)
    ap.add_argument("--window", type=int, default=20, help="samples of the windowed overlap maximum")
    args = ap.parse_args()
    for sweep in args.sweeps:
        rows = [r for run in sorted((sweep / "runs").iterdir()) if (r := step_history(run, args.window))]
        if not rows:
            print(f"{sweep}: no completed run with a time series")
            continue
        t = pd.DataFrame(rows)
        print(f"{sweep} ({len(t)} runs): first three intervals "
              f"{100 * t.start_extra_fraction.min():.2f}-{100 * t.start_extra_fraction.max():.2f} % of the steps "
              "beyond the fourth interval's dt; a windowed overlap maximum would need "
              f"{t.windowed_steps_ratio.min():.3f}-{t.windowed_steps_ratio.max():.3f} of the steps "
              f"(median {t.windowed_steps_ratio.median():.3f})")


if __name__ == "__main__":
    main()
