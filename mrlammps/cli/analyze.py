"""Subcommands analyze, oscillatory, snapshot and movie: one run's (or every sweep run's)
microstructure, moduli and pictures."""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

from mrlammps.analyses.dumps import truncation_note
from mrlammps.analyses.oscillatory import OscillatoryError, analyze_oscillatory
from mrlammps.analyses.snapshots import (
    OVITO_INSTALL,
    SnapshotError,
    frame_index,
    frame_step_time,
    movie,
    snapshot,
)
from mrlammps.analyses.structure import StructureAnalysis
from mrlammps.cli.common import (
    UsageError,
    failure_note,
    parse_time_s,
    pixel_size,
    run_summary,
)
from mrlammps.record.run_record import RunRecord
from mrlammps.studies.amplitude import amplitude_sweep
from mrlammps.studies.analysis import analyze_sweep
from mrlammps.studies.manifest import MANIFEST


def cmd_analyze(args) -> int:
    target = Path(args.run_dir)
    # MDAnalysis's progress bar over the frames, on a terminal only (a log file gets none)
    verbose = not args.quiet and sys.stderr.isatty()
    if (target / MANIFEST).exists():  # a sweep: every finished run with a dump, then the table
        done = analyze_sweep(target, redo=args.redo, verbose=verbose)
        again = f" ({done.kept} already analysed kept; --redo analyses them again)" if done.kept else ""
        print(f"{target}: analysed {done.analysed} runs{again}; structure columns (structure_*) added to "
              "results.parquet/.csv")
        for note in done.notes:
            print(f"note: {note}")
        return 0
    if not RunRecord.exists(target):
        print(f"error: {target} is neither a run directory nor a sweep directory", file=sys.stderr)
        return 2
    summary = run_summary(target)
    analysis = StructureAnalysis(target)
    frame = analysis.run(verbose=verbose).record()
    if analysis.dump_note:
        print(f"note: {analysis.dump_note}")
    if analysis.g_r_note:
        print(f"note: {analysis.g_r_note}")
    note = failure_note(summary, f"the run {target}")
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

    target = Path(args.run_dir)
    if args.discard_periods < 0:
        raise UsageError(f"--discard-periods {args.discard_periods}: allowed 0 or more")
    try:
        if (target / MANIFEST).exists():
            table, linear = amplitude_sweep(target, args.column, args.discard_periods)
            groups = [c for c in linear.columns if "." in c]
            print(table[[*groups, "strain_amplitude", "runs", "G1_Pa", "G1_sem_Pa", "G2_Pa", "G2_sem_Pa"]]
                  .to_string(index=False, float_format=lambda v: f"{v:.4g}"))
            for _, lin in linear.iterrows():
                where = ", ".join(f"{g} = {lin[g]}" for g in groups)
                end = lin["gamma_end"]
                print((f"{where}: " if where else "")
                      + f"G' plateau {lin['plateau_G1_Pa']:.4g} Pa (the {lin['plateau_points']} smallest amplitudes); "
                      + (f"linear range ends at gamma0 = {end:g} (G' below {lin['fraction']:.0%} of the plateau; "
                         f"crossing interpolated at {lin['gamma_crossing']:.3g})" if end is not None and pd.notna(end)
                         else f"G' stays above {lin['fraction']:.0%} of the plateau at every amplitude"))
            print(f"{target}: amplitude_sweep.csv, amplitude_sweep.png (and oscillatory.csv, lissajous.png per run)")
            return 0
        if not RunRecord.exists(target):
            raise UsageError(f"{target} is neither a run directory nor a sweep directory")
        summary = run_summary(target)
        r = analyze_oscillatory(target, args.column, args.discard_periods)
    except OscillatoryError as exc:
        raise UsageError(str(exc)) from None
    note = failure_note(summary, f"the run {target}")
    if note:
        print(note)
    print(f"G' = {r['G1_Pa']:.4g} ± {r['G1_sem_Pa']:.2g} Pa, G'' = {r['G2_Pa']:.4g} ± {r['G2_sem_Pa']:.2g} Pa "
          f"(tan delta {r['tan_delta']:.3g}; {r['n_periods']} periods, {r['error_method']}; "
          f"the solvent adds {r['solvent_G2_Pa']:.3g} Pa to G'')")
    print(f"{target}: oscillatory.csv, lissajous.png")
    return 0


def add_oscillatory_parser(sub) -> None:
    p = sub.add_parser("oscillatory", help="G', G'' and Lissajous plot of an oscillatory run, or an amplitude sweep",
                       epilog="example:\n  mrlammps oscillatory runs/osc          (or a sweep over shear.strain_amplitude)")
    p.add_argument("run_dir", help="an oscillatory run directory or a sweep directory")
    p.add_argument("--column", default="tau_plate_total_Pa", help="stress column (default tau_plate_total_Pa)")
    p.add_argument("--discard-periods", type=int, default=1, metavar="N",
                   help="periods discarded as start-up before the fit (default 1)")
    p.set_defaults(func=cmd_oscillatory)


def _require_dump(run_dir: Path) -> None:
    """UsageError (one line, rc 2) unless ``run_dir`` holds a run's dump."""
    if not RunRecord(run_dir).has_dump:
        raise UsageError(f"{run_dir} has no dump.lammpstrj (not a run directory, or run.dump_frames = 0)")


def cmd_snapshot(args) -> int:
    run_dir = Path(args.run_dir)
    _require_dump(run_dir)
    time_s = parse_time_s(args.time) if args.time is not None else None  # UsageError: rc 2
    try:
        frame = frame_index(run_dir, args.frame, time_s)
        path = snapshot(run_dir, frame=frame, out_png=args.output, renderer=args.renderer, size=args.size)
    except SnapshotError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    note = truncation_note(run_dir)
    if note:
        print(f"note: {note}")
    step, t = frame_step_time(run_dir, frame)  # say which frame was taken (--time: the nearest)
    when = f"t = {t * 1e3:.4g} ms" if t == t else "time unknown"
    nearest = f", the nearest to {time_s * 1e3:.4g} ms" if time_s is not None else ""
    print(f"wrote {path}: frame {frame} (step {step}, {when}){nearest}")
    return 0


def cmd_movie(args) -> int:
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


def add_analysis_commands(sub) -> None:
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
    which = p.add_mutually_exclusive_group()  # one frame: by time or by index, never both
    which.add_argument("--time", help="simulated time of the frame with a unit, e.g. 20ms, 150us, 0.02s (nearest frame)")
    which.add_argument("--frame", type=int, default=-1, help="frame index (default: -1, the last)")
    p.add_argument("--renderer", choices=("auto", "ovito", "matplotlib"), default="auto",
                   help=f"ovito: ray-traced ({OVITO_INSTALL}); matplotlib: flat projections; "
                        "auto (default): ovito if installed")
    p.add_argument("--size", type=pixel_size, default=(1600, 800), metavar="WxH", help="pixels (default 1600x800)")
    p.add_argument("-o", "--output", help="PNG path (default: RUN_DIR/snapshot_<step>.png)")
    p.set_defaults(func=cmd_snapshot)

    p = sub.add_parser("movie", help="MP4 or GIF of every dump frame of a run (same views as snapshot)",
                       epilog="example:\n  mrlammps movie runs/a -o a.mp4 --fps 6")
    p.add_argument("run_dir")
    p.add_argument("-o", "--output", required=True, help="movie file: .mp4 (H.264, imageio-ffmpeg) or .gif")
    p.add_argument("--renderer", choices=("auto", "ovito", "matplotlib"), default="matplotlib",
                   help="matplotlib (default, fast) or ovito (draft quality per frame); auto: ovito if installed")
    p.add_argument("--fps", type=float, default=4.0, help="frames per second (default 4)")
    p.add_argument("--size", type=pixel_size, default=(1200, 600), metavar="WxH", help="pixels (default 1200x600)")
    p.set_defaults(func=cmd_movie)
