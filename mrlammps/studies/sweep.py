"""Condition matrices: a base scene plus axes, run in parallel, resumable, one results table.

A matrix file (TOML):

    name = "fig6"
    base = "base.toml"                 # optional: a scene file (relative to this file)
    [set]                              # optional overrides applied to the base
    "run.time_s" = 0.05
    [axes]                             # Cartesian product of the listed values
    "friction.mu" = [0.2, 0.3, 0.4]
    "field.H_kA_per_m" = [34, 171]
    [[zip]]                            # fields that vary together (equal-length lists)
    "shear.rate_per_s" = [60, 100]
    "system.volume_fraction" = [0.1, 0.2]

Every run's directory is ``runs/<key>``, where the key hashes the fully resolved scene,
the package's physics version and the engine's files (deck template, plugin sources,
LAMMPS version): an overlapping sweep reuses finished runs, and a run is never reused
after anything that could change its result. Each run holds a lock while it runs
(released by the OS if its process dies); finished runs and the results table are
written atomically, so ``kill -9`` loses at most the runs in flight.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import shutil
import sys
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed, wait
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm import tqdm

from mrlammps import __version__
from mrlammps.deck.build import (
    build_deck,
    deck_problems,
    quotable_path,
    sampling_problems,
)
from mrlammps.deck.cost import estimate_cost
from mrlammps.deck.errors import DeckError
from mrlammps.engine.environment import package_source
from mrlammps.engine.interrupts import (
    StopRequest,
    held,
    interrupt_processes,
    mark_worker_interrupted,
    mark_worker_on_interrupt,
    worker_interrupted,
)
from mrlammps.engine.parallel import (
    available_cores,
    die_with_parent,
    rank_count_problem,
    ranks_that_pay,
    run_on_ranks,
)
from mrlammps.engine.plugin.build import resolve_plugin
from mrlammps.record.checkpoint import Checkpoint, CheckpointError, is_scene_of
from mrlammps.record.run_record import RunRecord
from mrlammps.record.rundir import RUN_LOCK, clear_run_dir, holds_run, run_dir_lock
from mrlammps.scene.load import SceneError, scene_from_dict
from mrlammps.simulate import continue_run, prepare, run_scene
from mrlammps.studies.manifest import (
    MANIFEST,
    RUNS,
    keep_matrix_file,
    manifest_for,
    read_manifest,
    runs_of_another_engine,
    write_manifest,
)
from mrlammps.studies.eta import TimeLeft, estimated_walls, time_left
from mrlammps.studies.matrix import Matrix, MatrixError, RunSpec, expand, load_matrix
from mrlammps.studies.optima import write_optima
from mrlammps.studies.table import (
    MU_AXIS,
    RESULTS,
    collect,
    read_summary,
    run_status,
    write_results,
)


class SweepInterrupted(RuntimeError):
    """Ctrl-C: the runs in flight were stopped and marked "interrupted", the table written."""

def execute_run(scene_data: dict[str, Any], run_dir: str, retry_failed: bool = False, ranks: int = 1,
                threads: int = 1, stop_event: str | None = None) -> dict[str, Any]:
    """Run one scene into run_dir (worker side; picklable). Holds an exclusive lock on the
    directory while running, so a resumed sweep never runs the same key twice at once.
    ``ranks`` > 1: the simulation runs under mpirun in a child process (killed with us);
    ``threads``: OpenMP threads per rank.
    ``stop_event``: the name of a Dask Event (a sweep on a cluster, where no signal reaches
    the workers): once it is set the run stops at its next sample, like Ctrl-C, and a run
    not started yet does not start."""

    die_with_parent()
    with _stop_on_event(stop_event) as stop:
        return _execute(scene_data, Path(run_dir), retry_failed, ranks, stop, threads)


@contextlib.contextmanager
def _stop_on_event(name: str | None):
    """A StopRequest asked as soon as the Dask Event ``name`` is set (checked by a watching
    thread every STOP_POLL_S), or None without an event."""
    if name is None:
        yield None
        return
    from distributed import Event

    event, stop, done = Event(name), StopRequest(), threading.Event()
    if event.is_set():
        stop.ask()

    def watch() -> None:
        while not done.wait(STOP_POLL_S) and not stop.requested:
            try:
                if event.is_set():
                    stop.ask()
            except Exception:  # noqa: BLE001  - the scheduler went away: the run goes on to its end
                return

    watcher = threading.Thread(target=watch, name="mrlammps-stop-watch", daemon=True)
    watcher.start()
    try:
        yield stop
    finally:
        done.set()
        watcher.join()


STOP_POLL_S = 0.5


def _execute(scene_data: dict[str, Any], run_dir_p: Path, retry_failed: bool, ranks: int,
             stop: StopRequest | None, threads: int = 1) -> dict[str, Any]:
    if worker_interrupted() or (stop is not None and stop.requested):  # Ctrl-C: start nothing new
        return {"status": "interrupted", "reused": False, "started": False}
    run_dir_p.mkdir(parents=True, exist_ok=True)
    with run_dir_lock(run_dir_p, wait=True):  # waits if another live process holds this run
        status = run_status(run_dir_p)
        if status == "completed" or (status == "failed" and not retry_failed):
            return {"status": status, "reused": True}
        resumed = _continue_where_it_stopped(scene_data, run_dir_p, status, ranks, stop, threads)
        if resumed is not None:
            return resumed
        for child in run_dir_p.iterdir():  # leftovers of a run that died: start clean
            if child.name != RUN_LOCK:
                shutil.rmtree(child) if child.is_dir() else child.unlink()
        started = time.perf_counter()
        try:
            scene = scene_from_dict(scene_data)
            if ranks > 1:
                return _run_under_mpirun(scene, run_dir_p, ranks, stop, threads)
            if worker_interrupted():
                return {"status": "interrupted", "reused": False, "started": False}
            result = run_scene(scene, run_dir_p, progress=False, stop=stop, threads=threads)
            if result.status == "interrupted" and stop is None:  # a local worker: start nothing more
                mark_worker_interrupted()
            return {"status": result.status, "reused": False, "error": result.summary.get("error")}
        except Exception as exc:  # a run that cannot even start is a failed run, not a dead sweep
            summary = {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                       "provenance": {"mrlammps": __version__, "source": package_source(),
                                      "wall_s": time.perf_counter() - started}}
            RunRecord(run_dir_p, summary).save()
            return {"status": "failed", "reused": False, "error": summary["error"]}


def _continue_where_it_stopped(scene_data: dict[str, Any], run_dir: Path, status: str | None, ranks: int,
                               stop: StopRequest | None, threads: int) -> dict[str, Any] | None:
    """A run that was interrupted (Ctrl-C, a session's end) or killed is continued from its
    last checkpoint to its planned end (simulate.continue_run: the same samples as a run
    without the stop), instead of starting again; None where it cannot be (no checkpoint,
    another scene, a failed run): the run starts anew. A run of several MPI ranks continues on
    one, with as many OpenMP threads more (its restart file does not depend on the ranks)."""
    if status not in (None, "interrupted"):
        return None
    threads *= max(1, ranks)
    try:
        scene = scene_from_dict(scene_data)
        # the sweep's scene is the one the checkpoint ran (continue_run checks the directory's
        # scene.toml against it, the versions and the run's status), and it has a part left
        # to run (a checkpoint at the end with a damaged summary: the run starts anew)
        point = Checkpoint.load(run_dir)
        if not is_scene_of(scene, point.scene_hash) or not point.time_s < scene.run.time_s:
            return None
        result = continue_run(run_dir, time_s=scene.run.time_s, stop=stop, threads=threads)
    except (CheckpointError, SceneError, DeckError):
        return None
    if result.status == "interrupted" and stop is None:  # a local worker: start nothing more
        mark_worker_interrupted()
    return {"status": result.status, "reused": False, "continued": True, "error": result.summary.get("error")}


def _run_under_mpirun(scene, run_dir: Path, ranks: int, stop: StopRequest | None = None,
                      threads: int = 1) -> dict[str, Any]:
    """One run of the sweep on ``ranks`` MPI ranks of ``threads`` OpenMP threads
    (engine.parallel.run_on_ranks), under the worker's lock on its directory (``stop``:
    passed on to the ranks once asked)."""
    launched = run_on_ranks(scene, run_dir, ranks, overwrite=True, quiet=True, capture_output=True, stop=stop,
                            threads=threads)
    if launched.status not in ("completed", "failed", "interrupted"):  # died before writing its summary
        error = f"mpirun exited {launched.returncode}: {launched.stderr}"
        RunRecord.write_status(run_dir, "failed", error)
        return {"status": "failed", "reused": False, "error": error}
    return {"status": launched.status, "reused": False, "error": (read_summary(run_dir) or {}).get("error")}


class _LocalExecutor:
    def __init__(self, jobs: int):
        # spawn: each worker starts a clean interpreter (one LAMMPS/MPI per process).
        self.pool = ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                                        initializer=mark_worker_on_interrupt)

    def submit(self, fn, *args):
        return self.pool.submit(fn, *args)

    def as_completed(self, futures):
        return as_completed(futures)

    def close(self):
        self.pool.shutdown(wait=False, cancel_futures=True)

    def interrupt(self, futures, timeout_s: float = 60.0) -> None:
        """Ctrl-C: cancel what has not started, pass the SIGINT on to the workers (a terminal
        sends it to them too; `kill -INT` of this process alone does not) and wait for the
        runs in flight to stop after their current chunk and write their summaries."""

        for fut in futures:
            fut.cancel()
        interrupt_processes([proc.pid for proc in list(getattr(self.pool, "_processes", {}).values())])
        wait([f for f in futures if not f.cancelled()], timeout=timeout_s)


CONNECT_TIMEOUT_S = "30s"  # how long the sweep tries to reach its Dask scheduler


class _DaskExecutor:
    """Runs on a Dask cluster. No signal reaches the workers: Ctrl-C sets a Dask Event that
    every run watches (execute_run's ``stop_event``), so the runs in flight stop at their
    next sample and write their summaries, and the queued ones do not start."""

    def __init__(self, address: str):
        try:
            from distributed import Client, Event
        except ImportError as exc:
            raise MatrixError('--scheduler needs Dask: pip install "dask[distributed]" '
                              '(in the mrlammps source checkout: pip install ".[cluster]")') from exc
        try:
            self.client = Client(address, timeout=CONNECT_TIMEOUT_S)
        except (OSError, ValueError, TypeError) as exc:  # a malformed address, or no scheduler there
            raise MatrixError(f"--scheduler {address!r}: cannot reach a Dask scheduler ({exc}); give the address "
                              "of a running one, e.g. tcp://host:8786") from None
        self.stop_event = f"mrlammps-stop-{uuid.uuid4().hex}"
        self._event = Event(self.stop_event, client=self.client)
        self.still_running: list = []  # after interrupt(): futures that did not stop in time

    def submit(self, fn, *args):
        return self.client.submit(fn, *args, stop_event=self.stop_event, pure=False)

    def as_completed(self, futures):
        from distributed import as_completed

        return as_completed(futures)

    def close(self):
        self.client.close()

    def interrupt(self, futures, timeout_s: float = 60.0) -> None:
        """Ctrl-C: set the stop event and wait up to ``timeout_s`` for every run to stop (at
        its next sample) or to return unstarted; those still going are left running on the
        cluster (``still_running``): their summaries will tell how they ended."""
        from distributed import wait as dask_wait

        self._event.set()
        try:
            dask_wait(list(futures), timeout=timeout_s)
        except Exception:  # noqa: BLE001  - timeout (or the scheduler went away)
            pass
        self.still_running = [f for f in futures if not f.done()]


def _jobs_and_ranks(todo: list[RunSpec], jobs: int | None, ranks: int | None, scheduler: str | None,
                    threads: int | None = None) -> tuple[int, dict[str, tuple[int, int]]]:
    """Simulations at a time, and (MPI ranks, OpenMP threads per rank) of each simulation, so
    that jobs x ranks x threads stays within the cores. Given ranks and/or threads: every run on
    that many (1 for the one not given), jobs = cores / (ranks x threads). Otherwise (auto): one
    rank and one thread each while there are at least as many runs as cores (side by side is
    the better use of the cores, bench/README.md); with fewer runs than cores each run gets its
    share of the cores as the ranks that pay (engine.parallel.ranks_that_pay)."""

    cores = available_cores()
    if ranks is not None or threads is not None or scheduler:
        r, th = ranks or 1, threads or 1
        return jobs or max(1, cores // (r * th)), {s.key: (r, th) for s in todo}
    share = max(1, cores // max(1, len(todo)))
    layout = {s.key: (1, 1) for s in todo}
    if share > 1:

        plugin_path, _ = resolve_plugin()
        for s in todo:
            try:
                deck = build_deck(scene_from_dict(s.scene_data), plugin_path)
                layout[s.key] = (ranks_that_pay(deck, share)[0], 1)
            except Exception:  # noqa: BLE001  - a run that cannot build its deck fails in its worker
                layout[s.key] = (1, 1)
    return jobs or max(1, min(len(todo) or 1, cores)), layout


FIELD_AXIS = "field.H_kA_per_m"


def check_runs(matrix: Matrix, specs: list[RunSpec]) -> None:
    """What `run` refuses of a scene before LAMMPS starts, for every run of a matrix, and a
    field axis that changes nothing: MatrixError naming the first run at fault."""
    field_blind = []
    found: dict[str, list[str]] = {}  # each problem with the runs that have it
    for spec in specs:  # what `run` refuses before LAMMPS starts is bad input here too, before anything is written
        scene = scene_from_dict(spec.scene_data)
        for problem in deck_problems(scene) or sampling_problems(scene):
            found.setdefault(problem, []).append(spec.label)
        field_blind.append(scene.field.magnetization == "saturated" and not scene.field.mutual_induction)
    if len(found) == 1:
        ((problem, labels),) = found.items()
        more = f" (and {len(labels) - 1} more run(s))" if len(labels) > 1 else ""
        raise MatrixError(f"[{labels[0]}]{more} {problem}")
    if found:
        lines = [f"  - [{labels[0]}]" + (f" (and {len(labels) - 1} more run(s))" if len(labels) > 1 else "")
                 + f" {problem}" for problem, labels in found.items()]
        raise MatrixError(f"{len(found)} problems:\n" + "\n".join(lines))
    if FIELD_AXIS in matrix.axis_fields and specs and all(field_blind):
        raise MatrixError(
            f"{FIELD_AXIS} is an axis, but under field.magnetization = 'saturated' (moments Ms V_p at any field) "
            "without field.mutual_induction the runs would be the same at every field: set a law that follows the "
            "field (e.g. \"field.magnetization\" = \"frohlich-kennelly\" with field.initial_susceptibility, or "
            "\"langevin\") or drop the axis")


def run_sweep(
    matrix_path: str | Path | Matrix,
    sweep_dir: str | Path,
    *,
    jobs: int | None = None,
    ranks: int | None = None,
    threads: int | None = None,
    scheduler: str | None = None,
    retry_failed: bool = False,
    dry_run: bool = False,
    progress: bool = True,
    on_event: Callable[[str, RunSpec, dict], None] | None = None,
    merge: bool = False,
    force_ranks: bool = False,
) -> pd.DataFrame:
    """Run (or resume) a matrix (a file or a Matrix) into sweep_dir; return the results table.
    A directory holding another matrix's sweep is refused (MatrixError) unless ``merge``.
    ``ranks`` above the cores (of this machine; not checked on a cluster) or leaving a rank
    less of the box than the interaction range is refused (MatrixError) unless ``force_ranks``.
    Ctrl-C stops the runs in flight after their current chunk, marks them "interrupted",
    writes the table and raises SweepInterrupted; a resumed sweep redoes them."""
    matrix = matrix_path if isinstance(matrix_path, Matrix) else load_matrix(matrix_path)
    specs = expand(matrix)
    if jobs is not None and jobs < 1:
        raise MatrixError(f"--jobs {jobs}: must be at least 1 (simulations at a time)")
    if ranks is not None and ranks < 1:
        raise MatrixError(f"--ranks {ranks}: must be at least 1")
    if threads is not None and threads < 1:
        raise MatrixError(f"--threads {threads}: must be at least 1")
    if ranks is not None and not force_ranks:  # before anything is written
        cores = None if scheduler else available_cores()
        for spec in specs:
            problem = rank_count_problem(scene_from_dict(spec.scene_data), ranks, cores)
            if problem:  # above the cores: the same for every run; a rank's share of the box: this run's
                raise MatrixError(problem if cores is not None and ranks > cores else f"{problem} [{spec.label}]")
    check_runs(matrix, specs)
    sweep_dir = Path(sweep_dir)
    if not (sweep_dir / MANIFEST).exists() and holds_run(sweep_dir):  # before anything is written
        raise MatrixError(f"{sweep_dir} holds a run (not a sweep): a sweep goes in a directory of its own; "
                          "use another -o")
    try:  # every run's deck names runs/<key>/ inside double quotes
        quotable_path(sweep_dir / RUNS, "the sweep directory")
    except DeckError as exc:
        raise MatrixError(str(exc)) from None
    stale = runs_of_another_engine(sweep_dir, specs)
    if stale and progress:  # said before anything is written or run: hours of runs done again otherwise
        print(f"note: {len(stale)} finished runs of this matrix in {sweep_dir} ran on another engine (another "
              f"mrlammps version or changed package files: a run key hashes them), e.g. {stale[0]['dir']}: not "
              "reused, this engine runs them anew beside them; to finish the sweep with the runs it has, run it "
              "with the version that ran them", file=sys.stderr, flush=True)
    # the cluster is reached before anything is written (a wrong or unreachable address leaves nothing)
    cluster = _DaskExecutor(scheduler) if scheduler and not dry_run else None
    try:
        if dry_run:  # the sweep as it would be, its decks rendered: nothing else written
            return dry_run_table(sweep_dir, specs, manifest_for(sweep_dir, matrix, specs, merge=merge))
        (sweep_dir / RUNS).mkdir(parents=True, exist_ok=True)
        write_manifest(sweep_dir, matrix, specs, merge=merge)
        if not isinstance(matrix_path, Matrix):
            keep_matrix_file(sweep_dir, Path(matrix_path))
        if MU_AXIS not in read_manifest(sweep_dir).get("axes", []):
            (sweep_dir / "optima.csv").unlink(missing_ok=True)  # never an earlier matrix's optima
        todo = pending_runs(sweep_dir, specs, retry_failed)
        if todo:
            # Build the plugin once here, not in every worker at the same time.

            resolve_plugin()
        jobs, rank_of = _jobs_and_ranks(todo, jobs, ranks, scheduler, threads)
    except BaseException:
        if cluster is not None:
            cluster.close()
        raise
    executor = cluster or _LocalExecutor(jobs)
    bar = SweepProgress(len(specs), len(specs) - len(todo), progress, None if scheduler else jobs)
    if progress and not scheduler and todo:  # how long the rest takes: said with each finished run
        estimates: dict = {}

        def left() -> TimeLeft | None:
            if not estimates:  # once, when first asked: the runs are under way by then
                done = [s for s in specs if run_status(sweep_dir / RUNS / s.key) == "completed"]
                estimates.update(estimated_walls(todo + done, resolve_plugin()[0]))
            return time_left(sweep_dir, specs, estimates, jobs)

        bar.time_left = left
    submitted = _run_all(executor, bar, todo, rank_of, sweep_dir, matrix, retry_failed, on_event)
    if submitted is not None:  # Ctrl-C
        _raise_interrupted(sweep_dir, *submitted)
    table = write_results(sweep_dir)
    if MU_AXIS in matrix.axis_fields:
        write_optima(sweep_dir, table)
    return table


def dry_run_table(sweep_dir: Path, specs: list[RunSpec], manifest: dict[str, Any]) -> pd.DataFrame:
    """``run_sweep(dry_run=True)``: the table the sweep would have (``manifest``: its sweep.json
    after this matrix, not written), with each run's number of steps (``steps_estimated``: the
    adaptive step's is an estimate) and estimated wall time on one core with its range
    (mrlammps.deck.cost.estimate_cost). Nothing runs and nothing of the sweep is written
    (sweep.json, matrix files, tables): only the decks of the runs not yet run, under
    runs/<key>/deck (a directory that holds a run, finished or not, is left as it is)."""

    plugin_path, _ = resolve_plugin()
    cost = {}
    for spec in specs:
        run_dir = sweep_dir / RUNS / spec.key
        if holds_run(run_dir):  # finished, failed or interrupted: its directory is its record
            deck = build_deck(scene_from_dict(spec.scene_data), plugin_path)
        else:
            clear_run_dir(run_dir / "deck", overwrite=False)  # an earlier dry run's deck
            deck = prepare(scene_from_dict(spec.scene_data), run_dir / "deck", plugin_path)
        cost[spec.key] = estimate_cost(deck)
    table = collect(sweep_dir, manifest)
    for col, get in (("steps", lambda e: e.steps), ("steps_estimated", lambda e: e.steps_estimated),
                     ("estimated_wall_s", lambda e: e.wall_s), ("estimated_wall_low_s", lambda e: e.wall_range_s[0]),
                     ("estimated_wall_high_s", lambda e: e.wall_range_s[1])):
        table[col] = [get(cost[k]) if k in cost else None for k in table["key"]]
    return table


def pending_runs(sweep_dir: Path, specs: list[RunSpec], retry_failed: bool) -> list[RunSpec]:
    """The runs still to do: not completed, and not failed unless ``retry_failed``."""
    todo = []
    for spec in specs:
        status = run_status(sweep_dir / RUNS / spec.key)
        if status == "completed" or (status == "failed" and not retry_failed):
            continue
        todo.append(spec)
    return todo


def _run_all(executor, bar: SweepProgress, todo: list[RunSpec], rank_of: dict[str, tuple[int, int]],
             sweep_dir: Path, matrix: Matrix, retry_failed: bool,
             on_event) -> tuple[list[RunSpec], list[RunSpec]] | None:
    """Submit ``todo`` to ``executor`` and record each run as it finishes (table, optima,
    ``on_event``). None when all finished; on Ctrl-C, after asking the executor to stop those
    in flight, the submitted runs and those that did not stop (still going on a cluster)."""
    futures: dict = {}
    try:
        futures = {executor.submit(execute_run, s.scene_data, str(sweep_dir / RUNS / s.key), retry_failed,
                                   *rank_of[s.key]): s
                   for s in todo}
        running = {s.key: s for s in todo}  # submitted, not finished (queued or running)
        bar.update(running)
        for fut in executor.as_completed(list(futures)):
            spec = futures[fut]
            try:
                outcome = fut.result()
            except Exception as exc:  # noqa: BLE001  - a crashed worker: record, go on
                outcome = {"status": "failed", "error": f"worker died: {exc}"}
                if run_status(sweep_dir / RUNS / spec.key) is None:
                    RunRecord.write_status(sweep_dir / RUNS / spec.key, "failed", outcome["error"])
            running.pop(spec.key, None)
            bar.finished(outcome["status"], running)
            table = write_results(sweep_dir)
            if MU_AXIS in matrix.axis_fields:
                write_optima(sweep_dir, table)
            if on_event:
                on_event(outcome["status"], spec, outcome)
    except KeyboardInterrupt:
        with held():  # finish the bookkeeping first
            executor.interrupt([f for f in futures if not f.done()])
        going = [futures[f] for f in getattr(executor, "still_running", [])]
        return list(futures.values()), going
    finally:
        bar.close()
        executor.close()
    return None


def _raise_interrupted(sweep_dir: Path, submitted: list[RunSpec], going: list[RunSpec] = ()) -> None:
    """After Ctrl-C: the runs in flight that stopped marked interrupted, the table written,
    SweepInterrupted; runs that did not stop (``going``: on a cluster) are said to go on."""
    going_keys = {s.key for s in going}
    with held():
        stopped = _mark_interrupted(sweep_dir, [s for s in submitted if s.key not in going_keys])
        table = write_results(sweep_dir)
    counts = table["status"].value_counts().to_dict()
    still = (f"; {len(going)} run(s) did not stop in time and go on on the cluster (their summaries will say "
             "how they ended): rerun the same command after they finish to update the table and resume"
             if going else "; rerun the same command to resume")
    raise SweepInterrupted(
        f"{stopped} run(s) in flight stopped and marked interrupted; table written to "
        f"{sweep_dir / (RESULTS + '.csv')} ({', '.join(f'{v} {k}' for k, v in counts.items())}){still}"
    )


def _started_unfinished(sweep_dir: Path, spec: RunSpec) -> bool:
    """The run's directory exists (it started) but holds no finished summary."""
    run_dir = sweep_dir / RUNS / spec.key
    return run_dir.is_dir() and run_status(run_dir) is None


def _mark_interrupted(sweep_dir: Path, specs: list[RunSpec]) -> int:
    """Every run of ``specs`` that started and did not finish gets status "interrupted" (one
    that stopped itself already wrote its summary); runs that never started stay pending."""
    count = 0
    for spec in specs:
        run_dir = sweep_dir / RUNS / spec.key
        if not _started_unfinished(sweep_dir, spec):
            continue
        summary = read_summary(run_dir)
        if summary is None or summary.get("status") != "interrupted":
            RunRecord.write_status(run_dir, "interrupted", "Ctrl-C")
        count += 1
    return count


class SweepProgress:
    """A tqdm bar on a terminal; one plain line per finished run in a log (not a terminal)."""

    def __init__(self, total: int, done: int, enabled: bool, slots: int | None = None):
        self.failed = 0
        self.time_left: Callable[[], TimeLeft | None] | None = None  # mrlammps.studies.eta, when it can be said
        self.slots = slots  # simulations at a time (local pool, first in first out); None: unknown (Dask)
        self.bar = None
        self.plain = enabled and not (sys.stderr.isatty() and sys.stdout.isatty())
        self.total, self.done = total, done
        if enabled and not self.plain:

            self.bar = tqdm(total=total, initial=done, unit="run", file=sys.stderr, dynamic_ncols=True)

    def counts(self, running: dict[str, RunSpec]) -> str:
        """'running R, queued Q, failed F' (submitted runs, when the pool size is unknown)."""
        if self.slots is None:
            return f"submitted {len(running)}, failed {self.failed}"
        now = min(len(running), self.slots)
        return f"running {now}, queued {len(running) - now}, failed {self.failed}"

    def update(self, running: dict[str, RunSpec]) -> None:
        if self.bar is not None:
            now = list(running.values())[: self.slots or 2]
            current = "; ".join(s.label for s in now[:2])
            left = self._time_left() if running else None
            self.bar.set_postfix_str(f"{self.counts(running)}{', ' + left.short() if left else ''} | {current}")

    def left(self, running: dict[str, RunSpec]) -> str:
        """'; about 2.1 h to go (...)' while runs are left and an estimate can be made."""
        left = self._time_left() if running else None
        return f"; {left.text()}" if left is not None else ""

    def _time_left(self) -> TimeLeft | None:
        if self.time_left is None:
            return None
        try:
            return self.time_left()
        except Exception:  # noqa: BLE001  - an estimate never stops a sweep
            return None

    def finished(self, status: str, running: dict[str, RunSpec]) -> None:
        if status == "failed":
            self.failed += 1
        self.done += 1
        if self.plain:
            print(f"sweep: {self.done}/{self.total} runs done ({status}), {self.counts(running)}{self.left(running)}",
                  file=sys.stderr, flush=True)
        if self.bar is not None:
            self.bar.update(1)
        self.update(running)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
