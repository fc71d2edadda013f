"""Subcommands run, render and validate."""

from __future__ import annotations

import sys
from pathlib import Path

import tomllib

from mrlammps.analyses.plots import plot_stages
from mrlammps.cli.common import (
    UsageError,
    add_scene_arguments,
    check_input_outside,
    load_scene_args,
    parse_time_s,
)
from mrlammps.deck.build import build_deck, deck_problems, quotable_path, sampling_problems
from mrlammps.deck.cost import cost_line
from mrlammps.deck.errors import DeckError
from mrlammps.engine.interrupts import ignore_further, stop_requests
from mrlammps.engine.parallel import (
    available_cores,
    check_parallel,
    rank_count_problem,
    ranks_that_pay,
    run_on_ranks,
    threads_supported,
    threads_that_pay,
    under_mpi_launcher,
)
from mrlammps.engine.plugin.build import rebuild_hint, resolve_plugin
from mrlammps.record.checkpoint import Checkpoint
from mrlammps.record.files import DECK_FILE, PLUGIN_COPY, STAGES_PLOT_FILE
from mrlammps.record.report import report
from mrlammps.record.rundir import claim_files, clear_run_dir, run_dir_lock
from mrlammps.scene.load import SceneError
from mrlammps.simulate import check_continuation, continue_run, prepare, run_scene
from mrlammps.studies.matrix import expand, load_matrix
from mrlammps.studies.sweep import check_runs

MATRIX_KEYS = {"base", "set", "axes", "zip"}  # a matrix's top-level keys: no scene has them


def _is_matrix(path: str | None) -> bool:
    try:
        return bool(path) and bool(MATRIX_KEYS & set(tomllib.loads(Path(path).read_text())))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False  # the scene loader says what is wrong with the file


def cmd_validate(args) -> int:
    if _is_matrix(args.scene):  # a condition matrix: every run it expands to, as sweep checks them
        if args.overrides:
            raise UsageError("--set applies to a scene; a matrix sets its fields in [set] and [axes]")
        matrix = load_matrix(args.scene)
        specs = expand(matrix)
        check_runs(matrix, specs)
        print(f"{args.scene}: a valid matrix of {len(specs)} runs (every one checked as `run` would; "
              "`mrlammps sweep ... --dry-run` lists them with their cost)")
        return 0
    scene = load_scene_args(args)
    # what no deck can run, and sampling too short for an error bar: refused by `run` before LAMMPS starts
    problems = deck_problems(scene) or sampling_problems(scene)
    if problems:
        raise SceneError(problems, args.scene or "default scene")
    print(f"{args.scene or 'default scene'}: valid (scene hash {scene.content_hash()})")
    return 0


def cmd_render(args) -> int:
    scene = load_scene_args(args)
    out = Path(args.output)
    check_input_outside(args.scene, out)
    plugin_path, note = resolve_plugin(allow_build=not args.no_plugin)
    try:
        with run_dir_lock(out):
            clear_run_dir(out, args.overwrite)
            deck = prepare(scene, out, plugin_path, plugin_beside=True)  # the deck travels: plugin beside it
    except DeckError as exc:
        raise DeckError(f"{exc}. ({note})") from None
    print(f"wrote {out / DECK_FILE} ({note})")
    if deck.plugin_path is not None:
        print(f"copied the plugin beside it: {out / PLUGIN_COPY} (the deck loads it from there)")
        print(f"note: {rebuild_hint()}")
    print(cost_line(deck))
    print(f"run it with: cd {out} && lmp -in in.lammps")
    return 0


def _whole(value: str, flag: str, what: str) -> int:
    try:
        n = int(value)
    except ValueError:
        raise SceneError([f"{flag}: {value!r} is neither 'auto' nor a whole number of {what} >= 1"], flag) from None
    if n < 1:
        raise SceneError([f"{flag}: {n} is not a whole number of {what} >= 1"], flag)
    return n


def _parallel_for(args, scene) -> tuple[int, int, str]:
    """(MPI ranks, OpenMP threads per rank, why) of `run`. --ranks and --threads given: those.
    --ranks auto (the default): the ranks that pay (engine.parallel.ranks_that_pay), or one
    rank with OpenMP threads where the scene is too small for ranks (bench/README.md,
    "Threads": at N = 2000 two ranks are as fast or faster); --threads auto: OMP_NUM_THREADS when set, else the cores left to each rank where the
    plugin and LAMMPS have OpenMP (engine.parallel.threads_that_pay). Under an MPI launcher
    this process is one rank: only the threads are chosen, on its share of the cores."""
    threads = None if args.threads == "auto" else _whole(args.threads, "--threads", "OpenMP threads")
    if args.no_plugin:
        return 1, threads or 1, "one rank (plain LAMMPS route)"
    plugin_path, _ = resolve_plugin()
    deck = build_deck(scene, plugin_path)
    cores = available_cores()
    if under_mpi_launcher() or args.ranks == "1":
        if threads is not None:
            return 1, threads, f"one rank, {threads} OpenMP thread{'s' * (threads > 1)} (--threads)"
        # under a launcher the ranks share the cores (their count is not known here)
        threads, why = threads_that_pay(deck, 1 if under_mpi_launcher() else cores)
        return 1, threads, f"one rank, {why}"
    if args.ranks == "auto":
        if threads is not None:
            ranks, why = ranks_that_pay(deck, max(1, cores // threads))
            return ranks, threads, f"{why}, {threads} OpenMP thread{'s' * (threads > 1)} each (--threads)"
        ranks, why = ranks_that_pay(deck, cores)
        if ranks == 1 and threads_supported(deck.plugin_path):  # too small for ranks: threads may still pay
            threads, why_threads = threads_that_pay(deck, cores)
            if threads > 1:
                return 1, threads, f"one rank, {why_threads}"
        return ranks, 1, why
    ranks = _whole(args.ranks, "--ranks", "MPI ranks")
    threads = threads or threads_that_pay(deck, max(1, cores // ranks))[0]
    problem = None if args.force_ranks else rank_count_problem(scene, ranks, cores // threads if threads > 1 else cores)
    if problem:
        raise UsageError(problem)
    check_parallel(deck, ranks)
    return ranks, threads, f"{ranks} MPI ranks (--ranks), {threads} OpenMP thread{'s' * (threads > 1)} each"


def _run_on_ranks(args, scene, out: Path, ranks: int, threads: int, why: str) -> int:
    """This `run` on ``ranks`` MPI ranks (engine.parallel.run_on_ranks, under this process's
    lock on the run directory); the ranks print the report. Exit code from the run's summary:
    0 completed, 1 failed or interrupted; 2 stays bad input (a rank refused the directory)."""
    if not args.quiet:
        print(f"running on {why}", file=sys.stderr)
    with run_dir_lock(out):
        launched = run_on_ranks(scene, out, ranks, overwrite=args.overwrite, quiet=args.quiet, threads=threads)
    ignore_further()
    if launched.status is not None and launched.returncode != 2:
        return 0 if launched.status == "completed" else 1
    code = launched.returncode
    return 1 if launched.forwarded and code != 2 else (code if code >= 0 else 1)


def cmd_run(args) -> int:
    # Signals are stop requests from here on: one that arrives before the run starts stops it
    # at its first sample, one after its last sample changes nothing (the run is complete).
    with stop_requests() as stop:
        scene = load_scene_args(args)
        out = Path(args.output) if args.output else Path("runs") / scene.name
        check_input_outside(args.scene, out)
        quotable_path(out, "the run directory")  # before anything is written (also on several ranks)
        ranks, threads, why = _parallel_for(args, scene)
        if ranks > 1:
            return _run_on_ranks(args, scene, out, ranks, threads, why)
        result = run_scene(scene, out, progress=not args.quiet, plugin_path=False if args.no_plugin else True,
                           overwrite=args.overwrite, stop=stop, threads=threads)
        if stop.requested:
            ignore_further()
        if result.rank == 0:  # under mpirun every rank returns the same result
            print(report(result))
            if scene.stages and len(result.timeseries) > 1:
                print(f"wrote {_stages_figure(out)} (the stress by stage)")
        return 0 if result.ok else 1


def _stages_figure(run_dir: Path) -> Path:
    """A staged run's figure of stress against time by stage, in its run directory."""
    claim_files(run_dir, [STAGES_PLOT_FILE])
    return plot_stages(run_dir, run_dir / STAGES_PLOT_FILE)


def cmd_continue(args) -> int:
    """Extend a finished or interrupted run from its last checkpoint (mrlammps.resume)."""
    with stop_requests() as stop:
        run_dir = Path(args.run_dir)
        if not run_dir.is_dir():
            raise UsageError(f"{run_dir}: no such run directory")
        time_s = parse_time_s(args.time)
        average_from_s = parse_time_s(args.average_from) if args.average_from else None
        Checkpoint.load(run_dir)  # no checkpoint: one line, before anything else
        scene = check_continuation(run_dir, time_s, average_from_s)  # any refusal before any other line
        if args.threads == "auto":  # as `run` chooses them for one rank
            deck = build_deck(scene, resolve_plugin()[0])
            threads, why = threads_that_pay(deck, available_cores())
            if not args.quiet:
                print(f"continuing on one rank, {why}", file=sys.stderr)
        else:
            threads = _whole(args.threads, "--threads", "OpenMP threads")
        result = continue_run(run_dir, time_s=time_s, average_from_s=average_from_s, progress=not args.quiet,
                              threads=threads, stop=stop)
        if stop.requested:
            ignore_further()
        print(report(result))
        return 0 if result.ok else 1


def add_scene_commands(sub) -> None:
    """Subcommands: run a scene or write its deck."""
    p = sub.add_parser("run", help="run a scene and print its steady-state shear stress",
                       epilog="example:\n  mrlammps run scene.toml -o runs/a --set friction.mu=2.5 --set field.H_kA_per_m=171")
    add_scene_arguments(p)
    p.add_argument("-o", "--output", help="run directory (default: runs/<scene name>)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run in the directory")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-plugin", action="store_true", help="plain LAMMPS only (no compiled plugin)")
    p.add_argument("--ranks", default="auto", metavar="N|auto",
                   help="MPI ranks for this simulation; auto (default): 2 or more when the scene is large "
                        "enough to gain (at least 1000 spheres per rank) and can run on several ranks, "
                        "relaunched under the bundled mpirun; 1: this process only; N is refused above the "
                        "cores or where a rank's part of the box is shorter than the interaction range")
    p.add_argument("--force-ranks", action="store_true",
                   help="run on --ranks N even above the cores or with a rank's part of the box shorter than "
                        "the interaction range (for testing; slow)")
    p.add_argument("--threads", default="auto", metavar="N|auto",
                   help="OpenMP threads per MPI rank (the plugin's styles and LAMMPS's neighbour lists); auto "
                        "(default): OMP_NUM_THREADS if set, else the cores left to each rank (at least 250 "
                        "spheres per thread); results agree with one thread to round-off")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("continue", help="extend a finished or interrupted run from its last checkpoint",
                       epilog="example:\n  mrlammps continue runs/a --time 100ms\n(runs on to 100 ms of simulated time)")
    p.add_argument("run_dir", help="the run directory (holds checkpoint.json)")
    p.add_argument("--time", required=True, help="the new end, simulated time with a unit (e.g. 100ms)")
    p.add_argument("--average-from", help="start of the new averaging window (default: the scene's rule, "
                                          "half of the new time unless run.average_from_s is set)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--threads", default="auto", metavar="N|auto",
                   help="OpenMP threads; auto (default): as `run` chooses them for one rank (OMP_NUM_THREADS if "
                        "set, else the cores, at least 250 spheres each); the trajectory is that of one thread "
                        "to round-off")
    p.set_defaults(func=cmd_continue)

    p = sub.add_parser("render", help="write the LAMMPS deck and its files, runnable with plain lmp",
                       epilog="example:\n  mrlammps render scene.toml -o deck/ && cd deck && lmp -in in.lammps")
    add_scene_arguments(p)
    p.add_argument("-o", "--output", required=True, help="directory for the deck")
    p.add_argument("--overwrite", action="store_true", help="replace a run held in the directory")
    p.add_argument("--no-plugin", action="store_true", help="plain LAMMPS only (no compiled plugin)")
    p.set_defaults(func=cmd_render)
