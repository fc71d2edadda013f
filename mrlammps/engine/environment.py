"""The versions and platform a run used (its summary's provenance): the package's source
(git commit of its checkout), the LAMMPS that ran (version and build), the machine."""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata as md
import json
import platform
import subprocess
from pathlib import Path
from typing import Any

from mrlammps import PHYSICS_VERSION
from mrlammps.deck import rendering

PACKAGE_DIR = Path(__file__).resolve().parents[1]  # mrlammps/
# Written into the package by setup.py's build_py when it is built from a git checkout
# (`pip install .` copies the package out of it): the commit it was built from.
SOURCE_RECORD = "_source.json"


def describe_environment() -> dict[str, Any]:
    def ver(pkg: str) -> str | None:
        try:
            return md.version(pkg)
        except md.PackageNotFoundError:
            return None

    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "lammps_wheel": ver("lammps"),
        "numpy": ver("numpy"),
        "mdanalysis": ver("MDAnalysis"),
    }


def git_state(root: Path) -> dict[str, Any] | None:
    """{"git_commit", "git_dirty"} of the git checkout ``root`` (dirty: a tracked file differs
    from the commit, as `git describe --dirty` says), or None if ``root`` is no checkout or
    git cannot tell."""
    if not (root / ".git").exists():  # a directory, or a file in a git worktree
        return None
    try:
        def git(*args: str) -> str:
            return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, check=True,
                                  timeout=30).stdout.strip()

        return {"git_commit": git("rev-parse", "HEAD"),
                "git_dirty": bool(git("status", "--porcelain", "--untracked-files=no"))}
    except (OSError, subprocess.SubprocessError):
        return None


def package_source(package_dir: Path = PACKAGE_DIR) -> dict[str, Any]:
    """Where the package that runs comes from: its source checkout (path, git commit, dirty),
    or an installed copy with the commit it was built from (``SOURCE_RECORD``), or an
    installed copy of unknown commit (git_commit None)."""
    package_dir = Path(package_dir)
    state = git_state(package_dir.parent)
    if state is not None:
        return {"installed": "run from its git checkout", "path": str(package_dir.parent), **state}
    try:
        recorded = json.loads((package_dir / SOURCE_RECORD).read_text())
        return {"installed": "built from a git checkout", "path": str(package_dir),
                "git_commit": recorded.get("git_commit"), "git_dirty": recorded.get("git_dirty")}
    except (OSError, ValueError):
        return {"installed": "not from a git checkout (commit unknown)", "path": str(package_dir),
                "git_commit": None, "git_dirty": None}


def describe_lammps(lmp) -> dict[str, Any]:
    """The LAMMPS a live instance ``lmp`` is: version, wheel, packages, build settings."""
    try:
        wheel = md.version("lammps")
    except md.PackageNotFoundError:
        wheel = None
    return {
        "version": lmp.version(),
        "wheel": wheel,
        "installed_packages": list(lmp.installed_packages),
        "mpi_support": lmp.has_mpi_support,
        "exceptions": lmp.has_exceptions,
        "gzip_support": lmp.has_gzip_support,
        "png_support": lmp.has_png_support,
        "jpeg_support": lmp.has_jpeg_support,
        "ffmpeg_support": lmp.has_ffmpeg_support,
        "curl_support": getattr(lmp, "has_curl_support", None),
        "gpu_device": lmp.has_gpu_device,
        "accelerators": lmp.accelerator_config,
        "integer_sizes": {name: int(lmp.extract_setting(name)) for name in ("bigint", "tagint", "imageint")},
        "os_and_compiler": lmp.get_os_info(),
    }


# The engine's identity: what a sweep keys runs on and a checkpoint is continued under.
RESULT_LAYERS = ("scene", "model", "record", "deck", "engine")
RESULT_MODULES = ("__init__.py", "simulate.py")  # PHYSICS_VERSION; the run itself
ENGINE_SOURCES = {".py", ".j2", ".cpp", ".h", ".toml"}


def engine_files(package: Path | None = None) -> dict[str, Path]:
    """The files besides the scene that decide a run's result, by name: every module of the
    layers a run passes through (RESULT_LAYERS, RESULT_MODULES; their data files such as the
    default scene and the plugin's C++ sources included) and the deck templates. ``package``:
    the mrlammps folder to look at (default: this installation's)."""
    package = PACKAGE_DIR if package is None else Path(package)
    files = {name: package / name for name in RESULT_MODULES}
    for layer in RESULT_LAYERS:
        files.update({f.relative_to(package).as_posix(): f for f in sorted((package / layer).rglob("*"))
                      if f.is_file() and f.suffix in ENGINE_SOURCES and "__pycache__" not in f.parts})
    files.update({f"templates/{f.name}": f for f in sorted(rendering.template_dir(package).iterdir())
                  if f.suffix == ".j2"})
    return files


def engine_fingerprint(package: Path | None = None) -> str:
    """Hash of everything besides the scene that decides a run's result: the physics version,
    the LAMMPS version and the contents of ``engine_files`` (a run is never reused after any
    of them changed; the same files in another place give the same hash)."""
    h = hashlib.sha256(f"physics {PHYSICS_VERSION}".encode())
    try:
        h.update(md.version("lammps").encode())
    except md.PackageNotFoundError:
        pass
    for name, path in engine_files(package).items():
        h.update(name.encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def this_engine_fingerprint() -> str:
    """engine_fingerprint() of this installation, once per process (its files do not change
    under a running process)."""
    return engine_fingerprint()

