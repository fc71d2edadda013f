"""One scene, start to finish: the lock on its run directory, the deck (deck.build), the
LAMMPS run (engine.run), the record (record.run_record). Signals are held as stop requests
from the first step to the last file written.

    from mrlammps.scene.load import load_scene
    from mrlammps.simulate import run_scene
    result = run_scene(load_scene(), "runs/a")
    result.summary["steady_state"]["tau_plate_total_Pa"]

``continue_run`` extends a finished or interrupted run from its last checkpoint
(record.checkpoint) to a later end and, if asked, a new averaging window: it reads the LAMMPS
restart file of the checkpoint (box and tilt, spheres, contact springs, step and clock) and the
engine's state beside it (adaptive step, sample clock, cadence), keeps the samples taken up to
the checkpoint and appends the rest to the same time series, dump and log. On one rank it
follows, sample for sample and to round-off, the run asked for the longer time from the start
(tests/test_continue.py). The directory then holds the longer run: scene.toml says its new
run.time_s (and the sample cadence that ran), summary.json its statistics over the new window
and, under ``continued``, the parts it was run in.

    result = continue_run("runs/a", time_s=0.1)   # run on to 100 ms
"""

from __future__ import annotations

import contextlib
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from mrlammps import PHYSICS_VERSION
from mrlammps.deck.build import (
    MIN_WINDOW_SAMPLES,
    Deck,
    ResumePoint,
    build_deck,
    check_sampling,
    quotable_path,
)
from mrlammps.deck.errors import DeckError
from mrlammps.engine.environment import this_engine_fingerprint
from mrlammps.engine.interrupts import StopRequest, stop_requests
from mrlammps.engine.parallel import check_parallel, mpi_world
from mrlammps.engine.plugin.build import resolve_plugin, sources_sha256
from mrlammps.engine.progress import RunProgress
from mrlammps.engine.run import run_deck
from mrlammps.engine.summary import run_summary, start_time
from mrlammps.record.checkpoint import (
    Checkpoint,
    CheckpointError,
    is_scene_of,
    rows_up_to,
)
from mrlammps.record.files import (
    DUMP_FILE,
    SUMMARY_FILE,
    TIMESERIES_PARQUET,
    atomic_write_text,
)
from mrlammps.record.run_record import RunRecord
from mrlammps.record.rundir import (
    claim_files,
    clear_run_dir,
    resolved_scene_files,
    run_dir_lock,
    write_resolved_scene,
)
from mrlammps.scene.load import SceneError, scene_from_dict
from mrlammps.scene.schema import Scene


@dataclass
class RunResult:
    run_dir: Path
    status: str
    summary: dict[str, Any]
    timeseries: pd.DataFrame
    rank: int = 0  # this process's MPI rank (0 without mpirun); only rank 0 wrote files

    @property
    def ok(self) -> bool:
        return self.status == "completed"


def prepare(scene: Scene, run_dir: str | Path, plugin_path: str | None, positions_d=None, *,
            write: bool = True, min_window_samples: int = MIN_WINDOW_SAMPLES, plugin_beside: bool = False) -> Deck:
    """Build the deck and (``write``: rank 0 under mpirun) write it and the resolved scene.
    A run shorter than a time step, or with fewer than ``min_window_samples`` samples in its
    averaging window, is refused (DeckError). ``plugin_beside``: a deck that travels, with a
    copy of the plugin beside it (``Deck.write``)."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    deck = build_deck(scene, plugin_path, positions_d)
    check_sampling(scene, deck.timestep.dt_s, deck.total_steps, deck.sample_every, min_window_samples)
    if write:  # every name claimed before anything is written: a user's file refuses the whole deck
        claim_files(run_dir, deck.write_names(plugin_beside=plugin_beside) + resolved_scene_files(scene, run_dir))
        deck.write(run_dir, plugin_beside=plugin_beside)
        write_resolved_scene(scene, run_dir)
    return deck


def run_scene(
    scene: Scene,
    run_dir: str | Path,
    *,
    progress: bool = False,
    plugin_path: str | None | bool = True,
    positions_d=None,
    overwrite: bool = False,
    min_window_samples: int = MIN_WINDOW_SAMPLES,
    stop: StopRequest | None = None,
    threads: int = 1,
) -> RunResult:
    """Run one scene into ``run_dir`` and write timeseries.csv/.parquet and summary.json.
    ``plugin_path``: True = build/find the package plugin, False = plain LAMMPS, or a path.
    ``positions_d``: optional initial positions (units of d) instead of random insertion.
    A directory that already holds a run raises RunDirectoryError unless ``overwrite``
    (then it is emptied first, as with the CLI's --overwrite); so does a directory another
    process is writing into. Ctrl-C or SIGTERM stops the run at its next sample (status
    "interrupted"), and until summary.json is written signals change nothing more (``stop``:
    a caller's engine.interrupts.StopRequest, to count signals that came before the run).
    ``min_window_samples``: a run whose averaging window holds fewer samples is refused
    (DeckError) before it starts; 0 for deliberate one-step runs (a static stress).
    ``threads``: OpenMP threads per MPI rank (mrlammps.engine.parallel.threads_that_pay picks
    them for `mrlammps run`); the trajectory is that of one thread to round-off.

    Under ``mpirun -np K`` every rank runs this; one simulation is spread over the K ranks,
    only rank 0 writes files and shows progress, and every rank returns the same result."""
    rank, nranks = mpi_world()
    run_dir = Path(run_dir)
    quotable_path(run_dir, "the run directory")  # LAMMPS reads it inside quotes: refused before anything is written
    with stop_requests(stop) as stop, contextlib.ExitStack() as stack:
        if rank == 0:
            stack.enter_context(run_dir_lock(run_dir))
            clear_run_dir(run_dir, overwrite)
        plugin_path, plugin_note = _plugin(plugin_path)
        try:
            deck = prepare(scene, run_dir, plugin_path, positions_d, write=rank == 0,
                           min_window_samples=min_window_samples)
            check_parallel(deck, nranks)  # before LAMMPS runs anything
        except DeckError as exc:
            raise DeckError(f"{exc}. ({plugin_note})") from None
        if rank == 0:
            _warn_above_bound(deck)
        bar = RunProgress(deck, progress and rank == 0)
        started = start_time()
        try:
            outcome = run_deck(deck, run_dir, on_sample=bar, stop=stop, threads=threads)
        finally:
            bar.close()
        frame = pd.DataFrame(outcome.rows)
        summary = run_summary(scene, deck, outcome, frame, plugin_note, started, nranks)
        if rank == 0:
            _write_record(RunRecord(run_dir, summary), frame)
        return RunResult(run_dir=run_dir, status=summary["status"], summary=summary, timeseries=frame, rank=rank)


def _write_record(record: RunRecord, frame: pd.DataFrame) -> None:
    """timeseries.parquet and summary.json, each atomically (never a partial file). A write
    that fails (a full disk) makes the run failed, its error saying what is not on disk; if
    the summary itself cannot be written, a minimal one (status and error) is tried, and the
    caller gets the whole summary either way."""
    summary, base_error, missing = record.summary, record.summary.get("error"), []

    def mark() -> None:
        note = ("not written: " + ", ".join(f"{name} ({why})" for name, why in missing)
                + f"; what could be written is in {record.run_dir}")
        summary["status"] = "failed"
        summary["error"] = f"{base_error}; {note}" if base_error else note

    if not frame.empty:
        try:
            record.write_timeseries_table(frame)
        except OSError as exc:
            missing.append((TIMESERIES_PARQUET, exc.strerror or str(exc)))
            mark()
    try:
        record.save()
        return
    except OSError as exc:
        missing.append((f"the full {SUMMARY_FILE}", exc.strerror or str(exc)))
        mark()
    with contextlib.suppress(OSError):  # a few bytes: may fit where the summary did not
        RunRecord.write_status(record.run_dir, summary["status"], summary["error"])


def _plugin(plugin_path: str | None | bool) -> tuple[str | None, str]:
    """(plugin path or None, the note saying which route): True builds or finds the package
    plugin, False is plain LAMMPS, a path is used as given."""
    if plugin_path is True:
        return resolve_plugin()
    if plugin_path is False:
        return None, "plain LAMMPS route (requested)"
    return plugin_path, "package plugin loaded"


def _warn_above_bound(deck: Deck) -> None:
    if deck.scene.run.timestep_s != "auto" and deck.timestep.dt_s > deck.timestep.bound_s:
        print(
            f"warning: run.timestep_s = {deck.timestep.dt_s:.3g} s exceeds the stability bound "
            f"{deck.timestep.bound_s:.3g} s ({deck.timestep.limited_by}); the run may blow up "
            '(run.timestep_s = "auto" uses the bound)',
            file=sys.stderr,
        )


CONTINUED_DECK_FILE = "in.continued.lammps"  # the deck of the last continuation (reads its checkpoint)


def continued_scene(scene: Scene, checkpoint: Checkpoint, time_s: float, average_from_s: float | None,
                    plugin_path: str | None = None) -> Scene:
    """``scene`` run on to ``time_s`` (the averaging window from ``average_from_s``, else the
    scene's own rule). Where the longer scene would choose another sample cadence than the one
    that ran, it states that one (``run.sample_every_steps``), so that the scene run from the
    start gives the same samples; a run continued to its own end (an interrupted one) keeps
    its scene as it was."""
    if scene.stages and abs(time_s - scene.run.time_s) > 1e-12 * scene.run.time_s:
        raise SceneError([f"--time {time_s * 1e3:g} ms: a staged run is continued only to its own end "
                          f"({scene.run.time_s * 1e3:g} ms; its stages fix its sample grid): run a scene with a "
                          "longer last stage instead"], "the continued scene")
    data = scene.resolved()
    data["run"]["time_s"] = time_s
    if scene.shear.oscillatory and scene.shear.periods is not None:  # its length is a number of periods
        periods = time_s / scene.shear.period_s
        if abs(periods - round(periods)) > 1e-6 * periods:
            raise SceneError([f"--time {time_s * 1e3:g} ms: an oscillatory run continues to a whole number of "
                              f"periods ({scene.shear.period_s * 1e3:g} ms each), e.g. "
                              f"{math.ceil(periods) * scene.shear.period_s * 1e3:g} ms"], "the continued scene")
        data["shear"]["periods"] = round(periods)
    if average_from_s is not None:
        data["run"]["average_from_s"] = average_from_s
    new = scene_from_dict(data, "the continued scene")
    deck = build_deck(new, plugin_path)
    if deck.sample_every != checkpoint.sample_every:
        data["run"]["sample_every_steps"] = checkpoint.sample_every
        new = scene_from_dict(data, "the continued scene")
        deck = build_deck(new, plugin_path)
    cadence = checkpoint.sample_every * checkpoint.dump_every_samples
    if cadence and deck.dump_every != cadence:  # the frame count whose cadence is the one that ran
        guess = max(1, round(deck.total_steps / cadence))
        for frames in sorted(range(max(1, guess - 2), guess + 3), key=lambda k: abs(k - guess)):
            data["run"]["dump_frames"] = frames
            trial = scene_from_dict(data, "the continued scene")
            if build_deck(trial, plugin_path).dump_every == cadence:
                new = trial
                break
        else:  # no frame count gives it: the cadence itself
            data["run"]["dump_frames"] = new.run.dump_frames
            data["run"]["dump_every_samples"] = checkpoint.dump_every_samples
            new = scene_from_dict(data, "the continued scene")
    if not new.average_from < time_s:
        raise SceneError([f"run.average_from_s = {new.average_from:g} s: the averaging window must start before "
                          f"the new end {time_s:g} s"], "the continued scene")
    return new


def check_continuable(run_dir: Path, scene: Scene, checkpoint: Checkpoint, time_s: float) -> None:
    """What stops a continuation, as CheckpointError (one line each)."""
    summary = RunRecord.load(run_dir).summary if RunRecord.exists(run_dir) else {}
    if summary.get("status") == "failed":
        raise CheckpointError(f"{run_dir}: the run failed ({summary.get('error')}); its last checkpoint "
                              f"(step {checkpoint.step}) would only lead there again: change the scene and run it anew")
    if not is_scene_of(scene, checkpoint.scene_hash):
        raise CheckpointError(f"{run_dir}: scene.toml is not the scene of the checkpoint (changed since?): a run "
                              "continues only with the scene it ran")
    if checkpoint.physics_version != PHYSICS_VERSION:
        raise CheckpointError(f"{run_dir}: the checkpoint is of physics version {checkpoint.physics_version}, this "
                              f"package computes version {PHYSICS_VERSION}: run the scene anew")
    if checkpoint.engine_fingerprint not in (None, this_engine_fingerprint()):
        raise CheckpointError(f"{run_dir}: the checkpoint was written by another version of the engine (its modules, "
                              "deck templates or LAMMPS differ from this installation's: the continued part would "
                              "follow other rules than the part that ran): run the scene anew, or continue it with "
                              "the version that ran it")
    if checkpoint.plugin_sources_sha256 not in (None, sources_sha256()):
        raise CheckpointError(f"{run_dir}: the checkpoint was written by another build of the package plugin, whose "
                              "styles keep their state in the restart file in their own way: run the scene anew")
    if not time_s > checkpoint.time_s * (1 + 1e-12):
        raise CheckpointError(f"--time {time_s * 1e3:g} ms: the run's checkpoint is at {checkpoint.time_s * 1e3:.6g} ms "
                              "already; give a later end")


def _trim_dump(path: Path, keep_through_step: int) -> None:
    """Frames after ``keep_through_step`` cut from the dump (a run killed after its last
    checkpoint had written them); the continued run writes them again. A frame starts at its
    ``ITEM: TIME`` (``dump_modify time yes``) or else its ``ITEM: TIMESTEP`` line."""
    if not path.is_file():
        return
    cut, offset, time_at, frame_at, want_step = None, 0, None, None, False
    with open(path, "rb") as fh:
        for line in fh:
            if want_step:
                if int(line) > keep_through_step:
                    cut = frame_at
                    break
                want_step, time_at = False, None
            elif line.startswith(b"ITEM: TIMESTEP"):
                frame_at, want_step = (time_at if time_at is not None else offset), True
            elif line.rstrip() == b"ITEM: TIME":
                time_at = offset
            offset += len(line)
    if cut is not None:
        with open(path, "r+b") as fh:
            fh.truncate(cut)


def check_continuation(run_dir: str | Path, time_s: float, average_from_s: float | None = None) -> Scene:
    """The scene the continuation of ``run_dir`` to ``time_s`` would run, or the one-line
    refusal (CheckpointError, SceneError) that continue_run would give: for a caller that
    prints anything before the run starts."""
    run_dir = Path(run_dir)
    checkpoint = Checkpoint.load(run_dir)
    scene = RunRecord(run_dir, {}).scene
    check_continuable(run_dir, scene, checkpoint, time_s)
    plugin_path, _ = _plugin(checkpoint.plugin_sources_sha256 is not None)
    return continued_scene(scene, checkpoint, time_s, average_from_s, plugin_path)


def check_continued_window(scene: Scene, earlier_rows: list[dict], resume_time_s: float, interval_s: float,
                           min_samples: int = MIN_WINDOW_SAMPLES) -> None:
    """Refuse (DeckError) a continuation whose averaging window would hold fewer than
    ``min_samples`` samples, the rule every run keeps: the samples already taken in it, and
    those the continuation takes from ``resume_time_s`` to the end at one every ``interval_s``
    (the sample spacing at the resume point; the last sample at the end)."""
    start, end = scene.average_from, scene.run.time_s
    taken = sum(1 for row in earlier_rows if row["time_s"] >= start * (1 - 1e-12))
    ahead = max(0.0, end - max(start, resume_time_s))
    new = math.ceil(ahead / interval_s - 1e-9) if interval_s > 0 else 0
    if taken + new < min_samples:
        raise DeckError(
            f"the averaging window ({start:.4g}-{end:.4g} s) would hold {taken + new} samples (one every "
            f"{interval_s:.3g} s), fewer than the {min_samples} an error bar needs: give an earlier --average-from "
            "or a longer --time")


def check_not_a_sweeps_run_changed(run_dir: Path, scene: Scene, time_s: float, average_from_s: float | None) -> None:
    """A run inside a sweep (runs/<key>/ beside sweep.json) is continued only to its planned end
    and window, as the sweep itself continues an interrupted run: its key hashes the planned
    scene, so a longer run there would be reused as the planned one (CheckpointError)."""
    sweep = run_dir.resolve().parent.parent
    if run_dir.resolve().parent.name != "runs" or not (sweep / "sweep.json").exists():
        return
    longer = abs(time_s - scene.run.time_s) > 1e-9 * scene.run.time_s
    moved = average_from_s is not None and abs(average_from_s - scene.average_from) > 1e-9 * scene.run.time_s
    if longer or moved:
        raise CheckpointError(
            f"{run_dir} is a run of the sweep {sweep}, planned for {scene.run.time_s * 1e3:g} ms: continued to "
            "another time or window it would no longer be the run its key names. Change run.time_s (or "
            "run.average_from_s) in the sweep's matrix and run the sweep, or copy the run directory out of the "
            "sweep and continue the copy")


def continue_run(run_dir: str | Path, *, time_s: float, average_from_s: float | None = None,
                 progress: bool = False, threads: int = 1, stop: StopRequest | None = None) -> RunResult:
    """Extend the run in ``run_dir`` from its last checkpoint to ``time_s`` seconds of
    simulated time (CheckpointError, SceneError: why it cannot be, before LAMMPS starts)."""
    run_dir = Path(run_dir)
    rank, nranks = mpi_world()
    if nranks > 1:
        raise CheckpointError("continue runs on one MPI rank (use --threads); its restart file is read by any count")
    with stop_requests(stop) as stop, run_dir_lock(run_dir):
        checkpoint = Checkpoint.load(run_dir)
        previous = RunRecord.load(run_dir).summary if RunRecord.exists(run_dir) else {}
        scene = RunRecord(run_dir, {}).scene
        check_continuable(run_dir, scene, checkpoint, time_s)
        check_not_a_sweeps_run_changed(run_dir, scene, time_s, average_from_s)
        # the route that ran: the package plugin, or plain LAMMPS (no plugin state in the checkpoint)
        plugin_path, plugin_note = _plugin(checkpoint.plugin_sources_sha256 is not None)
        new_scene = continued_scene(scene, checkpoint, time_s, average_from_s, plugin_path)
        resume = ResumePoint(restart_file=checkpoint.restart_file, step=checkpoint.step,
                             sample_every=checkpoint.sample_every, dump_every_samples=checkpoint.dump_every_samples)
        earlier = rows_up_to(run_dir, checkpoint.samples)
        try:
            deck = build_deck(new_scene, plugin_path, resume=resume)
            check_sampling(new_scene, deck.timestep.dt_s, deck.total_steps, deck.sample_every, 0)
            check_continued_window(new_scene, earlier, checkpoint.time_s, deck.sample_every * deck.timestep.dt_s)
        except DeckError as exc:
            raise DeckError(f"{exc}. ({plugin_note})") from None
        # frames the continuation writes again: after the checkpoint (a killed run), and on the
        # fixed schedule the checkpoint's own (a new LAMMPS dumps at the setup of a dump step)
        rewrites_own = not deck.adaptive_timestep and deck.dump_every and checkpoint.step % deck.dump_every == 0
        _trim_dump(run_dir / DUMP_FILE, checkpoint.step - 1 if rewrites_own else checkpoint.step)
        claim_files(run_dir, [CONTINUED_DECK_FILE])
        atomic_write_text(run_dir / CONTINUED_DECK_FILE, deck.text)
        write_resolved_scene(new_scene, run_dir)
        bar = RunProgress(deck, progress, first_step=checkpoint.step, first_time_s=checkpoint.time_s)
        started = start_time()
        try:
            outcome = run_deck(deck, run_dir, on_sample=bar, stop=stop, threads=threads, checkpoint=checkpoint,
                               earlier_rows=earlier)
        finally:
            bar.close()
        frame = pd.DataFrame(outcome.rows)
        summary = run_summary(new_scene, deck, outcome, frame, plugin_note, started, nranks)
        part = {"from_step": checkpoint.step, "from_time_s": checkpoint.time_s,
                "to_time_s": float(frame["time_s"].iloc[-1]) if not frame.empty else checkpoint.time_s,
                "started": started, "wall_s": outcome.wall_s, "status": outcome.status}
        first = checkpoint.segments or [{"from_step": 0, "from_time_s": 0.0, "to_time_s": checkpoint.time_s,
                                         "started": previous.get("provenance", {}).get("started"),
                                         "wall_s": previous.get("provenance", {}).get("wall_s"),
                                         "status": previous.get("status")}]
        summary["continued"] = [*first, part]
        # the run's wall time is all of its parts' (the last part's beside it), its rate over them
        walls = [w for w in (p.get("wall_s") for p in summary["continued"]) if isinstance(w, (int, float))]
        prov = summary.setdefault("provenance", {})
        if walls and isinstance(prov.get("wall_s"), (int, float)):
            prov["wall_s_last_part"] = prov["wall_s"]
            prov["wall_s"] = float(sum(walls))
            if isinstance(prov.get("steps"), (int, float)) and prov["wall_s"] > 0:
                prov["steps_per_s"] = prov["steps"] / prov["wall_s"]
        with contextlib.suppress(OSError, ValueError):
            _update_checkpoint_segments(run_dir, summary["continued"])
        _write_record(RunRecord(run_dir, summary), frame)
        return RunResult(run_dir=run_dir, status=summary["status"], summary=summary, timeseries=frame, rank=rank)


def _update_checkpoint_segments(run_dir: Path, segments: list[dict]) -> None:
    """The parts of the run, in the checkpoint it ended with (a further continuation lists them)."""
    point = Checkpoint.load(run_dir)
    point.segments = [s for s in segments if math.isfinite(s.get("to_time_s", math.nan))]
    point.save(run_dir)

