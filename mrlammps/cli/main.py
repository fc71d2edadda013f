"""Command line of mrlammps: magnetorheological-fluid simulations with LAMMPS (Pei et al. 2020).

Exit codes: 0 success, 1 the simulation failed or was interrupted, 2 bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import sys

from mrlammps import __version__
from mrlammps.cli.analyze import add_analysis_commands, add_oscillatory_parser
from mrlammps.cli.common import (
    CommandParser,
    UsageError,
    add_scene_arguments,
)
from mrlammps.cli.run import add_scene_commands, cmd_validate
from mrlammps.cli.study import add_flowcurve_parser, add_study_commands
from mrlammps.cli.sweep import add_sweep_commands
from mrlammps.deck.errors import DeckError
from mrlammps.engine.interrupts import ignore_further, sigterm_as_ctrl_c
from mrlammps.record.checkpoint import CheckpointError
from mrlammps.record.rundir import RunDirectoryError
from mrlammps.scene.load import SceneError
from mrlammps.studies.matrix import MatrixError
from mrlammps.studies.sweep import SweepInterrupted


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
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=CommandParser)

    add_scene_commands(sub)
    add_analysis_commands(sub)
    add_sweep_commands(sub)
    add_study_commands(sub)
    add_oscillatory_parser(sub)
    add_flowcurve_parser(sub)

    p = sub.add_parser("validate", help="check a scene file (list every problem) or a matrix (every run)",
                       epilog="example:\n  mrlammps validate scene.toml --set system.volume_fraction=0.2")
    add_scene_arguments(p)
    p.set_defaults(func=cmd_validate)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        with sigterm_as_ctrl_c():  # a batch scheduler's time limit stops a command like Ctrl-C
            return _main(argv)
    except KeyboardInterrupt:  # before or after a command's own handling (parsing the arguments)
        ignore_further()
        print("interrupted (Ctrl-C)", file=sys.stderr)
        return 130


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        args = parser.parse_args(["run", *(argv or [])])

    try:
        code = args.func(args)
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return code
    except (SceneError, DeckError, MatrixError, RunDirectoryError, UsageError, CheckpointError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if isinstance(exc, BrokenPipeError):  # `mrlammps results ... | head`: the reader has gone
            with contextlib.suppress(OSError, ValueError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 1
        where = f"{exc.filename}: " if exc.filename else ""
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):  # not bad input: the disk is full
            print(f"error: {where}{exc.strerror or exc}; free space and run the command again", file=sys.stderr)
            return 1
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except SweepInterrupted as exc:
        ignore_further()
        print(f"interrupted: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        ignore_further()
        print("interrupted (Ctrl-C)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
