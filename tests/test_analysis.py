"""Microstructure analysis on constructed configurations with known answers."""

from __future__ import annotations

import json

import MDAnalysis as mda
import numpy as np
import pandas as pd
import pytest
from MDAnalysis.lib.distances import apply_PBC

from mrlammps.analyses import structure as an
from mrlammps.analyses.dumps import open_dump
from mrlammps.analyses.snapshots import snapshot
from mrlammps.model.kernels import box_dimensions, pairs_within

pytestmark = pytest.mark.filterwarnings("ignore:Reader has no dt information")


def universe(positions, box) -> mda.Universe:
    """One-frame in-memory Universe; box = (lx, ly, lz, xy, xz, yz), positions wrapped in."""
    dims = box_dimensions(*box)
    pos = apply_PBC(np.asarray(positions, dtype=np.float32), dims)
    u = mda.Universe.empty(len(pos), trajectory=True)
    u.dimensions = dims
    u.atoms.positions = pos
    return u


def sc_lattice(n: int, a: float) -> np.ndarray:
    g = np.arange(n) * a
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) + 0.1


def line(n: int, direction, start=(0.0, 0.0, 0.0), spacing: float = 1.0) -> np.ndarray:
    d = np.asarray(direction, dtype=float)
    return np.asarray(start) + np.arange(n)[:, None] * spacing * d / np.linalg.norm(d)


@pytest.mark.parametrize("xz", [0.0, 1.5])
def test_rdf_simple_cubic(xz):
    a, n = 1.5, 8
    u = universe(sc_lattice(n, a), (n * a, n * a, n * a, 0.0, xz, 0.0))  # xz = a keeps the lattice
    rdf = an.RDF(u.atoms, r_max=4.0, nbins=100).run()  # bin width 0.04: 1.5 is a bin centre
    r, g = rdf.results.bins, rdf.results.rdf
    assert r[np.argmax(g)] == pytest.approx(1.5, abs=0.021)
    rho = len(u.atoms) / an.box_volume(u.dimensions)
    shell = 4 / 3 * np.pi * (rdf.results.edges[1:] ** 3 - rdf.results.edges[:-1] ** 3)
    first = (r > 1.2) & (r < 1.8)
    assert np.sum(rho * g[first] * shell[first]) == pytest.approx(6.0, rel=0.01)
    second = (r > 1.9) & (r < 2.3)  # sqrt(2) a = 2.12: 12 neighbours
    assert np.sum(rho * g[second] * shell[second]) == pytest.approx(12.0, rel=0.01)
    # anisotropic: the 6 neighbours are 2 along z and 4 in the xy plane
    f_par, f_perp = an.cone_fractions(30.0)
    assert np.sum(rho * rdf.results.rdf_parallel[first] * f_par
                  * shell[first]) == pytest.approx(2.0, rel=0.01)
    assert np.sum(rho * rdf.results.rdf_perp[first] * f_perp * shell[first]) == pytest.approx(4.0, rel=0.01)


def test_rdf_ideal_gas_is_flat_and_isotropic():
    rng = np.random.default_rng(1)
    u = universe(rng.uniform(0, 20, (4000, 3)), (20, 20, 20, 0, 6.0, 0))
    res = an.RDF(u.atoms, r_max=4.0, nbins=20).run().results
    sel = res.bins > 1.0
    for g in (res.rdf, res.rdf_parallel, res.rdf_perp):
        assert np.mean(g[sel]) == pytest.approx(1.0, abs=0.03)


def test_shape_classes_and_thickness():
    hexagon = np.array([[0, 0]] + [[np.cos(t), np.sin(t)] for t in np.arange(6) * np.pi / 3])
    thick = np.array([[x, y, z] for z in range(6) for x, y in hexagon]) + [5, 5, 2]
    chain = line(10, (0, 0, 1), (15, 5, 1))
    gx, gz = np.meshgrid(np.arange(6), np.arange(6))
    plate = np.stack([gx.ravel(), np.zeros(36), gz.ravel()], 1) + [3, 15, 2]
    single = np.array([[15.0, 15.0, 15.0]])
    pos = np.concatenate([chain, thick, plate, single])
    u = universe(pos, (25, 25, 25, 0, 0, 0))
    net = an.ContactNetwork(u.atoms).run()
    table = net.results.clusters[0].sort_values("size").reset_index(drop=True)
    assert list(table["size"]) == [1, 10, 36, 42]
    assert list(table["class"]) == ["single", "chain", "plate", "thick_chain"]
    assert table["thickness_d"][1] == pytest.approx(1.0, abs=1e-4)
    assert table["n_cross"][1] == pytest.approx(1.0, abs=1e-4)
    assert table["n_cross"][3] == pytest.approx(7.0, abs=1e-3)
    assert not table["percolating"].any()
    assert table["thickness_d"][3] == pytest.approx(1 + 2 * np.sqrt(6 / 7), abs=1e-3)
    row = net.results.frames[0]
    assert row["n_clusters"] == 4 and row["largest_cluster"] == 42
    dist = net.results.size_distribution
    assert list(dist["size"]) == [1, 10, 36, 42]
    assert dist["particle_fraction"].sum() == pytest.approx(1.0)
    assert row["frac_chain"] == pytest.approx(10 / 89)
    assert row["frac_single"] == pytest.approx(1 / 89)
    # contacts: chain 9 bonds, hex stack 6*12 + 5*7, 6x6 sheet 60
    assert row["contact_number"] == pytest.approx(2 * (9 + 72 + 35 + 60) / 89)


def test_small_clusters():
    pos = np.concatenate([line(2, (1, 0, 0), (2, 2, 2)),  # pair: chain
                          [[10, 10, 10], [11, 10, 10], [10.5, 10 + np.sqrt(3) / 2, 10]],  # triangle
                          [[2, 12, 12]]])
    fc = an.frame_clusters(pos, box_dimensions(16, 16, 16, 0, 0, 0))
    cls = sorted(zip(fc["clusters"]["size"], fc["clusters"]["class"]))
    assert cls == [(1, "single"), (2, "chain"), (3, "compact")]


@pytest.mark.parametrize("angle", [20.0, -20.0, 35.0])
def test_dip_angle_in_sheared_box(angle):
    t = np.radians(angle)
    chain = line(9, (np.sin(t), 0, np.cos(t)), (0.5, 4.0, -3.0))  # crosses z = 0 and x = 0
    u = universe(chain, (12, 12, 12, 0, 3.0, 0))
    assert np.ptp(u.atoms.positions[:, 2]) > 6  # split by the sliding boundary
    net = an.ContactNetwork(u.atoms).run()
    table = net.results.clusters[0]
    assert list(table["size"]) == [9]
    assert table["class"][0] == "chain"
    assert table["dip_deg"][0] == pytest.approx(angle, abs=1.0)
    assert table["tilt_deg"][0] == pytest.approx(abs(angle), abs=1.0)
    assert net.results.frames[0]["mean_dip_deg"] == pytest.approx(angle, abs=1.0)
    counts, edges = net.results.dip_histogram
    assert counts.sum() == 1 and (
        edges[np.argmax(counts)] <= table["dip_deg"][0] <= edges[np.argmax(counts) + 1])


def test_cluster_across_periodic_and_sliding_boundaries_from_dump(tmp_path):
    box = (8.0, 8.0, 8.0, 0.0, 2.7, 0.0)
    dims = box_dimensions(*box)
    chain = line(7, (0.15, 0, 1), (7.8, 3.0, -3.0))  # through z = 0 and x = 8
    others = np.array([[4.0, 4.0, 4.0], [1.0, 6.5, 6.0]])
    pos = apply_PBC(np.concatenate([chain, others]).astype(np.float32), dims).astype(float)
    assert np.ptp(pos[:7, 0]) > 4 and np.ptp(pos[:7, 2]) > 4  # really split by the boundaries
    an.write_lammps_dump(tmp_path / "dump.lammpstrj", [{"step": 10, "box": box, "positions": pos}])
    u = open_dump(tmp_path)
    assert np.allclose(u.dimensions, dims, atol=1e-4)  # the reader on a tilted box
    assert np.allclose(u.atoms.positions, pos, atol=1e-4)
    net = an.ContactNetwork(u.atoms).run()
    sizes = sorted(net.results.clusters[0]["size"])
    assert sizes == [1, 1, 7]
    assert net.results.frames[0]["largest_cluster"] == 7
    table = net.results.clusters[0]
    ch = table[table["size"] == 7].iloc[0]
    assert ch["class"] == "chain"
    assert ch["dip_deg"] == pytest.approx(np.degrees(np.arctan(0.15)), abs=0.5)
    # the unwrapped chain is contiguous: bond lengths 1 everywhere
    fc = an.frame_clusters(u.atoms.positions, u.dimensions)
    unw = fc["unwrapped"][:7]
    assert np.allclose(np.linalg.norm(np.diff(unw, axis=0), axis=1), 1.0, atol=1e-4)


def test_dipole_energy_head_to_tail_chain():
    n, m, cutoff = 6, 0.57735, 3.5
    pos = line(n, (0, 0, 1), (5, 5, 5))
    mom = np.tile([0.0, 0.0, m], (n, 1))
    expected = sum(-2 * m * m * (n - k) / k**3 for k in range(1, n) if k < cutoff) / n
    dims = box_dimensions(20, 20, 20, 0, 4.0, 0)
    assert an.dipole_energy_per_particle(pos, mom, dims, cutoff) == pytest.approx(expected, rel=1e-5)
    u = universe(pos, (20, 20, 20, 0, 4.0, 0))
    res = an.MagneticEnergy(u.atoms, cutoff=cutoff, zeeman=-0.3, moments=mom).run().results
    assert res.energy_per_particle[0] == pytest.approx(expected - 0.3, rel=1e-5)
    # side by side (perpendicular to the moments): repulsive, +m^2/r^3
    pair = line(2, (1, 0, 0), (5, 5, 5))
    assert an.dipole_energy_per_particle(pair, mom[:2], dims) == pytest.approx(m * m / 2, rel=1e-5)


def test_dipole_energy_from_dump_moments(tmp_path):
    pos = line(3, (0, 0, 1), (2, 2, 7.5))  # crosses z = 0 of a sheared box
    mom = np.tile([0.0, 0.0, 0.5], (3, 1))
    box = (9, 9, 9, 0, 2.0, 0)
    pos = apply_PBC(pos.astype(np.float32), box_dimensions(*box)).astype(float)
    an.write_lammps_dump(tmp_path / "dump.lammpstrj", [{"step": 0, "box": box, "positions": pos, "moments": mom}])
    res = an.MagneticEnergy(open_dump(tmp_path).atoms).run().results
    expected = -2 * 0.25 * (2 / 1 + 1 / 8) / 3
    assert res.energy_per_particle[0] == pytest.approx(expected, rel=1e-4)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    from mrlammps.scene.load import load_scene  # noqa: PLC0415
    from mrlammps.simulate import run_scene  # noqa: PLC0415

    run_dir = tmp_path_factory.mktemp("analysis_run")
    run_scene(load_scene(overrides=["system.n_particles=150", "run.time_s=0.002", "run.dump_frames=4"]), run_dir)
    return run_dir


def is_png(path) -> bool:
    return path.exists() and path.stat().st_size > 1000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_analyze_run_and_snapshot(small_run):
    df = an.analyze_run(small_run)
    n_frames = open_dump(small_run).trajectory.n_frames
    assert len(df) == n_frames
    for col in ("step", "time_s", "contact_number", "n_clusters", "mean_cluster_size", "largest_cluster",
                "frac_single", "frac_chain", "frac_thick_chain", "frac_plate", "frac_compact",
                "mean_dip_deg", "thickness_d", "magnetic_energy_per_particle_J"):
        assert col in df.columns
    fracs = df[[f"frac_{c}" for c in an.CLASSES]].sum(axis=1)
    assert np.allclose(fracs, 1.0)
    assert (df["n_clusters"] <= 150).all() and (df["largest_cluster"] >= 1).all()
    back = pd.read_parquet(small_run / "structure.parquet")
    assert len(back) == n_frames
    summary = json.loads((small_run / "structure_summary.json").read_text())
    assert summary["frames_averaged"] == n_frames - n_frames // 2
    assert summary["steady_state"]["contact_number"] == pytest.approx(df["contact_number"].iloc[n_frames // 2:].mean())
    assert is_png(small_run / "structure.png")
    half = df.iloc[n_frames // 2:]
    assert sum(summary["dip_distribution"]["clusters"]) == (half["n_clusters"] - half["frac_single"] * 150).sum()
    assert sum(summary["cluster_size_distribution"]["particle_fraction"]) == pytest.approx(1.0)
    # the recomputed magnetic energy against the run's own column at step 0
    ts = pd.read_parquet(small_run / "timeseries.parquet")
    common = df.merge(ts[["step", "magnetic_energy_per_particle_J"]], on="step", suffixes=("", "_run"))
    assert len(common) >= 1
    assert np.allclose(common["magnetic_energy_per_particle_J"], common["magnetic_energy_per_particle_J_run"],
                       rtol=1e-3)
    png = snapshot(small_run, frame=-1, out_png=small_run / "snap.png", renderer="matplotlib")
    assert png == small_run / "snap.png" and is_png(png)
    assert is_png(snapshot(small_run, frame=0, renderer="matplotlib"))


def test_percolating_chain_is_flagged():
    chain = line(8, (0, 0, 1), (3, 3, 0.5))  # 8 touching spheres through a box 8 d high
    fc = an.frame_clusters(chain, box_dimensions(8, 8, 8, 0, 0, 0))
    assert list(fc["clusters"]["size"]) == [8]
    assert fc["clusters"]["percolating"][0]
    assert an.frame_summary(fc)["frac_percolating"] == 1.0


def test_stress_carried_by_each_cluster_class_adds_up_to_the_run(small_run):
    from mrlammps.record.run_record import read_timeseries  # noqa: PLC0415

    df = an.analyze_run(small_run, plot=False)
    merged = df.merge(read_timeseries(small_run), on="step")
    assert len(merged) >= 3
    by_class = merged[[f"tau_xz_{c}_Pa" for c in an.CLASSES]].sum(axis=1)
    scale = merged["tau_xz_total_Pa"].abs().max()
    np.testing.assert_allclose(by_class, merged["tau_xz_total_Pa"], atol=1e-6 * scale)
    later = merged.iloc[-1]
    assert abs(later["tau_xz_single_Pa"]) < abs(later["tau_xz_total_Pa"])  # isolated spheres carry little


# ---------------------------------------------------------------- classes by cross-section and periodicity
HEXAGON = np.array([[0.0, 0.0]] + [[np.cos(t), np.sin(t)] for t in np.arange(6) * np.pi / 3])


def grid(nx: int, nz: int, origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """nx x nz square monolayer of touching spheres in the xz plane."""
    gx, gz = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
    return np.stack([gx.ravel(), np.zeros(gx.size), gz.ravel()], 1) + np.asarray(origin)


def hex_column(layers: int, origin) -> np.ndarray:
    return np.array([[x, y, z] for z in range(layers) for x, y in HEXAGON]) + np.asarray(origin)


def ase_dimensionality(positions, dims, tol=an.CONTACT_TOL):
    """Per atom: (component id, periodic dimensionality) from ASE's rank determination
    algorithm on the contact bonds with their cell offsets (an independent implementation)."""
    rank_determination = pytest.importorskip("ase.geometry.dimensionality.rank_determination",
                                             reason="ase (test extra) not installed")
    pos = np.asarray(positions, dtype=float)
    pairs, dr = pairs_within(pos, dims, 1.0 + tol)
    h = an.box_matrix(dims)
    offsets = np.rint((pos[pairs[:, 0]] - pos[pairs[:, 1]] - dr) @ np.linalg.inv(h)).astype(int)
    rda = rank_determination.RDA(len(pos))
    for (i, j), n in zip(pairs, offsets):
        # the bonded image of j sits at x_j + n @ h
        rda.insert_bond(int(i), int(j), tuple(int(v) for v in n))
    rda.check()
    comp, cdim = rda.get_components()
    return np.asarray(comp), np.array([cdim[c] for c in comp])


# name: (positions, box (lx, ly, lz, xy, xz, yz), expected class, expected periodic_dim, thickness)
SHAPES = {
    "box-spanning sheet": (grid(8, 8, (0.3, 4.0, 0.3)), (8, 9, 8, 0, 0, 0), "plate", 2, 1.0),
    "box-spanning bilayer": (np.concatenate([grid(8, 8, (0.3, 4.0, 0.3)), grid(8, 8, (0.3, 5.0, 0.3))]),
                             (8, 9, 8, 0, 0, 0), "plate", 2, 2.0),
    "3 x 9 ribbon": (grid(3, 9, (5, 5, 3)), (20, 20, 20, 0, 0, 0), "plate", 0, 1.0),
    "9 x 3 ribbon along the flow": (grid(9, 3, (5, 5, 3)), (20, 20, 20, 0, 0, 0), "plate", 0, 1.0),
    "2 x 9 ribbon": (grid(2, 9, (5, 5, 3)), (20, 20, 20, 0, 0, 0), "thick_chain", 0, 1 + 2 * np.sqrt(0.25)),
    "box-spanning ribbon 4 wide": (grid(4, 8, (2, 3, 0.5)), (12, 12, 8, 0, 0, 0), "plate", 1, 1.0),
    "hexagonal column 6 high": (hex_column(6, (5, 5, 2)), (15, 15, 15, 0, 0, 0), "thick_chain", 0,
                                1 + 2 * np.sqrt(6 / 7)),
    # leaning along the tilted box vector c = (2, 0, 8): periodic through the sliding boundary
    "box-spanning hexagonal column": (hex_column(8, (5, 5, 0.5)) + np.repeat(np.arange(8), 7)[:, None] * [0.25, 0, 0],
                                      (12, 12, 8, 0, 2.0, 0), "thick_chain", 1,
                                      1 + 2 * np.sqrt(3 / 7 * (1 + np.cos(np.arctan(0.25)) ** 2))),
    "single-file chain": (line(10, (0, 0, 1), (4, 4, 2)), (15, 15, 15, 0, 0, 0), "chain", 0, 1.0),
    "box-spanning tilted chain": (line(8, (0.25, 0, 1), (4, 4, 0.5), spacing=1.0),
                                  (12, 12, 8 * np.cos(np.arctan(0.25)), 0, 8 * np.sin(np.arctan(0.25)), 0),
                                  "chain", 1, 1.0),
    "3 x 3 x 3 cube": (np.stack(np.meshgrid(*[np.arange(3.0)] * 3), -1).reshape(-1, 3) + 4,
                       (12, 12, 12, 0, 0, 0), "compact", 0, None),
    "network in 3 directions": (np.unique(np.concatenate([line(8, (1, 0, 0), (0.2, 4, 4)),
                                                         line(8, (0, 1, 0), (4.2, 0, 4)),
                                                         line(8, (0, 0, 1), (4.2, 4, 0))]).round(6), axis=0),
                                (8, 8, 8, 0, 0, 0), "network", 3, None),
}


@pytest.mark.parametrize("name", list(SHAPES))
def test_cluster_class_by_cross_section_and_periodicity(name):
    pos, box, cls, pdim, thickness = SHAPES[name]
    dims = box_dimensions(*box)
    wrapped = apply_PBC(np.asarray(pos, dtype=np.float32), dims).astype(float)
    fc = an.frame_clusters(wrapped, dims)
    c = fc["clusters"]
    assert list(c["size"]) == [len(pos)], "one cluster"
    assert c["class"][0] == cls
    assert c["periodic_dim"][0] == pdim
    assert c["percolating"][0] == (pdim > 0)
    if thickness is not None:
        assert c["thickness_d"][0] == pytest.approx(thickness, abs=1e-3)
    # the dimensionality agrees with ASE's rank determination on the same bonds
    comp, dim_ase = ase_dimensionality(wrapped, dims)
    assert len(set(comp)) == 1 and dim_ase[0] == pdim


def test_column_period_and_particles_per_cross_section():
    pos, box, *_ = SHAPES["box-spanning hexagonal column"]
    fc = an.frame_clusters(apply_PBC(pos.astype(np.float32), box_dimensions(*box)).astype(float),
                           box_dimensions(*box))
    c = fc["clusters"]
    assert c["n_cross"][0] == pytest.approx(56 / np.hypot(2.0, 8.0), abs=1e-4)  # 56 spheres per period c
    assert c["dip_deg"][0] == pytest.approx(np.degrees(np.arctan(0.25)), abs=1e-3)  # along c
    pos, box, *_ = SHAPES["box-spanning tilted chain"]
    fc = an.frame_clusters(apply_PBC(pos.astype(np.float32), box_dimensions(*box)).astype(float),
                           box_dimensions(*box))
    assert fc["clusters"]["dip_deg"][0] == pytest.approx(np.degrees(np.arctan(0.25)), abs=1e-3)
    assert fc["clusters"]["n_cross"][0] == pytest.approx(1.0, abs=1e-4)


def test_all_classes_in_one_frame():
    """Shapes side by side in one box: each keeps its class (nothing leaks between them)."""
    ribbon = grid(3, 9, (1, 2, 1))
    column = hex_column(6, (10, 10, 2))
    chain = line(10, (0, 0, 1), (16, 3, 2))
    singles = np.array([[16.0, 16.0, 16.0], [3.0, 16.0, 16.0]])
    sheet = grid(20, 20, (0.2, 18.5, 0.2))  # spans x and z of the 20 x 22 x 20 box
    pos = np.concatenate([ribbon, column, chain, singles, sheet])
    dims = box_dimensions(20, 22, 20, 0, 0, 0)
    fc = an.frame_clusters(apply_PBC(pos.astype(np.float32), dims).astype(float), dims)
    got = sorted(zip(fc["clusters"]["size"], fc["clusters"]["class"]))
    assert got == [(1, "single"), (1, "single"), (10, "chain"), (27, "plate"), (42, "thick_chain"),
                   (400, "plate")]
    row = an.frame_summary(fc)
    assert row["frac_plate"] == pytest.approx(427 / len(pos))
    assert row["frac_network"] == 0.0
    assert row["plate_thickness_d"] == pytest.approx(1.0, abs=1e-4)


def test_hexagonal_sheet_across_the_sliding_boundary_from_dump(tmp_path):
    """A close-packed sheet in the xz plane that is periodic only through the tilted
    boundary: 7 rows of height sqrt(3)/2 alternate offsets 0, 1/2, and the image of row 0
    through z = lz arrives shifted by xz = 2.5, i.e. with the offset of row 7."""
    rows, lx = 7, 10
    lz = rows * np.sqrt(3) / 2
    sheet = np.array([[i + 0.5 * (k % 2), 5.0, k * np.sqrt(3) / 2 + 0.2]
                      for k in range(rows) for i in range(lx)])
    free = np.array([[3.0, 1.5, 3.0]])
    box = (lx, 10.0, lz, 0.0, 2.5, 0.0)
    dims = box_dimensions(*box)
    pos = apply_PBC(np.concatenate([sheet, free]).astype(np.float32), dims).astype(float)
    an.write_lammps_dump(tmp_path / "dump.lammpstrj", [{"step": 0, "box": box, "positions": pos}])
    u = open_dump(tmp_path)
    fc = an.frame_clusters(u.atoms.positions.astype(float), u.dimensions)
    c = fc["clusters"]
    got = sorted(zip(c["size"], c["class"], c["periodic_dim"]))
    assert got == [(1, "single", 0), (70, "plate", 2)]
    k = int(np.argmax(c["size"]))
    assert c["thickness_d"][k] == pytest.approx(1.0, abs=1e-3)
    assert fc["contact_number"][:70].mean() == pytest.approx(6.0)  # every sphere has 6 neighbours
    assert c["dip_deg"][k] == pytest.approx(0.0, abs=1e-3)  # steepest in-plane direction: z
    # without the tilt the same sheet is broken at the boundary: a plate, not a sheet
    flat = apply_PBC(sheet.astype(np.float32), box_dimensions(lx, 10.0, lz + 0.5, 0, 0, 0)).astype(float)
    fc0 = an.frame_clusters(flat, box_dimensions(lx, 10.0, lz + 0.5, 0, 0, 0))
    assert list(fc0["clusters"]["periodic_dim"]) == [1]
    assert list(fc0["clusters"]["class"]) == ["plate"]


# ---------------------------------------------------------------- tau_plate per class
@pytest.fixture(scope="module", params=[1, 3], ids=["dipole-every-1", "dipole-every-3"])
def friction_run(request, tmp_path_factory):
    """A small sheared run with every contribution (magnetic with c_m, vdW, normal,
    tangential with mu = 1), 4 dump frames; also with the dipole evaluated every 3 steps."""
    from mrlammps.scene.load import load_scene  # noqa: PLC0415
    from mrlammps.simulate import run_scene  # noqa: PLC0415

    run_dir = tmp_path_factory.mktemp(f"plate_run_{request.param}")
    run_scene(load_scene(overrides=["system.n_particles=80", "dipole.cutoff_d=3.0", "friction.mu=1.0",
                                    "run.time_s=0.0005", "run.dump_frames=4",
                                    f"dipole.every_steps={request.param}"]), run_dir)
    return run_dir


def test_plate_stress_by_class_adds_up_to_the_run(friction_run):
    from mrlammps.record.run_record import read_timeseries  # noqa: PLC0415

    assert "c_contacts[7]" in (friction_run / "in.lammps").read_text()
    df = an.analyze_run(friction_run, plot=False)
    ts = read_timeseries(friction_run)
    merged = df.merge(ts, on="step")
    assert len(merged) >= 3 and (merged["step"] > 0).sum() >= 2  # sheared frames, tilt lag applies
    for kind in ("plate", "xz"):
        by_class = merged[[f"tau_{kind}_{c}_Pa" for c in an.CLASSES]].sum(axis=1)
        np.testing.assert_allclose(by_class, merged[f"tau_{kind}_total_Pa"], rtol=1e-6,
                                   atol=1e-9 * merged[f"tau_{kind}_total_Pa"].abs().max())
    late = merged[merged["step"] > 0]
    # the two halves really differ (magnetic and tangential parts are not symmetric), so the
    # tau_xz split could not pass for the tau_plate one
    for c in ("magnetic", "tangential"):
        gap = (late[f"tau_plate_{c}_Pa"] - late[f"tau_xz_{c}_Pa"]).abs()
        assert (gap > 1e-3 * late["tau_plate_total_Pa"].abs()).all(), c
    plate_split = late[[f"tau_plate_{c}_Pa" for c in an.CLASSES]].sum(axis=1)
    assert (abs(plate_split - late["tau_xz_total_Pa"]) > 1e-4 * late["tau_plate_total_Pa"].abs()).all()


def test_magnetic_asymmetry_of_a_tilted_dimer():
    """Two parallel point dipoles (moments along z) at 30 degrees from z, 1.2 d apart: per
    atom half of dz F_x - dx F_z of the analytic pair force (c_m off: r > 1.5 d needs none;
    on: r <= 1.5 d gets c_m(1.2, 30))."""
    from mrlammps.model.derived import multibody_correction  # noqa: PLC0415

    m, r, t = 0.6, 1.2, np.radians(30.0)
    pos = np.array([[5.0, 5.0, 5.0], [5.0 + r * np.sin(t), 5.0, 5.0 + r * np.cos(t)]])
    mom = np.tile([0.0, 0.0, m], (2, 1))
    # force on 0 from 1: F = 3 m^2 / r^4 [(5 cos^2 - 1) n - 2 cos z], n from 0 to 1 (attractive head to tail)
    n = np.array([np.sin(t), 0.0, np.cos(t)])
    f0 = 3 * m * m / r**4 * ((5 * np.cos(t) ** 2 - 1) * n - 2 * np.cos(t) * np.array([0, 0, 1.0]))
    dr = pos[0] - pos[1]
    asym = 0.5 * (dr[2] * f0[0] - dr[0] * f0[2])
    assert abs(asym) > 0.05  # not symmetric: the moments are held along z
    box = (12.0, 12.0, 12.0, 0.0, 3.0, 0.0)
    got = an.magnetic_asymmetry_per_atom(pos, mom, box, "point", 3.0, multibody=False)
    np.testing.assert_allclose(got, [asym, asym], rtol=1e-12)
    got = an.magnetic_asymmetry_per_atom(pos, mom, box, "point", 3.0, multibody=True)
    np.testing.assert_allclose(got, [asym, asym] * multibody_correction(r, 30.0), rtol=1e-12)
    # across the sliding boundary: the same pair with atom 1 moved by -c (its image)
    shifted = pos - [[0, 0, 0], [3.0, 0.0, 12.0]]
    np.testing.assert_allclose(an.magnetic_asymmetry_per_atom(shifted + [0, 0, 0], mom, box, "point", 3.0, False),
                               [asym, asym], rtol=1e-9)


def test_analyze_a_frame_tilted_near_the_flip_in_a_narrow_box(tmp_path):
    """N = 130 at 10 vol%: a box of 8.8 d, just wide enough for the 4 d dipole cut-off upright;
    tilted by half its length (the frame at strain 0.5, before the flip) it is 7.9 d wide. The
    frame's magnetic energy then sums pairs to half that width, and the summary says so."""
    from mrlammps.scene.load import load_scene
    from mrlammps.simulate import run_scene

    scene = load_scene(None, ["system.n_particles=130", "field.H_kA_per_m=171", "run.time_s=0.005",
                              "run.dump_frames=10"])
    assert run_scene(scene, tmp_path / "run").ok
    frames = an.analyze_run(tmp_path / "run", plot=False)
    assert len(frames) == 11 and frames["magnetic_energy_per_particle_J"].notna().all()
    summary = json.loads((tmp_path / "run" / "structure_summary.json").read_text())
    assert "sums pairs to 3.9" in summary["energy_cutoff_note"]
