"""Subcommands sweep, results, plot and compare."""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

from mrlammps.analyses.plots import (
    differing_fields,
    figure_format_problem,
    fixed_conditions,
    label_rows,
    plot_rdfs,
    plot_sweep,
    plot_timeseries,
    run_labels,
)
from mrlammps.cli.common import UsageError, failure_note, run_summary
from mrlammps.deck.cost import format_duration
from mrlammps.record.results import window_drifts
from mrlammps.studies.compare import (
    CompareError,
    compare_dumps,
    compare_means,
    compare_structure,
    readable_timeseries,
)
from mrlammps.studies.manifest import MANIFEST, RUNS, zipped_groups
from mrlammps.studies.sweep import run_sweep
from mrlammps.studies.table import collect


def cmd_sweep(args) -> int:
    table = run_sweep(args.matrix, args.output, jobs=args.jobs, ranks=args.ranks, threads=args.threads,
                      scheduler=args.scheduler,
                      retry_failed=args.retry_failed, dry_run=args.dry_run, progress=not args.quiet,
                      merge=args.merge, force_ranks=args.force_ranks)
    if args.dry_run:

        estimated = " (estimated: the adaptive step's count is known only after a run)" \
            if table["steps_estimated"].any() else ""
        print(f"{len(table)} runs; decks under {Path(args.output) / 'runs'}/<key>/deck; "
              f"about {int(table['steps'].sum())} steps in all{estimated}, estimated wall time "
              f"~{format_duration(float(table['estimated_wall_s'].sum()))} on one core "
              f"({format_duration(float(table['estimated_wall_low_s'].sum()))}-"
              f"{format_duration(float(table['estimated_wall_high_s'].sum()))}, the range of the package's measured "
              "runs; a loaded machine is slower):")
    print(_results_text(table))
    failed = int((table["status"] == "failed").sum()) if "status" in table else 0
    if failed:
        print(f"{failed} run(s) failed; see the error column, fix, and rerun with --retry-failed")
    return 0 if not failed else 1


def _results_text(table) -> str:
    axes = [c for c in table.columns if "." in c]
    shown = axes + ["status"]
    for col in ("simulated_s", "tau_plate_total_Pa", "tau_plate_total_Pa_sem", "tau_plate_total_Pa_ci95_halfwidth",
                "tau_plate_total_Pa_n_eff", "tau_plate_total_Pa_stationary", "contact_number", "wall_s", "steps",
                "estimated_wall_s"):
        if col in table.columns:
            shown.append(col)
    with pd.option_context("display.width", 200, "display.max_rows", 500, "display.float_format", "{:.4g}".format):
        text = table[shown].to_string(index=False)
    return "\n".join([text, *_results_warnings(table)])


def _sweep_fields(table) -> list[str]:
    """The fields that vary over the whole sweep, pending runs included: while one run is done
    nothing varies between the done ones."""
    return differing_fields(table[[c for c in table.columns if "." in c]].to_dict("records"))


def _sweep_labels(table, keys: list[str]) -> list[str] | None:
    """Runs of a sweep named by the fields that vary over the whole sweep (one run alone has
    nothing that differs from the others drawn with it); None for a sweep of one condition."""
    fields = _sweep_fields(table)
    rows = table.set_index("key")
    if not fields or any(k not in rows.index for k in keys):  # a run the table does not list: run_labels
        return None
    labels = label_rows([rows.loc[k].to_dict() for k in keys], fields)
    return labels if len(set(labels)) == len(labels) else None  # the same conditions twice: run_labels tells them apart


def _results_warnings(table) -> list[str]:
    """Loud lines for runs whose headline window drifts or holds < 10 independent samples,
    each run named by its conditions (``_sweep_fields``), not its key."""
    lines = []
    done = table[table["status"] == "completed"] if "status" in table else table
    fields = _sweep_fields(table)

    def names(rows) -> str:
        return "; ".join(label_rows(rows.to_dict("records"), fields)) if fields else ", ".join(rows["key"])

    col = "tau_plate_total_Pa"
    if f"{col}_stationary" in done:
        drifting = done[window_drifts(done[f"{col}_stationary"])]
        if len(drifting):
            lines.append(f"WARNING: {len(drifting)} run(s) not stationary over the averaging window "
                         f"({col} drifts; the mean is not a steady-state value): {names(drifting)}")
    if f"{col}_n_eff" in done:
        few = done[done[f"{col}_n_eff"] < 10]
        if len(few):
            lines.append(f"WARNING: {len(few)} run(s) with fewer than 10 independent samples of {col} "
                         f"(error bars themselves uncertain): {names(few)}")
    return lines


def cmd_results(args) -> int:
    if not (Path(args.sweep_dir) / MANIFEST).is_file():
        raise UsageError(f"{args.sweep_dir} is not a sweep directory (no {MANIFEST}); give the -o of a sweep")
    table = collect(args.sweep_dir)
    print(_results_text(table))
    optima = Path(args.sweep_dir) / "optima.csv"
    if optima.exists() and optima.stat().st_size > 1:  # empty: fewer than two mu values done

        print("\noptimal friction coefficient per group (significance in `verdict`; 16-84 % bootstrap range):")
        print(pd.read_csv(optima).to_string(index=False))
    return 0


def cmd_plot(args) -> int:
    sweep_dir = Path(args.sweep_dir)
    if args.timeseries and (args.x or args.group or args.average):
        raise UsageError("--timeseries draws the runs' time series: --x, --group and --average are for the "
                         "sweep figure; give one or the other")
    if args.average and args.x in args.average:
        raise UsageError(f"--average {args.x} is the x axis: a field is either along x or averaged")
    if args.timeseries:
        out = Path(args.output or sweep_dir / "timeseries.png")
        keys = [Path(key).name for key in args.timeseries]  # 'KEY/' as a shell completes it
        dirs = [sweep_dir / RUNS / key for key in keys]
        missing = [k for k, d in zip(args.timeseries, dirs) if not d.is_dir() or not Path(k).name]
        if missing:
            raise UsageError(f"{sweep_dir}: no run {missing[0]!r} (the keys are in `mrlammps results {sweep_dir}`)")
        plot_timeseries(dirs, out, column=args.y, labels=_sweep_labels(collect(sweep_dir), keys))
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
                       average=args.average or ["system.seed"], zipped=zipped_groups(sweep_dir))
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    print(f"wrote {out}")
    return 0


def cmd_compare(args) -> int:
    try:
        return _compare(args)
    except CompareError as exc:  # a damaged time series or dump: one line, exit code 2
        raise UsageError(str(exc)) from None


def _compare(args) -> int:
    problem = figure_format_problem(args.output or "compare.png")
    if problem:
        raise UsageError(problem)
    runs = [Path(r) for r in args.runs]
    summaries = [run_summary(r) for r in runs]
    readable_timeseries(runs)
    names = run_labels(runs)  # by what differs between the runs, never run_0, run_1
    for k, (r, summary) in enumerate(zip(runs, summaries)):
        note = failure_note(summary, f"run_{k} ({names[k]}, {r})")
        if note:
            print(note + "; its steady-state values are missing (NaN) or come from a partial run")
    means = compare_means(runs)
    with pd.option_context("display.width", 220, "display.max_rows", 500, "display.float_format", "{:.4g}".format):
        print("steady-state means (run 0 is the reference; significant: |z| > 2 and the difference above "
              "round-off, 1e-9 of the mean, and above 1 % of the runs' own standard error):")
        for k, r in enumerate(runs):
            print(f"  run_{k}: {names[k]} ({r})")
        if means.empty:
            print("  no steady-state values in any run: none reached its averaging window")
        else:
            if not summaries[0].get("steady_state"):
                print(f"  run_0 ({names[0]}) has no steady-state values: no differences are computed; put a run "
                      "that reached its averaging window first")
            print(means.to_string(index=False))
        structure = compare_structure(runs)
        if structure is not None:
            print("\nstructure (steady state):")
            print(structure.set_axis(names, axis=1).to_string())
    out = Path(args.output or "compare.png")
    plot_timeseries(runs, out, labels=names)
    print(f"\nwrote {out}")
    if structure is not None:

        gr_png, left_out = plot_rdfs(runs, out.with_name(out.stem + "_gr.png"), labels=names)
        if gr_png is None:
            print("no g(r) figure: " + "; ".join(left_out))
        else:
            print(f"wrote {gr_png} (g(r) at the last analysed time)"
                  + "".join(f"\n  left out: {note}" for note in left_out))
    for k, r in enumerate(runs[1:], start=1):
        if (runs[0] / "dump.lammpstrj").exists() and (r / "dump.lammpstrj").exists():
            verdict = compare_dumps(runs[0], r, rtol=args.rtol, atol=args.atol)
            print(f"dumps run_0 ({names[0]}) vs run_{k} ({names[k]}): {verdict.pop('verdict')} {verdict}")
    return 0


def add_sweep_commands(sub) -> None:
    """Subcommands: condition matrices and their results."""
    p = sub.add_parser("sweep", help="run a condition matrix (parallel, resumable)",
                       epilog="example:\n  mrlammps sweep examples/paper/quick_large_friction.toml -o sweeps/q -j 2   (--dry-run first)")
    p.add_argument("matrix", help="matrix TOML file")
    p.add_argument("-o", "--output", required=True, help="sweep directory")
    p.add_argument("-j", "--jobs", type=int, help="simulations at a time (default: cores / (ranks x threads))")
    p.add_argument("--ranks", type=int, default=None,
                   help="MPI ranks per simulation (mpirun); default: 1 while there are at least as many runs "
                        "as cores, else the ranks (or threads) that pay on each run's share of the cores; K is "
                        "refused above the cores or where a rank's part of the box is shorter than the "
                        "interaction range")
    p.add_argument("--force-ranks", action="store_true",
                   help="run on --ranks K even above the cores or with a rank's part of the box shorter than the "
                        "interaction range (for testing; slow)")
    p.add_argument("--threads", type=int, default=None,
                   help="OpenMP threads per MPI rank; default: 1 (runs side by side, or the ranks that pay, use "
                        "the cores)")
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
