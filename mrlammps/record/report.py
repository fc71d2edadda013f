"""The text report of a finished run (what `mrlammps run` prints), from its summary alone."""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Any, Protocol

from mrlammps.record.results import HEADLINE, format_table, warnings_for
from mrlammps.record.run_record import RunRecord


class _RunOutcome(Protocol):
    run_dir: Path
    summary: dict[str, Any]


def report(result: _RunOutcome) -> str:
    s = result.summary
    lines = [f"run {result.run_dir}: {s['status']}"]
    if s.get("error"):
        lines.append(f"  {s['error']}")
    resume = _how_to_go_on(result)
    if resume:
        lines.append(resume)
    if s["steady_state"]:
        lo, hi = s["averaging_window_s"]
        lines.append(f"steady state over {lo * 1e3:.3g}-{hi * 1e3:.3g} ms (mean ± standard error from the "
                     "integrated autocorrelation time):")
        # a staged run's window is its last stage's: no run.time_s to advise (the stages set it)
        lines.append(format_table(s["steady_state"], s["contributions"],
                                  None if s.get("stages") else s.get("averaging_window_s")))
        h = s["headline"]
        if h:
            extra = ""
            if h.get("tau_plate_ci95_halfwidth_Pa") is not None:
                extra = (f" (95 % interval ± {h['tau_plate_ci95_halfwidth_Pa']:.2g} Pa, "
                         f"{h['n_eff']:.1f} independent samples"
                         + ("" if h.get("stationary", True) else ", NOT STATIONARY") + ")")
            lines.append(f"headline shear stress tau_plate = {h['tau_plate_Pa']:.4g} ± {h['tau_plate_sem_Pa']:.2g} Pa"
                         + extra)
    c = s.get("creep")
    if c:
        lines.append(f"stress-controlled at {c['stress_Pa']:g} Pa: " + (
            f"mean rate {c['mean_rate_per_s']:.4g} ± {c['rate_sem_per_s']:.2g} 1/s over the window "
            f"({c['state']}; the liquid alone: {c['newtonian_rate_per_s']:.4g} 1/s), strain {c['strain_end']:.4g} at the end"
            if "mean_rate_per_s" in c else f"{c['state']}"))
    for st in s.get("stages") or []:
        means = st.get("tau_plate_total_Pa")
        lines.append(f"stage {st['index']}: {st['start_s'] * 1e3:.4g}-{st['end_s'] * 1e3:.4g} ms at {st['rate_per_s']:g} 1/s, "
                     f"{st['H_kA_per_m']:g} kA/m: tau_plate = "
                     + (f"{means['mean']:.4g} ± {means['sem']:.2g} Pa over {st['window_s'][0] * 1e3:.4g}-"
                        f"{st['window_s'][1] * 1e3:.4g} ms" + ("" if means.get("trustworthy", True) else
                                                             f" (* {means['n_eff']:.1f} independent samples)")
                        if means else "not reached"))
    prov = s["provenance"]
    lines.append(
        (f"{prov['steps']} steps in {prov['wall_s']:.1f} s ({prov['steps_per_s']:.0f} steps/s), " if not s.get("continued")
         else f"{prov['steps']} steps, the last {prov['steps'] - s['continued'][-1]['from_step']} continued in "
              f"{prov['wall_s']:.1f} s ({prov['steps_per_s']:.0f} steps/s; {len(s['continued'])} parts), ")
        + (f"dt adapted {s['timestep']['dt_min_s']:.3g}-{s['timestep']['dt_max_s']:.3g} s (first {s['timestep']['dt_s']:.3g} s, "
           f"{s['timestep']['limited_by']})" if s["timestep"].get("policy") == "adaptive" and "dt_min_s" in s["timestep"]
           else f"dt = {s['timestep']['dt_s']:.3g} s ({s['timestep']['limited_by']})")
        + (f", dipoles every {s['timestep']['dipole_every_steps']} steps" if s["timestep"].get("dipole_every_steps", 1) > 1 else "")
    )
    st = s.get("startup")
    if st and st.get("startup_note"):
        lines.append(f"start-up: {st['startup_note']}")
    elif st:
        lines.append(f"start-up: peak {st['stress'].removesuffix('_Pa')} {st['startup_peak_Pa']:.4g} Pa at strain "
                     f"{st['startup_peak_strain']:.3g}, {st['overshoot_ratio']:.3g} x the steady mean")
    p = s.get("precision")
    if p:
        lines.append(
            f"precision: target sem {p['target_sem_percent']:g} % of {p['observable']}: {p['outcome']} "
            f"(sem {p['sem_percent']:.3g} % at {p['time_s'] * 1e3:.4g} ms; cap {p['max_time_s'] * 1e3:.4g} ms)"
        )
    table_warnings = set(warnings_for(s["steady_state"], [HEADLINE])) if s["steady_state"] else set()
    for note in s["notes"]:
        if note in table_warnings:
            continue  # already printed under the table
        lines.append(f"note: {note}")
    return "\n".join(lines)


def _how_to_go_on(result: _RunOutcome) -> str | None:
    """Where an interrupted run stopped and the command that goes on from its last checkpoint
    (None for any other run, or one without a checkpoint or a planned end)."""
    s = result.summary
    checkpoint = s.get("checkpoint") or {}
    if s.get("status") != "interrupted" or checkpoint.get("time_s") is None:
        return None
    planned = (RunRecord(result.run_dir).scene_data.get("run") or {}).get("time_s")
    reached = float(checkpoint["time_s"])
    if not isinstance(planned, (int, float)) or reached >= planned:
        return None
    return (f"stopped at t = {reached * 1e3:.3g} ms of {planned * 1e3:.4g} ms; its last checkpoint keeps it, to go on: "
            f"mrlammps continue {shlex.quote(str(result.run_dir))} --time {planned * 1e3:.10g}ms")
