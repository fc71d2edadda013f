"""Mutual induction (docs/model.md, "Magnetization laws"; field.mutual_induction): each moment follows the
total local field, the external field plus the point-dipole fields of its neighbours,

    m_i = |m|(|H_i|) H_i / |H_i|,   H_i = H0 + sum_j (3 (m_j.n) n - m_j) / (4 pi r^3),

over the neighbours j within the dipole cut-off (minimum image in the triclinic box), with
|m|(H) the scene's magnetization law times V_p. Solved self-consistently by fixed-point
iteration (under-relaxed when the residual grows; for the linear law this is the Jacobi-type
iteration of (I - alpha T) m = alpha H0), warm-started from the previous solution.

During a run the plugin's fix mr/induction solves the same iteration in the run itself, on
every MPI rank (law_table gives it the law); without the plugin mrlammps.engine.induction
refreshes the moments with solve_moments between runs. Everything here is numpy; positions in
units of d.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from mrlammps.model import kernels
from mrlammps.model.constants import MU0
from mrlammps.model.magnetization import moment_of_field

DEFAULT_EVERY_STEPS = 10


def induction_every_steps(scene, dipole_every_steps: int) -> int:
    """Steps between two solutions of the moments: field.induction_every_steps, or by default
    DEFAULT_EVERY_STEPS."""
    return scene.field.induction_every_steps or DEFAULT_EVERY_STEPS


DEFAULT_TOLERANCE = 1e-8


MAX_ITERATIONS = 2000


# A refresh that stalls (has not reached the tolerance in MAX_ITERATIONS iterations: the moments
# of deeply overlapping spheres under the cap can cycle between near-solutions) is taken when its
# last relative change is at most STALL_ACCEPT, or at most STALL_DRIFT_FRACTION of its own first
# change, and counted. The first change of a warm refresh is how far the moments had drifted
# since the last refresh (about 4e-3, relative, the largest, 10 steps apart: docs/model.md,
# "Magnetization laws"): the steps since then ran with moments that far off. A refresh taken at
# a change c leaves the moments about c from their solution, so any fraction below 1 leaves them
# nearer their solution than not refreshing would; half keeps a factor of 2 from that bound (the
# cycle's amplitude is a measure of its distance from the solution only to within a factor of
# order 1). An error of c in the moments is at most about 2c in the dipole forces, for the 10
# steps until the next refresh: below the error the schedule itself accepts between refreshes.
# Larger stalls stop the run.
STALL_ACCEPT = 1e-3
STALL_DRIFT_FRACTION = 0.5


class InductionNotConverged(RuntimeError):
    """The fixed-point iteration did not reach the tolerance."""

@dataclass
class InducedMoments:
    moments: np.ndarray  # (N, 3) A m^2
    fields: np.ndarray  # (N, 3) local field H_i, A/m (from the returned moments)
    iterations: int
    change: float  # last relative change max |m_new - m| / m_scale


@dataclass
class DipoleGeometry:
    """Neighbour pairs and their dipole-field tensors T_p = (3 n n - I) / (4 pi r^3) (1/m^3)."""

    n: int
    pairs: np.ndarray  # (P, 2)
    tensors: np.ndarray  # (P, 3, 3)

    @classmethod
    def build(cls, positions_d: np.ndarray, box_d: tuple | None, d: float, cutoff_d: float) -> "DipoleGeometry":
        """``box_d``: the LAMMPS box (lx, ly, lz, xy, xz, yz) in units of d, positions relative
        to its lower corner; or None for no periodicity (all pairs closer than the cut-off)."""
        pos = np.asarray(positions_d, dtype=float)
        if box_d is None:
            i, j = np.triu_indices(len(pos), k=1)
            pairs, dr = np.stack([i, j], axis=1), pos[i] - pos[j]
        else:
            pairs, dr = kernels.pairs_in_box(pos, box_d, cutoff_d)
        keep = np.einsum("pa,pa->p", dr, dr) < cutoff_d**2
        pairs, dr = pairs[keep], dr[keep]
        r = np.linalg.norm(dr, axis=1)
        nvec = dr / r[:, None]
        t = 3 * nvec[:, :, None] * nvec[:, None, :] - np.eye(3)[None]
        t /= (4 * math.pi * (r * d) ** 3)[:, None, None]
        return cls(n=len(pos), pairs=np.asarray(pairs, dtype=np.int64).reshape(-1, 2), tensors=t)

    def field_of(self, moments: np.ndarray) -> np.ndarray:
        """sum_j T_ij m_j for every i (A/m for moments in A m^2)."""
        h = np.zeros((self.n, 3))
        if len(self.pairs) == 0:
            return h
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        hi = np.einsum("pab,pb->pa", self.tensors, moments[j])
        hj = np.einsum("pab,pb->pa", self.tensors, moments[i])
        for a in range(3):
            h[:, a] = np.bincount(i, hi[:, a], self.n) + np.bincount(j, hj[:, a], self.n)
        return h

    def matrix(self) -> np.ndarray:
        """Dense (3N, 3N) T of m -> sum_j T_ij m_j (tests, small N)."""
        big = np.zeros((3 * self.n, 3 * self.n))
        for (i, j), t in zip(self.pairs, self.tensors):
            big[3 * i:3 * i + 3, 3 * j:3 * j + 3] += t
            big[3 * j:3 * j + 3, 3 * i:3 * i + 3] += t
        return big


def solve_moments(
    geometry: DipoleGeometry,
    H0: np.ndarray,
    law: Callable[[np.ndarray], np.ndarray],
    *,
    tol: float = DEFAULT_TOLERANCE,
    initial: np.ndarray | None = None,
    max_iter: int = MAX_ITERATIONS,
) -> InducedMoments:
    """Self-consistent moments (A m^2) for external field H0 (A/m, 3-vector) and the law
    |m| = law(|H|) (A m^2, vectorised). Stops when max_i |m_new - m_old| <= tol * m_scale,
    m_scale = law(|H0|) (the uniform moment). Raises InductionNotConverged."""
    H0 = np.asarray(H0, dtype=float)
    n = geometry.n
    scale = float(np.asarray(law(np.array([np.linalg.norm(H0)])))[0])
    if scale <= 0:
        return InducedMoments(np.zeros((n, 3)), np.tile(H0, (n, 1)), 0, 0.0)

    def update(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h = H0[None, :] + geometry.field_of(m)
        hmag = np.linalg.norm(h, axis=1)
        mag = np.asarray(law(hmag), dtype=float)
        safe = np.where(hmag > 0, hmag, 1.0)
        return (mag / safe)[:, None] * h, h

    m = np.tile(H0 / np.linalg.norm(H0) * scale, (n, 1)) if initial is None else np.array(initial, dtype=float)
    w, previous = 1.0, math.inf
    for it in range(1, max_iter + 1):
        target, h = update(m)
        step = target - m
        change = float(np.max(np.linalg.norm(step, axis=1))) / scale if n else 0.0
        if change <= tol:
            return InducedMoments(target, update(target)[1], it, change)
        if change > previous:  # growing residual: under-relax
            w = max(w * 0.5, 1e-3)
        previous = change
        m = m + w * step
    raise InductionNotConverged(
        f"mutual induction did not converge in {max_iter} iterations (relative change {change:.3g}, "
        f"tolerance {tol:g})"
    )


def scene_law(scene) -> Callable[[np.ndarray], np.ndarray]:
    """|m|(|H|) in A m^2 of the scene's magnetization law."""
    return lambda h: moment_of_field(scene, h)


# The law for the plugin's fix mr/induction, tabulated in the deck's reduced units: cubic
# Hermite between points (values and slopes), fine enough that the interpolant is within
# LAW_TABLE_TOLERANCE of the law, relative to the moment in the external field, for every
# field from LAW_TABLE_CHECK_FROM x H0 to the table's end (below, where no local field
# goes, the saturated law's jump at 0 cannot be followed by any interpolant).
LAW_TABLE_TOLERANCE = 1e-10
LAW_TABLE_CHECK_FROM = 0.05
# The table reaches LAW_TABLE_REACH x (H0 + M(H0)): a neighbour at contact adds at most
# M / 12 head to tail (2 m / (4 pi d^3)), so no local field comes near; beyond it the fix
# takes the last value and counts the fields it clamped (its vector, entry 5).
LAW_TABLE_REACH = 4.0


@dataclass(frozen=True)
class LawTable:
    text: str  # the table file's content
    h0: float  # the external field in the reduced field unit
    field_unit_A_per_m: float  # A/m per reduced field unit
    points: int
    max_relative_error: float


def hermite(p: np.ndarray, dp: np.ndarray, step: float, h: np.ndarray) -> np.ndarray:
    """The cubic Hermite interpolant of values p and slopes dp on the grid k * step (as the
    fix evaluates it); the last value beyond the grid."""
    x = np.clip(np.asarray(h, dtype=float) / step, 0, len(p) - 1)
    k = np.minimum(x.astype(int), len(p) - 2)
    t = x - k
    h00, h10, h01, h11 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2, t**3 - t**2
    return h00 * p[k] + h10 * step * dp[k] + h01 * p[k + 1] + h11 * step * dp[k + 1]


def law_table(scene, dv) -> LawTable:
    """|p|(|h|) of the scene's law in reduced units (p = m / s, h = H 4 pi d^3 / s with
    s = sqrt(4 pi F_u d^4 / mu0), so that the neighbours' field is sum (3 (p.n) n - p) / r^3
    in units of d): the grid doubled until the Hermite interpolant is within
    LAW_TABLE_TOLERANCE of the law (slopes by central differences of the law)."""
    s = math.sqrt(4 * math.pi * dv.force_unit * dv.d**4 / MU0)  # A m^2 per reduced moment
    unit = s / (4 * math.pi * dv.d**3)  # A/m per reduced field
    H0 = scene.field.H_kA_per_m * 1e3
    p0 = float(moment_of_field(scene, np.array([H0]))[0]) / s
    M0 = float(moment_of_field(scene, np.array([H0]))[0]) / dv.volume_particle
    h_max = LAW_TABLE_REACH * (H0 + M0) / unit

    def law(h):
        return np.asarray(moment_of_field(scene, np.asarray(h) * unit), dtype=float) / s

    n = 1025
    while True:
        h = np.linspace(0.0, h_max, n)
        step = h[1] - h[0]
        eps = 1e-4 * step
        p = law(h)
        dp = np.zeros_like(h)
        dp[1:] = (law(h[1:] + eps) - law(h[1:] - eps)) / (2 * eps)
        dp[0] = (p[1] - p[0]) / step  # the secant: no overshoot where the saturated law jumps at 0
        mids = (h[:-1] + h[1:]) / 2
        check = mids >= LAW_TABLE_CHECK_FROM * H0 / unit
        err = float(np.max(np.abs(hermite(p, dp, step, mids[check]) - law(mids[check])))) / p0
        if err <= LAW_TABLE_TOLERANCE or n > 2**18:
            break
        n = 2 * n - 1
    lines = [
        "# mrlammps: the magnetization law |p|(|h|) for fix mr/induction (reduced units: p = m / s,",
        f"# h = H 4 pi d^3 / s, s = {s:.10g} A m^2; field unit {unit:.10g} A/m), law {scene.field.magnetization!r};",
        f"# columns |p| and d|p|/dh at h = k HMAX / (N - 1); cubic Hermite within {err:.2g} of the law",
        f"# (relative to |p| at H0) from {LAW_TABLE_CHECK_FROM:g} H0 up.",
        f"N {n} HMAX {h_max!r}",
    ] + [f"{float(a)!r} {float(b)!r}" for a, b in zip(p, dp)]
    return LawTable(text="\n".join(lines) + "\n", h0=H0 / unit, field_unit_A_per_m=unit, points=n,
                    max_relative_error=err)
