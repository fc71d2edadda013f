"""Command line of mrlammps: magnetorheological-fluid simulations with LAMMPS (Pei et al. 2020).

Exit codes: 0 success, 1 the simulation failed or was interrupted, 2 bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import sys
import threading
from pathlib import Path

from mrlammps import __version__
from mrlammps.deck import DeckError, build_deck
from mrlammps.scene import SceneError, load_scene
from mrlammps.studies.sweep import MatrixError, SweepInterrupted


class UsageError(ValueError):
    """A wrong argument or path on the command line: one line, exit code 2."""


def _scene_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", nargs="?", help="scene TOML file (default: the bundled default scene)")
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
        help="override one field, e.g. --set friction.mu=2.5 (repeatable)",
    )


def _load(args):
    return load_scene(args.scene, args.overrides)


def cmd_validate(args) -> int:
    scene = _load(args)
    print(f"{args.scene or 'default scene'}: valid (scene hash {scene.content_hash()})")
    return 0


def _input_outside(scene_path: str | None, out: Path) -> None:
    """A run or render never writes over its input: the scene file must not lie in the output
    directory (which gets the resolved scene.toml, and which --overwrite empties)."""
    if not scene_path:
        return
    source, target = Path(scene_path).resolve(), out.resolve()
    if target == source.parent or target in source.parents:
        raise UsageError(f"the scene file {scene_path} is inside the output directory {out}, which the run "
                         "writes (its own scene.toml) and --overwrite empties; use another -o")


def cmd_render(args) -> int:
    from mrlammps.simulation import clear_run_dir, cost_line, prepare, resolve_plugin, run_dir_lock  # noqa: PLC0415

    scene = _load(args)
    out = Path(args.output)
    _input_outside(args.scene, out)
    plugin_path, note = resolve_plugin(allow_build=not args.no_plugin)
    try:
        with run_dir_lock(out):
            clear_run_dir(out, args.overwrite)
            deck = prepare(scene, out, plugin_path)
    except DeckError as exc:
        raise DeckError(f"{exc}. ({note})") from None
    print(f"wrote {out / 'in.lammps'} ({note})")
    print(cost_line(deck))
    print(f"run it with: cd {out} && lmp -in in.lammps")
    return 0


def _ranks_for(args, scene) -> tuple[int, str]:
    """The rank count of `run`: --ranks N, or with --ranks auto (default) what pays
    (engine.ranks_that_pay); 1 when already started by an MPI launcher."""
    from mrlammps.engine import ranks_that_pay, under_mpi_launcher  # noqa: PLC0415
    from mrlammps.simulation import resolve_plugin  # noqa: PLC0415

    if under_mpi_launcher() or args.ranks == "1" or args.no_plugin:
        return 1, "one rank"
    plugin_path, _ = resolve_plugin()
    deck = build_deck(scene, plugin_path)
    if args.ranks == "auto":
        return ranks_that_pay(deck)
    try:
        ranks = int(args.ranks)
    except ValueError:
        raise SceneError([f"--ranks: {args.ranks!r} is neither 'auto' nor a whole number of MPI ranks >= 1"], "--ranks") from None
    if ranks < 1:
        raise SceneError([f"--ranks: {ranks} is not a whole number of MPI ranks >= 1"], "--ranks")
    from mrlammps.engine import check_parallel  # noqa: PLC0415

    check_parallel(deck, ranks)
    return ranks, f"{ranks} MPI ranks (--ranks)"


def _relaunch_under_mpirun(args, ranks: int, why: str, scene_name: str) -> int:
    """Run this same `run` command on ``ranks`` ranks under the mpirun of the mpich wheel.
    Ctrl-C reaches every rank (same terminal process group); they agree to stop at one sample."""
    import signal  # noqa: PLC0415
    import subprocess  # noqa: PLC0415

    from mrlammps.studies.sweep import mpirun_path  # noqa: PLC0415

    cmd = [str(mpirun_path()), "-np", str(ranks), sys.executable, "-m", "mrlammps.cli", "run"]
    cmd += [args.scene] if args.scene else []
    for o in args.overrides:
        cmd += ["--set", o]
    cmd += ["-o", str(args.output)] if args.output else []
    cmd += ["--overwrite"] * bool(args.overwrite) + ["--quiet"] * bool(args.quiet) + ["--ranks", "1"]
    if not args.quiet:
        print(f"running on {why}", file=sys.stderr)
    # mpirun runs in a session of its own, so the terminal's Ctrl-C reaches only this process,
    # which passes the first one on to mpirun (which forwards it to every rank: they agree to
    # stop at one sample) and ignores the rest; Hydra receiving a burst of them itself races
    # with the ranks' exit and aborts.
    from mrlammps.studies.sweep import die_with_parent  # noqa: PLC0415

    proc = subprocess.Popen(cmd, start_new_session=True, preexec_fn=die_with_parent)
    forwarded = []

    def forward(signum, frame) -> None:  # noqa: ARG001
        if not forwarded:
            forwarded.append(signum)
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGINT)

    signal.signal(signal.SIGINT, forward)
    signal.signal(signal.SIGTERM, forward)
    while True:
        try:
            code = proc.wait()
            break
        except KeyboardInterrupt:  # not expected (the handler above); keep waiting
            continue
    _ignore_further_interrupts()
    # Hydra's mpiexec exits through the forwarded signal itself: the ranks' summary says how
    # the run ended (0 completed, 1 failed or interrupted; 2 stays bad input).
    out = Path(args.output) if args.output else Path("runs") / scene_name
    status = _summary_status(out)
    if status is not None and code != 2:
        return 0 if status == "completed" else 1
    return 1 if forwarded and code != 2 else (code if code >= 0 else 1)


def _summary_status(run_dir: Path) -> str | None:
    import json  # noqa: PLC0415

    try:
        return json.loads((run_dir / "summary.json").read_text()).get("status")
    except (OSError, ValueError, AttributeError):
        return None


def cmd_run(args) -> int:
    from mrlammps.simulation import report, run_scene  # noqa: PLC0415

    scene = _load(args)
    out = Path(args.output) if args.output else Path("runs") / scene.name
    _input_outside(args.scene, out)
    ranks, why = _ranks_for(args, scene)
    if ranks > 1:
        return _relaunch_under_mpirun(args, ranks, why, scene.name)
    result = run_scene(scene, out, progress=not args.quiet, plugin_path=False if args.no_plugin else True,
                       overwrite=args.overwrite)
    if result.status == "interrupted":
        _ignore_further_interrupts()
    if result.rank == 0:  # under mpirun every rank returns the same result
        print(report(result))
    return 0 if result.ok else 1


def _ignore_further_interrupts() -> None:
    """After Ctrl-C the command only reports and exits: more Ctrl-Cs of the same burst must not
    kill it half-way (Python's finalization would otherwise die of them silently)."""
    import signal  # noqa: PLC0415
    import threading  # noqa: PLC0415

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        # Blocked, not only ignored: Python's finalization restores the default disposition,
        # and a Ctrl-C arriving then would still kill the process (exit status -2).
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})


_TIME = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(s|ms|us)\s*$")


def _parse_time_s(text: str) -> float:
    """'50ms', '20us', '0.05s' -> seconds; anything else (no unit, a typo) is refused."""
    match = _TIME.match(text)
    if not match:
        raise UsageError(f"--time {text!r}: give a simulated time with a unit (s, ms or us), e.g. 50ms")
    return float(match.group(1)) * {"s": 1.0, "ms": 1e-3, "us": 1e-6}[match.group(2)]


def _run_summary(run_dir: Path) -> dict:
    from mrlammps.record import RunRecord, RunRecordError  # noqa: PLC0415

    try:
        return RunRecord.load(run_dir).summary
    except RunRecordError as exc:
        if exc.reason == "missing":
            raise UsageError(str(exc)) from None
        raise UsageError(f"{exc}; rerun into this directory with --overwrite") from None


def _failure_note(summary: dict, who: str) -> str | None:
    """One line saying that a run did not complete, or None if it did."""
    status = summary.get("status")
    if status == "completed":
        return None
    error = f": {summary['error']}" if summary.get("error") else ""
    return f"note: {who} {status}{error}"


def _structure_is_current(run_dir: Path) -> bool:
    """The run's structure was analysed from its present dump: structure_summary.json is no
    older than the dump and the summary holds it (StructureAnalysis.record)."""
    from mrlammps.record import STRUCTURE_SUMMARY_FILE, RunRecord  # noqa: PLC0415

    kept = run_dir / STRUCTURE_SUMMARY_FILE
    if not kept.exists() or kept.stat().st_mtime < (run_dir / "dump.lammpstrj").stat().st_mtime:
        return False
    return "structure" in RunRecord.load(run_dir).summary


def cmd_analyze(args) -> int:
    from mrlammps.analyses.structure import StructureAnalysis  # noqa: PLC0415
    from mrlammps.record import RunRecord  # noqa: PLC0415

    target = Path(args.run_dir)
    # MDAnalysis's progress bar over the frames, on a terminal only (a log file gets none)
    verbose = not args.quiet and sys.stderr.isatty()
    if (target / "sweep.json").exists():  # a sweep: every finished run with a dump, then the table
        from mrlammps.studies.sweep import RUNS, run_status, write_results  # noqa: PLC0415

        done = kept = 0
        for run_dir in sorted((target / RUNS).iterdir()):
            if run_status(run_dir) == "completed" and (run_dir / "dump.lammpstrj").exists():
                if not args.redo and _structure_is_current(run_dir):
                    kept += 1  # a sweep's analysis resumes like its runs: done once per dump
                    continue
                StructureAnalysis(run_dir).run(verbose=verbose).record()
                done += 1
        write_results(target)
        again = f" ({kept} already analysed kept; --redo analyses them again)" if kept else ""
        print(f"{target}: analysed {done} runs{again}; structure columns (structure_*) added to results.parquet/.csv")
        return 0
    if not RunRecord.exists(target):
        print(f"error: {target} is neither a run directory nor a sweep directory", file=sys.stderr)
        return 2
    summary = _run_summary(target)
    frame = StructureAnalysis(target).run(verbose=verbose).record()
    note = _failure_note(summary, f"the run {target}")
    if note:
        print(note)
        print(f"note: its dump ends at the failure: {len(frame)} frame(s) up to t = "
              f"{frame['time_s'].iloc[-1] * 1e3:.3g} ms, not a steady state")
    elif len(frame) < 2:
        print(f"note: only {len(frame)} dump frame: no steady state (raise run.dump_frames)")
    last = frame.iloc[-1]
    print(f"{target}: {len(frame)} frames analysed -> structure.parquet, structure_summary.json, structure.png "
          "(also added to summary.json under \"structure\")")
    print(
        f"last frame: contact number {last['contact_number']:.2f}, {int(last['n_clusters'])} clusters, "
        f"largest {int(last['largest_cluster'])}, mean dip angle {last['mean_dip_deg']:.1f} deg"
    )
    return 0


def cmd_oscillatory(args) -> int:
    """G', G'' and Lissajous figure of an oscillatory run; an amplitude sweep's table, figure
    and end of the linear range (mrlammps.analyses.oscillatory)."""
    from mrlammps.analyses.oscillatory import OscillatoryError, amplitude_sweep, analyze_oscillatory  # noqa: PLC0415
    from mrlammps.record import RunRecord  # noqa: PLC0415

    target = Path(args.run_dir)
    if args.discard_periods < 0:
        raise UsageError(f"--discard-periods {args.discard_periods}: allowed 0 or more")
    try:
        if (target / "sweep.json").exists():
            table, linear = amplitude_sweep(target, args.column, args.discard_periods)
            print(table[["strain_amplitude", "runs", "G1_Pa", "G1_sem_Pa", "G2_Pa", "G2_sem_Pa"]]
                  .to_string(index=False, float_format=lambda v: f"{v:.4g}"))
            end = linear["gamma_end"]
            print(f"G' plateau {linear['plateau_G1_Pa']:.4g} Pa (the {linear['plateau_points']} smallest amplitudes); "
                  + (f"linear range ends at gamma0 = {end:g} (G' below {linear['fraction']:.0%} of the plateau; "
                     f"crossing interpolated at {linear['gamma_crossing']:.3g})" if end is not None
                     else f"G' stays above {linear['fraction']:.0%} of the plateau at every amplitude"))
            print(f"{target}: amplitude_sweep.csv, amplitude_sweep.png (and oscillatory.csv, lissajous.png per run)")
            return 0
        if not RunRecord.exists(target):
            raise UsageError(f"{target} is neither a run directory nor a sweep directory")
        summary = _run_summary(target)
        r = analyze_oscillatory(target, args.column, args.discard_periods)
    except OscillatoryError as exc:
        raise UsageError(str(exc)) from None
    note = _failure_note(summary, f"the run {target}")
    if note:
        print(note)
    print(f"G' = {r['G1_Pa']:.4g} ± {r['G1_sem_Pa']:.2g} Pa, G'' = {r['G2_Pa']:.4g} ± {r['G2_sem_Pa']:.2g} Pa "
          f"(tan delta {r['tan_delta']:.3g}; {r['n_periods']} periods, {r['error_method']}; "
          f"the solvent adds {r['solvent_G2_Pa']:.3g} Pa to G'')")
    print(f"{target}: oscillatory.csv, lissajous.png")
    return 0


def _add_oscillatory_parser(sub) -> None:
    p = sub.add_parser("oscillatory", help="G', G'' and Lissajous plot of an oscillatory run, or an amplitude sweep",
                       epilog="example:\n  mrlammps oscillatory runs/osc          (or a sweep over shear.strain_amplitude)")
    p.add_argument("run_dir", help="an oscillatory run directory or a sweep directory")
    p.add_argument("--column", default="tau_plate_total_Pa", help="stress column (default tau_plate_total_Pa)")
    p.add_argument("--discard-periods", type=int, default=1, metavar="N",
                   help="periods discarded as start-up before the fit (default 1)")
    p.set_defaults(func=cmd_oscillatory)


MIN_SIZE = (400, 200)  # smaller, the matplotlib titles and legend leave no room for the views


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r}: give WIDTHxHEIGHT in pixels, e.g. 1600x800") from None
    if not (MIN_SIZE[0] <= w <= 8000 and MIN_SIZE[1] <= h <= 8000):
        raise argparse.ArgumentTypeError(f"size {text!r}: width {MIN_SIZE[0]}..8000 and height {MIN_SIZE[1]}..8000 pixels")
    return w, h


def _require_dump(run_dir: Path) -> None:
    """UsageError (one line, rc 2) unless ``run_dir`` holds a run's dump."""
    if not (run_dir / "dump.lammpstrj").exists():
        raise UsageError(f"{run_dir} has no dump.lammpstrj (not a run directory, or run.dump_frames = 0)")


def cmd_snapshot(args) -> int:
    from mrlammps.analyses.snapshots import SnapshotError, snapshot  # noqa: PLC0415

    run_dir = Path(args.run_dir)
    _require_dump(run_dir)
    time_s = _parse_time_s(args.time) if args.time is not None else None  # UsageError: rc 2
    try:
        path = snapshot(run_dir, frame=args.frame, out_png=args.output, time_s=time_s, renderer=args.renderer,
                        size=args.size)
    except SnapshotError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


def cmd_movie(args) -> int:
    from mrlammps.analyses.snapshots import SnapshotError, movie  # noqa: PLC0415

    run_dir = Path(args.run_dir)
    _require_dump(run_dir)
    if not 0.1 <= args.fps <= 60:
        print(f"error: --fps {args.fps}: must be 0.1..60 frames per second", file=sys.stderr)
        return 2
    try:
        path = movie(run_dir, args.output, renderer=args.renderer, fps=args.fps, size=args.size)
    except SnapshotError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


def cmd_sweep(args) -> int:
    from mrlammps.studies.sweep import run_sweep  # noqa: PLC0415

    table = run_sweep(args.matrix, args.output, jobs=args.jobs, ranks=args.ranks, scheduler=args.scheduler,
                      retry_failed=args.retry_failed, dry_run=args.dry_run, progress=not args.quiet,
                      merge=args.merge)
    if args.dry_run:
        from mrlammps.simulation import format_duration  # noqa: PLC0415

        print(f"{len(table)} runs; decks under {Path(args.output) / 'runs'}/<key>/deck; "
              f"{int(table['steps'].sum())} steps in all, estimated wall time "
              f"~{format_duration(float(table['estimated_wall_s'].sum()))} on one core:")
    print(_results_text(table))
    failed = int((table["status"] == "failed").sum()) if "status" in table else 0
    if failed:
        print(f"{failed} run(s) failed; see the error column, fix, and rerun with --retry-failed")
    return 0 if not failed else 1


def _results_text(table) -> str:
    import pandas as pd  # noqa: PLC0415

    axes = [c for c in table.columns if "." in c]
    shown = axes + ["status"]
    for col in ("tau_plate_total_Pa", "tau_plate_total_Pa_sem", "tau_plate_total_Pa_ci95_halfwidth",
                "tau_plate_total_Pa_n_eff", "tau_plate_total_Pa_stationary", "contact_number", "wall_s", "steps",
                "estimated_wall_s"):
        if col in table.columns:
            shown.append(col)
    with pd.option_context("display.width", 200, "display.max_rows", 500, "display.float_format", "{:.4g}".format):
        text = table[shown].to_string(index=False)
    return "\n".join([text, *_results_warnings(table)])


def _results_warnings(table) -> list[str]:
    """Loud lines for runs whose headline window drifts or holds < 10 independent samples."""
    lines = []
    done = table[table["status"] == "completed"] if "status" in table else table
    col = "tau_plate_total_Pa"
    if f"{col}_stationary" in done:
        drifting = done[done[f"{col}_stationary"] == False]  # noqa: E712  (NaN: not measured)
        if len(drifting):
            lines.append(f"WARNING: {len(drifting)} run(s) not stationary over the averaging window "
                         f"({col} drifts; the mean is not a steady-state value): {', '.join(drifting['key'])}")
    if f"{col}_n_eff" in done:
        few = done[done[f"{col}_n_eff"] < 10]
        if len(few):
            lines.append(f"WARNING: {len(few)} run(s) with fewer than 10 independent samples of {col} "
                         f"(error bars themselves uncertain): {', '.join(few['key'])}")
    return lines


def cmd_results(args) -> int:
    from mrlammps.studies.sweep import MANIFEST, collect  # noqa: PLC0415

    if not (Path(args.sweep_dir) / MANIFEST).is_file():
        raise UsageError(f"{args.sweep_dir} is not a sweep directory (no {MANIFEST}); give the -o of a sweep")
    table = collect(args.sweep_dir)
    print(_results_text(table))
    optima = Path(args.sweep_dir) / "optima.csv"
    if optima.exists() and optima.stat().st_size > 1:  # empty: fewer than two mu values done
        import pandas as pd  # noqa: PLC0415

        print("\noptimal friction coefficient per group (significance in `verdict`; 16-84 % bootstrap range):")
        print(pd.read_csv(optima).to_string(index=False))
    return 0


def cmd_plot(args) -> int:
    from mrlammps.analyses.plots import fixed_conditions, plot_sweep, plot_timeseries  # noqa: PLC0415
    from mrlammps.studies.sweep import RUNS, collect  # noqa: PLC0415

    sweep_dir = Path(args.sweep_dir)
    if args.timeseries:
        out = Path(args.output or sweep_dir / "timeseries.png")
        dirs = [sweep_dir / RUNS / key for key in args.timeseries]
        plot_timeseries(dirs, out, column=args.y, labels=args.timeseries)
    else:
        if not args.x:
            print("error: give --x FIELD (an axis of the sweep) or --timeseries KEY ...", file=sys.stderr)
            return 2
        out = Path(args.output or sweep_dir / f"{args.y}_vs_{args.x}.png")
        table = collect(sweep_dir)
        done = table[table["status"] == "completed"] if "status" in table else table
        fixed = fixed_conditions([sweep_dir / RUNS / key for key in done.get("key", [])])
        try:
            plot_sweep(table, args.x, out, group=args.group, y=args.y, fixed=fixed,
                       average=args.average or ["system.seed"])
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    print(f"wrote {out}")
    return 0


def cmd_compare(args) -> int:
    import pandas as pd  # noqa: PLC0415

    from mrlammps.studies.compare import compare_dumps, compare_means, compare_structure  # noqa: PLC0415
    from mrlammps.analyses.plots import plot_timeseries  # noqa: PLC0415

    runs = [Path(r) for r in args.runs]
    summaries = [_run_summary(r) for r in runs]
    for k, (r, summary) in enumerate(zip(runs, summaries)):
        note = _failure_note(summary, f"run_{k} ({r})")
        if note:
            print(note + "; its steady-state values are missing (NaN) or come from a partial run")
    means = compare_means(runs)
    with pd.option_context("display.width", 220, "display.max_rows", 500, "display.float_format", "{:.4g}".format):
        print("steady-state means (run 0 is the reference; significant: |z| > 2):")
        for k, r in enumerate(runs):
            print(f"  run_{k} = {r}")
        print(means.to_string(index=False))
        structure = compare_structure(runs)
        if structure is not None:
            print("\nstructure (steady state):")
            print(structure.to_string())
    out = Path(args.output or "compare.png")
    plot_timeseries(runs, out, labels=[f"run_{k}" for k in range(len(runs))])
    print(f"\nwrote {out}")
    if structure is not None:
        from mrlammps.analyses.plots import plot_rdfs  # noqa: PLC0415

        gr_png = out.with_name(out.stem + "_gr.png")
        plot_rdfs(runs, gr_png, labels=[f"run_{k}" for k in range(len(runs))])
        print(f"wrote {gr_png} (g(r) at the last analysed time)")
    for k, r in enumerate(runs[1:], start=1):
        if (runs[0] / "dump.lammpstrj").exists() and (r / "dump.lammpstrj").exists():
            verdict = compare_dumps(runs[0], r, rtol=args.rtol, atol=args.atol)
            print(f"dumps run_0 vs run_{k}: {verdict.pop('verdict')} {verdict}")
    return 0


def cmd_converge(args) -> int:
    import pandas as pd  # noqa: PLC0415

    from mrlammps.studies.converge import run_convergence  # noqa: PLC0415

    result = run_convergence(args.scene, args.vary, args.output, overrides=args.overrides, jobs=args.jobs,
                             progress=not args.quiet)
    view = result[result["observable"] == args.observable][
        ["axis", "setting", "is_reference", "status", "mean", "error", "noise", "relative_error", "wall_s", "steps_per_s"]
    ]
    with pd.option_context("display.width", 200, "display.float_format", "{:.4g}".format):
        print(f"{args.observable}: error against the most accurate setting of each axis (noise = combined sem)")
        print(view.to_string(index=False))
    out = Path(args.output)
    print(f"wrote {out / 'convergence.csv'}, {out / 'convergence.parquet'}, {out / 'convergence.png'}")
    return 0 if (result["status"] == "completed").all() else 1


def cmd_stability(args) -> int:
    import pandas as pd  # noqa: PLC0415

    from mrlammps.studies.stability import run_stability  # noqa: PLC0415

    table = run_stability(args.output, quick=args.quick, jobs=args.jobs, progress=not args.quiet)
    with pd.option_context("display.width", 250, "display.max_colwidth", 120, "display.float_format", "{:.4g}".format):
        print(table.to_string(index=False))
    print(f"wrote {Path(args.output) / 'stability.csv'}")
    silent_nan = table[(table["outcome"] == "completed") & ~table["all_samples_finite"]]
    return 1 if len(silent_nan) else 0


def cmd_study(args) -> int:
    from mrlammps.studies.report import is_matrix_file, run_study  # noqa: PLC0415

    target, out = Path(args.matrix), Path(args.output)
    if target.is_dir():
        matrices = sorted(p for p in target.glob("*.toml") if is_matrix_file(p))
        if not matrices:
            print(f"error: no matrix files in {target}", file=sys.stderr)
            return 2
        for path in matrices:
            report = run_study(path, out / path.stem, quick=args.quick, jobs=args.jobs, progress=not args.quiet)
            print(f"wrote {report}")
        return 0
    report = run_study(target, out, quick=args.quick, jobs=args.jobs, progress=not args.quiet)
    print(f"wrote {report}")
    return 0


def cmd_flowcurve(args) -> int:
    from mrlammps.studies.flowcurve import FlowCurveError, flow_curve_study  # noqa: PLC0415

    try:
        result = flow_curve_study(args.sweep_dir, args.output, y=args.y, model=args.model, data=args.data)
    except FlowCurveError as exc:
        raise UsageError(str(exc)) from None
    print(result.text())
    return 0


def _add_flowcurve_parser(sub) -> None:
    p = sub.add_parser("flowcurve", help="flow curves of a shear-rate sweep: Bingham/Casson/Herschel-Bulkley fits, "
                       "yield stress against H, viscosity against the Mason number",
                       epilog="example:\n  mrlammps flowcurve sweeps/fc --data rheometer.csv   (examples/flow_curve.toml)")
    p.add_argument("sweep_dir", help="a sweep directory whose matrix has a shear.rate_per_s axis")
    p.add_argument("--model", default="auto", choices=("auto", "bingham", "casson", "herschel-bulkley"),
                   help="model for the yield stress against H (default auto: lowest AIC summed over the curves)")
    p.add_argument("--data", help="rheometer CSV: shear_rate_1_per_s or H_kA_per_m, stress_Pa[, stress_err_Pa]")
    p.add_argument("--y", default="tau_plate_total_Pa", help="results column (default tau_plate_total_Pa)")
    p.add_argument("-o", "--output", help="output directory (default: the sweep directory)")
    p.set_defaults(func=cmd_flowcurve)


class _CommandParser(argparse.ArgumentParser):
    """A subcommand's parser: its epilog (the example) keeps its line breaks."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mrlammps", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Particle simulations of magnetorheological fluids with LAMMPS (the model of Pei et al. 2020):\n"
                    "a scene TOML -> a LAMMPS deck run in-process -> steady-state shear stress with its error,\n"
                    "split by force type, time series, per-atom dumps; sweeps, microstructure, figures.",
        epilog="a session:\n"
               "  mrlammps run -o runs/a                       the bundled default scene (about a minute)\n"
               "  mrlammps analyze runs/a                      clusters, contacts, g(r) from the dumps\n"
               "  mrlammps snapshot runs/a --time 20ms         a picture of the frame nearest 20 ms\n"
               "  mrlammps sweep matrix.toml -o sweeps/s -j 2  a condition matrix; then results, plot\n"
               "exit codes: 0 success, 1 a simulation failed or was interrupted, 2 bad input.\n"
               "`mrlammps COMMAND -h` shows each command's options and an example.")
    parser.add_argument("--version", action="version", version=f"mrlammps {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_CommandParser)

    _add_scene_commands(sub)
    _add_analysis_commands(sub)
    _add_sweep_commands(sub)
    _add_study_commands(sub)
    _add_oscillatory_parser(sub)
    _add_flowcurve_parser(sub)

    p = sub.add_parser("validate", help="check a scene file; list every problem",
                       epilog="example:\n  mrlammps validate scene.toml --set system.volume_fraction=0.2")
    _scene_args(p)
    p.set_defaults(func=cmd_validate)
    return parser


def _add_scene_commands(sub) -> None:
    """Subcommands: run a scene or write its deck."""
    p = sub.add_parser("run", help="run a scene and print its steady-state shear stress",
                       epilog="example:\n  mrlammps run scene.toml -o runs/a --set friction.mu=2.5 --set field.H_kA_per_m=171")
    _scene_args(p)
    p.add_argument("-o", "--output", help="run directory (default: runs/<scene name>)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run in the directory")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-plugin", action="store_true", help="plain LAMMPS only (no compiled plugin)")
    p.add_argument("--ranks", default="auto", metavar="N|auto",
                   help="MPI ranks for this simulation; auto (default): 2 or more when the scene is large "
                        "enough to gain (at least 1000 spheres per rank) and can run on several ranks, "
                        "relaunched under the bundled mpirun; 1: this process only")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("render", help="write the LAMMPS deck and its files, runnable with plain lmp",
                       epilog="example:\n  mrlammps render scene.toml -o deck/ && cd deck && lmp -in in.lammps")
    _scene_args(p)
    p.add_argument("-o", "--output", required=True, help="directory for the deck")
    p.add_argument("--overwrite", action="store_true", help="replace a run held in the directory")
    p.add_argument("--no-plugin", action="store_true", help="plain LAMMPS only (no compiled plugin)")
    p.set_defaults(func=cmd_render)


def _add_analysis_commands(sub) -> None:
    """Subcommands: a run's microstructure and pictures."""
    p = sub.add_parser("analyze", help="microstructure of a run's (or every sweep run's) dumps",
                       epilog="example:\n  mrlammps analyze runs/a          (or a sweep directory: every run, then the table)")
    p.add_argument("run_dir", help="a run directory or a sweep directory")
    p.add_argument("--quiet", action="store_true", help="no progress bar over the frames")
    p.add_argument("--redo", action="store_true",
                   help="a sweep: analyse every run again (default: only runs not analysed since their dump)")
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("snapshot", help="PNG of one dump frame: side and top views, spheres to scale, by cluster class",
                       epilog="example:\n  mrlammps snapshot runs/a --time 20ms --renderer ovito -o a_20ms.png")
    p.add_argument("run_dir")
    p.add_argument("--time", help="simulated time of the frame, e.g. 20ms, 150us, 0.02 (nearest frame)")
    p.add_argument("--frame", type=int, default=-1, help="frame index (default: -1, the last)")
    p.add_argument("--renderer", choices=("auto", "ovito", "matplotlib"), default="auto",
                   help="ovito: ray-traced (pip install \"mrlammps[ovito]\"); matplotlib: flat projections; "
                        "auto (default): ovito if installed")
    p.add_argument("--size", type=_size, default=(1600, 800), metavar="WxH", help="pixels (default 1600x800)")
    p.add_argument("-o", "--output", help="PNG path (default: RUN_DIR/snapshot_<step>.png)")
    p.set_defaults(func=cmd_snapshot)

    p = sub.add_parser("movie", help="MP4 or GIF of every dump frame of a run (same views as snapshot)",
                       epilog="example:\n  mrlammps movie runs/a -o a.mp4 --fps 6")
    p.add_argument("run_dir")
    p.add_argument("-o", "--output", required=True, help="movie file: .mp4 (H.264, imageio-ffmpeg) or .gif")
    p.add_argument("--renderer", choices=("auto", "ovito", "matplotlib"), default="matplotlib",
                   help="matplotlib (default, fast) or ovito (draft quality per frame); auto: ovito if installed")
    p.add_argument("--fps", type=float, default=4.0, help="frames per second (default 4)")
    p.add_argument("--size", type=_size, default=(1200, 600), metavar="WxH", help="pixels (default 1200x600)")
    p.set_defaults(func=cmd_movie)


def _add_sweep_commands(sub) -> None:
    """Subcommands: condition matrices and their results."""
    p = sub.add_parser("sweep", help="run a condition matrix (parallel, resumable)",
                       epilog="example:\n  mrlammps sweep examples/paper/quick_large_friction.toml -o sweeps/q -j 2   (--dry-run first)")
    p.add_argument("matrix", help="matrix TOML file")
    p.add_argument("-o", "--output", required=True, help="sweep directory")
    p.add_argument("-j", "--jobs", type=int, help="simulations at a time (default: cores / ranks)")
    p.add_argument("--ranks", type=int, default=None,
                   help="MPI ranks per simulation (mpirun); default: 1 while there are at least as many runs "
                        "as cores, else the ranks that pay on each run's share of the cores")
    p.add_argument("--scheduler", help="Dask scheduler address (tcp://host:8786) instead of local processes")
    p.add_argument("--dry-run", action="store_true", help="list the runs and render their decks, run nothing")
    p.add_argument("--retry-failed", action="store_true", help="rerun runs that failed before")
    p.add_argument("--merge", action="store_true",
                   help="add this matrix's runs to a sweep directory made by another matrix")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("results", help="a sweep's results table",
                       epilog="example:\n  mrlammps results sweeps/q")
    p.add_argument("sweep_dir")
    p.set_defaults(func=cmd_results)

    p = sub.add_parser("plot", help="PNG of a sweep: stress against an axis, or time series of runs",
                       epilog="example:\n  mrlammps plot sweeps/q --x friction.mu --group field.H_kA_per_m   (seeds averaged; caption lists the rest)\n  mrlammps plot sweeps/q --timeseries KEY1 KEY2 -o ts.png")
    p.add_argument("sweep_dir")
    p.add_argument("--x", help="axis on the horizontal, e.g. friction.mu")
    p.add_argument("--group", help="one curve per value of this axis (other varying axes: one panel each)")
    p.add_argument("--average", action="append", metavar="FIELD",
                   help="average runs over this axis (repeatable; default: system.seed only)")
    p.add_argument("--y", default="tau_plate_total_Pa", help="results column (default tau_plate_total_Pa)")
    p.add_argument("--timeseries", nargs="+", metavar="KEY", help="overlay the time series of these run keys")
    p.add_argument("-o", "--output", help="PNG path")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("compare", help="runs side by side: means, significance, time series, dumps",
                       epilog="example:\n  mrlammps compare runs/a runs/b -o a_vs_b.png")
    p.add_argument("runs", nargs="+")
    p.add_argument("-o", "--output", help="PNG of the overlaid time series (default compare.png)")
    p.add_argument("--rtol", type=float, default=1e-6, help="relative tolerance of the dump comparison")
    p.add_argument("--atol", type=float, default=1e-9, help="absolute tolerance (units of d / F_u)")
    p.set_defaults(func=cmd_compare)


def _add_study_commands(sub) -> None:
    """Subcommands: convergence, stability, studies."""
    p = sub.add_parser("converge", help="error against run time over numerical settings",
                       epilog="example:\n  mrlammps converge scene.toml --vary timestep=auto/4,auto,2*auto --vary dipole.cutoff_d=3,4,6 -o conv/")
    _scene_args(p)
    p.add_argument("--vary", action="append", required=True, metavar="FIELD=V1,V2,...",
                   help="one axis varied around the scene (repeatable); time steps as auto/4, auto, 2*auto")
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.add_argument("-j", "--jobs", type=int, help="simulations at a time (default: number of cores)")
    p.add_argument("--observable", default="tau_plate_total_Pa", help="observable printed (all are in the table)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_converge)

    p = sub.add_parser("stability", help="stiff and extreme cases under the automatic time step",
                       epilog="example:\n  mrlammps stability -o stab/ --quick")
    p.add_argument("-o", "--output", required=True, help="output directory")
    p.add_argument("--quick", action="store_true", help="three cases, 150 spheres, 2000 steps")
    p.add_argument("-j", "--jobs", type=int)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_stability)

    p = sub.add_parser("study", help="run, analyse and report a matrix (or every matrix in a folder)",
                       epilog="example:\n  mrlammps study examples/paper/model_choices.toml -o reports/mc --quick")
    p.add_argument("matrix", help="a matrix file, or a folder of them (e.g. examples/paper)")
    p.add_argument("-o", "--output", required=True, help="report directory")
    p.add_argument("--quick", action="store_true", help="small, short runs: the whole pipeline in minutes")
    p.add_argument("-j", "--jobs", type=int)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_study)


def _terminate_as_interrupt(signum, frame) -> None:
    """SIGTERM (a batch scheduler's time limit, `kill PID`) does what Ctrl-C does: whichever
    SIGINT handler is in force (a run's: stop after the current chunk and write the summary;
    a sweep's: pass it on to the runs in flight, mark them, write the table), else
    KeyboardInterrupt, even where SIGINT is ignored (a job started in the background)."""
    handler = signal.getsignal(signal.SIGINT)
    if callable(handler) and handler is not signal.default_int_handler:
        handler(signal.SIGINT, frame)
    else:
        raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    if threading.current_thread() is not threading.main_thread():  # signal handlers only there
        return _main(argv)
    previous = signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    try:
        return _main(argv)
    finally:
        signal.signal(signal.SIGTERM, previous)  # in-process callers (tests, notebooks) get theirs back


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        args = parser.parse_args(["run", *(argv or [])])
    from mrlammps.simulation import RunDirectoryError  # noqa: PLC0415

    try:
        code = args.func(args)
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return code
    except (SceneError, DeckError, MatrixError, RunDirectoryError, UsageError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if isinstance(exc, BrokenPipeError):  # `mrlammps results ... | head`: the reader has gone
            with contextlib.suppress(OSError, ValueError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 1
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except SweepInterrupted as exc:
        _ignore_further_interrupts()
        print(f"interrupted: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        _ignore_further_interrupts()
        print("interrupted (Ctrl-C)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
