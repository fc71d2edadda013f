"""Run a deck in-process through the LAMMPS Python module, in chunks, sampling the stress.

A thin, honest wrapper in the spirit of ASE's calculators: LAMMPS does the physics; this
module only steps it, reads what it computed (virials per sub-style, contact forces,
the dipole pair virial) between chunks, watches for trouble and writes what it has as it
goes, so nothing is lost when a run dies or is interrupted.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mrlammps import PHYSICS_VERSION, __version__
from mrlammps.deck.build import Deck
from mrlammps.engine.control import StressControl
from mrlammps.engine.environment import describe_lammps, this_engine_fingerprint
from mrlammps.engine.health import SimulationFailed, check_health, explain_lammps_error
from mrlammps.engine.induction import make_induction
from mrlammps.engine.interrupts import StopRequest, stop_requests
from mrlammps.engine.lammps_loader import lammps_module, new_instance
from mrlammps.engine.parallel import ParallelUnsupported, check_parallel, mpi_world
from mrlammps.engine.plugin.build import sources_sha256
from mrlammps.engine.sampler import Sampler, timeseries_columns
from mrlammps.engine.stepping import TimeStepper
from mrlammps.model.induction import InductionNotConverged
from mrlammps.record.checkpoint import (
    Checkpoint,
    CheckpointError,
    continuation_identity,
    other_restart,
)
from mrlammps.record.files import (
    CHECKPOINT_FILE,
    DUMP_FILE,
    LOG_FILE,
    RESTART_FILES,
    TIMESERIES_CSV,
)
from mrlammps.record.run_record import TimeseriesWriter
from mrlammps.record.rundir import claim_files
from mrlammps.record.statistics import steady_mean


@dataclass
class RunOutcome:
    status: str  # "completed", "interrupted", "failed"
    steps_done: int
    wall_s: float
    error: str | None = None
    rows: list[dict[str, float]] = field(default_factory=list)
    lammps_version: int | None = None  # LAMMPS's numeric version date, e.g. 20250722
    lammps_build: dict[str, Any] | None = None  # the LAMMPS that ran (mrlammps.engine.environment.describe_lammps)
    timestep: dict[str, Any] | None = None  # the schedule that ran (mrlammps.engine.stepping.TimeStepper.describe)
    precision: dict[str, Any] | None = None  # run.target_sem_percent: what the extension reached
    threads: int = 1  # OpenMP threads per MPI rank the run used (LAMMPS's comm->nthreads)
    first_step: int = 0  # a continued run: the step it started from (its checkpoint's)
    checkpoint: dict[str, Any] | None = None  # the last checkpoint written (step, time_s), or why none could be


def _start_induction(deck: Deck, lmp, resumed: bool = False):
    """Mutual induction hook (mrlammps.engine.induction): None without it; else the refresher,
    after solving the moments of the initial configuration (a continued run: the moments of
    its restart file are the solution already, and the next refresh starts from them)."""

    induction = make_induction(deck)
    if induction and resumed:
        induction.adopt(lmp)
    elif induction:
        _refresh_induction(induction, lmp, 0)
    return induction


def _refresh_induction(induction, lmp, step: int) -> None:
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
    stop: StopRequest | None = None,
    threads: int = 1,
    checkpoint: Checkpoint | None = None,
    earlier_rows: list[dict[str, float]] | None = None,
) -> RunOutcome:
    """Run ``deck`` (already written into ``run_dir``) in chunks of ``deck.sample_every``
    steps. Each sample is appended to timeseries.csv at once. Ctrl-C or SIGTERM stops the run
    at its next sample (status "interrupted"; "completed" if that was the last one). ``stop``:
    the caller's stop request (engine.interrupts.stop_requests), else one of its own.

    Under ``mpirun -np K`` every rank calls this with the same deck and runs the same
    commands; the samples are global (reduced over the ranks), so every rank gets the same
    rows, and only rank 0 writes timeseries.csv (LAMMPS writes its log and dumps from rank 0).
    A scene that cannot run on K ranks raises ParallelUnsupported before any command runs.
    ``threads``: OpenMP threads per rank (engine.lammps_loader.new_instance; the plugin's
    styles and LAMMPS's neighbour builds use them; the trajectory is that of one thread to
    round-off).

    Checkpoints (record.checkpoint) are written along the way and at the end of a run that
    did not fail. ``checkpoint`` and ``earlier_rows``: a continued run (its deck built with
    ``resume``), from that checkpoint's state with the samples it had taken."""
    run_dir = Path(run_dir)
    body = deck.body_in(run_dir)  # file names absolute: the working directory is never changed
    start = time.perf_counter()
    if mpi_world()[0] == 0:  # what LAMMPS and the time series will write, in the directory's file list
        claim_files(run_dir, [LOG_FILE, TIMESERIES_CSV, CHECKPOINT_FILE, *RESTART_FILES]
                    + [DUMP_FILE] * bool(deck.dump_every))
    # a continued run appends to the log of the run it continues
    lmp = new_instance(log=None if checkpoint else run_dir / LOG_FILE, screen=screen, threads=threads)
    if checkpoint:
        lmp.command(deck.log_append_command(run_dir / LOG_FILE))
    version = lmp.version()
    build = describe_lammps(lmp)
    rank, nranks = int(lmp.extract_setting("world_rank")), int(lmp.extract_setting("world_size"))
    used_threads = int(lmp.extract_setting("nthreads"))
    try:
        check_parallel(deck, nranks)
        if checkpoint and checkpoint.lammps_version is not None and int(version) != checkpoint.lammps_version:
            raise CheckpointError(f"the checkpoint was written by LAMMPS {checkpoint.lammps_version}, this is LAMMPS "
                                  f"{version}: a restart file is not read across versions")
    except (ParallelUnsupported, CheckpointError):
        lmp.close()
        raise
    state = _RunState(resume=checkpoint, rows=list(earlier_rows or []))
    if checkpoint:
        state.steps_done = checkpoint.step
        state.next_restart = other_restart(checkpoint.restart_file)
    with contextlib.ExitStack() as stack:
        if stop is None:
            stop = stack.enter_context(stop_requests())
        _run_chunks(lmp, deck, run_dir, body, rank, nranks, state, stop, on_sample)
    return RunOutcome(status=state.status, steps_done=state.steps_done, wall_s=time.perf_counter() - start,
                      error=state.error, rows=state.rows, lammps_version=version, lammps_build=build,
                      timestep=state.stepper.describe() if state.stepper is not None else None,
                      precision=state.precision or None, threads=used_threads,
                      first_step=checkpoint.step if checkpoint else 0, checkpoint=state.checkpoint_written)


def _run_chunks(lmp, deck: Deck, run_dir: Path, body: str, rank: int, nranks: int, state: _RunState,
                stop: StopRequest, on_sample) -> None:
    """The deck's setup and its sample intervals, every sample written at once; errors and
    stops end in ``state`` (never raised); the LAMMPS instance is closed at the end."""
    try:
        earlier = list(state.rows)
        with TimeseriesWriter(run_dir, timeseries_columns(deck.contributions, deck.oscillatory, deck.protocol.staged,
                                                         deck.scene.shear.stress_controlled,
                                                         "induction_fix" in deck.context), rank == 0,
                              earlier_rows=earlier) as series:

            def record(row: dict[str, float]) -> None:  # each sample on disk at once
                series.append(row)
                state.rows.append(row)
                state.stepper.observe(row)
                if series.error and state.write_error is None:  # a full disk: stop at the next sample
                    state.write_error = (f"{series.error} after {series.written} sample(s) on disk; the run "
                                         "stopped there. Free space (or use another output directory) and rerun "
                                         "with --overwrite")

            try:
                sampler, induction = _start_run(lmp, deck, body, nranks, state)
                if state.resume is None:
                    record(sampler.sample(lmp, 0.0, state.stepper.dt_s))
                _sample_loop(lmp, deck, state, record, sampler, induction, nranks, stop, on_sample, run_dir, rank)
                if state.checkpoint_step != state.steps_done:  # the run's end (completed or stopped)
                    _write_checkpoint(lmp, deck, run_dir, state, rank)
            except KeyboardInterrupt:
                state.status = "interrupted"
            except SimulationFailed as exc:
                state.status, state.error = "failed", str(exc)
            except Exception as exc:  # noqa: BLE001  - LAMMPS stopped in the deck's setup (before any chunk)
                what, advice = explain_lammps_error(str(exc), deck, at_setup=state.steps_done == 0)
                state.status, state.error = "failed", str(SimulationFailed(what, advice, state.steps_done))
        if series.error and state.write_error is None:  # the header, or the last flush
            state.write_error = f"{series.error} after {series.written} sample(s) on disk"
        if state.write_error is not None:
            state.status = "failed"
            state.error = state.write_error if state.error is None else f"{state.error}; {state.write_error}"
    finally:
        with contextlib.suppress(Exception):
            lmp.close()


@dataclass
class _RunState:
    """What run_deck has reached: read by its error handlers and its outcome."""

    status: str = "completed"
    error: str | None = None
    steps_done: int = 0
    rows: list[dict[str, float]] = field(default_factory=list)
    stepper: TimeStepper | None = None
    precision: dict[str, Any] = field(default_factory=dict)
    write_error: str | None = None  # the time series could not be written (a full disk): the run stops
    resume: Checkpoint | None = None  # a continued run: the checkpoint it started from
    next_restart: str = RESTART_FILES[0]  # the restart file the next checkpoint writes (they alternate)
    checkpoint_step: int | None = None  # the step of the last checkpoint written
    checkpoint_written: dict[str, Any] | None = None
    stage: int | None = None  # the stage the run is in (None: the reference the deck's body set up)
    control: StressControl | None = None  # stress-controlled shear: the rate of each interval
    applied_rate: float | None = None  # the rate fix deform has (None: the deck body's)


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
    if deck.scene.shear.stress_controlled:
        state.control = sampler.control = StressControl(deck.scene, state.rows)
    if state.resume is not None:
        state.stepper.restore(state.resume.stepper)
        state.checkpoint_step = state.resume.step
        if int(lmp.get_thermo("step")) != state.resume.step:
            raise SimulationFailed(f"the restart file is at step {int(lmp.get_thermo('step'))}, the checkpoint at "
                                   f"step {state.resume.step}", "Continue from a whole checkpoint.")
    if nranks > 1:
        lmp.commands_string(deck.stop_agreement_commands())
    _enter_stage(lmp, deck, state, deck.protocol.index_at(state.stepper.time_s))
    induction = _start_induction(deck, lmp, resumed=state.resume is not None)
    lmp.command("run 0 post no")
    return sampler, induction


# Checkpoints along the way: one every this many samples (record.checkpoint), besides the
# last: about ten in a run of the default ~400 samples. A count of samples, not a share of
# the run, so that a run and a longer run of the same scene checkpoint at the same samples:
# writing a restart file converts the positions of the tilted box to box coordinates and back
# (LAMMPS's write_restart), which moves them by round-off, and the two runs then stay the same
# run until the shorter one ends (tests/test_continue.py).
CHECKPOINT_EVERY_SAMPLES = 40


def _enter_stage(lmp, deck: Deck, state: _RunState, index: int) -> None:
    """Switch a staged run to stage ``index`` (its rate and moments) unless it is in it."""
    if deck.protocol.staged and index != state.stage:
        commands = deck.stage_commands(index, state.stage)
        if commands:
            lmp.commands_string(commands)
        state.stage = index


def _control_rate(lmp, deck: Deck, state: _RunState) -> tuple[float, float] | None:
    """Stress-controlled shear: the next interval's (rate, gain) from the samples so far, the
    rate applied to the box (fix deform redefined when it changes); None otherwise."""
    if state.control is None:
        return None
    rate, gain = state.control.next_rate(state.rows)
    if rate != state.applied_rate:
        lmp.commands_string(deck.rate_command(rate))
        state.applied_rate = rate
    return rate, gain


def _write_checkpoint(lmp, deck: Deck, run_dir: Path, state: _RunState, rank: int) -> None:
    """A LAMMPS restart file and checkpoint.json at the current sample (collective). A
    checkpoint that cannot be written (a full disk) is noted, and the run goes on."""
    stepper, name = state.stepper, state.next_restart
    try:
        lmp.command(deck.write_restart_command(run_dir / name))
        if rank == 0:
            Checkpoint(restart_file=name, step=state.steps_done, time_s=stepper.time_s, samples=len(state.rows),
                       sample_every=deck.sample_every, dump_every_samples=deck.dump_every_samples,
                       stepper=stepper.state(), scene_hash=continuation_identity(deck.scene),
                       lammps_version=int(lmp.version()), mrlammps=__version__, physics_version=PHYSICS_VERSION,
                       plugin_sources_sha256=sources_sha256() if deck.plugin_path else None,
                       segments=state.resume.segments if state.resume else [],
                       engine_fingerprint=this_engine_fingerprint()).save(run_dir)
    except Exception as exc:  # noqa: BLE001 - LAMMPS's write error, or the JSON's OSError
        state.checkpoint_written = {"error": f"no checkpoint at step {state.steps_done}: {exc}"}
        return
    state.next_restart = other_restart(name)
    state.checkpoint_step = state.steps_done
    state.checkpoint_written = {"step": state.steps_done, "time_s": stepper.time_s, "file": CHECKPOINT_FILE}


def _sample_loop(lmp, deck: Deck, state: _RunState, record: Callable[[dict[str, float]], None], sampler: Sampler,
                 induction, nranks: int, stop: StopRequest, on_sample, run_dir: Path, rank: int) -> None:
    """Sample interval after sample interval until the stepper is done (or the precision
    target extends it), a stop is agreed, or trouble raises SimulationFailed; a checkpoint
    every few samples."""
    stepper = state.stepper
    while not stepper.done or _extend_for_precision(deck, state.rows, stepper, state.precision):
        interval = stepper.next_interval()
        _enter_stage(lmp, deck, state, deck.protocol.index_at(interval.end_time_s))  # stages start on samples
        rate = _control_rate(lmp, deck, state)
        time_before = stepper.time_s
        if stepper.adaptive:
            lmp.command(deck.timestep_command(interval.dt_s))
            if interval.dump:
                lmp.commands_string(deck.dump_at_command(state.steps_done + interval.n_steps))
        state.steps_done, state.status = _run_interval(lmp, deck, induction, state.steps_done, interval.n_steps,
                                                       interval.dt_s)
        # every rank takes the same decision at the same sample (collective on several ranks)
        stopping = _stop_agreed(lmp, deck, nranks, state.status == "interrupted" or stop.requested
                                or state.write_error is not None)
        if stopping:
            state.status = "interrupted"
        stepper.advance(interval, state.steps_done - stepper.steps_done)
        if state.control is not None:
            state.control.advance(*rate, stepper.time_s - time_before)
        if stopping and stepper.done:
            state.status = "completed"  # the stop came with the last sample: the run is whole
        if interval.dump:
            lmp.commands_string(deck.dump_at_command(None))
        row = sampler.sample(lmp, stepper.time_s, interval.dt_s)
        record(row)
        check_health(lmp, row, deck, deck.scene.system.n_particles, sampler)
        if on_sample:
            on_sample(row, state.steps_done)
        if stopping:
            break
        if not stepper.done and stepper.intervals_done % CHECKPOINT_EVERY_SAMPLES == 0:
            _write_checkpoint(lmp, deck, run_dir, state, rank)


# run.target_sem_percent: each extension adds this fraction of run.time_s.
EXTENSION_FRACTION = 0.25


PRECISION_OBSERVABLE = "tau_plate_total_Pa"


def _extend_for_precision(deck: Deck, rows: list[dict[str, float]], stepper: TimeStepper,
                          precision: dict[str, Any]) -> bool:
    """With run.target_sem_percent: at the planned end, whether to run on (and extend the
    schedule): the headline's standard error (statistics.steady_mean over the averaging
    window) above the target and run.max_time_s not reached. Records the outcome in
    ``precision``. Every rank sees the same rows, so every rank decides the same."""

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


def _stop_agreed(lmp, deck: Deck, nranks: int, stop_here: bool) -> bool:
    """Whether the run stops at this sample: this rank's wish, or on several ranks any rank's
    (collective: every rank calls it at every sample)."""
    if nranks <= 1:
        return stop_here
    lmp.command(deck.stop_flag_command(stop_here))
    mod = lammps_module()
    return float(lmp.numpy.extract_compute("mr_stop", mod.LMP_STYLE_GLOBAL, mod.LMP_TYPE_SCALAR)) > 0.5


def _run_interval(lmp, deck: Deck, induction, steps_done: int, n_steps: int, dt_s: float) -> tuple[int, str]:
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
            what, advice = explain_lammps_error(str(exc), deck, dt_s)
            raise SimulationFailed(what, advice, steps_done) from None
        steps_done = int(lmp.get_thermo("step"))
    return steps_done, "completed"
