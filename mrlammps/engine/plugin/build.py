"""Build and cache the mrlammps LAMMPS plugin (``fix mr/overdamped``,
``pair_style mr/dipole``, ``compute mr/dipole/virial``).

The PyPI ``lammps`` wheel has no way to add styles except ``plugin load``, so the
C++ sources in :data:`SOURCES_DIR` are compiled once against the headers inside the
wheel and reused. The cache key covers the LAMMPS version and a hash of the sources
and compiler flags, so an upgraded wheel or an edited source never loads a stale,
ABI-incompatible ``.so``; the SHA-256 of the library as built is kept beside it and checked
before every use, so a damaged cache (a truncated file) is rebuilt, never loaded.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib.metadata
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from mrlammps.engine.lammps_loader import (
    lammps_include_dirs,
    lammps_module,
    lammps_openmp_runtime,
)

SOURCES_DIR = Path(__file__).resolve().parent  # the C++ sources beside this file
PLUGIN_NAME = "mrlammps_plugin.so"
BASE_FLAGS = ("-O2", "-fPIC", "-shared", "-std=c++17", "-DLAMMPS_SMALLBIG")
# OpenMP threads inside the plugin's styles (mr_threads.h); a build without it runs them on
# one thread (tried when the compiler refuses -fopenmp)
OPENMP_FLAGS = ("-fopenmp",)


class PluginUnavailable(RuntimeError):
    """The plugin cannot be built (no C++ compiler, or the compiler failed)."""

def _sources() -> list[Path]:
    return sorted(p for p in SOURCES_DIR.iterdir() if p.suffix in {".cpp", ".h"})


def _lammps_version() -> str:
    # The distribution version (e.g. 2025.7.22.4.0) also tells update releases apart.
    try:
        return importlib.metadata.version("lammps")
    except importlib.metadata.PackageNotFoundError:
        return str(getattr(lammps_module(), "__version__", "unknown"))


def _find_compiler() -> tuple[str | None, list[str]]:
    """First usable C++ compiler, and the names tried (for the error message)."""
    candidates = [os.environ["CXX"]] if os.environ.get("CXX") else []
    candidates += ["g++", "c++", "clang++"]
    for name in candidates:
        # $CXX may carry flags ("ccache g++"); only its first word must resolve.
        if shutil.which(name.split()[0]):
            return name, candidates
    return None, candidates


def _cache_root() -> Path:
    env = os.environ.get("MRLAMMPS_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "mrlammps"


def _openmp_link(scratch: Path) -> list[str]:
    """Linker arguments that make -fopenmp's ``-lgomp`` resolve to the OpenMP runtime the
    LAMMPS wheel links (one runtime, one thread pool in the process): a ``libgomp.so`` link to
    it in ``scratch`` first on the search path, and its folder as the run path. Empty when
    LAMMPS brings none of its own (the compiler's runtime is used)."""
    runtime = lammps_openmp_runtime()
    if runtime is None:
        return []
    link = scratch / "libgomp.so"
    link.symlink_to(runtime)
    return [f"-L{scratch}", f"-Wl,-rpath,{runtime.parent}"]


def _command(compiler: str, output: Path, scratch: Path | None = None) -> list[str]:
    """The compiler's command line; with ``scratch`` (a folder removed after the build) with
    OpenMP, else without."""
    includes = [f"-I{d}" for d in lammps_include_dirs()]
    omp = [*OPENMP_FLAGS, *_openmp_link(scratch)] if scratch is not None else []
    return [*compiler.split(), *BASE_FLAGS, *omp, *includes, *map(str, _sources()), "-o", str(output)]


def sources_sha256() -> str:
    """SHA-256 of the plugin's C++ sources: each file's name, NUL, content, NUL, in name order."""
    digest = hashlib.sha256()
    for src in _sources():
        digest.update(src.name.encode() + b"\0" + src.read_bytes() + b"\0")
    return digest.hexdigest()


def plugin_provenance(path: str | Path | None) -> dict[str, str | None]:
    """The plugin a run loaded, by content: SHA-256 of the library file (None on the plain
    route or if it is gone) and of the package's plugin sources."""
    try:
        library = hashlib.sha256(Path(path).read_bytes()).hexdigest() if path else None
    except OSError:
        library = None
    return {"plugin_sha256": library, "plugin_sources_sha256": sources_sha256()}


def _key(compiler: str) -> str:
    digest = hashlib.sha256()
    for src in _sources():
        digest.update(src.name.encode() + b"\0" + src.read_bytes() + b"\0")
    digest.update(" ".join([compiler, *BASE_FLAGS, *OPENMP_FLAGS]).encode())
    return digest.hexdigest()[:12]


def ensure_plugin() -> Path:
    """Path of the compiled plugin, building it on first use.

    The build goes to a temporary file in the target folder and is moved in place
    with ``os.replace`` under an ``fcntl`` lock, so parallel sweep workers neither
    compile twice nor ever load a half-written library.
    """
    compiler, tried = _find_compiler()
    if compiler is None:
        raise PluginUnavailable(
            "no C++ compiler found to build the mrlammps LAMMPS plugin "
            f"(tried: {', '.join(tried)}); install g++ or set $CXX"
        )
    folder = _cache_root() / "plugins" / f"lammps-{_lammps_version()}-{_key(compiler)}"
    target = folder / PLUGIN_NAME
    if intact(target):
        return target
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if intact(target):  # built by another process while we waited
            return target
        fd, tmp_name = tempfile.mkstemp(prefix=".build-", suffix=".so", dir=folder)
        os.close(fd)
        tmp = Path(tmp_name)
        try:
            try:
                with tempfile.TemporaryDirectory(prefix=".omp-", dir=folder) as scratch:
                    proc = subprocess.run(_command(compiler, tmp, Path(scratch)), capture_output=True, text=True,
                                          check=False)
                if proc.returncode != 0:  # no OpenMP in this compiler: the styles run on one thread
                    retry = subprocess.run(_command(compiler, tmp), capture_output=True, text=True, check=False)
                    proc = retry if retry.returncode == 0 else proc
            except OSError as exc:
                raise PluginUnavailable(f"cannot run C++ compiler {compiler!r}: {exc}") from exc
            if proc.returncode != 0:
                tail = "\n".join(proc.stderr.strip().splitlines()[-20:])
                raise PluginUnavailable(
                    f"building the mrlammps LAMMPS plugin failed ({compiler}, exit "
                    f"{proc.returncode}):\n{tail}"
                )
            digest = _sha256(tmp)
            os.replace(tmp, target)
            checksum_path(target).write_text(digest + "\n")  # the library as built (intact)
        finally:
            tmp.unlink(missing_ok=True)
    return target


def plugin_has_openmp(path: str | Path) -> bool:
    """Whether the plugin library at ``path`` was built with OpenMP (it calls libgomp's
    GOMP_parallel): its styles then run on LAMMPS's comm->nthreads threads."""
    try:
        return b"GOMP_parallel" in Path(path).read_bytes()
    except OSError:
        return False


def rebuild_hint() -> str:
    """How to build the plugin for another LAMMPS than this wheel's (a copy travels with a
    rendered deck, and loads only into the LAMMPS it was compiled against)."""
    sources = " ".join(p.name for p in _sources() if p.suffix == ".cpp")
    return (f"it is built for LAMMPS {_lammps_version()} (this environment's wheel); another LAMMPS needs its own "
            f"build: install mrlammps there (the plugin builds on first use), or in {SOURCES_DIR} run "
            f"g++ {' '.join(BASE_FLAGS + OPENMP_FLAGS)} -I<LAMMPS headers> -I<MPI headers> {sources} -o {PLUGIN_NAME}")


def checksum_path(library: Path) -> Path:
    """The SHA-256 of a built plugin, kept beside it."""
    return library.with_name(library.name + ".sha256")


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def intact(library: Path) -> bool:
    """The cached plugin is there and is the library that was built (its SHA-256 matches the
    one kept beside it): a truncated or damaged .so, which would kill the process loading it
    (SIGBUS), is rebuilt instead, as is one cached before the checksums."""
    try:
        return _sha256(library) == checksum_path(library).read_text().strip()
    except OSError:
        return False


def plugin_status() -> tuple[bool, str]:
    """(available, one-line note), never raising: for status displays and skips."""
    try:
        path = ensure_plugin()
    except Exception as exc:  # noqa: BLE001 - a status report must not raise
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        return False, f"mrlammps plugin unavailable: {first}"
    return True, f"mrlammps plugin: {path}"


def resolve_plugin(allow_build: bool = True) -> tuple[str | None, str]:
    """(path of the compiled plugin or None, a note saying which)."""
    if os.environ.get("MRLAMMPS_NO_PLUGIN") or not allow_build:
        return None, "plugin disabled (MRLAMMPS_NO_PLUGIN): plain LAMMPS route"

    try:
        return str(ensure_plugin()), "package plugin loaded"
    except PluginUnavailable as exc:
        return None, f"package plugin unavailable ({exc}); plain LAMMPS route"
