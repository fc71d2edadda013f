"""MPI: this process's rank, what can run on several ranks, how many ranks pay, and the
launch of a run under the mpich wheel's mpirun."""

from __future__ import annotations

import ctypes
import functools
import math
import os
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from mrlammps.deck.build import Deck
from mrlammps.deck.errors import DeckError
from mrlammps.engine.interrupts import StopRequest, forwarding_to, interrupt_processes
from mrlammps.engine.lammps_loader import new_instance, omp_num_threads_env
from mrlammps.engine.plugin.build import plugin_has_openmp
from mrlammps.model.derived import derive
from mrlammps.record.files import atomic_write_text
from mrlammps.record.run_record import RunRecord, RunRecordError
from mrlammps.record.rundir import LOCK_HELD_BY_PARENT
from mrlammps.scene.schema import Scene
from mrlammps.scene.tomlio import dumps_toml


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
    of its physics contributions (mrlammps.deck.physics), in deck order."""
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


# Spheres per OpenMP thread below which another thread does not pay (bench/README.md, "Threads").
MIN_PARTICLES_PER_THREAD = 250


def threads_supported(plugin_path: str | None) -> bool:
    """Whether OpenMP threads can speed up a run: LAMMPS has its OPENMP package (``package
    omp``) and the package plugin was built with OpenMP (its styles carry the threads)."""
    return plugin_path is not None and plugin_has_openmp(plugin_path) and lammps_has_openmp()


@functools.cache
def lammps_has_openmp() -> bool:
    """LAMMPS's OPENMP package is installed (from a throwaway instance; once per process)."""
    lmp = new_instance()
    try:
        return bool(lmp.has_package("OPENMP"))
    finally:
        lmp.close()


def threads_that_pay(deck: Deck, cores: int) -> tuple[int, str]:
    """OpenMP threads for one MPI rank of a simulation of ``deck`` with ``cores`` cores to
    itself, and why: OMP_NUM_THREADS when set; else as many as the cores, at least
    MIN_PARTICLES_PER_THREAD spheres each; 1 without the plugin's OpenMP build."""
    env = os.environ.get("OMP_NUM_THREADS")
    if env is not None:
        n = omp_num_threads_env()
        return n, f"{n} OpenMP thread{'s' * (n > 1)} (OMP_NUM_THREADS)"
    if cores <= 1:
        return 1, "one thread: one core"
    if not threads_supported(deck.plugin_path):
        return 1, "one thread: the plugin or LAMMPS has no OpenMP"
    n = deck.scene.system.n_particles
    threads = max(1, min(cores, n // MIN_PARTICLES_PER_THREAD))
    if threads == 1:
        return 1, f"one thread: N = {n} is below {2 * MIN_PARTICLES_PER_THREAD} spheres, where a second thread pays"
    return threads, f"{threads} OpenMP threads ({cores} cores, N = {n})"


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


def interaction_reach_d(scene: Scene) -> float:
    """The longest pair interaction of ``scene`` in units of d (the dipole or van der Waals
    cut-off; polydisperse: of the largest pair)."""
    sizes = scene.sizes
    scale = 1.0 if sizes is None else sizes.d_max_m / scene.material.diameter_m
    return max(scene.dipole.cutoff_d if scene.has_dipoles else 0.0, scene.run.vdw_cutoff_d * scale)


def processor_grid(lengths: tuple[float, float, float], ranks: int) -> tuple[int, int, int]:
    """The grid px x py x pz of ``ranks`` MPI ranks that LAMMPS chooses for a box of edge
    ``lengths`` (its default ``processors * * *``: of all factorisations, in LAMMPS's order,
    the first with the least sub-domain surface; ProcMap::best_factors, orthogonal box)."""
    lx, ly, lz = lengths
    best, best_surface = (1, 1, ranks), math.inf
    for i in range(1, ranks + 1):
        if ranks % i:
            continue
        for j in range(1, ranks // i + 1):
            if (ranks // i) % j:
                continue
            k = ranks // i // j
            surface = lx * ly / (i * j) + lx * lz / (i * k) + ly * lz / (j * k)
            if surface < best_surface:
                best, best_surface = (i, j, k), surface
    return best


def rank_share_d(lengths_d: tuple[float, float, float], ranks: int) -> float:
    """The thinnest part of the box one of ``ranks`` ranks holds along an edge the ranks cut
    (in the units of ``lengths_d``; an edge left whole is not shared with another rank)."""
    grid = processor_grid(lengths_d, ranks)
    return min((length / p for length, p in zip(lengths_d, grid) if p > 1), default=math.inf)


def rank_count_problem(scene: Scene, ranks: int, cores: int | None) -> str | None:
    """Why ``ranks`` MPI ranks for one simulation of ``scene`` are refused unless asked for
    explicitly (--force-ranks), or None: more ranks than ``cores`` (None: not known, e.g. the
    nodes of a cluster), or so many that LAMMPS's processor grid leaves a rank a part of the
    box thinner than the interaction range along an edge it cuts (the ranks would mostly
    exchange ghost spheres)."""
    if ranks <= 1:
        return None
    if cores is not None and ranks > cores:
        return (f"--ranks {ranks} is more than the {cores} core(s) available to this process: ranks beyond the "
                "cores only wait on each other while each holds its own LAMMPS in memory; use --ranks "
                f"{cores} or fewer, or add --force-ranks to run on {ranks} anyway")
    lengths_d, reach = derive(scene).box_lengths_red, interaction_reach_d(scene)
    share = rank_share_d(lengths_d, ranks)
    if share < reach:
        most = max(r for r in range(1, ranks) if rank_share_d(lengths_d, r) >= reach)
        grid = " x ".join(map(str, processor_grid(lengths_d, ranks)))
        box = " x ".join(f"{v:.3g}" for v in lengths_d)
        return (f"--ranks {ranks}: LAMMPS cuts the box of N = {scene.system.n_particles} spheres ({box} d) into a "
                f"{grid} grid, leaving each rank {share:.2g} d of it, less than the interaction range "
                f"{reach:g} d (the ranks would mostly exchange ghost spheres); use --ranks {most} (the most ranks "
                f"below {ranks} whose grid leaves each at least {reach:g} d), or add --force-ranks to run on "
                f"{ranks} anyway")
    return None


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


def mpirun_path() -> Path:
    """The mpirun of the mpich wheel beside this Python, else the one on PATH."""

    mpirun = Path(sys.executable).parent / "mpirun"
    if not mpirun.exists():
        mpirun = Path(shutil.which("mpirun") or "mpirun")
    return mpirun


def die_with_parent() -> None:
    """Linux: a worker process is killed when the sweep process dies (kill -9 included)."""
    try:

        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:  # noqa: BLE001  - best effort; the run lock still prevents double runs
        pass


@dataclass
class Launched:
    """What a run on several ranks left: mpirun's exit code, its last error output (when
    captured), the signals passed on to it, and the run's status from its summary (None: the
    ranks died before writing one)."""

    returncode: int
    stderr: str
    forwarded: list[int]
    status: str | None


def run_on_ranks(scene: Scene, run_dir: str | Path, ranks: int, *, overwrite: bool = False, quiet: bool = True,
                 capture_output: bool = False, stop: StopRequest | None = None, threads: int = 1) -> Launched:
    """The one launcher of a simulation on ``ranks`` MPI ranks: ``mpirun -np ranks python -m
    mrlammps.cli run SCENE -o RUN_DIR --ranks 1 --threads T`` (every rank runs the same command
    line; they spread one simulation, rank 0 writes; ``threads`` OpenMP threads per rank), for
    `mrlammps run --ranks N` and a sweep's runs.
    The scene is written resolved beside the run directory (never into it: a run does not
    write over its input) and removed afterwards. The caller holds the run directory's lock
    (record.rundir.run_dir_lock); the ranks write into it under that lock. mpirun gets a
    session of its own and dies with this process; the first Ctrl-C or SIGTERM reaching this
    process is passed on to it (the ranks agree to stop at one sample), the rest are ignored;
    so is ``stop`` once asked (a caller's StopRequest, where no signal arrives: a Dask worker)."""
    run_dir = Path(run_dir)
    scene_file = run_dir.parent / f".{run_dir.name}.input.toml"
    atomic_write_text(scene_file, dumps_toml(scene.resolved(), header="input of a run on several MPI ranks"))
    cmd = [str(mpirun_path()), "-np", str(ranks), sys.executable, "-m", "mrlammps.cli", "run", str(scene_file),
           "-o", str(run_dir), "--ranks", "1", "--threads", str(int(threads))] + ["--quiet"] * quiet \
        + ["--overwrite"] * overwrite
    env = dict(os.environ, **{LOCK_HELD_BY_PARENT: str(run_dir.resolve())})
    try:
        proc = subprocess.Popen(cmd, start_new_session=True, preexec_fn=die_with_parent, env=env,
                                stderr=subprocess.PIPE if capture_output else None,
                                stdout=subprocess.DEVNULL if capture_output else None, text=True)
        with forwarding_to(proc) as forwarded:
            while True:
                try:
                    _, err = proc.communicate(timeout=None if stop is None else 0.5)
                    break
                except subprocess.TimeoutExpired:
                    if stop.requested and not forwarded:
                        forwarded.append(signal.SIGINT)
                        interrupt_processes([proc.pid])
                except KeyboardInterrupt:  # not expected (the forwarding handler); keep waiting
                    continue
    finally:
        scene_file.unlink(missing_ok=True)
    try:
        status = RunRecord.load(run_dir).status
    except RunRecordError:
        status = None
    return Launched(returncode=proc.returncode, stderr=(err or "").strip()[-2000:], forwarded=list(forwarded),
                    status=status)
