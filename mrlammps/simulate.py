"""One scene, start to finish: the lock on its run directory, the deck (deck.build), the
LAMMPS run (engine.run), the record (record.run_record). Signals are held as stop requests
from the first step to the last file written.

    from mrlammps.scene.load import load_scene
    from mrlammps.simulate import run_scene
    result = run_scene(load_scene(), "runs/a")
    result.summary["steady_state"]["tau_plate_total_Pa"]
"""

from __future__ import annotations

import contextlib
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from mrlammps.deck.build import MIN_WINDOW_SAMPLES, Deck, build_deck, check_sampling, quotable_path
from mrlammps.deck.errors import DeckError
from mrlammps.engine.interrupts import StopRequest, stop_requests
from mrlammps.engine.parallel import check_parallel, mpi_world
from mrlammps.engine.plugin.build import resolve_plugin
from mrlammps.engine.progress import RunProgress
from mrlammps.engine.run import run_deck
from mrlammps.engine.summary import run_summary, start_time
from mrlammps.record.files import SUMMARY_FILE, TIMESERIES_PARQUET
from mrlammps.record.run_record import RunRecord
from mrlammps.record.rundir import (
    claim_files,
    clear_run_dir,
    resolved_scene_files,
    run_dir_lock,
    write_resolved_scene,
)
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
