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
import fcntl
import hashlib
import importlib.metadata
import itertools
import json
import os
import shutil
import signal
import sys
import time
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import pandas as pd

from mrlammps import PHYSICS_VERSION
from mrlammps.record import RunRecord, RunRecordError
from mrlammps.fileio import atomic_write_text, atomic_write_with, dumps_toml, toml_value
from mrlammps.scene import (DEFAULT_SCENE, PATH_FIELDS, SceneError, apply_overrides, read_scene_dict,
                            resolve_path_value, resolve_scene_paths, scene_from_dict)

MANIFEST = "sweep.json"
# Per observable, beside its mean and `_sem`, the results table holds these (see results.steady_state).
STAT_COLUMNS = ("ci95_halfwidth", "n_eff", "stationary", "drift_per_window", "steady_start_s")
RESULTS = "results"
RUNS = "runs"
LOCK = ".lock"


class MatrixError(ValueError):
    pass


class SweepInterrupted(RuntimeError):
    """Ctrl-C: the runs in flight were stopped and marked "interrupted", the table written."""


@dataclass
class Matrix:
    name: str
    base: dict[str, Any]
    axes: dict[str, list[Any]] = field(default_factory=dict)
    zips: list[dict[str, list[Any]]] = field(default_factory=list)
    fixed: list[str] = field(default_factory=list)  # the [set] fields: a column of every results row

    @property
    def axis_fields(self) -> list[str]:
        return list(self.axes) + [f for group in self.zips for f in group]


@dataclass
class RunSpec:
    key: str
    values: dict[str, Any]  # axis field -> value
    scene_data: dict[str, Any]  # resolved scene, plain data

    @property
    def label(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in self.values.items()) or "base"


def load_matrix(path: str | Path) -> Matrix:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise MatrixError(f"no such matrix file: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise MatrixError(f"{path}: not valid TOML: {exc}") from None
    unknown = set(data) - {"name", "base", "set", "axes", "zip"}
    if unknown:
        raise MatrixError(f"{path}: unknown top-level keys {sorted(unknown)} (allowed: name, base, set, axes, zip)")
    base_path = (path.parent / data["base"]) if "base" in data else DEFAULT_SCENE
    base = resolve_scene_paths(read_scene_dict(base_path), base_path.parent)
    overrides = [f"{k}={toml_value(v)}" for k, v in (data.get("set") or {}).items()]
    base = resolve_scene_paths(apply_overrides(base, overrides), path.parent)
    axes = data.get("axes") or {}
    zips = data.get("zip") or []
    paths = {".".join(f) for f in PATH_FIELDS}  # a path on an axis: relative to the matrix file
    axes = {k: [resolve_path_value(v, path.parent) for v in vs] if k in paths and isinstance(vs, list) else vs
            for k, vs in axes.items()}
    zips = [{k: [resolve_path_value(v, path.parent) for v in vs] if k in paths and isinstance(vs, list) else vs
             for k, vs in g.items()} for g in zips]
    for fname, values in axes.items():
        if not isinstance(values, list) or not values:
            raise MatrixError(f"{path}: axes.{fname!r} must be a non-empty list")
    for k, group in enumerate(zips):
        lengths = {len(v) if isinstance(v, list) else -1 for v in group.values()}
        if len(lengths) != 1 or -1 in lengths or 0 in lengths:
            raise MatrixError(f"{path}: zip group {k + 1}: every field needs a list, all of the same length")
    fields = list(axes) + [f for g in zips for f in g]
    dup = {f for f in fields if fields.count(f) > 1}
    if dup:
        raise MatrixError(f"{path}: fields on more than one axis: {sorted(dup)}")
    name = str(data.get("name", path.stem))
    return Matrix(name=name, base=base, axes=axes, zips=zips, fixed=list(data.get("set") or {}))


def engine_fingerprint() -> str:
    """Hash of everything besides the scene that decides a run's result."""
    from mrlammps.rendering import template_dir  # noqa: PLC0415
    from mrlammps.plugin import SOURCES_DIR  # noqa: PLC0415

    h = hashlib.sha256(f"physics {PHYSICS_VERSION}".encode())
    try:
        h.update(importlib.metadata.version("lammps").encode())
    except importlib.metadata.PackageNotFoundError:
        pass
    for folder in (template_dir(), Path(SOURCES_DIR)):
        for f in sorted(folder.iterdir()):
            if f.suffix in {".j2", ".cpp", ".h"}:
                h.update(f.name.encode() + f.read_bytes())
    # The Python that decides what runs: the deck and its physics objects, the time-step
    # bounds and "auto" choices (dipole.every_steps), and the adaptive schedule, which is not
    # in the deck text.
    package = Path(__file__).resolve().parents[1]
    for path in [*(package / name for name in DECIDING_MODULES), *sorted((package / "physics").glob("*.py"))]:
        h.update(path.name.encode() + path.read_bytes())
    return h.hexdigest()


DECIDING_MODULES = ("deck.py", "rendering.py", "model.py", "stepping.py", "magnetization.py", "hamaker.py")


def run_key(scene_data: dict[str, Any], fingerprint: str) -> str:
    blob = json.dumps(scene_data, sort_keys=True) + fingerprint
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def expand(matrix: Matrix) -> list[RunSpec]:
    """Every run of the matrix, validated (all problems reported before anything runs)."""
    axis_lists = [[(f, v) for v in values] for f, values in matrix.axes.items()]
    zip_lists = [[tuple(zip(group, combo)) for combo in zip(*group.values())] for group in matrix.zips]
    fingerprint = engine_fingerprint()
    specs, problems, seen = [], [], set()
    for combo in itertools.product(*axis_lists, *zip_lists):
        values: dict[str, Any] = {}
        for item in combo:
            if isinstance(item[0], tuple):
                values.update(dict(item))
            else:
                values[item[0]] = item[1]
        data = apply_overrides(matrix.base, [f"{k}={toml_value(v)}" for k, v in values.items()])
        label = ", ".join(f"{k}={v}" for k, v in values.items())
        try:
            scene = scene_from_dict(data, label or "base")
        except SceneError as exc:
            problems.extend(f"[{label or 'base'}] {p}" for p in exc.problems)
            continue
        resolved = scene.resolved()
        # a measured magnetization table: its content keys the run, not only its path
        key = run_key(resolved, fingerprint + (scene.content_hash() if scene.field.magnetization_table else ""))
        if key in seen:
            continue
        seen.add(key)
        specs.append(RunSpec(key=key, values=values, scene_data=resolved))
    if problems:
        raise SceneError(problems, f"matrix {matrix.name}")
    return specs


def read_summary(run_dir: Path) -> dict[str, Any] | None:
    """A run's summary.json, or None if absent or unreadable (a truncated file after a crash
    or a full disk: a warning, and the run counts as pending, so a sweep redoes it)."""
    path = RunRecord.summary_path(run_dir)
    try:
        return RunRecord.load(run_dir).summary
    except RunRecordError as exc:
        if exc.reason == "unreadable":
            print(f"warning: {path} cannot be read ({exc.detail}); the run counts as pending and a sweep reruns it",
                  file=sys.stderr)
        elif exc.reason == "not-a-summary":
            print(f"warning: {path} is not a run summary; the run counts as pending", file=sys.stderr)
        return None


def run_status(run_dir: Path) -> str | None:
    """Status of a finished run ("completed"/"failed"), or None if absent or unfinished."""
    summary = read_summary(run_dir)
    status = summary.get("status") if summary else None
    return status if status in ("completed", "failed") else None


def execute_run(scene_data: dict[str, Any], run_dir: str, retry_failed: bool = False, ranks: int = 1) -> dict[str, Any]:
    """Run one scene into run_dir (worker side; picklable). Holds an exclusive lock on the
    directory while running, so a resumed sweep never runs the same key twice at once.
    ``ranks`` > 1: the simulation runs under mpirun in a child process (killed with us)."""
    from mrlammps.simulation import run_scene  # noqa: PLC0415

    die_with_parent()
    if _WORKER_INTERRUPTED:  # Ctrl-C reached this worker: start nothing new
        return {"status": "interrupted", "reused": False, "started": False}
    run_dir_p = Path(run_dir)
    run_dir_p.mkdir(parents=True, exist_ok=True)
    with open(run_dir_p / LOCK, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # waits if another live process holds this run
        status = run_status(run_dir_p)
        if status == "completed" or (status == "failed" and not retry_failed):
            return {"status": status, "reused": True}
        for child in run_dir_p.iterdir():  # leftovers of a run that died: start clean
            if child.name != LOCK:
                shutil.rmtree(child) if child.is_dir() else child.unlink()
        started = time.perf_counter()
        try:
            scene = scene_from_dict(scene_data)
            if ranks > 1:
                return _run_under_mpirun(scene, run_dir_p, ranks)
            if _WORKER_INTERRUPTED:
                return {"status": "interrupted", "reused": False, "started": False}
            result = run_scene(scene, run_dir_p, progress=False)
            if result.status == "interrupted":
                _mark_worker_interrupted()
            return {"status": result.status, "reused": False, "error": result.summary.get("error")}
        except Exception as exc:  # a run that cannot even start is a failed run, not a dead sweep
            summary = {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                       "provenance": {"wall_s": time.perf_counter() - started}}
            RunRecord(run_dir_p, summary).save()
            return {"status": "failed", "reused": False, "error": summary["error"]}


def mpirun_path() -> Path:
    """The mpirun of the mpich wheel beside this Python, else the one on PATH."""
    import sys  # noqa: PLC0415

    mpirun = Path(sys.executable).parent / "mpirun"
    if not mpirun.exists():
        mpirun = Path(shutil.which("mpirun") or "mpirun")
    return mpirun


_WORKER_INTERRUPTED = False


def _mark_worker_interrupted(*_args) -> None:
    global _WORKER_INTERRUPTED
    _WORKER_INTERRUPTED = True


def _worker_init() -> None:
    """Worker process: Ctrl-C between runs only marks the worker, which then starts no further
    run (during a run, run_scene stops the engine after its chunk)."""
    signal.signal(signal.SIGINT, _mark_worker_interrupted)


def _run_under_mpirun(scene, run_dir: Path, ranks: int) -> dict[str, Any]:
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415


    mpirun = mpirun_path()
    scene_file = run_dir.parent / f".{run_dir.name}.input.toml"  # beside, not in: a run never writes over its input
    scene_file.write_text(dumps_toml(scene.resolved()))
    cmd = [str(mpirun), "-np", str(ranks), sys.executable, "-m", "mrlammps.cli", "run", str(scene_file),
           "-o", str(run_dir), "--quiet", "--overwrite"]
    proc = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=die_with_parent)
    scene_file.unlink(missing_ok=True)
    status = run_status(run_dir)
    if status is None:  # died before writing its summary
        error = f"mpirun exited {proc.returncode}: {proc.stderr.strip()[-2000:]}"
        RunRecord.write_status(run_dir, "failed", error)
        return {"status": "failed", "reused": False, "error": error}
    return {"status": status, "reused": False, "error": (read_summary(run_dir) or {}).get("error")}


def die_with_parent() -> None:
    """Linux: a worker process is killed when the sweep process dies (kill -9 included)."""
    try:
        import ctypes  # noqa: PLC0415
        import signal  # noqa: PLC0415

        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:  # noqa: BLE001  - best effort; the run lock still prevents double runs
        pass


def matrix_definition(matrix: Matrix) -> dict[str, Any]:
    """The matrix as plain data (kept in the manifest: is a new matrix the same one?)."""
    return json.loads(json.dumps(asdict(matrix), sort_keys=True, default=str))


def write_manifest(sweep_dir: Path, matrix: Matrix, specs: list[RunSpec], merge: bool = False) -> None:
    """Write sweep.json for ``matrix``. A sweep directory holds one matrix: another one is
    refused (MatrixError) unless ``merge``, which keeps the earlier runs and adds the new."""
    path = sweep_dir / MANIFEST
    runs = [{"key": s.key, "values": s.values, "dir": f"{RUNS}/{s.key}"} for s in specs]
    def value(dotted: str) -> Any:  # from the resolved base, so a quick study records its own N, time
        section, _, key = dotted.partition(".")
        return (matrix.base.get(section) or {}).get(key)

    fixed = {f: value(f) for f in matrix.fixed if f not in matrix.axis_fields}
    manifest = {"name": matrix.name, "axes": matrix.axis_fields, "set": fixed,
                "definitions": [matrix_definition(matrix)], "runs": runs}
    if path.exists():
        old = json.loads(path.read_text())
        same = (matrix_definition(matrix) in old.get("definitions", [])
                if "definitions" in old else {r["key"] for r in old["runs"]} == {r["key"] for r in runs})
        if same and not merge:
            manifest = {**old, "runs": _union(old["runs"], runs) if len(old.get("definitions", [])) > 1 else runs}
        elif not merge:
            raise MatrixError(
                f"{sweep_dir} holds the sweep {old.get('name')!r} of another matrix ({len(old['runs'])} runs); "
                f"use another -o, or add these runs to it with --merge (merge=True)"
            )
        else:
            definitions = old.get("definitions", [])
            if matrix_definition(matrix) not in definitions:
                definitions = definitions + [matrix_definition(matrix)]
            axes = list(dict.fromkeys(old.get("axes", []) + matrix.axis_fields))
            names = old.get("name") if old.get("name") == matrix.name else f"{old.get('name')}+{matrix.name}"
            manifest = {"name": names, "axes": axes, "set": {**old.get("set", {}), **fixed},
                        "definitions": definitions, "runs": _union(old["runs"], runs)}
    atomic_write_text(path, json.dumps(manifest, indent=2, default=str) + "\n")


def _union(old: list[dict], new: list[dict]) -> list[dict]:
    keys = {r["key"] for r in old}
    return old + [r for r in new if r["key"] not in keys]


def _keep_matrix_file(sweep_dir: Path, matrix_path: Path) -> None:
    """matrix.toml is the first matrix; a merged one is kept as matrix-2.toml, matrix-3.toml..."""
    text = matrix_path.read_text()
    kept = [sweep_dir / "matrix.toml", *sorted(sweep_dir.glob("matrix-*.toml"))]
    if any(p.exists() and p.read_text() == text for p in kept):
        return
    target = sweep_dir / "matrix.toml"
    k = 2
    while target.exists():
        target, k = sweep_dir / f"matrix-{k}.toml", k + 1
    shutil.copyfile(matrix_path, target)


def collect(sweep_dir: str | Path) -> pd.DataFrame:
    """The tidy results table: one row per run of the manifest."""
    sweep_dir = Path(sweep_dir)
    manifest = json.loads((sweep_dir / MANIFEST).read_text())
    rows = []
    for run in manifest["runs"]:
        row: dict[str, Any] = dict(run["values"])
        row.update(manifest.get("set") or {})  # fixed conditions: a row describes its run on its own
        row["key"] = run["key"]
        s = read_summary(sweep_dir / run["dir"])
        if s is not None:
            row["status"] = s.get("status")
            row["error"] = s.get("error")
            prov = s.get("provenance", {})
            row["wall_s"] = prov.get("wall_s")
            row["steps_per_s"] = prov.get("steps_per_s")
            row["mason_number"] = _mason_number(s, sweep_dir / run["dir"])
            if s.get("size_distribution"):  # polydisperse: what was run (docs/model.md, "Polydispersity")
                from mrlammps.sizes import label_of  # noqa: PLC0415

                dist = s["size_distribution"]
                row["size_distribution"] = label_of(dist)
                row["d_ref_m"] = dist.get("d_ref_m")
                row["sampled_geometric_std"] = dist.get("sampled_geometric_std")
            for name, stat in (s.get("steady_state") or {}).items():
                row[name] = stat["mean"]
                row[f"{name}_sem"] = stat["sem"]
                for extra in STAT_COLUMNS:  # absent in summaries written before these statistics
                    if extra in stat:
                        row[f"{name}_{extra}"] = stat[extra]
            for name, value in (s.get("startup") or {}).items():  # steady runs' start-up overshoot
                if name.startswith(("startup_", "overshoot")):
                    row[name] = value
            for name, value in ((s.get("structure") or {}).get("steady_state") or {}).items():
                if isinstance(value, (int, float)) and name not in ("step", "time_s"):
                    row[f"structure_{name}"] = value
        else:
            row["status"] = "pending"
        rows.append(row)
    return pd.DataFrame(rows)


def _mason_number(summary: dict[str, Any], run_dir: Path) -> float | None:
    """The run's Mason number (summary["mason_number"]); for a summary written before it was
    recorded, computed from the run's resolved scene.toml (None if that is unreadable)."""
    if "mason_number" in summary:
        return summary["mason_number"]
    from mrlammps.model import mason_number  # noqa: PLC0415
    from mrlammps.scene import load_scene  # noqa: PLC0415

    try:
        return mason_number(load_scene(run_dir / "scene.toml"))
    except (SceneError, OSError):
        return None


def write_results(sweep_dir: Path) -> pd.DataFrame:
    table = collect(sweep_dir)
    stored = table.copy()
    for col in stored.columns:  # an axis mixing numbers and words ("auto") is stored as text
        if stored[col].dtype == object and len({type(v) for v in stored[col].dropna()}) > 1:
            stored[col] = stored[col].astype(str)
    for suffix, writer in ((".parquet", lambda p: stored.to_parquet(p, index=False)),
                           (".csv", lambda p: stored.to_csv(p, index=False))):
        atomic_write_with(sweep_dir / f"{RESULTS}{suffix}", writer)
    return table


class _LocalExecutor:
    def __init__(self, jobs: int):
        import multiprocessing  # noqa: PLC0415
        from concurrent.futures import ProcessPoolExecutor  # noqa: PLC0415

        # spawn: each worker starts a clean interpreter (one LAMMPS/MPI per process).
        self.pool = ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                                        initializer=_worker_init)

    def submit(self, fn, *args):
        return self.pool.submit(fn, *args)

    def as_completed(self, futures):
        from concurrent.futures import as_completed  # noqa: PLC0415

        return as_completed(futures)

    def close(self):
        self.pool.shutdown(wait=False, cancel_futures=True)

    def interrupt(self, futures, timeout_s: float = 60.0) -> None:
        """Ctrl-C: cancel what has not started, pass the SIGINT on to the workers (a terminal
        sends it to them too; `kill -INT` of this process alone does not) and wait for the
        runs in flight to stop after their current chunk and write their summaries."""
        from concurrent.futures import wait  # noqa: PLC0415

        for fut in futures:
            fut.cancel()
        for proc in list(getattr(self.pool, "_processes", {}).values()):
            with contextlib.suppress(OSError, ValueError):
                os.kill(proc.pid, signal.SIGINT)
        wait([f for f in futures if not f.cancelled()], timeout=timeout_s)


class _DaskExecutor:
    def __init__(self, address: str):
        try:
            from distributed import Client  # noqa: PLC0415
        except ImportError as exc:
            raise MatrixError('--scheduler needs Dask: pip install "mrlammps[cluster]"') from exc
        self.client = Client(address)

    def submit(self, fn, *args):
        return self.client.submit(fn, *args, pure=False)

    def as_completed(self, futures):
        from distributed import as_completed  # noqa: PLC0415

        return as_completed(futures)

    def close(self):
        self.client.close()

    def interrupt(self, futures, timeout_s: float = 60.0) -> None:
        self.client.cancel(list(futures))


def _jobs_and_ranks(todo: list[RunSpec], jobs: int | None, ranks: int | None,
                    scheduler: str | None) -> tuple[int, dict[str, int]]:
    """Simulations at a time and MPI ranks per simulation. Given ranks: every run on that many,
    jobs = cores / ranks. Otherwise (auto): one rank each while there are at least as many
    runs as cores (side by side is the better use, bench/README.md); with fewer runs than
    cores, each run gets the ranks that pay on its share of the cores (engine.ranks_that_pay)."""
    from mrlammps.engine import available_cores, ranks_that_pay  # noqa: PLC0415

    cores = available_cores()
    if ranks is not None or scheduler:
        r = ranks or 1
        return jobs or max(1, cores // r), {s.key: r for s in todo}
    share = max(1, cores // max(1, len(todo)))
    rank_of = {s.key: 1 for s in todo}
    if share > 1:
        from mrlammps.deck import build_deck  # noqa: PLC0415
        from mrlammps.simulation import resolve_plugin  # noqa: PLC0415

        plugin_path, _ = resolve_plugin()
        for s in todo:
            try:
                rank_of[s.key] = ranks_that_pay(build_deck(scene_from_dict(s.scene_data), plugin_path), share)[0]
            except Exception:  # noqa: BLE001  - a run that cannot build its deck fails in its worker
                rank_of[s.key] = 1
    return jobs or max(1, min(len(todo) or 1, cores)), rank_of


def run_sweep(
    matrix_path: str | Path | Matrix,
    sweep_dir: str | Path,
    *,
    jobs: int | None = None,
    ranks: int | None = None,
    scheduler: str | None = None,
    retry_failed: bool = False,
    dry_run: bool = False,
    progress: bool = True,
    on_event: Callable[[str, RunSpec, dict], None] | None = None,
    merge: bool = False,
) -> pd.DataFrame:
    """Run (or resume) a matrix (a file or a Matrix) into sweep_dir; return the results table.
    A directory holding another matrix's sweep is refused (MatrixError) unless ``merge``.
    Ctrl-C stops the runs in flight after their current chunk, marks them "interrupted",
    writes the table and raises SweepInterrupted; a resumed sweep redoes them."""
    matrix = matrix_path if isinstance(matrix_path, Matrix) else load_matrix(matrix_path)
    specs = expand(matrix)
    sweep_dir = Path(sweep_dir)
    (sweep_dir / RUNS).mkdir(parents=True, exist_ok=True)
    write_manifest(sweep_dir, matrix, specs, merge=merge)
    if not isinstance(matrix_path, Matrix):
        _keep_matrix_file(sweep_dir, Path(matrix_path))
    if MU_AXIS not in json.loads((sweep_dir / MANIFEST).read_text())["axes"]:
        (sweep_dir / "optima.csv").unlink(missing_ok=True)  # never an earlier matrix's optima
    if dry_run:
        return dry_run_table(sweep_dir, specs)
    todo = pending_runs(sweep_dir, specs, retry_failed)
    if todo:
        # Build the plugin once here, not in every worker at the same time.
        from mrlammps.simulation import resolve_plugin  # noqa: PLC0415

        resolve_plugin()
    if ranks is not None and ranks < 1:
        raise MatrixError(f"--ranks {ranks}: must be at least 1")
    jobs, rank_of = _jobs_and_ranks(todo, jobs, ranks, scheduler)
    executor = _DaskExecutor(scheduler) if scheduler else _LocalExecutor(jobs)
    bar = SweepProgress(len(specs), len(specs) - len(todo), progress, None if scheduler else jobs)
    submitted = _run_all(executor, bar, todo, rank_of, sweep_dir, matrix, retry_failed, on_event)
    if submitted is not None:  # Ctrl-C
        _raise_interrupted(sweep_dir, submitted)
    table = write_results(sweep_dir)
    if MU_AXIS in matrix.axis_fields:
        write_optima(sweep_dir, table)
    return table


def dry_run_table(sweep_dir: Path, specs: list[RunSpec]) -> pd.DataFrame:
    """``run_sweep(dry_run=True)``: every run's deck prepared (under runs/<key>/deck), the
    table with its number of steps and estimated wall time; nothing runs."""
    from mrlammps.simulation import estimated_wall_s, prepare, resolve_plugin  # noqa: PLC0415

    plugin_path, _ = resolve_plugin()
    cost = {}
    for spec in specs:
        deck = prepare(scene_from_dict(spec.scene_data), sweep_dir / RUNS / spec.key / "deck", plugin_path)
        cost[spec.key] = (deck.total_steps, estimated_wall_s(deck))
    table = collect(sweep_dir)
    table["steps"] = [cost.get(k, (None, None))[0] for k in table["key"]]
    table["estimated_wall_s"] = [cost.get(k, (None, None))[1] for k in table["key"]]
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


def _run_all(executor, bar: "SweepProgress", todo: list[RunSpec], rank_of: dict[str, int], sweep_dir: Path,
             matrix: Matrix, retry_failed: bool, on_event) -> list[RunSpec] | None:
    """Submit ``todo`` to ``executor`` and record each run as it finishes (table, optima,
    ``on_event``). None when all finished; on Ctrl-C the submitted runs, after asking the
    executor to stop those in flight."""
    futures: dict = {}
    try:
        futures = {executor.submit(execute_run, s.scene_data, str(sweep_dir / RUNS / s.key), retry_failed,
                                   rank_of[s.key]): s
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
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # finish the bookkeeping first
        try:
            executor.interrupt([f for f in futures if not f.done()])
        finally:
            signal.signal(signal.SIGINT, previous)
        return list(futures.values())
    finally:
        bar.close()
        executor.close()
    return None


def _raise_interrupted(sweep_dir: Path, submitted: list[RunSpec]) -> None:
    """After Ctrl-C: the runs in flight marked interrupted, the table written, SweepInterrupted."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        stopped = _mark_interrupted(sweep_dir, submitted)
        table = write_results(sweep_dir)
    finally:
        signal.signal(signal.SIGINT, previous)
    counts = table["status"].value_counts().to_dict()
    raise SweepInterrupted(
        f"{stopped} run(s) in flight stopped and marked interrupted; table written to "
        f"{sweep_dir / (RESULTS + '.csv')} ({', '.join(f'{v} {k}' for k, v in counts.items())}); "
        "rerun the same command to resume"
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


MU_AXIS = "friction.mu"


SEED_AXIS = "system.seed"


def replicate_means(table: pd.DataFrame, by: list[str], y: str) -> pd.DataFrame:
    """Seeds are replicates: per group of ``by``, the mean of y over seeds, its
    between-seed standard error (std / sqrt(k), NaN for one seed), the within-run error
    of that mean (sqrt(sum sem^2) / k) and ``sem``, the one to use: the larger of the two
    (one seed: the within-run error)."""
    import numpy as np  # noqa: PLC0415

    done = table[table["status"] == "completed"].dropna(subset=[y]) if "status" in table else table.dropna(subset=[y])
    sem_col = f"{y}_sem"
    rows = []
    for key, g in (done.groupby(by, dropna=False) if by else [((), done)]):
        k = len(g)
        between = float(g[y].std(ddof=1) / np.sqrt(k)) if k >= 2 else float("nan")
        within = float(np.sqrt((g[sem_col] ** 2).sum()) / k) if sem_col in g else float("nan")
        row = dict(zip(by, key if isinstance(key, tuple) else (key,)))
        row.update({"mean": float(g[y].mean()), "between_seed_sem": between, "within_run_sem": within,
                    "sem": float(np.nanmax([between, within])) if np.isfinite([between, within]).any() else float("nan"),
                    "n_seeds": k, "values": g[y].to_numpy()})
        rows.append(row)
    return pd.DataFrame(rows)


def friction_optima(
    table: pd.DataFrame, y: str = "tau_plate_total_Pa", n_boot: int = 2000, seed: int = 0
) -> pd.DataFrame:
    """Per group of the other axes: the friction coefficient of largest mean stress (seeds
    averaged), and whether that optimum is significant: the best against the runner-up
    (Welch's t-test on the seeds' values with two or more seeds at both, else a z-test on
    the within-run errors) and all mu values against the flat hypothesis (one-way ANOVA
    F-test over the seeds' values with seeds, else a chi-square on the within-run errors).
    The 16-84 % range of the optimum is a parametric bootstrap over the means' errors."""
    import numpy as np  # noqa: PLC0415
    from scipy import stats as st  # noqa: PLC0415

    if y not in table.columns:
        return pd.DataFrame()
    axis_cols = [c for c in table.columns if "." in c and c not in (MU_AXIS, SEED_AXIS)]
    reps = replicate_means(table, axis_cols + [MU_AXIS], y)
    if reps.empty:
        return pd.DataFrame()
    rng = np.random.default_rng(seed)
    rows = []
    for key, g in (reps.groupby(axis_cols, dropna=False) if axis_cols else [((), reps)]):
        g = g.sort_values(MU_AXIS)
        if len(g) < 2:
            continue
        mus, means, sems = g[MU_AXIS].to_numpy(), g["mean"].to_numpy(), g["sem"].fillna(0).to_numpy()
        order = np.argsort(means)[::-1]
        b, r = order[0], order[1]
        with_seeds = bool((g["n_seeds"] >= 2).all())
        if with_seeds:
            p_runner = float(st.ttest_ind(g["values"].iloc[b], g["values"].iloc[r], equal_var=False).pvalue)
            p_flat = float(st.f_oneway(*g["values"].tolist()).pvalue)
            method = "seeds: Welch t (best vs runner-up), one-way ANOVA F (flat)"
        else:
            diff_err = float(np.hypot(sems[b], sems[r]))
            p_runner = float(2 * st.norm.sf(abs(means[b] - means[r]) / diff_err)) if diff_err > 0 else float("nan")
            w = 1 / np.where(sems > 0, sems, np.nan) ** 2
            chi2 = float(np.nansum(w * (means - np.nansum(w * means) / np.nansum(w)) ** 2))
            p_flat = float(st.chi2.sf(chi2, len(g) - 1))
            method = "within-run errors: z (best vs runner-up), chi-square (flat)"
        draws = rng.normal(means, sems, size=(n_boot, len(mus)))
        picks = mus[np.argmax(draws, axis=1)]
        at_edge = bool(b in (0, len(g) - 1))
        significant = bool(p_runner < 0.05 and p_flat < 0.05)
        if len(g) < 3:
            verdict = f"only {len(g)} mu values: an optimum cannot be located (the larger of two is always at an edge)"
        elif not p_flat < 0.05:
            verdict = f"not significant: the stress is flat in mu within errors (p = {p_flat:.2g})"
        elif not p_runner < 0.05:
            verdict = (f"not significant: mu = {mus[b]:g} and mu = {mus[r]:g} are equal within errors "
                       f"(p = {p_runner:.2g})")
        else:
            verdict = "significant" + (" (at the edge of the mu range: the optimum may lie outside)" if at_edge else "")
        row = dict(zip(axis_cols, key if isinstance(key, tuple) else (key,)))
        row.update({
            "mu_opt": float(mus[b]),
            f"{y}_at_opt": float(means[b]),
            f"{y}_sem_at_opt": float(sems[b]),
            "mu_runner_up": float(mus[r]),
            "diff_to_runner_up": float(means[b] - means[r]),
            "diff_sem": float(np.hypot(sems[b], sems[r])),
            "p_best_vs_runner_up": p_runner,
            "p_flat": p_flat,
            "significant": significant and len(g) >= 3,
            "verdict": verdict,
            "test": method,
            "mu_opt_p16": float(np.percentile(picks, 16)),
            "mu_opt_p84": float(np.percentile(picks, 84)),
            "p_at_edge": float(np.mean((picks == mus.min()) | (picks == mus.max()))),
            "n_mu": len(mus),
            "n_seeds": int(g["n_seeds"].min()),
        })
        rows.append(row)
    return pd.DataFrame(rows)


def write_optima(sweep_dir: Path, table: pd.DataFrame) -> None:
    optima = friction_optima(table)
    atomic_write_with(sweep_dir / "optima.csv", lambda p: optima.to_csv(p, index=False))


class SweepProgress:
    """A tqdm bar on a terminal; one plain line per finished run in a log (not a terminal)."""

    def __init__(self, total: int, done: int, enabled: bool, slots: int | None = None):
        self.failed = 0
        self.slots = slots  # simulations at a time (local pool, first in first out); None: unknown (Dask)
        self.bar = None
        self.plain = enabled and not (sys.stderr.isatty() and sys.stdout.isatty())
        self.total, self.done = total, done
        if enabled and not self.plain:
            from tqdm import tqdm  # noqa: PLC0415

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
            self.bar.set_postfix_str(f"{self.counts(running)} | {current}")

    def finished(self, status: str, running: dict[str, RunSpec]) -> None:
        if status == "failed":
            self.failed += 1
        self.done += 1
        if self.plain:
            print(f"sweep: {self.done}/{self.total} runs done ({status}), {self.counts(running)}",
                  file=sys.stderr, flush=True)
        if self.bar is not None:
            self.bar.update(1)
        self.update(running)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
