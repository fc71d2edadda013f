"""Import the PyPI ``lammps`` module with MPICH's ``libmpi.so.12`` preloaded.

The ``lammps`` wheel links against MPICH but does not put the library on the loader
path; ``lammps[mpi]`` installs it under the environment's ``lib/``. Loading it once,
globally, by absolute path makes ``lammps.lammps()`` work with no LD_LIBRARY_PATH.
"""

from __future__ import annotations

import ctypes
import functools
import importlib.metadata
import os
import sys
from pathlib import Path
from types import ModuleType


class LammpsUnavailable(RuntimeError):
    """The LAMMPS Python module or its MPI library cannot be loaded."""

def _mpich_library() -> Path | None:
    try:
        dist = importlib.metadata.distribution("mpich")
    except importlib.metadata.PackageNotFoundError:
        dist = None
    if dist is not None:
        for entry in dist.files or []:
            if entry.name == "libmpi.so.12":
                path = Path(dist.locate_file(entry)).resolve()
                if path.exists():
                    return path
    candidate = Path(sys.prefix) / "lib" / "libmpi.so.12"
    return candidate if candidate.exists() else None


@functools.cache
def load_mpi() -> Path | None:
    """Preload libmpi.so.12 (RTLD_GLOBAL); return its path, or None if not found."""
    path = _mpich_library()
    if path is not None:
        ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
    return path


@functools.cache
def lammps_module() -> ModuleType:
    """The ``lammps`` Python package, importable and able to create instances."""
    load_mpi()
    try:
        import lammps  # noqa: PLC0415  (import after libmpi is loaded)
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise LammpsUnavailable(
            f"cannot import the LAMMPS Python module ({exc}); "
            'install it with: pip install "lammps[mpi]"'
        ) from exc
    return lammps


def lammps_include_dirs() -> list[Path]:
    """Header folders for compiling plugins: LAMMPS's own and MPI's."""
    mod = lammps_module()
    base = Path(mod.__file__).resolve().parent
    dirs = [base / "include" / "lammps"]
    mpi_inc = Path(sys.prefix) / "include"
    if (mpi_inc / "mpi.h").exists():
        dirs.append(mpi_inc)
    return dirs


def omp_num_threads_env() -> int:
    """The thread count LAMMPS starts with: OMP_NUM_THREADS if it is a whole number >= 1,
    else 1 (LAMMPS's own default when it is unset)."""
    try:
        n = int(os.environ.get("OMP_NUM_THREADS", "").split(",")[0])
    except ValueError:
        return 1
    return max(n, 1)


def lammps_openmp_runtime() -> Path | None:
    """The OpenMP runtime the wheel's liblammps links (auditwheel's renamed libgomp in
    ``lammps.libs/``), or None (another build: the compiler's own runtime is then used). A
    plugin linked against this very file shares LAMMPS's thread pool instead of starting a
    second OpenMP runtime in the process."""
    base = Path(lammps_module().__file__).resolve().parent
    found = sorted((base.parent / f"{base.name}.libs").glob("libgomp*.so*"))
    return found[0] if found else None


def new_instance(*, log: str | Path | None = None, screen: bool = False, threads: int = 1):
    """A fresh in-process LAMMPS instance (never finalize MPI: more may follow). ``threads``:
    OpenMP threads per MPI rank. LAMMPS takes OMP_NUM_THREADS at start (1 when unset); any
    other count is set with ``-pk omp N`` (the OPENMP package's ``package omp N``: it sets
    ``comm->nthreads``, which the package plugin's styles use, and threads LAMMPS's neighbour
    list builds)."""
    mod = lammps_module()
    args = ["-nocite"]
    if not screen:
        args += ["-screen", "none"]
    args += ["-log", str(log) if log else "none"]
    if int(threads) != omp_num_threads_env():
        args += ["-pk", "omp", str(int(threads))]
    try:
        return mod.lammps(cmdargs=args)
    except OSError as exc:  # pragma: no cover
        raise LammpsUnavailable(f"cannot start LAMMPS: {exc}") from exc
