"""Magnetization laws M(H) of docs/model.md, "Magnetization laws" (SI units, vectorised over H).

Every law gives the magnitude of the magnetization M (A/m) of a sphere in a field of
magnitude H (A/m); the moment is m = M V_p along the (local) field. The laws and their
parameters (all in the scene's [field] table, see FieldSpec):

- ``saturated``:          M = Ms for H > 0.
- ``langevin``:           M = Ms L(xi), L(x) = coth x - 1/x, xi = mu0 Ms V_m H / (k_B T),
                          V_m = pi d_m^3 / 6 with d_m = field.magnetic_diameter_m (default: the
                          particle diameter), T = field.temperature_K (default 298 K).
- ``linear``:             m = 4 pi R^3 beta H, i.e. M = 3 beta H, beta = (mu_p - mu_f)/(mu_p + 2 mu_f)
                          (field.particle_permeability, field.fluid_permeability; relative).
- ``frohlich-kennelly``:  M = chi0 Ms H / (Ms + chi0 H) (field.initial_susceptibility).
- ``table``:              a measured curve (VSM data), field.magnetization_table: a CSV with the
                          columns H_A_per_m, M_A_per_m, interpolated monotonically (PCHIP, so the
                          interpolant never overshoots the data), M = M(H_max) above the last
                          row; (0, 0) is added when the table starts above H = 0.

M(0) = 0 for every law.
"""

from __future__ import annotations

import functools
import hashlib
import math
from pathlib import Path

import numpy as np

from mrlammps.constants import K_BOLTZMANN, MU0

DEFAULT_TEMPERATURE_K = 298.0


def langevin(x):
    """L(x) = coth x - 1/x, accurate near 0 (series) and for large x; works on arrays."""
    x = np.asarray(x, dtype=float)
    ax = np.abs(x)
    small = ax < 1e-3
    safe = np.where(small, 1.0, x)
    with np.errstate(over="ignore"):
        big = 1.0 / np.tanh(safe) - 1.0 / safe
    series = x / 3 - x**3 / 45 + 2 * x**5 / 945
    out = np.where(small, series, big)
    return out if out.ndim else float(out)


def beta_factor(mu_p: float, mu_f: float) -> float:
    """Clausius-Mossotti contrast factor (mu_p - mu_f) / (mu_p + 2 mu_f)."""
    return (mu_p - mu_f) / (mu_p + 2 * mu_f)


def magnetic_volume(scene) -> float:
    """V_m of the Langevin law, m^3 (default: the particle volume)."""
    dm = scene.field.magnetic_diameter_m
    dm = scene.material.diameter_m if dm is None else dm
    return math.pi * dm**3 / 6


def temperature(scene) -> float:
    t = scene.field.temperature_K
    return DEFAULT_TEMPERATURE_K if t is None else t


def magnetization(scene, H_A_per_m, magnetic_volume_m3: float | None = None):
    """|M| (A/m) of the scene's law at field magnitude H (A/m); scalar or array.
    ``magnetic_volume_m3``: V_m of the Langevin law instead of the scene's (a polydisperse
    sphere's own volume, docs/model.md, "Polydispersity"); the other laws do not use it."""
    H = np.asarray(H_A_per_m, dtype=float)
    f, ms = scene.field, scene.material.saturation_magnetization_A_per_m
    law = f.magnetization
    if law == "saturated":
        M = np.where(H > 0, ms, 0.0)
    elif law == "langevin":
        vm = magnetic_volume(scene) if magnetic_volume_m3 is None else magnetic_volume_m3
        xi = MU0 * ms * vm * H / (K_BOLTZMANN * temperature(scene))
        M = ms * langevin(xi)
    elif law == "linear":
        mu_f = 1.0 if f.fluid_permeability is None else f.fluid_permeability
        M = 3.0 * beta_factor(f.particle_permeability, mu_f) * H
    elif law == "frohlich-kennelly":
        chi0 = f.initial_susceptibility
        M = chi0 * ms * H / (ms + chi0 * H) if ms > 0 else np.zeros_like(H)
    elif law == "table":
        interp, h_max = table_interpolator(f.magnetization_table)
        M = interp(np.clip(H, 0.0, h_max))  # flat above the last measured field
    else:  # pragma: no cover - the scene schema allows only the laws above
        raise ValueError(f"unknown magnetization law {law!r}")
    M = np.where(H > 0, M, 0.0)
    return M if M.ndim else float(M)


def moment_of_field(scene, H_A_per_m):
    """|m| = |M| V_p (A m^2) at field magnitude H (A/m)."""
    vp = math.pi * scene.material.diameter_m**3 / 6
    return np.asarray(magnetization(scene, H_A_per_m)) * vp


# ----------------------------------------------------------------- measured M(H) tables
TABLE_COLUMNS = ("H_A_per_m", "M_A_per_m")


class MagnetizationTableError(ValueError):
    """A magnetization table that cannot be used; the message is one line naming the problem."""


def read_table(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(H, M) in A/m of a measured curve, sorted by H, with (0, 0) prepended when the table
    starts above H = 0. MagnetizationTableError (one line) for a missing or unreadable file,
    other columns than H_A_per_m, M_A_per_m, fewer than 2 rows, values that are not finite
    numbers, H < 0, a repeated H, M < 0, M(0) != 0 or M decreasing with H."""
    import pandas as pd  # noqa: PLC0415

    from mrlammps.fileio import read_user_csv  # noqa: PLC0415

    path = Path(path)
    where = f"field.magnetization_table = {str(path)!r}"
    frame = read_user_csv(path, where, MagnetizationTableError)
    columns = list(frame.columns)
    if sorted(columns) != sorted(TABLE_COLUMNS):
        raise MagnetizationTableError(
            f"{where}: columns {columns}; a magnetization table has exactly the columns "
            f"{', '.join(TABLE_COLUMNS)} (field and magnetization in A/m)")
    frame.columns = columns
    values = frame[list(TABLE_COLUMNS)].apply(pd.to_numeric, errors="coerce").to_numpy(dtype=float)
    if len(values) < 2:
        raise MagnetizationTableError(f"{where}: {len(values)} row(s); at least 2 (H, M) points are needed")
    if not np.isfinite(values).all():
        raise MagnetizationTableError(f"{where}: every H_A_per_m and M_A_per_m must be a finite number")
    values = values[np.argsort(values[:, 0], kind="stable")]
    H, M = values[:, 0], values[:, 1]
    if H[0] < 0:
        raise MagnetizationTableError(f"{where}: H_A_per_m = {H[0]:g} < 0; the table gives M against |H| >= 0")
    if np.any(np.diff(H) == 0):
        raise MagnetizationTableError(f"{where}: H_A_per_m = {H[1:][np.diff(H) == 0][0]:g} appears twice")
    if M.min() < 0:
        raise MagnetizationTableError(f"{where}: M_A_per_m = {M.min():g} < 0; allowed: M >= 0")
    if H[0] == 0 and M[0] != 0:
        raise MagnetizationTableError(
            f"{where}: M_A_per_m = {M[0]:g} at H = 0; every law has M(0) = 0 (no remanence)")
    drops = np.flatnonzero(np.diff(M) < 0)
    if len(drops):
        k = drops[0]
        raise MagnetizationTableError(
            f"{where}: M decreases from {M[k]:g} to {M[k + 1]:g} A/m between H = {H[k]:g} and {H[k + 1]:g} A/m; "
            "the curve must be monotone non-decreasing (one branch, e.g. the mean of the VSM loop)")
    if H[0] > 0:
        H, M = np.concatenate([[0.0], H]), np.concatenate([[0.0], M])
    return H, M


@functools.lru_cache(maxsize=32)
def _cached_interpolator(path: str, mtime_ns: int, size: int):  # noqa: ARG001  (cache keys)
    from scipy.interpolate import PchipInterpolator  # noqa: PLC0415

    H, M = read_table(path)
    return PchipInterpolator(H, M, extrapolate=False), float(H[-1])


def table_interpolator(path: str | Path):
    """(PCHIP interpolant of M(H), largest H of the table); cached per file version (its
    modification time and size), so mutual induction does not reread the file each refresh."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        raise MagnetizationTableError(f"field.magnetization_table = {str(p)!r}: no such file") from None
    return _cached_interpolator(str(p), st.st_mtime_ns, st.st_size)


def table_problems(path: str | Path, H_A_per_m: float) -> list[str]:
    """The problems of a table for a scene at field H (A/m): the table's own (read_table), or
    a table that ends below H (an extrapolated M would be a guess)."""
    try:
        H, _ = read_table(path)
    except MagnetizationTableError as exc:
        return [str(exc)]
    if H[-1] < H_A_per_m:
        return [f"field.magnetization_table = {str(path)!r} ends at H = {H[-1] / 1e3:g} kA/m, below the scene's "
                f"field.H_kA_per_m = {H_A_per_m / 1e3:g}: measure (or give) M up to at least that field"]
    return []


def table_digest(path: str | Path) -> str:
    """sha256 of the table file's bytes (a changed table is a changed scene)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
