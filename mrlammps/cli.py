"""Command line: mrlammps run | render | validate.

Exit codes: 0 success, 1 the simulation failed or was interrupted, 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mrlammps import __version__
from mrlammps.deck import DeckError, build_deck
from mrlammps.scene import SceneError, load_scene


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


def cmd_render(args) -> int:
    from mrlammps.simulation import prepare, resolve_plugin  # noqa: PLC0415

    scene = _load(args)
    plugin_path, note = resolve_plugin(allow_build=not args.no_plugin)
    out = Path(args.output)
    try:
        deck = prepare(scene, out, plugin_path)
    except DeckError as exc:
        raise DeckError(f"{exc}. ({note})") from None
    print(f"wrote {out / 'in.lammps'} ({deck.total_steps} steps, dt = {deck.timestep.dt_s:.3g} s; {note})")
    print(f"run it with: cd {out} && lmp -in in.lammps")
    return 0


def cmd_run(args) -> int:
    from mrlammps.simulation import report, run_scene  # noqa: PLC0415

    scene = _load(args)
    out = Path(args.output) if args.output else Path("runs") / scene.name
    if (out / "summary.json").exists() and not args.overwrite:
        print(f"error: {out} already holds a run; use --overwrite or another -o", file=sys.stderr)
        return 2
    result = run_scene(scene, out, progress=not args.quiet, plugin_path=False if args.no_plugin else True)
    print(report(result))
    return 0 if result.ok else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mrlammps", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"mrlammps {__version__}")
    sub = parser.add_subparsers(dest="command")

    p = sub.add_parser("run", help="run a scene and print its steady-state shear stress")
    _scene_args(p)
    p.add_argument("-o", "--output", help="run directory (default: runs/<scene name>)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run in the directory")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-plugin", action="store_true", help="plain LAMMPS only (no compiled plugin)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("render", help="write the LAMMPS deck and its files, runnable with plain lmp")
    _scene_args(p)
    p.add_argument("-o", "--output", required=True, help="directory for the deck")
    p.add_argument("--no-plugin", action="store_true", help="plain LAMMPS only (no compiled plugin)")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("validate", help="check a scene file; list every problem")
    _scene_args(p)
    p.set_defaults(func=cmd_validate)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        args = parser.parse_args(["run", *(argv or [])])
    try:
        return args.func(args)
    except SceneError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except DeckError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
