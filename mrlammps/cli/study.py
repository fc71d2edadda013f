"""Subcommands converge, stability, study and flowcurve."""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

from mrlammps.cli.common import UsageError, add_scene_arguments
from mrlammps.studies.converge import run_convergence
from mrlammps.studies.flowcurve import FlowCurveError, flow_curve_study
from mrlammps.studies.report import is_matrix_file, run_study
from mrlammps.studies.stability import run_stability


def cmd_converge(args) -> int:
    result = run_convergence(args.scene, args.vary, args.output, overrides=args.overrides, jobs=args.jobs,
                             progress=not args.quiet)
    view = result[result["observable"] == args.observable][
        ["axis", "setting", "is_reference", "status", "mean", "error", "noise", "noise_method", "relative_error", "wall_s",
         "steps_per_s"]
    ]
    with pd.option_context("display.width", 200, "display.float_format", "{:.4g}".format):
        print(f"{args.observable}: error against the most accurate setting of each axis (noise: the standard error "
              "of that difference, from the paired difference series where the runs pair, else the two combined; "
              "noise_method says which)")
        print(view.to_string(index=False))
    out = Path(args.output)
    print(f"wrote {out / 'convergence.csv'}, {out / 'convergence.parquet'}, {out / 'convergence.png'}")
    return 0 if (result["status"] == "completed").all() else 1


def cmd_stability(args) -> int:
    table = run_stability(args.output, quick=args.quick, jobs=args.jobs, progress=not args.quiet)
    with pd.option_context("display.width", 250, "display.max_colwidth", 120, "display.float_format", "{:.4g}".format):
        print(table.to_string(index=False))
    print(f"wrote {Path(args.output) / 'stability.csv'}")
    silent_nan = table[(table["outcome"] == "completed") & ~table["all_samples_finite"]]
    return 1 if len(silent_nan) else 0


def cmd_study(args) -> int:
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
    try:
        result = flow_curve_study(args.sweep_dir, args.output, y=args.y, model=args.model, data=args.data)
    except FlowCurveError as exc:
        raise UsageError(str(exc)) from None
    print(result.text())
    return 0


def add_flowcurve_parser(sub) -> None:
    p = sub.add_parser("flowcurve", help="flow curves of a shear-rate sweep: Bingham/Casson/Herschel-Bulkley fits, "
                       "yield stress against H, viscosity against the Mason number",
                       epilog="example:\n  mrlammps flowcurve sweeps/fc --data rheometer.csv   (examples/flow_curve.toml)")
    p.add_argument("sweep_dir", help="a sweep directory whose matrix has a shear.rate_per_s axis")
    p.add_argument("--model", default="auto", choices=("auto", "bingham", "casson", "herschel-bulkley"),
                   help="model for the yield stress against H (default auto: lowest AICc summed over the curves; among models within 2 of it, the fewest parameters, then Bingham, Casson, Herschel-Bulkley)")
    p.add_argument("--data", help="rheometer CSV: shear_rate_1_per_s or H_kA_per_m, stress_Pa[, stress_err_Pa]")
    p.add_argument("--y", default="tau_plate_total_Pa", help="results column (default tau_plate_total_Pa)")
    p.add_argument("-o", "--output", help="output directory (default: the sweep directory)")
    p.set_defaults(func=cmd_flowcurve)


def add_study_commands(sub) -> None:
    """Subcommands: convergence, stability, studies."""
    p = sub.add_parser("converge", help="error against run time over numerical settings",
                       epilog="example:\n  mrlammps converge scene.toml --vary timestep=auto/4,auto,2*auto --vary dipole.cutoff_d=3,4,6 -o conv/")
    add_scene_arguments(p)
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
