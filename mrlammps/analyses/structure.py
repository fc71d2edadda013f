"""Microstructure of a run's dump: g(r), contact network, cluster shapes, dip angles and the
magnetic energy recomputed from a frame (docs/model.md, "Stress").

Everything works on an MDAnalysis Universe (``mrlammps.analyses.dumps.open_dump``) in reduced units
(length = particle diameter d = 1) in the triclinic LAMMPS box sheared in xz. Pair vectors
are minimum-imaged in that box, which is exactly the Lees-Edwards image convention (the
box vector c = (xz, yz, lz) carries the sliding offset), so a cluster that crosses the
periodic or the sliding boundary is one cluster.

Public API
----------
- ``RDF(atomgroup, r_max=4, nbins=160, cone_deg=30)``: g(r), g_parallel (pairs within
  cone_deg of the field axis z), g_perp (within cone_deg of the xy plane).
- ``ContactNetwork(atomgroup, tol=0.05)``: contacts r < 1 + tol, contact numbers,
  clusters, cluster shapes/classes, dip angles, thickness (per frame in ``results``).
- ``MagneticEnergy(atomgroup, cutoff=4, zeeman=0, moments=None)``: point-dipole energy per
  particle (reduced units) from mux muy muz.
- array functions: ``frame_clusters(positions, dims, tol)`` (all of the above for one frame),
  ``frame_summary``, ``cluster_table``, ``size_distribution``, ``rdf_counts``, ``rdf_norm``,
  ``cone_fractions``, ``contact_clusters``, ``unwrap_clusters``, ``cluster_shapes``,
  ``classify_shapes``, ``dip_angles``, ``dipole_energy_per_particle``.
Periodic clusters. Unwrapping a cluster along a breadth-first spanning tree of its
contact graph, every bond off the tree closes a cycle; its image shift n (integer units of
the box vectors a, b, c of the tilted box, so cycles through the sliding boundary count
right) is u_i - u_j - dr_ij = n @ (a, b, c). The rank of the lattice these shifts span is
the cluster's periodic dimensionality (``periodic_dim``; the rank-determination idea of
``ase.geometry.dimensionality``, checked against ASE's implementation in the tests):
0 finite, 1 a column spanning the box in one direction, 2 a sheet, 3 a network.
``percolating`` = periodic_dim > 0. Neighbour searches use one minimum image per pair, so
r_max and the energy cut-off must not exceed half the box's smallest perpendicular width
(``RDF`` raises; ``StructureAnalysis`` skips g(r) then).
- ``StructureAnalysis(run_dir, r_max=4, nbins=160, tol=0.05, energy_cutoff=the run's dipole cut-off)``: the whole
  per-frame table of a run (what ``mrlammps analyze`` and ``mrlammps study`` write);
  ``.run(...)``, then ``.save()`` (structure.parquet, structure_summary.json, structure.png)
  or ``.record()`` (also summary.json["structure"]). ``analyze_run(run_dir)`` = run + save.
- ``write_lammps_dump(path, frames)``: a minimal LAMMPS text dump (tests, benchmark).

Cluster classes. l1 >= l2 >= l3 are the eigenvalues of the gyration tensor (d^2, positions
unwrapped along the bond tree). The cross-section of a cluster has two variances c1 >= c2:
(l2, l3) for a finite cluster; for a column those of its positions projected on the plane
normal to its period. A variance c is a width w = sqrt(12 c + 1) in spheres (exactly n for
a row of n touching spheres; 3 hexagonally packed rows give 2.65).
- "single": one particle;
- "network": spans the box in three directions (periodic_dim 3);
- "plate": a sheet (periodic_dim 2), or a finite cluster or column whose cross-section is
  flat: w1 > PLATE_ASPECT * w2 (2) and w1 >= PLATE_MIN_WIDTH (2.5, i.e. at least 3 rows),
  however long it is (a 3 x 9 ribbon is a plate, a 2 x 9 one a thick chain);
- "chain" / "thick_chain": a column, or a finite elongated cluster (l1 > ELONGATED * l2,
  ELONGATED = 4, i.e. length/width > 2), that is not flat: "chain" if sqrt(c1) < THIN_D
  (0.35 d: one particle thick; a straight single file has c1 = 0, two chains side by side
  sqrt(c1) = 0.5), otherwise "thick_chain";
- "compact": everything else (a 3-particle triangle, a 2 x 2 square, a blob).
Thickness: chains and thick chains 1 + 2 sqrt(c1 + c2) (the envelope diameter; exact for
particles on a ring of radius a around the axis: 1 + 2a; a single file gives 1, a
7-particle hexagonal bundle 2.85 against its true envelope 3); plates across their plane,
1 + 2 sqrt(c2) (a sheet: along its normal; 1 for a monolayer, 2 for a square bilayer); others
1 + 2 sqrt(l2 + l3). Particles per cross-section n_cross = n / sqrt(12 l1 + 1) (exactly 1
for a straight chain of touching spheres, 7 for stacked 7-particle hexagons); for a column
n / |period|.
Dip angle: long axis e1 (the period of a column; the steepest in-plane direction of a sheet;
else the eigenvector of l1) oriented with e1_z >= 0, dip_deg =
atan2(e1_x, e1_z) in degrees (signed, projected on the xz plane; positive when the top of
the cluster leans toward +x, the flow direction); tilt_deg = arccos(e1_z) is the 3D angle.
"""

from __future__ import annotations

import math
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from MDAnalysis.analysis.base import AnalysisBase
from MDAnalysis.lib.mdamath import box_volume as _bv
from MDAnalysis.lib.mdamath import triclinic_vectors
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from mrlammps.analyses.dumps import (
    dump_frame_count,
    iter_frames,
    open_dump,
    step_dt_s,
    step_strain_increment,
    step_times_s,
    truncation_note,
)
from mrlammps.analyses.plots import subplots
from mrlammps.model.derived import in_field, moment_magnitude, multibody_correction, zeeman_energy_J
from mrlammps.model.kernels import (
    box_dimensions,
    min_image,
    pairs_in_box,
    pairs_within,
    point_dipole_energy,
    point_dipole_forces,
    sf_dipole_forces,
)
from mrlammps.record.files import DUMP_FILE, STRUCTURE_PLOT_FILE
from mrlammps.record.run_record import RunRecord, read_structure_summary
from mrlammps.scene.stages import Protocol

CLASSES = ("single", "chain", "thick_chain", "plate", "compact", "network")
ELONGATED = 4.0
THIN_D = 0.35
PLATE_ASPECT = 2.0  # the wider transverse extent exceeds the narrower one by more than this ...
PLATE_MIN_WIDTH = 2.5  # ... and is at least this many spheres (w = sqrt(12 l + 1): 3 rows -> 2.65..3)
CONTACT_TOL = 0.05
DIP_BINS = np.linspace(-90.0, 90.0, 37)
CLASS_COLORS = {"single": "0.7", "chain": "tab:blue", "thick_chain": "tab:red",
                "plate": "tab:green", "compact": "tab:orange", "network": "tab:purple"}


# ---------------------------------------------------------------------------- geometry
def box_volume(dims) -> float:
    return float(_bv(np.asarray(dims, dtype=np.float64)))


def max_rdf_range(dims) -> float:
    """Half the smallest perpendicular width of the (triclinic) box: beyond it one minimum
    image per pair no longer covers every neighbour."""

    a, b, c = triclinic_vectors(np.asarray(dims, dtype=np.float64))
    vol = abs(np.dot(a, np.cross(b, c)))
    widths = [vol / np.linalg.norm(np.cross(b, c)), vol / np.linalg.norm(np.cross(c, a)),
              vol / np.linalg.norm(np.cross(a, b))]
    return 0.5 * min(widths)


# ---------------------------------------------------------------------------- g(r)
def rdf_counts(dr: np.ndarray, edges: np.ndarray, cone_deg: float = 30.0):
    """Histograms of pair distances: all pairs, pairs within cone_deg of z, pairs within
    cone_deg of the xy plane."""
    r = np.linalg.norm(dr, axis=1)
    cos_z = np.abs(dr[:, 2]) / np.where(r > 0, r, 1.0)
    par = cos_z >= np.cos(np.radians(cone_deg))
    perp = cos_z <= np.sin(np.radians(cone_deg))
    return (np.histogram(r, edges)[0], np.histogram(r[par], edges)[0], np.histogram(r[perp], edges)[0])


def rdf_norm(n: int, volume: float, edges: np.ndarray) -> np.ndarray:
    """Ideal-gas pair count per shell: N(N-1)/2 / V * shell volume."""
    shell = 4.0 / 3.0 * np.pi * (edges[1:] ** 3 - edges[:-1] ** 3)
    return 0.5 * n * (n - 1) / volume * shell


def cone_fractions(cone_deg: float) -> tuple[float, float]:
    """Solid-angle fractions: both cones of half-angle cone_deg around +-z (1 - cos),
    and the band within cone_deg of the xy plane (sin)."""
    t = np.radians(cone_deg)
    return 1.0 - np.cos(t), np.sin(t)


class RDF(AnalysisBase):
    """Frame-averaged g(r) (r in d) and its anisotropic parts.

    results: bins (shell centres), edges, rdf, rdf_parallel, rdf_perp, count (all pairs per
    shell, summed over frames), per_frame (list of g(r) per frame if keep_frames)."""

    def __init__(self, atomgroup, r_max: float = 4.0, nbins: int = 160, cone_deg: float = 30.0,
                 keep_frames: bool = False, **kwargs):
        super().__init__(atomgroup.universe.trajectory, **kwargs)
        self._ag = atomgroup
        self.r_max, self.nbins, self.cone_deg, self.keep_frames = r_max, nbins, cone_deg, keep_frames

    def _prepare(self):
        self.edges = np.linspace(0.0, self.r_max, self.nbins + 1)
        self._counts = np.zeros((3, self.nbins))
        self._norm = np.zeros(self.nbins)
        self._frames = []

    def _single_frame(self):
        dims = self._ts.dimensions
        if self.r_max > max_rdf_range(dims) + 1e-9:
            raise ValueError(f"r_max {self.r_max} exceeds half the box width {max_rdf_range(dims):.3g}")
        _, dr = pairs_within(self._ag.positions, dims, self.r_max)
        counts = np.array(rdf_counts(dr, self.edges, self.cone_deg), dtype=float)
        norm = rdf_norm(len(self._ag), box_volume(dims), self.edges)
        self._counts += counts
        self._norm += norm
        if self.keep_frames:
            self._frames.append(counts[0] / norm)

    def _conclude(self):
        f_par, f_perp = cone_fractions(self.cone_deg)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.results.rdf = self._counts[0] / self._norm
            self.results.rdf_parallel = self._counts[1] / (self._norm * f_par)
            self.results.rdf_perp = self._counts[2] / (self._norm * f_perp)
        self.results.edges = self.edges
        self.results.bins = 0.5 * (self.edges[1:] + self.edges[:-1])
        self.results.count = self._counts[0]
        self.results.per_frame = self._frames


# ---------------------------------------------------------------------------- clusters
def contact_clusters(n: int, pairs: np.ndarray):
    """(contact number per particle, cluster label per particle, cluster sizes) of the
    graph whose edges are ``pairs``."""

    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    degree = np.bincount(pairs.ravel(), minlength=n)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
    _, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels)
    return degree, labels, sizes


def unwrap_clusters(positions: np.ndarray, dims, pairs: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Positions made contiguous per cluster: walk a spanning tree of each cluster (breadth
    first from its lowest-index particle) adding minimum-image bond vectors."""

    pos = np.asarray(positions, dtype=np.float64)
    n = len(pos)
    if len(pairs) == 0:
        return pos.copy()
    # a virtual node n joined to one root per cluster makes the forest a single tree
    _, roots = np.unique(labels, return_index=True)
    rows = np.concatenate([pairs[:, 0], np.full(len(roots), n)])
    cols = np.concatenate([pairs[:, 1], roots])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n + 1, n + 1)).tocsr()
    _, pred = breadth_first_order(graph, n, directed=False, return_predecessors=True)
    parent = pred[:n].copy()
    is_root = parent == n
    parent[is_root] = np.flatnonzero(is_root)
    offset = min_image(pos - pos[parent], dims)
    offset[is_root] = 0.0
    # pointer jumping: offset becomes the vector from the root to each particle
    while True:
        grand = parent[parent]
        if np.array_equal(grand, parent):
            break
        offset = offset + offset[parent]
        parent = grand
    return pos[parent] + offset


def cluster_shapes(unwrapped: np.ndarray, labels: np.ndarray, sizes: np.ndarray) -> dict:
    """Per cluster: size, centre, sorted eigenvalues l1 >= l2 >= l3 (d^2), principal axis."""
    k = len(sizes)
    w = sizes.astype(float)
    centre = np.stack([np.bincount(labels, unwrapped[:, a], minlength=k) for a in range(3)], 1) / w[:, None]
    d = unwrapped - centre[labels]
    gyr = np.empty((k, 3, 3))
    for a in range(3):
        for b in range(a, 3):
            s = np.bincount(labels, d[:, a] * d[:, b], minlength=k) / w
            gyr[:, a, b] = gyr[:, b, a] = s
    evals, evecs = np.linalg.eigh(gyr)  # ascending
    evals = np.clip(evals[:, ::-1], 0.0, None)
    axis = evecs[:, :, 2]
    axis = axis * np.where(axis[:, 2] < 0, -1.0, 1.0)[:, None]
    return {"size": sizes, "centre": centre, "l": evals, "axis": axis}


def box_matrix(dims) -> np.ndarray:
    """Rows a, b, c: the box vectors of the (triclinic, sheared) box, c = (xz, yz, lz)."""

    return np.asarray(triclinic_vectors(np.asarray(dims, dtype=np.float64)), dtype=np.float64)


def image_shifts(unwrapped: np.ndarray, contacts: np.ndarray, dr: np.ndarray, dims) -> np.ndarray:
    """Integer box-vector shift of every contact after unwrapping along the spanning tree:
    n with u_i - u_j - dr_ij = n @ (a, b, c). Tree bonds have n = 0; a bond with n != 0
    closes a cycle through a periodic image, and n is that cycle's image shift."""
    if len(contacts) == 0:
        return np.zeros((0, 3), dtype=np.int64)
    gap = unwrapped[contacts[:, 0]] - unwrapped[contacts[:, 1]] - dr
    return np.rint(gap @ np.linalg.inv(box_matrix(dims))).astype(np.int64)


def periodic_lattice(shifts: np.ndarray, contact_cluster: np.ndarray, n_clusters: int, dims) -> dict:
    """Periodic dimensionality of each cluster: the rank of the lattice spanned by the image
    shifts of its cycles (0 finite, 1 column, 2 sheet, 3 network; the rank determination of
    ase.geometry.dimensionality, here on the contact graph). Also, in Cartesian d: the
    primitive period of a column (``period``) and the unit normal of a sheet (``normal``)."""
    h = box_matrix(dims)
    dim = np.zeros(n_clusters, dtype=np.int64)
    period = np.full((n_clusters, 3), np.nan)
    normal = np.full((n_clusters, 3), np.nan)
    wraps = np.any(shifts != 0, axis=1)
    for k in np.unique(contact_cluster[wraps]):
        n = np.unique(shifts[wraps & (contact_cluster == k)], axis=0)
        rank = int(np.linalg.matrix_rank(n.astype(np.float64)))
        dim[k] = rank
        if rank == 1:
            # every shift is an integer multiple m p of one primitive integer vector p; the
            # lattice is generated by gcd(m) p
            p = n[0] // np.gcd.reduce(np.abs(n[0]))
            m = (n @ p) // int(p @ p)
            period[k] = int(np.gcd.reduce(np.abs(m))) * p @ h
        elif rank == 2:
            normal[k] = np.linalg.svd(n @ h)[2][2]
    return {"periodic_dim": dim, "period": period, "normal": normal}


def _gyration(d: np.ndarray) -> np.ndarray:
    """Eigenvalues (descending) of the gyration tensor of the displacements d (rows)."""
    return np.clip(np.linalg.eigvalsh(d.T @ d / len(d))[::-1], 0.0, None)


def cross_section(unwrapped: np.ndarray, labels: np.ndarray, shapes: dict, lattice: dict) -> np.ndarray:
    """Per cluster the two variances (c1 >= c2, d^2) of its cross-section: finite clusters
    (l2, l3) about the long axis; columns the gyration of the positions projected on the
    plane normal to the period (unwrapping shifts along the period do not change it);
    sheets (nan, variance along the normal), so c2 is the variance across the sheet."""
    l = shapes["l"]
    cross = l[:, 1:3].copy()
    d = unwrapped - shapes["centre"][labels]
    for k in np.flatnonzero(lattice["periodic_dim"] == 1):
        t = lattice["period"][k] / np.linalg.norm(lattice["period"][k])
        dk = d[labels == k]
        cross[k] = _gyration(dk - np.outer(dk @ t, t))[:2]
    for k in np.flatnonzero(lattice["periodic_dim"] == 2):
        cross[k] = (np.nan, float(np.var(d[labels == k] @ lattice["normal"][k])))
    return cross


def classify_shapes(sizes: np.ndarray, l: np.ndarray, periodic_dim: np.ndarray | None = None,
                    cross: np.ndarray | None = None) -> np.ndarray:
    """Class name per cluster from sizes, gyration eigenvalues l (k x 3, descending), periodic
    dimensionality and cross-section variances (``cross_section``; default (l2, l3), i.e.
    finite clusters). Thresholds: module docstring."""
    sizes = np.asarray(sizes)
    pdim = np.zeros(len(sizes), dtype=np.int64) if periodic_dim is None else np.asarray(periodic_dim)
    cross = l[:, 1:3] if cross is None else np.asarray(cross)
    with np.errstate(invalid="ignore"):
        w1, w2 = np.sqrt(12.0 * cross[:, 0] + 1.0), np.sqrt(12.0 * cross[:, 1] + 1.0)
        flat = (w1 >= PLATE_MIN_WIDTH) & (w1 > PLATE_ASPECT * w2)
        thin = np.sqrt(cross[:, 0]) < THIN_D
    finite, column = pdim == 0, pdim == 1
    elongated = finite & (l[:, 0] > ELONGATED * l[:, 1])
    out = np.full(len(sizes), "compact", dtype=object)
    out[(elongated | column) & thin] = "chain"
    out[(elongated | column) & ~thin] = "thick_chain"
    out[(finite | column) & flat] = "plate"  # the cross-section decides, however long
    out[pdim == 2] = "plate"  # a sheet
    out[pdim == 3] = "network"
    out[sizes == 1] = "single"
    return out


def dip_angles(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(signed dip in the xz plane, 3D tilt from z), degrees, of principal axes with e_z >= 0."""
    dip = np.degrees(np.arctan2(axis[:, 0], axis[:, 2]))
    tilt = np.degrees(np.arccos(np.clip(axis[:, 2], -1.0, 1.0)))
    return dip, tilt


def frame_clusters(positions: np.ndarray, dims, tol: float = CONTACT_TOL,
                   pairs: np.ndarray | None = None, dr: np.ndarray | None = None) -> dict:
    """Contact network and cluster shapes of one frame. ``pairs``/``dr`` (any cutoff
    >= 1 + tol) may be passed to avoid a second neighbour search."""
    pos = np.asarray(positions, dtype=np.float64)
    if pairs is None:
        pairs, dr = pairs_within(pos, dims, 1.0 + tol)
    r = np.linalg.norm(dr, axis=1)
    contacts = pairs[r < 1.0 + tol]
    degree, labels, sizes = contact_clusters(len(pos), contacts)
    unwrapped = unwrap_clusters(pos, dims, contacts, labels)
    shapes = cluster_shapes(unwrapped, labels, sizes)
    shifts = image_shifts(unwrapped, contacts, dr[r < 1.0 + tol], dims)
    lattice = periodic_lattice(shifts, labels[contacts[:, 0]] if len(contacts) else np.zeros(0, int),
                               len(sizes), dims)
    pdim = lattice["periodic_dim"]
    cross = cross_section(unwrapped, labels, shapes, lattice)
    classes = classify_shapes(sizes, shapes["l"], pdim, cross)
    # Long axis for the dip angle: the period of a column; for a sheet its steepest in-plane
    # direction (the field axis z projected on the sheet); else the gyration axis.
    axis = shapes["axis"].copy()
    col = pdim == 1
    axis[col] = lattice["period"][col] / np.linalg.norm(lattice["period"][col], axis=1)[:, None]
    for k in np.flatnonzero(pdim == 2):
        e = np.array([0.0, 0.0, 1.0]) - lattice["normal"][k][2] * lattice["normal"][k]
        if np.linalg.norm(e) > 1e-6:
            axis[k] = e / np.linalg.norm(e)
    axis *= np.where(axis[:, 2] < 0, -1.0, 1.0)[:, None]
    dip, tilt = dip_angles(axis)
    l = shapes["l"]
    # thickness: envelope of the cross-section; plates (finite or sheet) across their plane
    thickness = 1.0 + 2.0 * np.sqrt(l[:, 1] + l[:, 2])
    tube = np.isin(classes, ("chain", "thick_chain"))
    thickness[tube] = 1.0 + 2.0 * np.sqrt(cross[tube, 0] + cross[tube, 1])
    plate = classes == "plate"
    thickness[plate] = 1.0 + 2.0 * np.sqrt(cross[plate, 1])
    n_cross = sizes / np.sqrt(12.0 * l[:, 0] + 1.0)
    n_cross[col] = sizes[col] / np.linalg.norm(lattice["period"][col], axis=1)
    shapes.update({
        "axis": axis,
        "percolating": pdim > 0,
        "periodic_dim": pdim,
        "class": classes,
        "dip_deg": dip,
        "tilt_deg": tilt,
        "thickness_d": thickness,
        "n_cross": n_cross,
    })
    return {"contacts": contacts, "contact_number": degree, "labels": labels, "unwrapped": unwrapped,
            "clusters": shapes}


def cluster_table(fc: dict) -> pd.DataFrame:
    """One row per cluster of a ``frame_clusters`` result."""
    c = fc["clusters"]
    return pd.DataFrame({
        "size": c["size"], "class": c["class"], "l1": c["l"][:, 0], "l2": c["l"][:, 1],
        "l3": c["l"][:, 2], "dip_deg": c["dip_deg"], "tilt_deg": c["tilt_deg"],
        "thickness_d": c["thickness_d"], "n_cross": c["n_cross"], "percolating": c["percolating"],
        "periodic_dim": c["periodic_dim"],
    })


def frame_summary(fc: dict) -> dict:
    """Scalar per-frame descriptors of a ``frame_clusters`` result."""
    c = fc["clusters"]
    sizes, classes = c["size"], c["class"]
    n = int(sizes.sum())
    row = {
        "contact_number": float(fc["contact_number"].mean()) if n else 0.0,
        "n_clusters": int(len(sizes)),
        "mean_cluster_size": float(sizes.mean()),
        "weight_mean_cluster_size": float((sizes**2).sum() / n),
        "largest_cluster": int(sizes.max()),
    }
    for name in CLASSES:
        row[f"frac_{name}"] = float(sizes[classes == name].sum() / n)
    row["frac_percolating"] = float(sizes[c["percolating"]].sum() / n)
    multi = sizes > 1
    chains = np.isin(classes, ("chain", "thick_chain"))
    row["mean_dip_deg"] = float(c["dip_deg"][multi].mean()) if multi.any() else np.nan
    row["weighted_dip_deg"] = float(np.average(c["dip_deg"][multi], weights=sizes[multi])) if multi.any() else np.nan
    row["mean_abs_dip_deg"] = float(np.abs(c["dip_deg"][multi]).mean()) if multi.any() else np.nan
    row["mean_tilt_deg"] = float(c["tilt_deg"][multi].mean()) if multi.any() else np.nan
    row["thickness_d"] = (float(np.average(c["thickness_d"][chains], weights=sizes[chains]))
                          if chains.any() else np.nan)
    row["n_cross"] = float(np.average(c["n_cross"][chains], weights=sizes[chains])) if chains.any() else np.nan
    plates = classes == "plate"
    row["plate_thickness_d"] = (float(np.average(c["thickness_d"][plates], weights=sizes[plates]))
                                if plates.any() else np.nan)
    return row


class ContactNetwork(AnalysisBase):
    """Contacts r < 1 + tol, clusters and their shapes, per frame.

    results: contact_number (mean per frame), frames (list of per-frame dicts from
    ``frame_summary``), summary (DataFrame of them), clusters (list of per-frame cluster
    DataFrames: size, class, l1 l2 l3, dip_deg, tilt_deg, thickness_d, n_cross), labels
    (list of cluster labels per particle), dip_histogram (counts, edges over all frames)."""

    def __init__(self, atomgroup, tol: float = CONTACT_TOL, **kwargs):
        super().__init__(atomgroup.universe.trajectory, **kwargs)
        self._ag = atomgroup
        self.tol = tol

    def _prepare(self):
        self._rows, self._tables, self._labels, self._cn = [], [], [], []

    def _single_frame(self):
        fc = frame_clusters(self._ag.positions, self._ts.dimensions, self.tol)
        self._rows.append(frame_summary(fc))
        self._tables.append(cluster_table(fc))
        self._labels.append(fc["labels"])
        self._cn.append(fc["contact_number"])

    def _conclude(self):
        self.results.frames = self._rows
        self.results.summary = pd.DataFrame(self._rows)
        self.results.clusters = self._tables
        self.results.labels = self._labels
        self.results.contact_numbers = self._cn
        self.results.contact_number = np.array([r["contact_number"] for r in self._rows])
        dips = np.concatenate([t["dip_deg"][t["size"] > 1].to_numpy() for t in self._tables]) if self._tables else []
        self.results.dip_histogram = np.histogram(dips, bins=DIP_BINS)
        self.results.size_distribution = size_distribution([t["size"].to_numpy() for t in self._tables])


def size_distribution(sizes_per_frame) -> pd.DataFrame:
    """Cluster-size distribution over frames: size s, mean number of clusters of size s per
    frame, and the fraction of particles in clusters of size s."""
    allsizes = np.concatenate(list(sizes_per_frame)) if len(sizes_per_frame) else np.zeros(0, int)
    if len(allsizes) == 0:
        return pd.DataFrame({"size": [], "clusters_per_frame": [], "particle_fraction": []})
    s, counts = np.unique(allsizes, return_counts=True)
    return pd.DataFrame({"size": s, "clusters_per_frame": counts / len(sizes_per_frame),
                         "particle_fraction": s * counts / allsizes.sum()})


# ---------------------------------------------------------------------------- energy
def dipole_energy_per_particle(positions: np.ndarray, moments: np.ndarray, dims, cutoff: float = 4.0,
                               zeeman: float = 0.0, pairs=None, dr=None) -> float:
    """Point-dipole energy per particle, reduced units: sum_{i<j, r<cutoff}
    (mi.mj - 3 (mi.n)(mj.n)) / r^3 / N + zeeman (the Zeeman energy per particle, reduced).
    Multiply by force_N * length_m for joules."""
    pos = np.asarray(positions, dtype=np.float64)
    m = np.asarray(moments, dtype=np.float64)
    if pairs is None:
        pairs, dr = pairs_within(pos, dims, cutoff)
    keep = np.einsum("pa,pa->p", dr, dr) < cutoff**2
    pairs, dr = pairs[keep], dr[keep]
    e = point_dipole_energy(dr, m[pairs[:, 0]], m[pairs[:, 1]]).sum() if len(pairs) else 0.0
    return float(e) / len(pos) + zeeman


def frame_moments(ts) -> np.ndarray:
    return np.stack([np.asarray(ts.data[k], dtype=np.float64) for k in ("mux", "muy", "muz")], axis=1)


class MagneticEnergy(AnalysisBase):
    """Point-dipole energy per particle (reduced) per frame; moments from the dump's
    mux muy muz unless given (N x 3). results.energy_per_particle."""

    def __init__(self, atomgroup, cutoff: float = 4.0, zeeman: float = 0.0, moments=None, **kwargs):
        super().__init__(atomgroup.universe.trajectory, **kwargs)
        self._ag = atomgroup
        self.cutoff, self.zeeman, self.moments = cutoff, zeeman, moments

    def _prepare(self):
        self._e = []

    def _single_frame(self):
        m = frame_moments(self._ts)[self._ag.indices] if self.moments is None else self.moments
        self._e.append(dipole_energy_per_particle(self._ag.positions, m, self._ts.dimensions,
                                                  self.cutoff, self.zeeman))

    def _conclude(self):
        self.results.energy_per_particle = np.array(self._e)


# ---------------------------------------------------------------------------- plate stress per atom
def dump_box(box_lines) -> tuple[np.ndarray, tuple[float, ...]]:
    """(lower corner, (lx, ly, lz, xy, xz, yz)) from the four BOX BOUNDS lines of a LAMMPS
    text dump (``mrlammps.analyses.dumps.iter_frames``)."""
    rows = [[float(v) for v in line.split()] for line in box_lines[1:4]]
    xy, xz, yz = (rows[0][2], rows[1][2], rows[2][2]) if "xy" in box_lines[0] else (0.0, 0.0, 0.0)
    xlo = rows[0][0] - min(0.0, xy, xz, xy + xz)
    xhi = rows[0][1] - max(0.0, xy, xz, xy + xz)
    ylo, yhi = rows[1][0] - min(0.0, yz), rows[1][1] - max(0.0, yz)
    zlo, zhi = rows[2][0], rows[2][1]
    return np.array([xlo, ylo, zlo]), (xhi - xlo, yhi - ylo, zhi - zlo, xy, xz, yz)


def magnetic_asymmetry_per_atom(positions: np.ndarray, moments: np.ndarray, box: tuple, style: str,
                                cutoff: float, multibody: bool) -> np.ndarray:
    """Per atom, half the sum over its dipole pairs of dz F_x - dx F_z (reduced units; dr =
    x_i - x_j, F the force on i): the part of the magnetic W_zx that stress/atom, which holds
    dx F_z, misses. Forces of the deck's dipole style recomputed from positions (relative to
    the box's lower corner) and moments: ``point`` (pair mr/dipole, with c_m(r, theta) for
    r <= 1.5 d when ``multibody``), ``cut`` (point dipoles), ``sf`` (lj/sf/dipole/sf).
    ``box`` (lx, ly, lz, xy, xz, yz) must carry the tilt the forces saw (docs/lammps-notes.md: the
    dumped tilt less one step's increment under shear)."""

    pairs, dr = pairs_in_box(positions, box, cutoff)
    mi, mj = moments[pairs[:, 0]], moments[pairs[:, 1]]
    if style == "sf":
        force = sf_dipole_forces(dr, mi, mj, cutoff)
    else:
        cm = None
        if style == "point" and multibody:
            r = np.linalg.norm(dr, axis=1)
            cm = multibody_correction(r, np.degrees(np.arccos(np.clip(np.abs(dr[:, 2]) / r, 0.0, 1.0))))
        force = point_dipole_forces(dr, mi, mj, cm)
    asym = 0.5 * (dr[:, 2] * force[:, 0] - dr[:, 0] * force[:, 2])
    out = np.zeros(len(positions))
    np.add.at(out, pairs[:, 0], asym)
    np.add.at(out, pairs[:, 1], asym)
    return out


def plate_stress_per_atom(columns: list[str], data: np.ndarray, box_lines, step: int, scene,
                          contributions: list[str], strain_per_step: float) -> np.ndarray | None:
    """Per atom, its share of V tau_plate = -V W_zx (reduced units; sum over atoms / V is the
    run's tau_plate_total), from one full-precision dump frame (``dumps.iter_frames``).
    stress/atom gives -V W_xz per atom (dx F_z); the central contributions (van der Waals,
    normal contact) have dz F_x = dx F_z pair by pair, so only the non-central ones need
    their dz F_x - dx F_z: the magnetic one recomputed from positions and moments, the
    tangential contact one from the dumped per-atom contact virial (c_contacts[3], [7]).
    None when the dump lacks what is needed."""
    if "c_atom_stress[5]" not in columns:
        return None
    col = {name: k for k, name in enumerate(columns)}
    out = data[:, col["c_atom_stress[5]"]].copy()
    if "tangential" in contributions:
        if "c_contacts[7]" not in col:
            return None
        out -= data[:, col["c_contacts[7]"]] - data[:, col["c_contacts[3]"]]
    if "magnetic" in contributions:
        if "mux" not in col:
            return None
        lo, box = dump_box(box_lines)
        if step > 0 and strain_per_step:
            # fix deform tilts the box at the end of the step: the forces saw one increment less
            box = box[:4] + (box[4] - strain_per_step * box[2],) + box[5:]
        pos = data[:, [col["x"], col["y"], col["z"]]] - lo
        mom = data[:, [col["mux"], col["muy"], col["muz"]]]
        if scene.dipole.cutoff_d * (1 + 1e-4) >= max_rdf_range(box_dimensions(*box)):
            return None  # a frame tilted near the flip, narrower than twice the cut-off: no minimum image
        out -= magnetic_asymmetry_per_atom(pos, mom, box, scene.dipole.style, scene.dipole.cutoff_d,
                                           scene.field.multibody_correction)
    return out


# ---------------------------------------------------------------------------- dump writing
def write_lammps_dump(path, frames) -> Path:
    """Write a LAMMPS text dump. ``frames``: iterable of dicts with step, box (lx, ly, lz,
    xy, xz, yz; origin 0), positions (N x 3, unscaled), optional moments (N x 3)."""
    path = Path(path)
    with path.open("w") as fh:
        for fr in frames:
            lx, ly, lz, xy, xz, yz = fr["box"]
            pos = np.asarray(fr["positions"], dtype=float)
            n = len(pos)
            mom = np.asarray(fr.get("moments", np.zeros((n, 3))), dtype=float)
            xlo_b = min(0.0, xy, xz, xy + xz)
            xhi_b = lx + max(0.0, xy, xz, xy + xz)
            fh.write(f"ITEM: TIMESTEP\n{int(fr['step'])}\nITEM: NUMBER OF ATOMS\n{n}\n")
            fh.write("ITEM: BOX BOUNDS xy xz yz pp pp pp\n")
            fh.write(f"{xlo_b:.12g} {xhi_b:.12g} {xy:.12g}\n{min(0.0, yz):.12g} {ly + max(0.0, yz):.12g} {xz:.12g}\n")
            fh.write(f"0 {lz:.12g} {yz:.12g}\n")
            fh.write("ITEM: ATOMS id type radius x y z mux muy muz\n")
            block = np.column_stack([np.arange(1, n + 1), np.ones(n), np.full(n, 0.5), pos, mom])
            np.savetxt(fh, block, fmt=["%d", "%d", "%.3g"] + ["%.10g"] * 6)
    return path


# ---------------------------------------------------------------------------- a run
def _check_universe_of_run(universe, run_dir: Path) -> None:
    """A Universe given to StructureAnalysis is the run's dump: the same number of spheres and
    frames (each frame is read in step with the dump's own float64 values)."""
    n_atoms, n_frames = RunRecord.load(run_dir).scene.system.n_particles, dump_frame_count(run_dir / DUMP_FILE)[0]
    if universe.atoms.n_atoms != n_atoms or universe.trajectory.n_frames != n_frames:
        raise ValueError(f"the Universe ({universe.atoms.n_atoms} atoms, {universe.trajectory.n_frames} frames) is "
                         f"not the dump of {run_dir} ({n_atoms} spheres, {n_frames} frames): open it with "
                         f"mrlammps.analyses.dumps.open_dump({str(run_dir)!r})")


class StructureAnalysis(AnalysisBase):
    """The microstructure of one run, frame by frame (MDAnalysis's AnalysisBase: ``run(start,
    stop, step, frames, verbose)``; ``verbose=True`` shows its progress bar).

        sa = StructureAnalysis("runs/a").run(verbose=True)
        sa.results.frame       # one row per analysed dump frame (what structure.parquet holds)
        sa.results.summary     # means over the second half of the frames (structure_summary.json)
        sa.save()              # writes structure.parquet, structure_summary.json, structure.png
        sa.record()            # save() and the summary stored under summary["structure"]

    Per frame: step, time_s, contact number, clusters, class fractions, dip angles,
    thickness (``frame_summary``); the shear stress carried by each cluster class,
    tau_xz_<class>_Pa (stress/atom, symmetric) and the headline tau_plate_<class>_Pa (plus
    the non-central dz F_x - dx F_z per atom, ``plate_stress_per_atom``); the magnetic energy
    per particle in J (point dipoles within ``energy_cutoff`` d, and with -mu0 m H). g(r) of
    the first, middle and last analysed frame (``results.g_r``), when ``r_max`` fits the box."""

    def __init__(self, run_dir, r_max: float = 4.0, nbins: int = 160, tol: float = CONTACT_TOL,
                 energy_cutoff: float | None = None, universe=None, **kwargs):
        """``energy_cutoff``: d; default the run's own dipole.cutoff_d (the pairs its magnetic
        energy column sums). ``universe``: a Universe of the run's dump the caller opened already (``open_dump``,
        or MDAnalysis's own reader of that file), analysed frame by frame with the run's scene
        and stresses; it must hold the run's spheres and frames (else ValueError)."""
        self.run_dir = Path(run_dir)
        self.universe = open_dump(self.run_dir) if universe is None else universe
        if universe is not None:
            _check_universe_of_run(universe, self.run_dir)
        self.dump_note = truncation_note(self.run_dir)  # a dump cut short: how many whole frames are read
        super().__init__(self.universe.trajectory, **kwargs)
        self.r_max, self.nbins, self.tol, self.energy_cutoff = r_max, nbins, tol, energy_cutoff
        self.edges = np.linspace(0.0, r_max, nbins + 1)

    def run(self, *args, **kwargs) -> "StructureAnalysis":
        # the dump has no dt of its own (open_dump sets the run's): a harmless reader warning
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Reader has no dt information")
            return super().run(*args, **kwargs)

    def _prepare(self):
        record = RunRecord.load(self.run_dir)
        self._scene = record.scene
        if self.energy_cutoff is None:
            self.energy_cutoff = float(self._scene.dipole.cutoff_d)
        self._energy_cut_clamped = None  # the shortest cut-off a tilted frame's width allowed
        self._g_skipped: list[float] = []  # half-widths of the g(r) frames r_max did not fit
        self._contributions = record.contributions
        self._units = record.units
        self._time_of = step_times_s(self.run_dir)
        self._dt_of = step_dt_s(self.run_dir)  # the last step's dt at a frame (the adaptive step changes it)
        # -mu0 m H per particle (J), as in the run's time series (0 for a summary without moments)
        # polydisperse: the mean moment (the reference one times <d^3> / d^3)
        moment = float(record.derived.get("moment", 0.0)) * float(record.derived.get("mean_volume_ratio") or 1.0)
        self._zeeman_J = zeeman_energy_J(moment, self._scene.field.H_kA_per_m)
        # a staged run: the field (and moment) of the stage a frame is in
        self._protocol = Protocol(self._scene)
        self._step_strain = step_strain_increment(self.run_dir, self._protocol)  # the one-step tilt lag
        self._moment_J_per_T = moment
        sliced = self._sliced_trajectory
        frames = list(sliced.frames) if hasattr(sliced, "frames") else list(range(sliced.start, sliced.stop, sliced.step))
        self._keep_g = sorted({frames[0], frames[len(frames) // 2], frames[-1]}) if frames else []
        self._full = iter_frames(self.run_dir / DUMP_FILE)  # float64 frames, in step with the Universe
        self._rows, self._g_frames, self._sizes, self._dips = [], {}, [], []

    def _zeeman_at(self, time_s: float) -> float:
        """-m.B0 per particle (J) at ``time_s``: in the scene's field, or a staged run's stage's."""
        if not self._protocol.staged:
            return self._zeeman_J
        H = self._protocol.field_of(self._protocol.index_at(time_s))
        reference = moment_magnitude(self._scene)
        ratio = moment_magnitude(in_field(self._scene, H)) / reference if reference > 0 else 0.0
        return zeeman_energy_J(self._moment_J_per_T * ratio, H)

    def _single_frame(self):
        ts = self._ts
        dims = ts.dimensions
        pos = self.universe.atoms.positions.astype(np.float64)
        keep_g = ts.frame in self._keep_g
        # g(r) only where r_max fits the box (as below): else it would widen the search past it
        fits = self.r_max <= max_rdf_range(dims) + 1e-9
        # the energy's pairs within the run's cut-off, or within half the box's narrowest width
        # where a frame tilted near the flip is narrower (noted in the summary)
        energy_cut = min(self.energy_cutoff, max_rdf_range(dims) * (1 - 1e-6))
        if energy_cut < self.energy_cutoff:
            self._energy_cut_clamped = min(self._energy_cut_clamped or math.inf, energy_cut)
        cut = max(1.0 + self.tol, energy_cut, self.r_max if keep_g and fits else 0.0)
        pairs, dr = pairs_within(pos, dims, cut)  # one neighbour search for contacts, energy and g(r)
        near = np.einsum("pa,pa->p", dr, dr) < (1.0 + self.tol) ** 2 * 1.0000001
        fc = frame_clusters(pos, dims, self.tol, pairs[near], dr[near])
        st = int(ts.data["step"])
        row = {"frame": ts.frame, "step": st, "time_s": self._time_of(st)}
        row.update(frame_summary(fc))
        if "c_atom_stress[5]" in ts.data:
            row.update(self._class_stresses(ts, st, fc["clusters"]["class"][fc["labels"]]))
        if all(k in ts.data for k in ("mux", "muy", "muz")):
            e = dipole_energy_per_particle(pos, frame_moments(ts), dims, energy_cut, 0.0, pairs, dr)
            row["magnetic_pair_energy_per_particle_J"] = e * self._units.energy_J
            row["magnetic_energy_per_particle_J"] = e * self._units.energy_J + self._zeeman_at(row["time_s"])
        self._rows.append(row)
        cl = fc["clusters"]
        self._sizes.append(cl["size"])
        self._dips.append((cl["dip_deg"][cl["size"] > 1], cl["size"][cl["size"] > 1]))
        if keep_g and fits:
            g = rdf_counts(dr, self.edges)[0] / rdf_norm(len(pos), box_volume(dims), self.edges)
            self._g_frames[ts.frame] = (self._time_of(st), g)
        elif keep_g:
            self._g_skipped.append(max_rdf_range(dims))

    @property
    def g_r_note(self) -> str | None:
        """Why g(r) is missing at some or all of the frames it samples (None when it is not)."""
        if not getattr(self, "_g_skipped", None):
            return None
        n, of = len(self._g_skipped), len(self._g_skipped) + len(self._g_frames)
        where = "at any of the frames it samples" if n == of else f"at {n} of the {of} frames it samples"
        return (f"g(r) not computed {where}: its range r_max = {self.r_max:g} d exceeds half the box's narrowest "
                f"width ({min(self._g_skipped):.2g} d); a larger box (more particles) gives it")

    def _class_stresses(self, ts, step: int, atom_class: np.ndarray) -> dict[str, float]:
        """Shear stress carried by each cluster class, Pa. tau_xz: per-atom stress/atom is
        symmetric, so its xz entry splits the run's tau_xz_total_Pa. tau_plate = -W_zx:
        stress/atom plus the dz F_x - dx F_z of the non-central contributions, per atom,
        from the full-precision frame (``plate_stress_per_atom``)."""
        s_xz = np.asarray(ts.data["c_atom_stress[5]"], dtype=float)
        volume = box_volume(ts.dimensions)
        out = {f"tau_xz_{name}_Pa": self._units.per_atom_stress_to_Pa(s_xz[atom_class == name].sum(), volume)
               for name in CLASSES}
        frame64 = next((f for f in self._full if f[0] == step), None)
        if frame64 is None:
            return out
        _, box_lines, columns, data = frame64
        plate = plate_stress_per_atom(columns, data, box_lines, step, self._scene, self._contributions,
                                      self._step_strain(step))
        if plate is not None:
            lx, ly, lz = dump_box(box_lines)[1][:3]
            for name in CLASSES:
                out[f"tau_plate_{name}_Pa"] = self._units.per_atom_stress_to_Pa(plate[atom_class == name].sum(),
                                                                                 lx * ly * lz)
        return out

    def _conclude(self):
        df = pd.DataFrame(self._rows)
        self.results.frame = df
        self.results.g_r = {"r_d": 0.5 * (self.edges[1:] + self.edges[:-1]), "frames": dict(self._g_frames)}
        self.results.summary = self._steady_summary(df) if len(df) else {}

    def _steady_summary(self, df: pd.DataFrame) -> dict:
        half = df.iloc[len(df) // 2:]
        h0 = len(df) // 2
        dips = np.concatenate([d for d, _ in self._dips[h0:]])
        dip_w = np.concatenate([w for _, w in self._dips[h0:]])
        dist = size_distribution(self._sizes[h0:])
        steady = {k: (float(half[k].mean()) if pd.api.types.is_numeric_dtype(half[k]) else None)
                  for k in df.columns if k not in ("frame", "step")}
        return {
            "averaging_window_s": [float(half["time_s"].iloc[0]), float(half["time_s"].iloc[-1])],
            "frames_averaged": int(len(half)),
            "frames_read": int(self.universe.trajectory.n_frames),
            **({"dump_note": self.dump_note} if self.dump_note else {}),
            "steady_state": steady,
            "thresholds": {"contact_tol_d": self.tol, "elongated_l1_over_l2": ELONGATED, "thin_sqrt_c1_d": THIN_D,
                           "plate_width_ratio": PLATE_ASPECT, "plate_min_width_spheres": PLATE_MIN_WIDTH},
            "definitions": DEFINITIONS,
            "energy_cutoff_d": self.energy_cutoff,
            **({"g_r_note": self.g_r_note} if self.g_r_note else {}),
            **({"energy_cutoff_note": f"frames tilted near the box flip are narrower than twice the cut-off: their "
                                      f"magnetic energy sums pairs to {self._energy_cut_clamped:.4g} d"}
               if self._energy_cut_clamped is not None else {}),
            "dip_distribution": {"edges_deg": list(DIP_BINS),
                                 "clusters": list(np.histogram(dips, DIP_BINS)[0].astype(float)),
                                 "particles": list(np.histogram(dips, DIP_BINS, weights=dip_w)[0])},
            "cluster_size_distribution": {k: list(map(float, dist[k])) for k in dist.columns},
            "g_r": {"r_d": list(self.results.g_r["r_d"]),
                    **{f"t={t:.4g}s": list(g) for t, g in self._g_frames.values()}},
        }

    def save(self, plot: bool = True) -> pd.DataFrame:
        """Write structure.parquet, structure_summary.json and (``plot``) structure.png into
        the run directory; returns the per-frame table."""
        df = self.results.frame
        record = RunRecord(self.run_dir)
        record.write_structure(df, self.results.summary)
        if plot:
            record.claim(STRUCTURE_PLOT_FILE)
            _plot_structure(self.run_dir / STRUCTURE_PLOT_FILE, df, self.edges, self._g_frames, self.g_r_note)
        return df

    def record(self, plot: bool = True) -> pd.DataFrame:
        """``save``, and the structure summary stored under ``summary["structure"]`` in the
        run's summary.json (what ``mrlammps analyze`` and ``mrlammps study`` do for each run)."""
        df = self.save(plot=plot)
        RunRecord.load(self.run_dir).attach_structure(read_structure_summary(self.run_dir))
        return df


DEFINITIONS = {
    "periodic_dim": "rank of the lattice of image shifts of a cluster's cycles: 1 column, 2 sheet, 3 network",
    "width": "w = sqrt(12 c + 1) spheres for a cross-section variance c (n for a row of n touching spheres)",
    "thickness_d": "1 + 2 sqrt(c1 + c2) of the cross-section, size-weighted over chain and thick_chain clusters",
    "plate_thickness_d": "1 + 2 sqrt(c2): across the plate (a sheet: along its normal), size-weighted",
    "dip_deg": "atan2(e1_x, e1_z) of the long axis with e1_z >= 0 (a column: its period; a sheet: its "
               "steepest in-plane direction); mean over clusters of size > 1",
    "magnetic_energy_per_particle_J": "point dipoles within energy_cutoff_d, plus -mu0 m H",
}


def analyze_run(run_dir, r_max: float = 4.0, nbins: int = 160, tol: float = CONTACT_TOL,
                energy_cutoff: float | None = None, plot: bool = True, step: int | None = None,
                verbose: bool = False) -> pd.DataFrame:
    """``StructureAnalysis`` of every ``step``-th dump frame, saved: one row per frame;
    writes structure.parquet, structure_summary.json and (``plot``) structure.png."""
    analysis = StructureAnalysis(run_dir, r_max=r_max, nbins=nbins, tol=tol, energy_cutoff=energy_cutoff)
    return analysis.run(step=step, verbose=verbose).save(plot=plot)


def analyze_and_record(run_dir, verbose: bool = False) -> pd.DataFrame:
    """``StructureAnalysis(run_dir).run().record()``: the analysis of a finished run, its
    structure summary also stored under ``summary["structure"]`` in summary.json."""
    return StructureAnalysis(run_dir).run(verbose=verbose).record()


def _plot_structure(path: Path, df: pd.DataFrame, edges, g_frames, g_note: str | None = None) -> None:
    fig, (a, b) = subplots(1, 2, figsize=(10, 4))
    r = 0.5 * (edges[1:] + edges[:-1])
    for t, g in g_frames.values():
        a.plot(r, g, label=f"t = {t * 1e3:.3g} ms")
    a.set_xlabel("r / d")
    a.set_ylabel("g(r)")
    if g_frames:
        a.legend()
    if g_note:  # an empty panel says why it is empty; beside curves, in a corner under them
        if g_frames:
            a.text(0.98, 0.02, textwrap.fill(g_note, 60), transform=a.transAxes, ha="right", va="bottom", fontsize=6)
        else:
            a.text(0.5, 0.5, textwrap.fill(g_note, 48), transform=a.transAxes, ha="center", va="center", fontsize=8)
    t_ms = df["time_s"] * 1e3
    for name in CLASSES:
        b.plot(t_ms, df[f"frac_{name}"], marker=".", label=name, color=CLASS_COLORS[name])
    b.set_xlabel("t / ms")
    b.set_ylabel("fraction of particles")
    b.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
