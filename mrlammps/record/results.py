"""Steady-state statistics of a run's time series, and the run summary.

Samples of a sheared suspension are correlated in time, so the naive standard error
sigma / sqrt(n) is too small. Every number here comes from ``mrlammps.record.statistics``:
the mean over the averaging window with its standard error from the integrated
autocorrelation time, a Student-t 95 % half-width, the number of independent samples
n_eff, a drift test of the window (a straight line's rise over the window against its
error) and the detected start of the steady state, reported beside the fixed window.
"""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from mrlammps.record.statistics import (
    MIN_N_EFF,
    detect_steady_start,
    drift_test,
    steady_mean,
)

HEADLINE = "tau_plate_total_Pa"
NOT_OBSERVABLES = ("step", "time_s", "strain", "dt_s", "stage", "H_kA_per_m", "control_gain")  # staged, controlled runs


def window_drifts(stationary: pd.Series) -> pd.Series:
    """Per run, whether its averaging window was measured and found drifting, from a results
    table's ``<observable>_stationary`` column (bools, or their text read back from a CSV);
    NaN (not measured) is not drift."""
    return stationary.map(lambda v: v is False or str(v).lower() in ("false", "0", "0.0")).astype(bool)


def steady_state(frame: pd.DataFrame, start_s: float) -> dict[str, dict[str, Any]]:
    """Per observable over time >= start_s: mean, sem, ci95_halfwidth, n_eff, tau_int
    (samples), n_samples, trustworthy (n_eff >= 10), stationary and drift_per_window
    (with drift_sem), and steady_start_s, the start of the steady state detected on the
    whole series."""
    window = frame[frame["time_s"] >= start_s]
    times = frame["time_s"].to_numpy()
    out: dict[str, dict[str, Any]] = {}
    for col in frame.columns:
        if col in NOT_OBSERVABLES:
            continue
        values = window[col].to_numpy(dtype=float)
        m = steady_mean(values)
        d = drift_test(values, window["time_s"].to_numpy())
        start = detect_steady_start(frame[col].to_numpy(dtype=float)) if len(frame) else 0
        out[col] = {
            "mean": m.mean,
            "sem": m.sem,
            "ci95_halfwidth": m.ci95_halfwidth,
            "n_eff": m.n_eff,
            "tau_int_samples": m.tau_int,
            "n_samples": m.n,
            "trustworthy": m.trustworthy,
            "stationary": d.stationary,
            "drift_per_window": d.trend_per_window,
            "drift_sem": d.trend_sem,
            "steady_start_s": float(times[start]) if len(times) else math.nan,
        }
        if m.reason:
            out[col]["note"] = m.reason
    return out


def headline(stats: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The numbers printed at the end of a run."""
    if HEADLINE not in stats:
        return {}
    s = stats[HEADLINE]
    return {"tau_plate_Pa": s["mean"], "tau_plate_sem_Pa": s["sem"],
            "tau_plate_ci95_halfwidth_Pa": s.get("ci95_halfwidth"), "n_eff": s.get("n_eff"),
            "stationary": s.get("stationary"), "trustworthy": s.get("trustworthy")}


def warnings_for(stats: dict[str, dict[str, Any]], names: list[str] | None = None) -> list[str]:
    """One loud line per observable whose window drifts or holds too few independent samples."""
    lines = []
    for name in names or list(stats):
        s = stats.get(name)
        if not s or "stationary" not in s:
            continue
        if not s["stationary"]:
            lines.append(
                f"WARNING: {name} is not stationary over the averaging window: it drifts by "
                f"{s['drift_per_window']:.3g} ± {s['drift_sem']:.2g} over the window; the steady state "
                f"appears to start at {s['steady_start_s'] * 1e3:.3g} ms. Its mean is not a steady-state value.")
        if not s["trustworthy"]:
            lines.append(
                f"WARNING: {name}: only {s['n_eff']:.1f} independent samples in the window (< {MIN_N_EFF:g}); "
                "the error bar is itself uncertain (run longer)")
    return lines


def _flags(s: dict[str, Any]) -> str:
    return ("!" if not s.get("stationary", True) else "") + ("*" if not s.get("trustworthy", True) else "")


def uncertainty_line(stats: dict[str, dict[str, Any]], names: list[str],
                     window_s: tuple[float, float] | list[float] | None = None) -> str | None:
    """One plain line on what of ``names`` (the headline first, in detail; the others by name)
    is uncertain, and what to do: fewer than 10 independent samples (the error bar is itself
    uncertain) or a drifting window (the mean is not a steady-state value). With ``window_s``
    (the averaging window) it gives the run time whose window would hold 15 independent
    samples of the first flagged name. None when nothing is flagged."""
    flagged = [n for n in names if n in stats
               and not (stats[n].get("trustworthy", True) and stats[n].get("stationary", True))]
    if not flagged:
        return None
    first, s = flagged[0], stats[flagged[0]]
    what = []
    if not s.get("stationary", True):
        what.append(f"is not stationary over the window (drifts by {s['drift_per_window']:.3g} ± "
                    f"{s['drift_sem']:.2g}; steady from about {s['steady_start_s'] * 1e3:.3g} ms), so its mean is not "
                    "a steady-state value")
    if not s.get("trustworthy", True):
        what.append(f"holds only {s['n_eff']:.1f} independent samples (< {MIN_N_EFF:g}), so its error bar is itself "
                    "uncertain")
    text = f"{'the headline ' if first == HEADLINE else ''}{first} " + ", and it ".join(what)
    if len(flagged) > 1:
        text += f"; {', '.join(flagged[1:])} {'are' if len(flagged) > 2 else 'is'} flagged too (! and * above)"
    advice = "for numbers to publish, run longer"
    if window_s is not None:
        lo, hi = window_s
        factor = max(2, math.ceil(1.5 * MIN_N_EFF / max(s["n_eff"], 0.1))) if not s.get("trustworthy", True) else 2
        advice += f": --set run.time_s={lo + factor * (hi - lo):.3g} ({factor}x the window)"
    return f"WARNING: {text}; {advice}"


def format_table(stats: dict[str, dict[str, Any]], contributions: list[str],
                 window_s: tuple[float, float] | list[float] | None = None) -> str:
    """A short plain-text table of the steady-state shear stresses, Pa (mean ± sem;
    ! = the window drifts, * = fewer than 10 independent samples), with one plain line under
    it on what of the totals is uncertain and what to do (``uncertainty_line``)."""
    lines = [f"{'shear stress (Pa)':<22}" + "".join(f"{c:>24}" for c in [*contributions, "total"])]
    flagged = []
    for kind, label in (("plate", "tau_plate (headline)"), ("xz", "-W_xz (LAMMPS pxz)"), ("paper", "tau_paper (eq. 13)")):
        cells = []
        for c in [*contributions, "total"]:
            s = stats.get(f"tau_{kind}_{c}_Pa")
            cells.append(f"{s['mean']:>12.4g} ± {s['sem']:<7.2g}{_flags(s):<2}" if s else f"{'-':>24}")
        lines.append(f"{label:<22}" + "".join(f"{c:>24}" for c in cells))
        flagged.append(f"tau_{kind}_total_Pa")
    if any(_flags(s) for s in stats.values() if isinstance(s, dict)):
        lines.append("! = the window drifts (not stationary), * = fewer than 10 independent samples")
    line = uncertainty_line(stats, [n for n in flagged if n in stats], window_s)
    if line:
        lines.append(line)
    return "\n".join(lines)
