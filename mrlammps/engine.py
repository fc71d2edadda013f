"""Run a deck in-process through the LAMMPS Python module, in chunks, sampling the stress.

A thin, honest wrapper in the spirit of ASE's calculators: LAMMPS does the physics; this
module only steps it, reads what it computed (virials per sub-style, contact forces,
the dipole pair virial) between chunks, watches for trouble and writes what it has as it
goes, so nothing is lost when a run dies or is interrupted.
"""

from __future__ import annotations

import contextlib
import csv
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mrlammps import stress
from mrlammps.deck import Deck
from mrlammps.lammps_loader import lammps_module, new_instance
from mrlammps.model import MU0

TIMESERIES_FILE = "timeseries.csv"
LOG_FILE = "log.lammps"
# A contact deeper than this (in d) means the time step is far too large.
RUNAWAY_OVERLAP_D = 0.15


class SimulationFailed(RuntimeError):
    """The run blew up; ``advice`` says what to change. What was computed is on disk."""

    def __init__(self, what: str, advice: str, step: int | None = None):
        self.what, self.advice, self.step = what, advice, step
        where = f" at step {step}" if step is not None else ""
        super().__init__(f"simulation failed{where}: {what}. {advice}")


@dataclass
class RunOutcome:
    status: str  # "completed", "interrupted", "failed"
    steps_done: int
    wall_s: float
    error: str | None = None
    rows: list[dict[str, float]] = field(default_factory=list)
    lammps_version: int | None = None  # LAMMPS's numeric version date, e.g. 20250722


@contextlib.contextmanager
def _working_directory(path: Path):
    old = Path.cwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(old)


def timeseries_columns(contributions: list[str]) -> list[str]:
    cols = ["step", "time_s", "strain"]
    for kind in stress.STRESS_KINDS:
        cols += [f"tau_{kind}_{c}_Pa" for c in contributions] + [f"tau_{kind}_total_Pa"]
    cols += ["W_xx_total_Pa", "W_yy_total_Pa", "W_zz_total_Pa"]
    if "magnetic" in contributions:
        cols.append("magnetic_energy_per_particle_J")
    cols += ["contact_number", "max_overlap_d"]
    return cols


def read_contacts(lmp) -> np.ndarray:
    """Rows of the deck's `compute contacts` (dist dx dy dz p1 p2 p3: overlapping pairs,
    dx = x_i - x_j, p = tangential force on i), reduced units."""
    mod = lammps_module()
    nrows = lmp.extract_compute("contacts", mod.LMP_STYLE_LOCAL, mod.LMP_SIZE_ROWS)
    if not nrows:
        return np.zeros((0, 7))
    arr = lmp.numpy.extract_compute("contacts", mod.LMP_STYLE_LOCAL, mod.LMP_TYPE_ARRAY)
    return np.array(arr, dtype=float).reshape(-1, 7)


class Sampler:
    """Reads one sample of every diagnostic from a live LAMMPS instance (reduced units in,
    SI out)."""

    def __init__(self, deck: Deck):
        self.deck = deck
        self.dv = deck.derived
        self.n = deck.scene.system.n_particles
        self.gdot_dt = float(deck.context["shear_rate"]) * float(deck.context["dt"])  # tilt strain per step
        mod = lammps_module()
        self.GLOBAL, self.LOCAL = mod.LMP_STYLE_GLOBAL, mod.LMP_STYLE_LOCAL
        self.SCALAR, self.VECTOR, self.ARRAY = mod.LMP_TYPE_SCALAR, mod.LMP_TYPE_VECTOR, mod.LMP_TYPE_ARRAY

    def _vector(self, lmp, cid: str, n: int) -> np.ndarray:
        v = lmp.numpy.extract_compute(cid, self.GLOBAL, self.VECTOR)
        return np.array(v[:n], dtype=float)

    def sample(self, lmp) -> dict[str, float]:
        scene, dv = self.deck.scene, self.dv
        boxlo, boxhi, xy, yz, xz, _, _ = lmp.extract_box()
        lx, ly, lz = (boxhi[k] - boxlo[k] for k in range(3))
        volume = lx * ly * lz
        step = int(lmp.get_thermo("step"))
        tensors: dict[str, np.ndarray] = {}
        contributions = self.deck.contributions
        contacts = read_contacts(lmp)
        if "magnetic" in contributions:
            if scene.dipole.style == "point":
                tensors["magnetic"] = self._vector(lmp, "mag_virial", 9).reshape(3, 3) / volume
            else:
                x = lmp.numpy.extract_atom("x")[: self.n]
                mu = lmp.numpy.extract_atom("mu")[: self.n, :3]
                # Forces of the last step saw the tilt before fix deform's end-of-step update.
                # (At step 0 the forces come from setup, with the current tilt.)
                xz_forces = xz - self.gdot_dt * lz if (self.deck.context["shear"] and step > 0) else xz
                dims = stress.box_dimensions(lx, ly, lz, xy, xz_forces, yz)
                tensors["magnetic"] = stress.native_dipole_tensor(
                    scene.dipole.style, x - np.asarray(boxlo), mu, dims, scene.dipole.cutoff_d, volume
                )
        if "vdw" in contributions:
            tensors["vdw"] = stress.tensor_from_lammps6(self._vector(lmp, "pres_vdw", 6))
        contact6 = self._vector(lmp, "pres_contact", 6)
        dr, ft = contacts[:, 1:4], contacts[:, 4:7]
        w_n, w_t = stress.contact_split(contact6, dr, ft, volume)
        tensors["normal"] = w_n
        if "tangential" in contributions:
            tensors["tangential"] = w_t

        to_pa = dv.stress_unit
        time_s = step * self.deck.timestep.dt_s
        row: dict[str, float] = {
            "step": step,
            "time_s": time_s,
            "strain": scene.shear.rate_per_s * time_s,
        }
        for kind in stress.STRESS_KINDS:
            total = 0.0
            for c in contributions:
                value = stress.shear_numbers(c, tensors[c])[kind] * to_pa
                row[f"tau_{kind}_{c}_Pa"] = value
                total += value
            row[f"tau_{kind}_total_Pa"] = total
        w_total = sum(tensors[c] for c in contributions)
        for a, axis in enumerate("xyz"):
            row[f"W_{axis}{axis}_total_Pa"] = w_total[a, a] * to_pa
        if "magnetic" in contributions:
            pair_energy = lmp.numpy.extract_compute("mag_energy", self.GLOBAL, self.SCALAR)
            zeeman = -MU0 * dv.moment * scene.field.H_kA_per_m * 1e3
            row["magnetic_energy_per_particle_J"] = zeeman + float(pair_energy) * dv.energy_unit / self.n
        row["contact_number"] = 2.0 * len(contacts) / self.n
        row["max_overlap_d"] = float(np.max(1.0 - contacts[:, 0])) if len(contacts) else 0.0
        return row


def _check_health(lmp, row: dict[str, float], deck: Deck, n: int) -> None:
    step = int(row["step"])
    x = lmp.numpy.extract_atom("x")[:n]
    f = lmp.numpy.extract_atom("f")[:n]
    dt_note = (
        f"the time step ({deck.timestep.dt_s:.3g} s; stability bound {deck.timestep.bound_s:.3g} s, "
        f"set by {deck.timestep.limited_by})"
    )
    if not (np.isfinite(x).all() and np.isfinite(f).all()):
        raise SimulationFailed(
            "positions or forces became NaN/inf",
            f"The explicit integration diverged: reduce {dt_note}, e.g. run.timestep_s = "
            f"{deck.timestep.bound_s / 2:.3g}.",
            step,
        )
    if not all(math.isfinite(v) for v in row.values()):
        raise SimulationFailed("a stress sample is NaN/inf", f"Reduce {dt_note}.", step)
    if row["max_overlap_d"] > RUNAWAY_OVERLAP_D:
        raise SimulationFailed(
            f"runaway overlap: two spheres overlap by {row['max_overlap_d']:.3f} d "
            f"(limit {RUNAWAY_OVERLAP_D} d)",
            f"Contacts are too soft for the forces or {dt_note} is too large: reduce run.timestep_s "
            f"(try {deck.timestep.bound_s / 2:.3g}) or raise material.youngs_modulus_Pa / asperity_height_d.",
            step,
        )


def _explain_lammps_error(message: str, deck: Deck) -> tuple[str, str]:
    dt = f"run.timestep_s (now {deck.timestep.dt_s:.3g} s; try {deck.timestep.bound_s / 2:.3g})"
    if "table inner cutoff" in message:
        return (
            "two spheres came closer than 0.5 d (the van der Waals table's inner end)",
            f"The integration blew up: reduce {dt}.",
        )
    if "Lost atoms" in message or "Out of range atoms" in message:
        return ("atoms were lost (moved too far in one step)", f"The integration blew up: reduce {dt}.")
    return (f"LAMMPS stopped with: {message.strip()}", "See log.lammps in the run directory.")


def _start_induction(deck: Deck, lmp):
    """Mutual induction hook (mrlammps.induction): None without it; else the refresher,
    after solving the moments of the initial configuration."""
    from mrlammps.induction import make_induction  # noqa: PLC0415

    induction = make_induction(deck)
    if induction:
        _refresh_induction(induction, lmp, 0)
    return induction


def _refresh_induction(induction, lmp, step: int) -> None:
    from mrlammps.induction import InductionNotConverged  # noqa: PLC0415

    try:
        induction.refresh(lmp)
    except InductionNotConverged as exc:
        raise SimulationFailed(str(exc), "Raise field.induction_tolerance or use a weaker law.", step) from None


def run_deck(
    deck: Deck,
    run_dir: str | Path,
    *,
    on_sample: Callable[[dict[str, float], int], None] | None = None,
    screen: bool = False,
) -> RunOutcome:
    """Run ``deck`` (already written into ``run_dir``) in chunks of ``deck.sample_every``
    steps. Each sample is appended to timeseries.csv at once. Ctrl-C stops after the
    current chunk and returns status "interrupted"."""
    run_dir = Path(run_dir)
    columns = timeseries_columns(deck.contributions)
    n = deck.scene.system.n_particles
    rows: list[dict[str, float]] = []
    start = time.perf_counter()
    lmp = new_instance(log=run_dir / LOG_FILE, screen=screen)
    version = lmp.version()
    status, error, steps_done = "completed", None, 0
    try:
        with _working_directory(run_dir), open(TIMESERIES_FILE, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=columns, extrasaction="raise")
            writer.writeheader()
            try:
                lmp.commands_string(deck.body)
                natoms = lmp.get_natoms()
                if natoms != n:
                    raise SimulationFailed(
                        f"random insertion placed only {natoms} of {n} spheres",
                        "Lower system.volume_fraction or system.n_particles.",
                    )
                sampler = Sampler(deck)
                induction = _start_induction(deck, lmp)
                lmp.command("run 0 post no")
                row = sampler.sample(lmp)
                writer.writerow(row)
                rows.append(row)
                # Chunks end at every sample and, with mutual induction, every moment refresh.
                every = [deck.sample_every] + ([induction.every] if induction else [])
                while steps_done < deck.total_steps:
                    if induction and steps_done > 0 and steps_done % induction.every == 0:
                        _refresh_induction(induction, lmp, steps_done)  # after the sample of this step
                    boundary = min((steps_done // k + 1) * k for k in every)
                    chunk = min(boundary, deck.total_steps) - steps_done
                    try:
                        lmp.command(f"run {chunk} post no")
                    except KeyboardInterrupt:
                        status = "interrupted"
                    except Exception as exc:  # LAMMPS errors arrive as plain exceptions
                        what, advice = _explain_lammps_error(str(exc), deck)
                        raise SimulationFailed(what, advice, steps_done) from None
                    steps_done = int(lmp.get_thermo("step"))
                    at_sample = steps_done % deck.sample_every == 0 or steps_done >= deck.total_steps
                    if not at_sample and status != "interrupted":
                        continue
                    row = sampler.sample(lmp)
                    writer.writerow(row)
                    fh.flush()
                    rows.append(row)
                    _check_health(lmp, row, deck, n)
                    if on_sample:
                        on_sample(row, steps_done)
                    if status == "interrupted":
                        break
            except KeyboardInterrupt:
                status = "interrupted"
            except SimulationFailed as exc:
                status, error = "failed", str(exc)
    finally:
        with contextlib.suppress(Exception):
            lmp.close()
    return RunOutcome(status=status, steps_done=steps_done, wall_s=time.perf_counter() - start, error=error,
                      rows=rows, lammps_version=version)


def describe_environment() -> dict[str, Any]:
    import platform  # noqa: PLC0415
    import importlib.metadata as md  # noqa: PLC0415

    def ver(pkg: str) -> str | None:
        try:
            return md.version(pkg)
        except md.PackageNotFoundError:
            return None

    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "lammps_wheel": ver("lammps"),
        "numpy": ver("numpy"),
        "mdanalysis": ver("MDAnalysis"),
    }
