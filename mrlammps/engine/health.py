"""What counts as a blown-up run, and what to tell the user to change: NaN positions or
forces, a runaway overlap, LAMMPS errors explained in the scene's own terms."""

from __future__ import annotations

import math
import re

import numpy as np

from mrlammps.deck.build import Deck
from mrlammps.engine.sampler import Sampler
from mrlammps.model.timestep import RUNAWAY_OVERLAP_D

# With the normal-force cap (docs/model.md, "Running through the cap") a deep overlap is the
# model's own yielding, not a blow-up: the capped force cannot stop a pair pushed harder than
# the cap, and the overlap grows only as fast as the flow pushes. The run goes on through any
# overlap, spheres passing through each other included (the dipole force of pairs closer than
# 0.9 d is held at 0.9 d, the van der Waals table reaches 0.001 d). Overlaps beyond this are
# named in the failure message of a blow-up, so that a reader sees whether spheres had passed
# through each other.
PASS_THROUGH_OVERLAP_D = 0.5

# A blow-up of the explicit step, with or without the cap: a sphere displaced relative to the
# flow by more than this (in d) in one step, |F_i| dt / xi. A stable step moves a sphere by a
# fraction of the overlap a contact can take (~1e-3 d); capped contact forces cannot do this.
MAX_STEP_DISPLACEMENT_D = 0.05

class SimulationFailed(RuntimeError):
    """The run blew up; ``advice`` says what to change. What was computed is on disk."""

    def __init__(self, what: str, advice: str, step: int | None = None):
        self.what, self.advice, self.step = what, advice, step
        where = f" at step {step}" if step is not None else ""
        super().__init__(f"simulation failed{where}: {what}. {advice}")


def step_advice(deck: Deck, dt_s: float) -> str:
    """What to change about the time step that was in use (``dt_s``: the adaptive step of the
    interval that failed, or the fixed one), naming the scene field."""
    ts = deck.timestep
    if deck.scene.run.timestep_s == "auto":
        return (f"the automatic time step was {dt_s:.3g} s (its a-priori bound {ts.bound_s:.3g} s, set by "
                f"{ts.limited_by}): set run.timestep_s = {dt_s / 2:.3g} (half of it) to run on a smaller fixed step")
    return (f"reduce run.timestep_s (now {dt_s:.3g} s; stability bound {ts.bound_s:.3g} s, set by {ts.limited_by}), "
            f"e.g. run.timestep_s = {min(dt_s, ts.bound_s) / 2:.3g}")


def weaker_forces_advice(scene) -> str:
    """What lowers the magnetic forces of ``scene``: the field where the magnetization law
    follows it, the saturation magnetization under the saturated law (moments Ms V_p at any field)."""
    if scene.field.magnetization == "saturated":
        return (f"lower material.saturation_magnetization_A_per_m (now {scene.material.saturation_magnetization_A_per_m:.3g}; "
                "the saturated moments do not follow the field)")
    return f"lower field.H_kA_per_m (now {scene.field.H_kA_per_m:g})"


def contact_advice(deck: Deck) -> str:
    m = deck.scene.material
    return (f"raise material.youngs_modulus_Pa (now {m.youngs_modulus_Pa:.3g} Pa) or material.asperity_height_d "
            f"(now {m.asperity_height_d:g}), or {weaker_forces_advice(deck.scene)}")


def check_health(lmp, row: dict[str, float], deck: Deck, n: int, sampler: Sampler | None = None) -> None:
    """Raises SimulationFailed on trouble. Collective on several ranks (gathered atoms,
    reduced sample values), so every rank reaches the same verdict."""
    step = int(row["step"])
    if sampler is not None and lmp.extract_setting("world_size") > 1:
        x, f = sampler.gather(lmp, "x"), sampler.gather(lmp, "f")
    else:
        x = lmp.numpy.extract_atom("x")[:n]
        f = lmp.numpy.extract_atom("f")[:n]
    dt_s = row.get("dt_s", deck.timestep.dt_s)
    dt_s = dt_s if math.isfinite(dt_s) and dt_s > 0 else deck.timestep.dt_s
    if not (np.isfinite(x).all() and np.isfinite(f).all()):
        raise SimulationFailed("positions or forces became NaN/inf",
                               f"The explicit integration diverged: {step_advice(deck, dt_s)}.", step)
    if not all(math.isfinite(v) for v in row.values()):
        raise SimulationFailed("a stress sample is NaN/inf", f"The integration diverged: {step_advice(deck, dt_s)}.",
                               step)
    if deck.scene.kinetics.normal_force_cap is not None:
        _check_capped(f, row, deck, step, dt_s)
        return
    if row["max_overlap_d"] > RUNAWAY_OVERLAP_D:
        raise SimulationFailed(
            f"runaway overlap: two spheres overlap by {row['max_overlap_d']:.3f} d "
            f"(limit {RUNAWAY_OVERLAP_D} d)",
            f"Contacts are too soft for the forces, or the step too large: {contact_advice(deck)}; or "
            f"{step_advice(deck, dt_s)}.",
            step,
        )


def max_step_displacement_d(f: np.ndarray, dt_s: float, deck: Deck) -> float:
    """The largest displacement of a sphere relative to the flow in one step, |F_i| dt / xi, in d
    (reduced units: xi = 1 for equal spheres, f the forces of the last evaluation)."""
    if len(f) == 0:
        return 0.0
    return float(np.sqrt(np.max(np.einsum("ia,ia->i", f, f)))) * dt_s / deck.derived.time_unit


def _check_capped(f: np.ndarray, row: dict[str, float], deck: Deck, step: int, dt_s: float) -> None:
    """The capped contact: a blow-up is a step that moves a sphere too far, not a deep overlap
    (docs/model.md, "Running through the cap"): there is no overlap limit."""
    moved = max_step_displacement_d(f, dt_s, deck)
    if moved > MAX_STEP_DISPLACEMENT_D:
        passed = (f"; the deepest overlap is {row['max_overlap_d']:.3f} d (spheres passing through each other)"
                  if row["max_overlap_d"] > PASS_THROUGH_OVERLAP_D else "")
        raise SimulationFailed(
            f"the explicit step blew up: a sphere moved {moved:.3g} d relative to the flow in one step "
            f"(limit {MAX_STEP_DISPLACEMENT_D} d){passed}",
            f"The integration diverged: {step_advice(deck, dt_s)}.",
            step,
        )


def explain_lammps_error(message: str, deck: Deck, dt_s: float | None = None, *,
                         at_setup: bool = False) -> tuple[str, str]:
    """(what happened, what to change) for a LAMMPS error during a run at time step ``dt_s``
    (default: the deck's first); ``at_setup``: in the deck's setup, before any step was taken,
    where no time step can be the cause."""
    dt_s = deck.timestep.dt_s if dt_s is None else dt_s
    if at_setup and "table inner cutoff" in message:
        inner = "0.001 d" if deck.scene.kinetics.normal_force_cap is not None else "0.5 d"
        return (
            f"two spheres of the initial configuration are closer than {inner} (the van der Waals table's "
            "inner end), before any step was taken",
            "The starting positions overlap: if they were given (positions_d, a continued configuration), "
            "separate the spheres (reduce the overlap to below the asperity height), or let the package "
            "place them (no positions given)",
        )
    if "table inner cutoff" in message and deck.scene.kinetics.normal_force_cap is not None:
        return (
            "two spheres' centres came within 0.001 d of each other (the van der Waals table's inner end "
            "with the normal-force cap): a pair passing through each other almost exactly head on, or a "
            "blow-up of the step",
            f"If the overlaps of the last samples grew slowly (overlap_p99_d, max_overlap_d in the time "
            f"series), rerun with another system.seed; else {step_advice(deck, dt_s)}.",
        )
    if "table inner cutoff" in message:
        return (
            "two spheres came closer than 0.5 d (the van der Waals table's inner end)",
            f"The integration blew up: the contacts are too soft for the forces ({contact_advice(deck)}), "
            f"or {step_advice(deck, dt_s)}.",
        )
    stall = re.search(r"mutual induction did not converge in (\d+) iterations \(relative change ([0-9.eE+-]+)", message)
    if stall:
        accepted = re.search(r"accepted up to ([0-9.eE+-]+)", message)
        above = f", above the {accepted.group(1)} a stalled refresh is taken at" if accepted else ""
        return (
            f"a refresh of the mutual induction stalled: not at its tolerance after {stall.group(1)} iterations, "
            f"the last relative change {stall.group(2)}{above} (the moments of spheres deep in contact can cycle "
            "between near-solutions)",
            "Raise field.induction_tolerance (a refresh is then taken at that change), refresh more often "
            "(field.induction_every_steps: the moments start nearer their solution), or rerun with another "
            "system.seed; the run's samples up to here are kept.",
        )
    if "Lost atoms" in message or "Out of range atoms" in message:
        return ("atoms were lost (moved too far in one step)",
                f"The integration blew up: {step_advice(deck, dt_s)}.")
    return (f"LAMMPS stopped with: {message.strip()}", "See log.lammps in the run directory.")
