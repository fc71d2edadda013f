"""Long-range dipoles as a reference (issue #26 item 4; mrlammps.analyses.long_range).

LAMMPS's ewald/disp with pair lj/long/dipole/long sums point dipoles over the periodic images
in a triclinic box: checked against the analytic lattice sum of a simple cubic lattice of
aligned dipoles (the Lorentz value -2 pi p^2 / (3 a^3) per dipole with conducting boundaries),
in an upright box and in one tilted by a lattice spacing (the same lattice), and against the
direct sum of an isolated pair; the truncated sums' W_xz against the package's own Python
tensor; the cut-off table of a run's frames with its columns."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mrlammps.analyses.long_range import cutoff_table, dipole_sums
from mrlammps.model import stress
from mrlammps.scene.load import load_scene
from mrlammps.simulate import run_scene


def cubic_lattice(n: int, a: float, tilt: float):
    """n^3 sites of spacing a, moments 1 along z, folded into the box tilted by ``tilt`` in xz."""
    edge = n * a
    sites = np.array([[i * a + 0.1, j * a + 0.1, k * a + 0.1] for i in range(n) for j in range(n) for k in range(n)])
    low = sites[:, 2] * tilt / edge
    sites[:, 0] = low + np.mod(sites[:, 0] - low, edge)
    return sites, np.tile([0.0, 0.0, 1.0], (len(sites), 1)), (edge, edge, edge, 0.0, tilt, 0.0)


@pytest.mark.parametrize("tilt", [0.0, 2.0], ids=["upright", "tilted-by-a-spacing"])
def test_ewald_gives_the_lorentz_lattice_sum_in_a_triclinic_box(tilt):
    positions, moments, box = cubic_lattice(4, 2.0, tilt)
    sums = dipole_sums(positions, moments, box, method="ewald", cutoff_d=3.5)
    assert sums.energy_per_particle == pytest.approx(-2 * math.pi / 3 / 2.0**3, rel=1e-5)
    assert abs(sums.w_xz_per_volume) < 1e-12  # cubic symmetry: no shear stress
    # the truncated sum of the same lattice lacks the Lorentz (boundary) term: it is ~0
    assert abs(dipole_sums(positions, moments, box, method="cut", cutoff_d=3.5).energy_per_particle) < 0.02


def test_an_isolated_pair_is_the_same_by_every_method():
    positions = np.array([[10.0, 10.0, 10.0], [11.0, 10.0, 11.2]])
    moments = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    box = (30.0, 30.0, 30.0, 0.0, 3.0, 0.0)
    ewald = dipole_sums(positions, moments, box, method="ewald", cutoff_d=6.0)
    cut = dipole_sums(positions, moments, box, method="cut", cutoff_d=14.0)
    # the images 30 d away change the pair's numbers by a few 1e-3
    assert ewald.energy_per_particle == pytest.approx(cut.energy_per_particle, rel=1e-2)
    assert ewald.w_xz_per_volume == pytest.approx(cut.w_xz_per_volume, rel=1e-2)
    # the pair's energy per particle: (p^2 / r^3)(1 - 3 cos^2 theta) / 2, r^2 = 1 + 1.44
    r = math.sqrt(1 + 1.2**2)
    assert cut.energy_per_particle == pytest.approx(0.5 * (1 - 3 * (1.2 / r) ** 2) / r**3, rel=1e-9)
    # LAMMPS's W_xz of the cut sum is the package's Python tensor's
    tensor = stress.native_dipole_tensor("cut", positions, moments, box, 14.0, 30.0**3)
    assert cut.w_xz_per_volume == pytest.approx(tensor[0, 2], rel=1e-9)


def test_a_cutoff_beyond_half_the_box_is_refused():
    positions, moments, box = cubic_lattice(2, 2.0, 0.0)
    with pytest.raises(ValueError, match="below half the box"):
        dipole_sums(positions, moments, box, method="cut", cutoff_d=2.5)


def test_the_cutoff_table_of_a_run(tmp_path):
    scene = load_scene(None, ["system.n_particles=200", "field.H_kA_per_m=171", "run.time_s=0.004",
                              "run.dump_frames=2"])
    run = run_scene(scene, tmp_path / "run")
    assert run.ok
    table = cutoff_table(tmp_path / "run", frames=1, cutoffs_d=(2.0, 3.0, 4.0, 6.0))
    # box of 10.2 d: cut-offs to 4 d (6 d is beyond half the box and left out), two truncations
    assert sorted(set(table["cutoff_d"][table["method"] != "ewald"])) == [2.0, 3.0, 4.0]
    assert len(table) == 1 + 2 * 3
    ewald = table[table["method"] == "ewald"].iloc[0]
    assert ewald["tau_xz_error_relative"] == 0 and ewald["time_vs_ewald"] == 1
    cut = table[(table["method"] == "cut")].sort_values("cutoff_d")
    # the longer cut-off is closer to the Ewald stress, and the last is the plate reference
    errors = cut["tau_xz_error_relative"].abs().to_numpy()
    assert errors[-1] < errors[0]
    assert cut["tau_plate_vs_longest_cut_relative"].iloc[-1] == 0
    assert abs(cut["tau_xz_vs_longest_cut_relative"].iloc[-1]) < 1e-9  # LAMMPS's W_xz = the Python tensor's
    assert (table["net_transverse_moment"] < 1e-9).all()  # moments along the field (no induction)
