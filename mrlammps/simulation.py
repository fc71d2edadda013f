"""One scene, start to finish: scene -> deck -> LAMMPS run -> time series -> summary.

    from mrlammps import Scene, run_scene
    result = run_scene(Scene(), "runs/a")
    result.summary["steady_state"]["tau_plate_total_Pa"]
"""

from __future__ import annotations

import contextlib
import fcntl
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from mrlammps import PHYSICS_VERSION, __version__
from mrlammps.deck import (DECK_FILE, DUMP_FILE, MIN_WINDOW_SAMPLES, VDW_TABLE_FILE, Deck, DeckError, build_deck,
                           check_sampling)
from mrlammps.engine import LOG_FILE, TIMESERIES_FILE, check_parallel, describe_environment, mpi_world, run_deck
from mrlammps.physics import Contacts, Dipoles, VanDerWaals
from mrlammps.model import mason_number
from mrlammps.record import SUMMARY_FILE, RunRecord, Units
from mrlammps.record.results import HEADLINE, format_table, headline, steady_state, warnings_for
from mrlammps.scene import Scene
from mrlammps.fileio import atomic_write_text, dumps_toml

SCENE_FILE = "scene.toml"
RUN_LOCK = ".run.lock"  # held (flock) by the process writing into a run directory
SWEEP_LOCK = ".lock"  # the sweep's per-run lock (mrlammps.studies.sweep), kept when a directory is emptied
# What a run leaves (besides its deck): any of these means the directory holds a run.
RUN_MARKERS = (SUMMARY_FILE, TIMESERIES_FILE, "timeseries.parquet", LOG_FILE, DUMP_FILE)
# The user's files a scene reads (a measured magnetization curve, a list of diameters) are
# copied into the run directory and its resolved scene names the copies: the run directory
# alone reproduces the run, even after the user's CSV is moved or edited (its sha256, not
# its path, keys the scene: Scene.content_hash).
USER_FILE_COPIES = {("field", "magnetization_table"): "magnetization_table.csv",
                    ("material", "size_distribution", "diameters_csv"): "diameters.csv"}
MAGNETIZATION_TABLE_COPY = USER_FILE_COPIES[("field", "magnetization_table")]
DECK_FILES = (DECK_FILE, VDW_TABLE_FILE, SCENE_FILE, *USER_FILE_COPIES.values())
# Kinds of file mrlammps writes into a run directory (deck, tables, logs, analysis, plots).
# --overwrite empties a directory only if it holds nothing else: never a user's own files.
OWN_SUFFIXES = {".lammps", ".lammpstrj", ".table", ".toml", ".csv", ".parquet", ".json", ".png", ".tmp", ".lock"}
# One core, measured (bench/parallel_results.txt, N = 2000 at the base condition): cost per
# particle and step of the package route and of plain LAMMPS (native styles, fix move).
SECONDS_PER_PARTICLE_STEP = {"plugin": 0.66e-6, "fix-move": 1.08e-6}


class RunDirectoryError(ValueError):
    """The run directory cannot take this run: it holds another run (and overwriting was not
    asked for), another process is writing into it, or it holds files mrlammps did not write."""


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


def resolve_plugin(allow_build: bool = True) -> tuple[str | None, str]:
    """(path of the compiled plugin or None, a note saying which)."""
    if os.environ.get("MRLAMMPS_NO_PLUGIN") or not allow_build:
        return None, "plugin disabled (MRLAMMPS_NO_PLUGIN): plain LAMMPS route"
    from mrlammps.plugin import PluginUnavailable, ensure_plugin  # noqa: PLC0415

    try:
        return str(ensure_plugin()), "package plugin loaded"
    except PluginUnavailable as exc:
        return None, f"package plugin unavailable ({exc}); plain LAMMPS route"


def holds_run(run_dir: str | Path) -> bool:
    """True if ``run_dir`` holds (part of) a run: a summary, a time series, a log or a dump."""
    return any((Path(run_dir) / name).exists() for name in RUN_MARKERS)


def foreign_entries(run_dir: Path) -> list[str]:
    """Entries of ``run_dir`` that mrlammps does not write (folders, other kinds of file)."""
    return sorted(p.name for p in run_dir.iterdir()
                  if p.is_dir() or p.suffix not in OWN_SUFFIXES and p.name not in (RUN_LOCK, SWEEP_LOCK))


def clear_run_dir(run_dir: str | Path, overwrite: bool) -> None:
    """Make ``run_dir`` ready for a new run or deck, so that nothing of an earlier one stays:
    a directory that holds a run is refused unless ``overwrite``, and then emptied (only if
    everything in it is of the kinds mrlammps writes); a bare deck (render) is replaced."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        return
    if holds_run(run_dir):
        if not overwrite:
            raise RunDirectoryError(f"{run_dir} already holds a run; use --overwrite (overwrite=True) "
                                    "to replace it, or another output directory")
        foreign = foreign_entries(run_dir)
        if foreign:
            raise RunDirectoryError(
                f"{run_dir} holds a run and files mrlammps did not write ({', '.join(foreign[:5])}); "
                "--overwrite empties a run directory, so move those away or use another output directory"
            )
        for child in run_dir.iterdir():
            if child.name not in (RUN_LOCK, SWEEP_LOCK):
                child.unlink()
    else:
        for name in DECK_FILES:  # a deck of an earlier render: its vdW table may not be rewritten
            with contextlib.suppress(FileNotFoundError):
                (run_dir / name).unlink()


@contextlib.contextmanager
def run_dir_lock(run_dir: str | Path):
    """Exclusive lock on ``run_dir`` (created if needed) while a run or render writes into it;
    a second process is refused at once. Released by the OS if the process dies."""
    run_dir = Path(run_dir)
    created = not run_dir.exists()
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        fh = open(run_dir / RUN_LOCK, "a+")
    except OSError as exc:
        raise RunDirectoryError(f"cannot write into {run_dir}: {exc.strerror or exc}") from None
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "?"
            raise RunDirectoryError(f"another mrlammps process (pid {holder}) is writing into {run_dir}; "
                                    "wait for it to finish or use another output directory") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        try:
            yield run_dir
        except BaseException:
            if created and [p.name for p in run_dir.iterdir()] == [RUN_LOCK]:  # refused before writing
                (run_dir / RUN_LOCK).unlink()
                run_dir.rmdir()
            raise
    finally:
        fh.close()


def estimated_wall_s(deck: Deck) -> float:
    """Rough wall time of ``deck`` on one core, s (measured cost per particle-step at the base
    condition; scales with the neighbour count, so denser or longer-ranged scenes take longer)."""
    per = SECONDS_PER_PARTICLE_STEP.get(deck.integrator, SECONDS_PER_PARTICLE_STEP["fix-move"])
    # The dipole pair is ~80 % of a step at the base condition (bench/README.md: K = 8 ran 3.3x
    # faster), and the adaptive step's count is at most the a-priori one: an upper estimate.
    per *= DIPOLE_COST_SHARE / deck.every_steps + (1 - DIPOLE_COST_SHARE)
    return deck.total_steps * deck.scene.system.n_particles * per


DIPOLE_COST_SHARE = 0.8


def format_duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.2g} s"


def cost_line(deck: Deck) -> str:
    """'N steps (dt = ...), estimated wall time ~T on one core' for render and --dry-run."""
    steps = (f"at most {deck.total_steps} steps (dt from {deck.timestep.dt_s:.3g} s, adapted to the contacts, "
             if deck.adaptive_timestep else f"{deck.total_steps} steps (dt = {deck.timestep.dt_s:.3g} s, ")
    return (f"{steps}{deck.scene.system.n_particles} spheres), "
            f"estimated wall time ~{format_duration(estimated_wall_s(deck))} on one core")


def prepare(scene: Scene, run_dir: str | Path, plugin_path: str | None, positions_d=None, *,
            write: bool = True, min_window_samples: int = MIN_WINDOW_SAMPLES) -> Deck:
    """Build the deck and (``write``: rank 0 under mpirun) write it and the resolved scene.
    A run shorter than a time step, or with fewer than ``min_window_samples`` samples in its
    averaging window, is refused (DeckError)."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    deck = build_deck(scene, plugin_path, positions_d)
    check_sampling(scene, deck.timestep.dt_s, deck.total_steps, deck.sample_every, min_window_samples)
    if write:
        deck.write(run_dir)
        write_resolved_scene(scene, run_dir)
    return deck


def write_resolved_scene(scene: Scene, run_dir: Path) -> None:
    """The run's provenance: scene.toml with every field's value, and a copy of each user
    file it reads (USER_FILE_COPIES; the resolved scene names the copy, relative to itself)."""
    resolved, header = scene.resolved(), f"resolved scene (mrlammps {__version__})"
    for (*sections, key), name in USER_FILE_COPIES.items():
        node = resolved
        for section in sections:
            node = node.get(section) if isinstance(node, dict) else None
        source = node.get(key) if isinstance(node, dict) else None
        if source is None:
            continue
        copy = run_dir / name
        if Path(source).resolve() != copy.resolve():
            atomic_write_text(copy, Path(source).read_text())
        node[key] = name
        header += f"; {'.'.join((*sections, key))} copied from {str(source)!r}"  # repr: one line, whatever the path
    atomic_write_text(run_dir / SCENE_FILE, dumps_toml(resolved, header=header))


PLAIN_PROGRESS_LINES = 10  # without a terminal: one line per tenth of the run


class _Progress:
    """tqdm bar in simulated time, with steps/s and ETA, on a terminal; a few plain lines
    when stdout or stderr is not a terminal (a log file); silent when not wanted."""

    def __init__(self, deck: Deck, enabled: bool):
        self.bar = None
        self.plain = enabled and not (sys.stderr.isatty() and sys.stdout.isatty())
        self.deck, self.started, self.next_line = deck, time.perf_counter(), 1
        if enabled and not self.plain:
            from tqdm import tqdm  # noqa: PLC0415

            # In simulated milliseconds: with the adaptive step the number of steps is not known ahead.
            self.bar = tqdm(
                total=round(deck.scene.run.time_s * 1e3, 9), unit="ms", desc=deck.scene.name, file=sys.stderr,
                dynamic_ncols=True, smoothing=0.1, mininterval=0.5 if sys.stderr.isatty() else 10.0,
                bar_format="{l_bar}{bar}| {n:.3g}/{total:.3g} ms simulated [{elapsed}<{remaining}{postfix}]",
            )
        self.last = 0.0

    def __call__(self, row: dict[str, float], steps: int) -> None:
        if self.plain:
            self._line(row, steps)
        if self.bar is None:
            return
        now_ms = row["time_s"] * 1e3
        self.bar.update(now_ms - self.last)
        self.last = now_ms
        self.bar.set_postfix_str(
            f"sim time {row['time_s'] * 1e3:.2f} ms (step {steps}), tau_plate {row['tau_plate_total_Pa']:.3g} Pa, "
            f"contacts/sphere {row['contact_number']:.2f}",
            refresh=False,  # the bar redraws at its own pace (mininterval), not at every sample
        )

    def _line(self, row: dict[str, float], steps: int) -> None:
        # In simulated time: the adaptive step does not know its number of steps ahead.
        total, now = self.deck.scene.run.time_s, row["time_s"]
        if now * PLAIN_PROGRESS_LINES < self.next_line * total * (1 - 1e-9):
            return
        self.next_line = int(now * PLAIN_PROGRESS_LINES / total * (1 + 1e-9)) + 1
        wall = time.perf_counter() - self.started
        rate = steps / wall if wall > 0 else float("nan")
        eta = wall * (total - now) / now if now > 0 else float("nan")
        print(f"{self.deck.scene.name}: {min(100, int(100 * now / total + 1e-9)):3d}% t = {now * 1e3:.4g} of "
              f"{total * 1e3:.4g} ms, step {steps}, tau_plate = {row['tau_plate_total_Pa']:.3g} Pa, "
              f"{rate:.0f} steps/s, ETA {format_duration(max(0.0, eta))}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_scene(
    scene: Scene,
    run_dir: str | Path,
    *,
    progress: bool = False,
    plugin_path: str | None | bool = True,
    positions_d=None,
    overwrite: bool = False,
    min_window_samples: int = MIN_WINDOW_SAMPLES,
) -> RunResult:
    """Run one scene into ``run_dir`` and write timeseries.csv/.parquet and summary.json.
    ``plugin_path``: True = build/find the package plugin, False = plain LAMMPS, or a path.
    ``positions_d``: optional initial positions (units of d) instead of random insertion.
    A directory that already holds a run raises RunDirectoryError unless ``overwrite``
    (then it is emptied first, as with the CLI's --overwrite); so does a directory another
    process is writing into. Ctrl-C stops the run after the current chunk (status
    "interrupted"); further Ctrl-Cs are ignored until summary.json is written.
    ``min_window_samples``: a run whose averaging window holds fewer samples is refused
    (DeckError) before it starts; 0 for deliberate one-step runs (a static stress).

    Under ``mpirun -np K`` every rank runs this; one simulation is spread over the K ranks,
    only rank 0 writes files and shows progress, and every rank returns the same result."""
    rank, _ = mpi_world()
    with contextlib.ExitStack() as stack:
        if rank == 0:
            stack.enter_context(run_dir_lock(run_dir))
            clear_run_dir(run_dir, overwrite)
        stack.enter_context(_INTERRUPTS.guard())
        return _run_scene(scene, run_dir, progress=progress, plugin_path=plugin_path, positions_d=positions_d,
                          min_window_samples=min_window_samples)


REPEAT_INTERRUPT_GRACE_S = 2.0  # Ctrl-Cs this soon after an interrupted run are part of the same burst


class _InterruptGuard:
    """SIGINT during a run: the first raises KeyboardInterrupt (the engine stops after its
    chunk); repeated ones, during the run and for REPEAT_INTERRUPT_GRACE_S after it, are
    ignored, so that a burst of Ctrl-Cs cannot stop summary.json from being written. A later
    Ctrl-C restores the earlier handler and is passed on to it."""

    def __init__(self) -> None:
        self.seen = self.active = False
        self.until = 0.0
        self.previous: Any = signal.default_int_handler

    def handler(self, signum, frame) -> None:
        if not self.seen:
            self.seen = True
            raise KeyboardInterrupt
        if self.active or time.monotonic() < self.until:
            return
        signal.signal(signal.SIGINT, self.previous)
        if callable(self.previous):
            self.previous(signum, frame)
        elif self.previous == signal.SIG_DFL:
            os.kill(os.getpid(), signum)

    @contextlib.contextmanager
    def guard(self):
        if threading.current_thread() is not threading.main_thread():
            yield  # signal handlers can only be set in the main thread
            return
        self.seen, self.active = False, True
        previous = signal.signal(signal.SIGINT, self.handler)
        self.previous = signal.default_int_handler if previous is None else previous
        try:
            yield
        finally:
            self.active = False
            if self.seen:
                self.until = time.monotonic() + REPEAT_INTERRUPT_GRACE_S
            else:
                signal.signal(signal.SIGINT, self.previous)


_INTERRUPTS = _InterruptGuard()


def _run_scene(scene: Scene, run_dir: str | Path, *, progress: bool, plugin_path: str | None | bool,
               positions_d, min_window_samples: int) -> RunResult:
    run_dir = Path(run_dir)
    rank, nranks = mpi_world()
    if plugin_path is True:
        plugin_path, plugin_note = resolve_plugin()
    elif plugin_path is False:
        plugin_path, plugin_note = None, "plain LAMMPS route (requested)"
    else:
        plugin_note = "package plugin loaded"
    try:
        deck = prepare(scene, run_dir, plugin_path, positions_d, write=rank == 0, min_window_samples=min_window_samples)
        check_parallel(deck, nranks)  # before LAMMPS runs anything
    except DeckError as exc:
        raise DeckError(f"{exc}. ({plugin_note})") from None
    if rank == 0 and scene.run.timestep_s != "auto" and deck.timestep.dt_s > deck.timestep.bound_s:
        print(
            f"warning: run.timestep_s = {deck.timestep.dt_s:.3g} s exceeds the stability bound "
            f"{deck.timestep.bound_s:.3g} s ({deck.timestep.limited_by}); the run may blow up "
            '(run.timestep_s = "auto" uses the bound)',
            file=sys.stderr,
        )
    bar = _Progress(deck, progress and rank == 0)
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    try:
        outcome = run_deck(deck, run_dir, on_sample=bar)
    finally:
        bar.close()
    frame = pd.DataFrame(outcome.rows)
    if not frame.empty and rank == 0:
        frame.to_parquet(run_dir / "timeseries.parquet", index=False)
    stats = steady_state(frame, scene.average_from) if not frame.empty else {}
    reached = float(frame["time_s"].iloc[-1]) if not frame.empty else 0.0
    summary = {
        "status": outcome.status,
        "error": outcome.error,
        "scene": scene.name,
        "scene_hash": scene.content_hash(),
        "mason_number": mason_number(scene),  # docs/model.md, "Mason number"
        **({"size_distribution": scene.sizes.describe()} if scene.sizes is not None else {}),
        "contributions": deck.contributions,
        "headline": headline(stats) if reached >= scene.average_from else {},
        "averaging_window_s": [scene.average_from, reached],
        "steady_state": stats if reached > scene.average_from else {},
        "notes": _notes(scene, deck, plugin_note, reached)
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
        **_startup_section(scene, frame, reached),
        "units": Units.of(deck.derived).as_dict(),
        "derived": deck.derived.as_dict(),
        "provenance": _provenance(deck, outcome, started, nranks),
        "files": {
            "deck": "in.lammps",
            "log": LOG_FILE,
            "timeseries": [TIMESERIES_FILE, "timeseries.parquet"],
            "dump": DUMP_FILE if deck.dump_every else None,
        },
    }
    if rank == 0:
        RunRecord(run_dir, summary).save()
    return RunResult(run_dir=run_dir, status=outcome.status, summary=summary, timeseries=frame, rank=rank)


def _startup_section(scene: Scene, frame: pd.DataFrame, reached: float) -> dict[str, Any]:
    """{"startup": the stress overshoot of start-up} for a steady-shear run that reached its
    averaging window (mrlammps.record.startup), else nothing."""
    from mrlammps.record.startup import startup_overshoot  # noqa: PLC0415

    if scene.shear.oscillatory or scene.shear.rate_per_s <= 0 or frame.empty or reached <= scene.average_from:
        return {}
    found = startup_overshoot(frame["time_s"], frame["strain"], frame[HEADLINE], scene.average_from)
    return {"startup": {**found, "stress": HEADLINE}} if found else {}


def _provenance(deck: Deck, outcome, started: str, nranks: int) -> dict[str, Any]:
    """What ran, where and how fast (summary["provenance"])."""
    return {
        "mrlammps": __version__,
        "physics_version": PHYSICS_VERSION,
        "lammps_version": outcome.lammps_version,
        "deck_sha256": deck.sha256,
        "seed": deck.scene.system.seed,
        "integrator": deck.integrator,
        "plugin": deck.plugin_path,
        "started": started,
        "wall_s": outcome.wall_s,
        "steps": outcome.steps_done,
        "steps_per_s": outcome.steps_done / outcome.wall_s if outcome.wall_s > 0 else float("nan"),
        "mpi_ranks": nranks,
        "environment": describe_environment(),
    }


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
    # each contribution's notes (mrlammps.physics), in the order the summary has always had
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


def report(result: RunResult) -> str:
    s = result.summary
    lines = [f"run {result.run_dir}: {s['status']}"]
    if s.get("error"):
        lines.append(f"  {s['error']}")
    if s["steady_state"]:
        lo, hi = s["averaging_window_s"]
        lines.append(f"steady state over {lo * 1e3:.3g}-{hi * 1e3:.3g} ms (mean ± standard error from the "
                     "integrated autocorrelation time):")
        lines.append(format_table(s["steady_state"], s["contributions"]))
        h = s["headline"]
        if h:
            extra = ""
            if h.get("tau_plate_ci95_halfwidth_Pa") is not None:
                extra = (f" (95 % interval ± {h['tau_plate_ci95_halfwidth_Pa']:.2g} Pa, "
                         f"{h['n_eff']:.1f} independent samples"
                         + ("" if h.get("stationary", True) else ", NOT STATIONARY") + ")")
            lines.append(f"headline shear stress tau_plate = {h['tau_plate_Pa']:.4g} ± {h['tau_plate_sem_Pa']:.2g} Pa"
                         + extra)
    prov = s["provenance"]
    lines.append(
        f"{prov['steps']} steps in {prov['wall_s']:.1f} s ({prov['steps_per_s']:.0f} steps/s), "
        + (f"dt adapted {s['timestep']['dt_min_s']:.3g}-{s['timestep']['dt_max_s']:.3g} s (first {s['timestep']['dt_s']:.3g} s, "
           f"{s['timestep']['limited_by']})" if s["timestep"].get("policy") == "adaptive" and "dt_min_s" in s["timestep"]
           else f"dt = {s['timestep']['dt_s']:.3g} s ({s['timestep']['limited_by']})")
        + (f", dipoles every {s['timestep']['dipole_every_steps']} steps" if s["timestep"].get("dipole_every_steps", 1) > 1 else "")
    )
    st = s.get("startup")
    if st:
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
