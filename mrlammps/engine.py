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
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mrlammps import stress
from mrlammps.deck import Deck, DeckError
from mrlammps.lammps_loader import lammps_module, new_instance
from mrlammps.record import Units
from mrlammps.physics import SampleFrame, read_contacts  # noqa: F401  (read_contacts: its old import path)
from mrlammps.stepping import TimeStepper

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
    timestep: dict[str, Any] | None = None  # the schedule that ran (mrlammps.stepping.TimeStepper.describe)
    precision: dict[str, Any] | None = None  # run.target_sem_percent: what the extension reached


def timeseries_columns(contributions: list[str], oscillatory: bool = False) -> list[str]:
    # oscillatory shear adds the imposed rate gamma0 omega cos(omega t) (the Lissajous plot's
    # second axis); "strain" is then gamma0 sin(omega t), the box tilt / L_z
    cols = ["step", "time_s", "strain", "dt_s"] + (["strain_rate_per_s"] if oscillatory else [])
    for kind in stress.STRESS_KINDS:
        cols += [f"tau_{kind}_{c}_Pa" for c in contributions] + [f"tau_{kind}_total_Pa"]
    cols += ["W_xx_total_Pa", "W_yy_total_Pa", "W_zz_total_Pa"]
    if "magnetic" in contributions:
        cols.append("magnetic_energy_per_particle_J")
    cols += ["contact_number", "max_overlap_d"]
    return cols


def mpi_world() -> tuple[int, int]:
    """(rank, size) of this process in MPI_COMM_WORLD, from a throwaway LAMMPS instance (so
    any launcher works); (0, 1) when run without mpirun. Cached per process."""
    global _WORLD
    if _WORLD is None:
        lmp = new_instance()
        try:
            _WORLD = (int(lmp.extract_setting("world_rank")), int(lmp.extract_setting("world_size")))
        finally:
            lmp.close()
    return _WORLD


_WORLD: tuple[int, int] | None = None


class ParallelUnsupported(DeckError):
    """The scene asks for something that runs on one MPI rank only."""


def parallel_limitations(deck: Deck) -> list[str]:
    """What in ``deck`` cannot run on several MPI ranks (empty: all of it can): the reasons
    of its physics contributions (mrlammps.physics), in deck order."""
    return [reason for c in deck.physics for reason in c.one_rank_reasons()]


# Spheres per MPI rank below which a second rank does not pay (bench/README.md: N = 2000 on
# 2 ranks ran 1.8x faster than on one; the halo of the 4 d dipole cut-off grows relative to a
# rank's domain as it shrinks).
MIN_PARTICLES_PER_RANK = 1000
# Environment variables by which MPI launchers (MPICH/Hydra, Open MPI, PMIx, Slurm) mark their ranks.
_LAUNCHER_VARIABLES = ("PMI_RANK", "PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "SLURM_STEP_NUM_TASKS")


def under_mpi_launcher() -> bool:
    """True when this process was started by an MPI launcher (then it never relaunches)."""
    return any(v in os.environ for v in _LAUNCHER_VARIABLES)


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def ranks_that_pay(deck: Deck, cores: int | None = None) -> tuple[int, str]:
    """How many MPI ranks one simulation of ``deck`` should use on ``cores`` cores, and why:
    1 when the scene is one-rank only (parallel_limitations) or too small to gain."""
    cores = available_cores() if cores is None else cores
    limits = parallel_limitations(deck)
    if limits:
        return 1, "one rank: " + "; ".join(limits)
    n = deck.scene.system.n_particles
    ranks = max(1, min(cores, n // MIN_PARTICLES_PER_RANK))
    if ranks == 1:
        why = (f"one rank: N = {n} is below {2 * MIN_PARTICLES_PER_RANK} spheres, where a second rank pays"
               if cores > 1 else "one rank: one core available")
        return 1, why
    return ranks, f"{ranks} MPI ranks ({cores} cores, N = {n}: at least {MIN_PARTICLES_PER_RANK} spheres per rank)"


def check_parallel(deck: Deck, nranks: int) -> None:
    """Refuse, before LAMMPS runs anything, what cannot run on ``nranks`` > 1 ranks."""
    if nranks <= 1:
        return
    problems = parallel_limitations(deck)
    if problems:
        raise ParallelUnsupported(
            f"this scene cannot run on {nranks} MPI ranks: " + "; ".join(problems)
            + ". Run it on one rank (without mpirun), or change these options"
        )


class Sampler:
    """Reads one sample of every diagnostic from a live LAMMPS instance (reduced units in,
    SI out)."""

    def __init__(self, deck: Deck):
        self.deck = deck
        self.dv = deck.derived
        self.units = Units.of(deck.derived)  # the one conversion of reduced stress to Pa
        self.n = deck.scene.system.n_particles
        self.gdot_red = float(deck.context["shear_rate"])  # reduced shear rate: tilt strain per reduced time
        mod = lammps_module()
        self.GLOBAL, self.LOCAL = mod.LMP_STYLE_GLOBAL, mod.LMP_STYLE_LOCAL
        self.SCALAR, self.VECTOR, self.ARRAY = mod.LMP_TYPE_SCALAR, mod.LMP_TYPE_VECTOR, mod.LMP_TYPE_ARRAY

    def vector(self, lmp, cid: str, n: int) -> np.ndarray:
        """The first ``n`` entries of global compute ``cid``'s vector."""
        v = lmp.numpy.extract_compute(cid, self.GLOBAL, self.VECTOR)
        return np.array(v[:n], dtype=float)

    def gather(self, lmp, name: str) -> np.ndarray:
        """Per-atom ``name`` (3 columns) of all atoms on every rank, ordered by atom id
        (collective: every rank must call it)."""
        raw = lmp.gather_atoms(name, 1, 3)
        return np.ctypeslib.as_array(raw).reshape(self.n, 3).copy()

    def sample(self, lmp, time_s: float | None = None, dt_s: float | None = None) -> dict[str, float]:
        """One row at the current step. ``time_s``: the simulated time (default step x the
        deck's dt; the adaptive schedule passes its own); ``dt_s``: the last step's dt.
        Each physics contribution reads its own virial (mrlammps.physics); the contacts first."""
        scene = self.deck.scene
        dt_s = self.deck.timestep.dt_s if dt_s is None else dt_s
        boxlo, boxhi, xy, yz, xz, _, _ = lmp.extract_box()
        lx, ly, lz = (boxhi[k] - boxlo[k] for k in range(3))
        step = int(lmp.get_thermo("step"))
        # The tilt strain of the last step, which its forces did not see (LAMMPS-NOTES: the
        # one-step lag); read by the contributions that recompute pairs from positions.
        t_now = step * self.deck.timestep.dt_s if time_s is None else time_s
        self.last_step_strain = scene.shear.strain_increment(t_now, dt_s) if step > 0 else 0.0
        frame = SampleFrame(np.asarray(boxlo), lx, ly, lz, xy, xz, yz, step, dt_s)
        readings = {id(c): c.read(self, lmp, frame) for c in sorted(self.deck.physics, key=lambda c: not c.read_first)}
        tensors = {label: t for c in self.deck.physics for label, t in readings[id(c)].tensors.items()}
        contributions = self.deck.contributions

        time_s = step * self.deck.timestep.dt_s if time_s is None else time_s
        row: dict[str, float] = {
            "step": step,
            "time_s": time_s,
            "strain": scene.shear.strain_at(time_s),
            "dt_s": dt_s,  # of the step that ended here (the adaptive step changes it between samples)
        }
        if scene.shear.oscillatory:
            row["strain_rate_per_s"] = scene.shear.rate_at(time_s)
        for kind in stress.STRESS_KINDS:
            total = 0.0
            for c in contributions:
                value = self.units.stress_to_Pa(stress.shear_numbers(c, tensors[c])[kind])
                row[f"tau_{kind}_{c}_Pa"] = value
                total += value
            row[f"tau_{kind}_total_Pa"] = total
        w_total = sum(tensors[c] for c in contributions)
        for a, axis in enumerate("xyz"):
            row[f"W_{axis}{axis}_total_Pa"] = self.units.stress_to_Pa(w_total[a, a])
        for c in self.deck.physics:  # magnetic energy, then contact number and largest overlap
            row.update(readings[id(c)].columns)
        return row


def _check_health(lmp, row: dict[str, float], deck: Deck, n: int, sampler: Sampler | None = None) -> None:
    """Raises SimulationFailed on trouble. Collective on several ranks (gathered atoms,
    reduced sample values), so every rank reaches the same verdict."""
    step = int(row["step"])
    if sampler is not None and lmp.extract_setting("world_size") > 1:
        x, f = sampler.gather(lmp, "x"), sampler.gather(lmp, "f")
    else:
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
    current chunk and returns status "interrupted".

    Under ``mpirun -np K`` every rank calls this with the same deck and runs the same
    commands; the samples are global (reduced over the ranks), so every rank gets the same
    rows, and only rank 0 writes timeseries.csv (LAMMPS writes its log and dumps from rank 0).
    A scene that cannot run on K ranks raises ParallelUnsupported before any command runs."""
    run_dir = Path(run_dir)
    body = deck.body_in(run_dir)  # file names absolute: the working directory is never changed
    start = time.perf_counter()
    lmp = new_instance(log=run_dir / LOG_FILE, screen=screen)
    version = lmp.version()
    rank, nranks = int(lmp.extract_setting("world_rank")), int(lmp.extract_setting("world_size"))
    try:
        check_parallel(deck, nranks)
    except ParallelUnsupported:
        lmp.close()
        raise
    state = _RunState()
    stop = _StopRequest()
    try:
        with open(run_dir / TIMESERIES_FILE if rank == 0 else os.devnull, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=timeseries_columns(deck.contributions, deck.oscillatory), extrasaction="raise")
            writer.writeheader()

            def record(row: dict[str, float]) -> None:  # each sample on disk at once
                writer.writerow(row)
                fh.flush()
                state.rows.append(row)
                state.stepper.observe(row)

            try:
                sampler, induction = _start_run(lmp, deck, body, nranks, state)
                record(sampler.sample(lmp, 0.0, state.stepper.dt_s))
                _sample_loop(lmp, deck, state, record, sampler, induction, nranks, stop, on_sample)
            except KeyboardInterrupt:
                state.status = "interrupted"
            except SimulationFailed as exc:
                state.status, state.error = "failed", str(exc)
            except Exception as exc:  # noqa: BLE001  - LAMMPS stopped in the deck's setup (before any chunk)
                what, advice = _explain_lammps_error(str(exc), deck)
                state.status, state.error = "failed", str(SimulationFailed(what, advice, state.steps_done))
    finally:
        stop.restore()
        with contextlib.suppress(Exception):
            lmp.close()
    return RunOutcome(status=state.status, steps_done=state.steps_done, wall_s=time.perf_counter() - start,
                      error=state.error, rows=state.rows, lammps_version=version,
                      timestep=state.stepper.describe() if state.stepper is not None else None,
                      precision=state.precision or None)


@dataclass
class _RunState:
    """What run_deck has reached: read by its error handlers and its outcome."""

    status: str = "completed"
    error: str | None = None
    steps_done: int = 0
    rows: list[dict[str, float]] = field(default_factory=list)
    stepper: TimeStepper | None = None
    precision: dict[str, Any] = field(default_factory=dict)


def _start_run(lmp, deck: Deck, body: str, nranks: int, state: _RunState):
    """Run the deck's setup and a `run 0`; returns (sampler, induction refresher or None)."""
    lmp.commands_string(body)
    n = deck.scene.system.n_particles
    natoms = lmp.get_natoms()
    if natoms != n:
        raise SimulationFailed(f"random insertion placed only {natoms} of {n} spheres",
                               "Lower system.volume_fraction or system.n_particles.")
    sampler = Sampler(deck)
    state.stepper = TimeStepper(deck)
    if nranks > 1:
        lmp.commands_string(deck.stop_agreement_commands())
    induction = _start_induction(deck, lmp)
    lmp.command("run 0 post no")
    return sampler, induction


def _sample_loop(lmp, deck: Deck, state: _RunState, record: Callable[[dict[str, float]], None], sampler: Sampler,
                 induction, nranks: int, stop: "_StopRequest", on_sample) -> None:
    """Sample interval after sample interval until the stepper is done (or the precision
    target extends it), a stop is agreed, or trouble raises SimulationFailed."""
    stepper = state.stepper
    while not stepper.done or _extend_for_precision(deck, state.rows, stepper, state.precision):
        interval = stepper.next_interval()
        if stepper.adaptive:
            lmp.command(deck.timestep_command(interval.dt_s))
            if interval.dump:
                lmp.command(deck.dump_at_command(state.steps_done + interval.n_steps))
        state.steps_done, state.status = _run_interval(lmp, deck, induction, state.steps_done, interval.n_steps)
        if _stop_agreed(lmp, deck, nranks, state.status == "interrupted" or stop.requested):
            state.status = "interrupted"
        stepper.advance(interval, state.steps_done - stepper.steps_done)
        if interval.dump:
            lmp.command(deck.dump_at_command(None))
        row = sampler.sample(lmp, stepper.time_s, interval.dt_s)
        record(row)
        _check_health(lmp, row, deck, deck.scene.system.n_particles, sampler)
        if on_sample:
            on_sample(row, state.steps_done)
        if state.status == "interrupted":
            break


# run.target_sem_percent: each extension adds this fraction of run.time_s.
EXTENSION_FRACTION = 0.25
PRECISION_OBSERVABLE = "tau_plate_total_Pa"


def _extend_for_precision(deck: Deck, rows: list[dict[str, float]], stepper: TimeStepper,
                          precision: dict[str, Any]) -> bool:
    """With run.target_sem_percent: at the planned end, whether to run on (and extend the
    schedule): the headline's standard error (statistics.steady_mean over the averaging
    window) above the target and run.max_time_s not reached. Records the outcome in
    ``precision``. Every rank sees the same rows, so every rank decides the same."""
    from mrlammps.statistics import steady_mean  # noqa: PLC0415

    run = deck.scene.run
    if run.target_sem_percent is None:
        return False
    window = [r[PRECISION_OBSERVABLE] for r in rows if r["time_s"] >= deck.scene.average_from]
    m = steady_mean(window)
    sem_percent = 100.0 * m.sem / abs(m.mean) if m.mean and math.isfinite(m.sem) else math.inf
    max_time = run.max_time_s if run.max_time_s is not None else MAX_TIME_FACTOR * run.time_s
    precision.update(target_sem_percent=run.target_sem_percent, sem_percent=sem_percent,
                     observable=PRECISION_OBSERVABLE, time_s=stepper.time_s, max_time_s=max_time)
    if sem_percent <= run.target_sem_percent:
        precision["outcome"] = "target reached"
        return False
    if stepper.time_s >= max_time * (1 - 1e-12):
        precision["outcome"] = "max_time_s reached before the target"
        return False
    stepper.extend(min(EXTENSION_FRACTION * run.time_s, max_time - stepper.time_s))
    return True


MAX_TIME_FACTOR = 4.0  # default run.max_time_s: 4 x run.time_s


class _StopRequest:
    """Ctrl-C (SIGINT) during a run only sets a flag: the run stops at the next sample, writes
    its summary, and a second Ctrl-C does not tear it down half-way. On several MPI ranks the
    ranks agree on the stop at the same sample (_stop_agreed). Signal handlers exist only in
    the main thread (a Dask worker thread keeps Python's default: KeyboardInterrupt)."""

    def __init__(self) -> None:
        self.requested = False
        self._previous = None
        try:
            self._previous = signal.signal(signal.SIGINT, self._handle)
        except ValueError:  # not the main thread
            self._previous = None

    def _handle(self, signum, frame) -> None:  # noqa: ARG002
        self.requested = True

    def restore(self) -> None:
        if self._previous is not None:
            # After an interrupted run, further Ctrl-Cs are ignored until the caller (run_scene)
            # has written the summary and put its own handler back.
            signal.signal(signal.SIGINT, signal.SIG_IGN if self.requested else self._previous)
            self._previous = None


def _stop_agreed(lmp, deck: Deck, nranks: int, stop_here: bool) -> bool:
    """Whether the run stops at this sample: this rank's wish, or on several ranks any rank's
    (collective: every rank calls it at every sample)."""
    if nranks <= 1:
        return stop_here
    lmp.command(deck.stop_flag_command(stop_here))
    mod = lammps_module()
    return float(lmp.numpy.extract_compute("mr_stop", mod.LMP_STYLE_GLOBAL, mod.LMP_TYPE_SCALAR)) > 0.5


def _run_interval(lmp, deck: Deck, induction, steps_done: int, n_steps: int) -> tuple[int, str]:
    """Run one sample interval of ``n_steps``, in chunks that end on every moment refresh of
    mutual induction (refreshed after the sample of the step it falls on). Returns the step
    reached and "completed" or "interrupted" (Ctrl-C: the current chunk is finished)."""
    target = steps_done + n_steps
    while steps_done < target:
        if induction and steps_done > 0 and steps_done % induction.every == 0:
            _refresh_induction(induction, lmp, steps_done)
        boundary = min(target, (steps_done // induction.every + 1) * induction.every) if induction else target
        try:
            if deck.oscillatory:
                lmp.command(deck.run_start_command())
            lmp.command(f"run {boundary - steps_done} post no")
        except KeyboardInterrupt:
            return int(lmp.get_thermo("step")), "interrupted"
        except Exception as exc:  # LAMMPS errors arrive as plain exceptions
            what, advice = _explain_lammps_error(str(exc), deck)
            raise SimulationFailed(what, advice, steps_done) from None
        steps_done = int(lmp.get_thermo("step"))
    return steps_done, "completed"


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
