"""A run's summary (summary.json): its status, steady-state statistics, time step, units,
notes and provenance, put together from the scene, the deck and what the engine reached."""

from __future__ import annotations

import math
import time
from typing import Any

import pandas as pd

from mrlammps import PHYSICS_VERSION, __version__
from mrlammps.deck.build import Deck
from mrlammps.deck.physics.contacts import Contacts
from mrlammps.deck.physics.dipoles import Dipoles
from mrlammps.deck.physics.vdw import VanDerWaals
from mrlammps.engine.health import weaker_forces_advice
from mrlammps.engine.environment import describe_environment, package_source
from mrlammps.engine.plugin.build import plugin_provenance
from mrlammps.engine.run import RunOutcome
from mrlammps.model.derived import at_rate, in_field, mason_number
from mrlammps.model.induction import STALL_ACCEPT, STALL_DRIFT_FRACTION
from mrlammps.model.units import Units
from mrlammps.record.files import (
    DECK_FILE,
    DUMP_FILE,
    LOG_FILE,
    TIMESERIES_CSV,
    TIMESERIES_PARQUET,
)
from mrlammps.record.results import HEADLINE, headline, steady_state, warnings_for
from mrlammps.record.startup import startup_overshoot
from mrlammps.record.statistics import steady_mean
from mrlammps.scene.schema import Scene
from mrlammps.scene.stages import Protocol


def start_time() -> str:
    """The wall-clock start of a run, as the summary's provenance states it."""
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def run_summary(scene: Scene, deck: Deck, outcome: RunOutcome, frame: pd.DataFrame, plugin_note: str,
                started: str, nranks: int) -> dict[str, Any]:
    """The summary of a run that reached ``outcome`` with the time series ``frame``."""
    stats = steady_state(frame, scene.average_from) if not frame.empty else {}
    reached = float(frame["time_s"].iloc[-1]) if not frame.empty else 0.0
    summary = {
        "status": outcome.status,
        "error": outcome.error,
        "scene": scene.name,
        "scene_hash": scene.content_hash(),
        # docs/model.md, "Mason number"; of no single rate in a staged or stress-controlled run (its
        # stages and its creep section state theirs)
        "mason_number": None if scene.stages or scene.shear.stress_controlled else mason_number(scene),
        **({"size_distribution": scene.sizes.describe()} if scene.sizes is not None else {}),
        "contributions": deck.contributions,
        "headline": headline(stats) if reached >= scene.average_from else {},
        "averaging_window_s": [scene.average_from, reached],
        "steady_state": stats if reached > scene.average_from else {},
        "notes": _notes(scene, deck, plugin_note, reached) + _overlap_warning(scene, frame) + _stall_note(frame)
        + (warnings_for(stats, [HEADLINE]) if reached > scene.average_from else []),
        "timestep": {
            "dt_s": deck.timestep.dt_s,  # the first (a-priori) step; the standalone deck's step
            "chosen": "auto" if scene.run.timestep_s == "auto" else "user",
            "limited_by": deck.timestep.limited_by,
            "bounds_s": deck.timestep.bounds_s,
            "dipole_every_steps": deck.every_steps,
            "sample_interval_s": deck.sample_interval_s,
            **(outcome.timestep or {"policy": "adaptive" if deck.adaptive_timestep else "fixed"}),
        },
        **({"precision": outcome.precision} if outcome.precision else {}),
        **({"stages": stage_statistics(scene, frame)} if scene.stages else {}),
        **({"creep": creep_statistics(scene, frame)} if scene.shear.stress_controlled and not frame.empty else {}),
        **({"checkpoint": outcome.checkpoint} if getattr(outcome, "checkpoint", None) else {}),
        **_startup_section(scene, frame, reached, stats),
        "units": Units.of(deck.derived).as_dict(),
        "derived": deck.derived.as_dict(),
        "provenance": _provenance(deck, outcome, started, nranks),
        "files": {
            "deck": DECK_FILE,
            "log": LOG_FILE,
            "timeseries": [TIMESERIES_CSV, TIMESERIES_PARQUET],
            "dump": DUMP_FILE if deck.dump_every else None,
        },
    }
    return summary


# The stresses each stage of a staged run states (over the second half of the stage).
STAGE_OBSERVABLES = ("tau_plate_total_Pa", "tau_xz_total_Pa", "tau_paper_total_Pa", "tau_plate_magnetic_Pa")


# A stress-controlled run is "arrested" when the 95 % upper bound of its mean rate over the
# window (or the largest rate in it) is below this fraction of the rate the liquid alone would
# flow at (stress / eta), "flowing" when the 95 % lower bound (or the smallest rate) is above
# it, else "undecided".
ARREST_FRACTION = 0.01


def creep_statistics(scene: Scene, frame: pd.DataFrame) -> dict[str, Any]:
    """A stress-controlled run (engine.control): the imposed stress, the mean rate over the
    averaging window with its error, the strain reached, the apparent viscosity stress / rate
    and whether the strain stopped growing (ARREST_FRACTION, criterion stated)."""
    sigma, eta = float(scene.shear.stress_Pa), scene.fluid.viscosity_Pa_s
    window = frame[frame["time_s"] >= scene.average_from]
    m = steady_mean(window["strain_rate_per_s"].to_numpy(float)) if len(window) else None
    newtonian = sigma / eta
    out: dict[str, Any] = {"stress_Pa": sigma, "newtonian_rate_per_s": newtonian,
                           "strain_end": float(frame["strain"].iloc[-1]),
                           "criterion": f"arrested if the 95 % upper bound of the window's mean rate (or its largest "
                                        f"rate) is below {ARREST_FRACTION:g} x stress / eta, flowing if its lower bound "
                                        "(or its smallest rate) is above"}
    if m is None or not math.isfinite(m.mean):
        return {**out, "state": "not reached"}
    half = m.ci95_halfwidth if math.isfinite(m.ci95_halfwidth) else math.inf
    threshold = ARREST_FRACTION * newtonian
    rates = window["strain_rate_per_s"].to_numpy(float)
    # the window's own range decides where its interval cannot (a series that does not decorrelate)
    state = ("arrested" if min(m.mean + half, rates.max()) < threshold
             else "flowing" if max(m.mean - half, rates.min()) > threshold else "undecided")
    out.update(mean_rate_per_s=m.mean, rate_sem_per_s=m.sem, rate_ci95_halfwidth_per_s=m.ci95_halfwidth,
               window_strain=float(window["strain"].iloc[-1] - window["strain"].iloc[0]),
               apparent_viscosity_Pa_s=sigma / m.mean if m.mean > 0 else math.inf, state=state,
               mason_number=mason_number(at_rate(scene, m.mean)) if m.mean > 0 else None)
    return out


def stage_statistics(scene: Scene, frame: pd.DataFrame) -> list[dict[str, Any]]:
    """Per stage of a staged run: its times, rate and field, and the mean of each stress over
    the stage's second half (where a step test's response has mostly settled; the time
    series holds the transient) with its standard error; a stage the run did not reach has
    no means."""
    protocol = Protocol(scene)
    out = []
    for i, (start, end) in enumerate(zip(protocol.starts, protocol.boundaries_s())):
        window = [0.5 * (start + end), end]
        rows = frame[(frame["time_s"] >= window[0] * (1 - 1e-12)) & (frame["time_s"] <= end * (1 + 1e-12))] \
            if not frame.empty else frame
        stage_scene = at_rate(in_field(scene, protocol.field_of(i)), protocol.rate_of(i))
        entry = {"index": i, "start_s": start, "end_s": end, "rate_per_s": protocol.rate_of(i),
                 "H_kA_per_m": protocol.field_of(i), "mason_number": mason_number(stage_scene),
                 "window_s": window, "n_samples": len(rows)}
        reached = not frame.empty and float(frame["time_s"].iloc[-1]) >= end * (1 - 1e-12)
        for column in STAGE_OBSERVABLES:
            if reached and column in rows:
                m = steady_mean(rows[column].to_numpy(float))
                entry[column] = {"mean": m.mean, "sem": m.sem, "n_eff": m.n_eff, "trustworthy": m.trustworthy}
        out.append(entry)
    return out


def _startup_section(scene: Scene, frame: pd.DataFrame, reached: float, stats: dict[str, Any]) -> dict[str, Any]:
    """{"startup": the stress overshoot of start-up} for a steady-shear run that reached its
    averaging window (mrlammps.record.startup; without a start-up in the run, the reason),
    else nothing."""

    if scene.stages or scene.shear.oscillatory or scene.shear.stress_controlled or scene.shear.rate_per_s <= 0 or frame.empty or reached <= scene.average_from:
        return {}
    found = startup_overshoot(frame["time_s"], frame["strain"], frame[HEADLINE], scene.average_from,
                              steady_sem_Pa=(stats.get(HEADLINE) or {}).get("sem"))
    return {"startup": {**found, "stress": HEADLINE}} if found else {}


def _provenance(deck: Deck, outcome, started: str, nranks: int) -> dict[str, Any]:
    """What ran, where and how fast (summary["provenance"]): the package (version, source and
    git commit), the LAMMPS (version and build), the plugin (path and hashes), the deck."""
    return {
        "mrlammps": __version__,
        "source": package_source(),
        "physics_version": PHYSICS_VERSION,
        "lammps_version": outcome.lammps_version,
        "lammps": outcome.lammps_build,
        "deck_sha256": deck.sha256,
        "seed": deck.scene.system.seed,
        "integrator": deck.integrator,
        "plugin": deck.plugin_path,
        **plugin_provenance(deck.plugin_path),
        "started": started,
        "wall_s": outcome.wall_s,
        "steps": outcome.steps_done,
        # of this part (a continued run: from its checkpoint's step on)
        "steps_per_s": ((outcome.steps_done - getattr(outcome, "first_step", 0)) / outcome.wall_s
                        if outcome.wall_s > 0 else float("nan")),
        "mpi_ranks": nranks,
        "omp_threads": getattr(outcome, "threads", 1),
        "environment": describe_environment(),
    }


def _overlap_warning(scene: Scene, frame: pd.DataFrame) -> list[str]:
    """A WARNING when a contact got deeper than the asperity height h (material.asperity_height_d):
    the Hertz law is that of the asperities (docs/model.md, "Forces"), so deeper the spheres'
    cores interpenetrate and the contact force is no longer the model's."""
    if frame.empty or "max_overlap_d" not in frame:
        return []
    deepest, h = float(frame["max_overlap_d"].max()), scene.material.asperity_height_d
    if not deepest > h:
        return []
    return [f"WARNING: contacts reached an overlap of {deepest:.3g} d, {deepest / h:.3g} x the asperity height "
            f"material.asperity_height_d = {h:g}: the Hertz asperity law no longer describes them (the spheres' "
            f"cores interpenetrate); raise material.youngs_modulus_Pa (now {scene.material.youngs_modulus_Pa:.3g} Pa) "
            f"or material.asperity_height_d, or {weaker_forces_advice(scene)}"]


def _stall_note(frame: pd.DataFrame) -> list[str]:
    """How many induction refreshes were taken stalled (model.induction.STALL_ACCEPT), if any."""
    if frame.empty or "induction_stalled_refreshes" not in frame:
        return []
    n = int(frame["induction_stalled_refreshes"].sum())
    if n == 0:
        return []
    return [f"mutual induction: {n} refresh(es) stalled before the tolerance and were taken at a relative change of "
            f"at most {float(frame['induction_stalled_max_change'].max()):.3g} (accepted up to {STALL_ACCEPT:g}, or "
            f"{STALL_DRIFT_FRACTION:g} of the refresh's own drift since the last one; column "
            "induction_stalled_refreshes)"]


def _notes(scene: Scene, deck: Deck, plugin_note: str, reached: float) -> list[str]:
    notes = [plugin_note]
    if scene.shear.oscillatory:
        notes.append(
            f"oscillatory shear: gamma(t) = {scene.shear.strain_amplitude:g} sin(2 pi {scene.shear.frequency_Hz:g} Hz t); "
            f"shear.rate_per_s is the peak rate gamma0 omega = {scene.shear.rate_per_s:.4g} 1/s (set from them); "
            "the steady_state means average over the cycles: G', G'' from `mrlammps oscillatory RUN_DIR`"
        )
    sizes = scene.sizes
    if sizes is not None:  # docs/model.md, "Polydispersity"
        notes.append(
            f"polydisperse spheres: {sizes.label()}; sampled median {sizes.describe()['sampled_median_diameter_m']:.4g} m, "
            f"{sizes.d_min_m:.4g}..{sizes.d_max_m:.4g} m; reduced length d = D[4,3] = {sizes.d_ref_m:.4g} m; "
            f"{sizes.n_classes} size classes for the van der Waals tables (a sphere's diameter within "
            f"{100 * sizes.class_error:.3g} % of its class's); c_m with the pair's mean diameter (d_i + d_j)/2; "
            "the time step bounded by the smallest sphere"
        )
    if scene.material.density_kg_per_m3 is not None and scene.kinetics.rotation != "inertial":
        notes.append(f"material.density_kg_per_m3 = {scene.material.density_kg_per_m3:g} is unused here: it acts on "
                     f"inertial rotation only (kinetics.rotation = \"inertial\"; this run's is "
                     f"\"{scene.kinetics.rotation}\")")
    # each contribution's notes (mrlammps.deck.physics), in the order the summary has always had
    for kind in (VanDerWaals, Dipoles, Contacts):
        notes += [n for c in deck.physics if isinstance(c, kind) for n in c.notes(deck)]
    if scene.run.timestep_s != "auto" and deck.timestep.dt_s > deck.timestep.bound_s:
        notes.append(
            f"WARNING: run.timestep_s = {deck.timestep.dt_s:.3g} s exceeds the stability bound "
            f"{deck.timestep.bound_s:.3g} s ({deck.timestep.limited_by})"
        )
    if reached < scene.average_from:
        notes.append("the run stopped before the averaging window: no steady-state values")
    return notes
