"""Pair virials per force contribution and the three shear-stress numbers of docs/model.md, "Stress".

W^c_ab = (1/V) sum_pairs r_a F^c_b with r = x_i - x_j and F^c the force on i from j
(LAMMPS's convention: its pressure tensor P is W). With non-central forces (friction;
dipoles held along z) W is not symmetric, so three shear numbers exist:

- tau_plate = -W_zx: x-force per area across planes normal to z (a rheometer plate). Headline.
- tau_xz    = -W_xz: what LAMMPS prints as -pxz.
- tau_paper : the paper's eq. 13 read literally: -W_xz for magnetic and vdW parts, the
              symmetrised -(W_xz + W_zx)/2 for the contact parts.

Everything here is numpy on reduced numbers; the engine converts to Pa.
"""

from __future__ import annotations

import numpy as np

CONTACT = {"normal", "tangential"}
STRESS_KINDS = ("plate", "xz", "paper")

# LAMMPS's 6-vector order of pressure components.
_VOIGT = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


def tensor_from_lammps6(p6) -> np.ndarray:
    """3x3 tensor from LAMMPS's (xx, yy, zz, xy, xz, yz), assuming a central force (symmetric)."""
    p6 = np.asarray(p6, dtype=float)
    w = np.zeros((3, 3))
    for k, (a, b) in enumerate(_VOIGT.values()):
        w[a, b] = w[b, a] = p6[k]
    return w


def pair_sum_tensor(dr: np.ndarray, force: np.ndarray, volume: float) -> np.ndarray:
    """(1/V) sum r_a F_b over pairs; dr = x_i - x_j, force = force on i (rows)."""
    if len(dr) == 0:
        return np.zeros((3, 3))
    return np.einsum("pa,pb->ab", np.asarray(dr, float), np.asarray(force, float)) / volume


def contact_split(contact6, dr_contacts, ft_contacts, volume: float) -> tuple[np.ndarray, np.ndarray]:
    """(W_normal, W_tangential) from the granular sub-style's LAMMPS virial 6-vector (whose
    off-diagonal entries are sum dx Fy, dx Fz, dy Fz of the total contact force) and the
    per-contact tangential forces on atom i. The normal force is central: its tensor is
    symmetric and equals the LAMMPS entries minus the tangential ones."""
    w_t = pair_sum_tensor(dr_contacts, ft_contacts, volume)
    c6 = np.asarray(contact6, dtype=float)
    upper = np.array([w_t[a, b] for a, b in _VOIGT.values()])
    w_n = tensor_from_lammps6(c6 - upper)
    return w_n, w_t


def shear_numbers(contribution: str, w: np.ndarray) -> dict[str, float]:
    """plate / xz / paper shear stress of one contribution's tensor (reduced units)."""
    plate = -w[2, 0]
    xz = -w[0, 2]
    paper = -(w[0, 2] + w[2, 0]) / 2 if contribution in CONTACT else xz
    return {"plate": plate, "xz": xz, "paper": paper}


def point_dipole_forces(dr: np.ndarray, mi: np.ndarray, mj: np.ndarray, cm: np.ndarray | None = None) -> np.ndarray:
    """Force on i from j (reduced units, qqrd2e = 1) for point dipoles; dr = x_i - x_j.
    docs/model.md, "Dipoles, with the multibody correction c_m", with n = -dr/|dr| from i to j."""
    r = np.linalg.norm(dr, axis=1)
    n = -dr / r[:, None]
    mi_n = np.einsum("pa,pa->p", mi, n)
    mj_n = np.einsum("pa,pa->p", mj, n)
    mi_mj = np.einsum("pa,pa->p", mi, mj)
    pref = 3.0 / r**4
    if cm is not None:
        pref = pref * cm
    return pref[:, None] * ((-mi_mj + 5 * mi_n * mj_n)[:, None] * n - mi_n[:, None] * mj - mj_n[:, None] * mi)


def point_dipole_energy(dr: np.ndarray, mi: np.ndarray, mj: np.ndarray) -> np.ndarray:
    r = np.linalg.norm(dr, axis=1)
    n = dr / r[:, None]
    return (np.einsum("pa,pa->p", mi, mj) - 3 * np.einsum("pa,pa->p", mi, n) * np.einsum("pa,pa->p", mj, n)) / r**3


def sf_dipole_forces(dr: np.ndarray, mi: np.ndarray, mj: np.ndarray, cutoff: float) -> np.ndarray:
    """Force on i from j of LAMMPS's lj/sf/dipole/sf (dipole-dipole part, epsilon 0), as in
    its source (pair_lj_sf_dipole_sf.cpp); dr = x_i - x_j."""
    rsq = np.einsum("pa,pa->p", dr, dr)
    r = np.sqrt(rsq)
    rc2inv = 1.0 / cutoff**2
    pdotp = np.einsum("pa,pa->p", mi, mj)
    pidotr = np.einsum("pa,pa->p", mi, dr)
    pjdotr = np.einsum("pa,pa->p", mj, dr)
    afac = 1.0 - rsq * rsq * rc2inv * rc2inv
    a = (afac * (pdotp - 3.0 * pidotr * pjdotr / rsq))[:, None] * dr
    bfac = 1.0 - 4.0 * rsq * np.sqrt(rsq * rc2inv) * rc2inv + 3.0 * rsq * rsq * rc2inv * rc2inv
    presf = 2.0 * pidotr * pjdotr / rsq
    b = bfac[:, None] * (pjdotr[:, None] * mi + pidotr[:, None] * mj - presf[:, None] * dr)
    return 3.0 / r[:, None] ** 5 * (a + b)


def box_dimensions(lx: float, ly: float, lz: float, xy: float, xz: float, yz: float) -> np.ndarray:
    """MDAnalysis box [a, b, c, alpha, beta, gamma] of a LAMMPS triclinic box."""
    from MDAnalysis.lib.mdamath import triclinic_box  # noqa: PLC0415

    return triclinic_box(np.array([lx, 0, 0]), np.array([xy, ly, 0]), np.array([xz, yz, lz]))


def pairs_within(positions: np.ndarray, dims: np.ndarray, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """(index pairs i<j, dr = x_i - x_j minimum-imaged) for all pairs closer than cutoff."""
    from MDAnalysis.lib.distances import minimize_vectors, self_capped_distance  # noqa: PLC0415

    pos = np.ascontiguousarray(positions, dtype=np.float64)
    pairs, _ = self_capped_distance(pos, cutoff, box=dims)
    if len(pairs) == 0:
        return pairs.reshape(0, 2), np.zeros((0, 3))
    dr = minimize_vectors(pos[pairs[:, 0]] - pos[pairs[:, 1]], dims)
    return pairs, dr


def pairs_in_box(positions, box: tuple, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Like pairs_within, for a LAMMPS box (lx, ly, lz, xy, xz, yz) with positions relative
    to its lower corner, with exact float64 minimum-image vectors: MDAnalysis keeps boxes in
    float32, so its candidates (searched a little wider) get their vectors recomputed from
    the lattice shift it found."""
    pos = np.asarray(positions, dtype=np.float64)
    lx, ly, lz, xy, xz, yz = (float(v) for v in box)
    pairs, dr_found = pairs_within(pos, box_dimensions(lx, ly, lz, xy, xz, yz), cutoff * (1 + 1e-5))
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    h = np.array([[lx, 0.0, 0.0], [xy, ly, 0.0], [xz, yz, lz]])
    raw = pos[pairs[:, 0]] - pos[pairs[:, 1]]
    shift = np.rint((np.asarray(dr_found, dtype=float) - raw) @ np.linalg.inv(h))
    dr = raw + shift @ h
    keep = np.einsum("pa,pa->p", dr, dr) < cutoff**2
    return pairs[keep], dr[keep]


def native_dipole_tensor(style: str, positions, moments, box: tuple, cutoff: float, volume: float) -> np.ndarray:
    """Full magnetic pair virial for LAMMPS's native dipole styles, which only report its
    upper triangle (sum dx Fz, not sum dz Fx). ``box``: (lx, ly, lz, xy, xz, yz)."""
    pairs, dr = pairs_in_box(positions, box, cutoff)
    mi, mj = moments[pairs[:, 0]], moments[pairs[:, 1]]
    force = point_dipole_forces(dr, mi, mj) if style == "cut" else sf_dipole_forces(dr, mi, mj, cutoff)
    return pair_sum_tensor(dr, force, volume)
