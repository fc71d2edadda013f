"""Polydisperse spheres (docs/model.md, "Polydispersity"): a bidisperse dimer's forces on the real
engine against hand values, the drag of unequal spheres, the time-step bound of the smallest
sphere, a log-normal sample, the unchanged monodisperse deck, and bad inputs.

Hand values are written out here from docs/model.md, not taken from the package.
"""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mrlammps.deck.build import build_deck
from mrlammps.model.derived import derive
from mrlammps.model.hamaker import (
    hamaker_energy,
    hamaker_energy_pair,
    hamaker_force,
    hamaker_force_pair,
)
from mrlammps.model.timestep import timestep_bounds
from mrlammps.scene.load import SceneError, load_scene

MU0 = 4e-7 * math.pi
D1, D2 = 200e-9, 400e-9  # the dimer's diameters, m
DATA = Path(__file__).parent / "data"


def dimer(make_scene, extra: dict | None = None):
    """Two spheres of 200 and 400 nm (kind = "list": sphere 1 is the small one)."""
    from conftest import BASE_SCENE, _merge

    from mrlammps.scene.load import scene_from_dict

    data = _merge(BASE_SCENE, {"material": {"size_distribution": {"kind": "list", "diameters_m": [D1, D2]}},
                               "system": {"volume_fraction": 0.001}})
    data = _merge(data, extra or {})
    del data["material"]["diameter_m"]  # the distribution gives the diameters
    return scene_from_dict(data, "bidisperse dimer")


def axis_pair(scene, r_m: float, axis: int) -> np.ndarray:
    """Positions (units of the reference d) of sphere 1 below / left of sphere 2 at distance r."""
    dv = derive(scene)
    a = np.full(3, dv.box_edge_red / 2 - r_m / dv.d / 2)
    b = a.copy()
    b[axis] += r_m / dv.d
    return np.array([a, b])


def d_ref(d1: float = D1, d2: float = D2) -> float:
    """The reduced length of a polydisperse scene: D[4,3] = sum d^4 / sum d^3."""
    return (d1**4 + d2**4) / (d1**3 + d2**3)


# ------------------------------------------------------------------------- dipoles


@pytest.mark.parametrize("correction", [False, True], ids=["cm-off", "cm-mean-diameter"])
def test_unequal_dipoles_head_to_tail(make_scene, live_deck, by_id, correction):
    """Head to tail along z: attraction 3 mu0 m1 m2 / (2 pi r^4), m_i = Ms pi d_i^3 / 6; with c_m,
    the correction at r / ((d1 + d2)/2), the pair's mean diameter (docs/model.md)."""
    scene = dimer(make_scene, {"field": {"H_kA_per_m": 34.0, "multibody_correction": correction}})
    r = 1.2 * (D1 + D2) / 2
    lmp, deck = live_deck(scene, axis_pair(scene, r, 2))
    f = by_id(lmp, "f") * deck.derived.force_unit
    ms = scene.material.saturation_magnetization_A_per_m
    m1, m2 = ms * math.pi * D1**3 / 6, ms * math.pi * D2**3 / 6
    expected = 3 * MU0 * m1 * m2 / (2 * math.pi * r**4)
    if correction:  # theta = 0, r / d_mean = 1.2
        expected *= 1 + (3 - 2 * 1.2) ** 2 * (0.6017 / (1 + math.exp((0 - 34.55) / 12.52)) - 0.2279)
    assert f[0] == pytest.approx([0, 0, expected], rel=1e-9, abs=1e-9 * expected), "sphere 1 pulled up to sphere 2"
    assert f[1] == pytest.approx([0, 0, -expected], rel=1e-9, abs=1e-9 * expected)
    mu = by_id(lmp, "mu")
    assert mu[1, 3] / mu[0, 3] == pytest.approx((D2 / D1) ** 3, rel=1e-12), "moments by volume"


# ---------------------------------------------------------------------------- Hertz


@pytest.mark.parametrize("delta_rel", [1e-3, 1e-2])
def test_unequal_hertz_contact(make_scene, live_deck, by_id, delta_rel):
    """F = k_n sqrt(R_eff delta) delta, R_eff = R1 R2 / (R1 + R2), k_n = (4/3) E/(1-nu^2) sqrt(h/d)
    with h/d the asperity height per reference d; contact at r = R1 + R2 (none just beyond)."""
    scene = dimer(make_scene, {"material": {"youngs_modulus_Pa": 5e9}})
    R1, R2 = D1 / 2, D2 / 2
    delta = delta_rel * (R1 + R2)
    lmp, deck = live_deck(scene, axis_pair(scene, R1 + R2 - delta, 0))
    f = by_id(lmp, "f") * deck.derived.force_unit
    m = scene.material
    kn = (4 / 3) * m.youngs_modulus_Pa / (1 - m.poisson_ratio**2) * math.sqrt(m.asperity_height_d)
    expected = kn * math.sqrt(R1 * R2 / (R1 + R2) * delta) * delta
    assert scene.material.diameter_m == pytest.approx(d_ref(), rel=1e-12)
    assert f[0, 0] == pytest.approx(-expected, rel=1e-6), f"Hertz push on the small sphere: {f[0, 0]} N vs {-expected} N"
    assert f[1, 0] == pytest.approx(expected, rel=1e-6)

    lmp2, deck2 = live_deck(scene, axis_pair(scene, (R1 + R2) * (1 + 1e-4), 0))
    np.testing.assert_array_equal(by_id(lmp2, "f"), 0.0)  # apart: no contact, no other force


# ----------------------------------------------------------------- van der Waals


def test_general_hamaker_form():
    """Two-sphere Hamaker: -dU/dr of the energy (numerically), the equal-sphere form at a = b."""
    a, b = 0.3, 0.7
    r = np.array([1.02, 1.1, 1.3, 1.5])
    h = 1e-6
    numeric = -(hamaker_energy_pair(r + h, a, b) - hamaker_energy_pair(r - h, a, b)) / (2 * h)
    np.testing.assert_allclose(hamaker_force_pair(r, a, b), numeric, rtol=1e-6)
    np.testing.assert_allclose(hamaker_energy_pair(r, 0.5, 0.5), hamaker_energy(r), rtol=1e-12)
    np.testing.assert_allclose(hamaker_force_pair(r, 0.5, 0.5), hamaker_force(r), rtol=1e-12)


@pytest.mark.parametrize("gap", [1.1, 1.3])
def test_unequal_hamaker_force(make_scene, live_deck, by_id, gap):
    """The LAMMPS force of the size-class table at r = gap (R1 + R2) against the analytic
    derivative F = (A/6) 64 a^3 b^3 r / ((r^2 - (a+b)^2)^2 (r^2 - (a-b)^2)^2), attractive."""
    A = 1e-19
    scene = dimer(make_scene, {"material": {"hamaker_J": A}})
    a, b = D1 / 2, D2 / 2
    r = gap * (a + b)
    lmp, deck = live_deck(scene, axis_pair(scene, r, 0))
    f = by_id(lmp, "f") * deck.derived.force_unit
    expected = A / 6 * 64 * a**3 * b**3 * r / ((r**2 - (a + b) ** 2) ** 2 * (r**2 - (a - b) ** 2) ** 2)
    assert f[0, 0] == pytest.approx(expected, rel=2e-4), f"vdW pull on the small sphere: {f[0, 0]} N vs {expected} N"
    assert f[1, 0] == pytest.approx(-expected, rel=2e-4)
    equal_spheres = A * D1**6 / (6 * r**3 * (r**2 - D1**2) ** 2)  # the wrong (equal-sphere, d1) form differs
    assert abs(equal_spheres / expected - 1) > 0.1


# --------------------------------------------------------------------------- drag


def test_unequal_spheres_drift_at_F_over_xi_i(make_scene, live_deck, by_id):
    """Side by side (repulsion 3 mu0 m1 m2 / (4 pi r^4), equal and opposite), one step: each
    sphere moves F dt / xi_i with xi_i = 3 pi eta d_i c_h, so the small one twice as far."""
    dt = 1e-6
    scene = dimer(make_scene, {"field": {"H_kA_per_m": 34.0, "multibody_correction": False},
                               "run": {"timestep_s": dt, "time_s": dt}})
    r = 2.0 * (D1 + D2) / 2
    x0 = axis_pair(scene, r, 0)
    lmp, deck = live_deck(scene, x0, then="run 1")
    dx = (by_id(lmp, "x") - x0) * deck.derived.d
    ms = scene.material.saturation_magnetization_A_per_m
    m1, m2 = ms * math.pi * D1**3 / 6, ms * math.pi * D2**3 / 6
    force = 3 * MU0 * m1 * m2 / (4 * math.pi * r**4)
    phi = scene.system.volume_fraction
    c_h = (1 + 5.81 * phi) / (1 - phi) ** 3 + 0.48 * phi ** (1 / 3) / (1 - phi) ** 4
    xi1, xi2 = (3 * math.pi * scene.fluid.viscosity_Pa_s * d * c_h for d in (D1, D2))
    assert dx[0, 0] == pytest.approx(-force / xi1 * dt, rel=1e-6), "small sphere: -F dt / (3 pi eta d1 c_h)"
    assert dx[1, 0] == pytest.approx(force / xi2 * dt, rel=1e-6), "large sphere: F dt / (3 pi eta d2 c_h)"
    assert -dx[0, 0] / dx[1, 0] == pytest.approx(D2 / D1, rel=1e-6)


def test_free_unequal_spheres_follow_the_flow_and_spin_at_half_the_vorticity(make_scene, live_deck, by_id):
    """No forces: both sizes move with u(z) and (rotation overdamped) spin at gdot/2 about y."""
    scene = dimer(make_scene, {"shear": {"rate_per_s": 100.0}, "kinetics": {"rotation": "overdamped"},
                               "run": {"timestep_s": 1e-6, "time_s": 1e-6}})
    lmp, deck = live_deck(scene, axis_pair(scene, 4.0 * (D1 + D2), 0), then="run 1")
    w = by_id(lmp, "omega") / deck.derived.time_unit
    np.testing.assert_allclose(w[:, 1], 50.0, rtol=1e-9)


def test_rotational_drag_per_sphere(make_scene, live_deck, by_id):
    """A known torque T_i = p_i x E on each moment (LAMMPS fix efield, point dipoles, no
    charge) turns sphere i at omega_i = T_i / xi_r,i with xi_r,i = pi eta d_i^3 c_h, i.e.
    d_i^3 / 3 in reduced units: omega_y = 3 p_i E / d_i^3 (the same for both sizes here, since
    p_i is proportional to d_i^3; a common xi_r would spin the small one 8x slower)."""
    scene = dimer(make_scene, {"field": {"H_kA_per_m": 34.0}, "kinetics": {"rotation": "overdamped"},
                               "run": {"timestep_s": 1e-7, "time_s": 1e-7}})
    dv = derive(scene)
    x0 = axis_pair(scene, 0.5 * dv.box_edge, 0)  # half a box apart: beyond the 4 d dipole cut-off
    E = 0.01
    lmp, deck = live_deck(scene, x0, then=f"fix torque all efield {E} 0.0 0.0\nrun 1")
    mu = by_id(lmp, "mu")
    radius = by_id(lmp, "radius")
    w = by_id(lmp, "omega")
    expected = 3 * mu[:, 2] * E / (2 * radius) ** 3
    assert radius[1] / radius[0] == pytest.approx(2.0, rel=1e-12)
    np.testing.assert_allclose(w[:, 1], expected, rtol=1e-9)
    np.testing.assert_allclose(w[:, [0, 2]], 0.0, atol=1e-12 * abs(expected).max())


# ------------------------------------------------------------------------ time step


def test_smallest_sphere_sets_the_time_step(make_scene):
    """The contact bound of a pair of the smallest spheres, (d_min/d)^(2/3) of the reference
    pair's at the same force; the dipolar bound divided by 16 k^3/(1+k)^4 (k = d2/d1 = 2)."""
    poly = dimer(make_scene, {"field": {"H_kA_per_m": 34.0}})
    mono = make_scene({"material": {"diameter_m": d_ref()}, "field": {"H_kA_per_m": 34.0},
                       "system": {"volume_fraction": 0.001}})
    bp, bm = timestep_bounds(poly), timestep_bounds(mono)
    # same reference d and force scale; the box (viscous chain force) differs: compare at the
    # expected-force floor the dipoles set (10 F0 > the chain force in both)
    assert derive(poly).F0 == pytest.approx(derive(mono).F0, rel=1e-12)
    assert bp["contact stiffness"] / bm["contact stiffness"] == pytest.approx((D1 / d_ref()) ** (2 / 3), rel=1e-9)
    k = D2 / D1
    assert bp["dipolar motion"] / bm["dipolar motion"] == pytest.approx((1 + k) ** 4 / (16 * k**3), rel=1e-12)


# ---------------------------------------------------------------------- sampling


def test_lognormal_sample_recovers_median_and_sigma_g():
    """N = 2000 from median 300 nm, sigma_g 1.3 truncated at 3 sigma: the sample's median and
    geometric std within 3 standard errors (the truncated normal's std is 0.9865 sigma)."""
    from scipy.stats import truncnorm

    scene = load_scene(None, ['material.size_distribution = {kind = "lognormal", median_diameter_m = 300e-9, '
                              'geometric_std = 1.3}', "system.n_particles = 2000"])
    d = scene.sizes.diameters_m
    n, s = d.size, math.log(1.3)
    ln = np.log(d)
    se_median = 1.2533 * s / math.sqrt(n)
    assert abs(np.median(ln) - math.log(300e-9)) < 3 * se_median
    sd_expected = s * truncnorm.std(-3, 3)
    assert abs(ln.std(ddof=1) - sd_expected) < 3 * sd_expected / math.sqrt(2 * n)
    assert d.min() >= 300e-9 * 1.3**-3 * (1 - 1e-12) and d.max() <= 300e-9 * 1.3**3 * (1 + 1e-12)
    sizes = scene.sizes
    assert sizes.n_classes == 5 and sizes.class_error < math.exp(6 * s / 5) - 1  # within one ln-bin
    # the box holds the real volumes at the volume fraction
    dv = derive(scene)
    assert dv.box_edge**3 * scene.system.volume_fraction == pytest.approx(math.pi / 6 * (d**3).sum(), rel=1e-12)


def test_packing_without_overlap_at_the_real_diameters():
    scene = load_scene(None, ['material.size_distribution = {kind = "bidisperse", diameters_m = [200e-9, 500e-9], '
                              'number_fractions = [0.7, 0.3]}', "system.n_particles = 300",
                              "system.volume_fraction = 0.25", "field.H_kA_per_m = 0.0"])
    deck = build_deck(scene, "/nonexistent/mrlammps_plugin.so")
    spheres = deck.context["spheres"]
    pos = np.array([[float(s["x"]), float(s["y"]), float(s["z"])] for s in spheres])
    diam = np.array([float(s["diameter"]) for s in spheres])
    assert sorted({s["type"] for s in spheres}) == [1, 2]
    assert sum(diam < 0.7) == 210  # 0.7 x 300 small ones
    L = deck.derived.box_edge_red
    delta = pos[:, None, :] - pos[None, :, :]
    delta -= L * np.round(delta / L)
    dist = np.sqrt((delta**2).sum(-1)) + np.eye(len(diam)) * 1e9
    assert (dist >= 0.5 * (diam[:, None] + diam[None, :]) - 1e-12).all()
    assert "scale diameter" in deck.text and "create_box      2 box" in deck.text


# ----------------------------------------------------------- monodisperse unchanged


def test_monodisperse_default_deck_is_unchanged():
    """The default scene's deck and files, byte for byte as rendered at main 8eb18b9 (its contact
    pair since issue #23: mr/contact, the same hertz + mindlin law on a short list)."""
    deck = build_deck(load_scene(), "/opt/mrlammps/mrlammps_plugin.so")
    assert deck.text == (DATA / "default_scene_deck.lammps").read_text()
    files = {n: hashlib.sha256(t.encode()).hexdigest() for n, t in deck.files.items()}
    assert files == json.loads((DATA / "default_scene_deck_files.json").read_text())
    assert load_scene().content_hash() == "6330d3a318ed8987"
    assert "d_min" not in deck.derived.as_dict()
    assert "size_distribution" not in load_scene().resolved()["material"]  # the sweep run key's scene part


# --------------------------------------------------------------------- bad input

BAD = {
    "sigma_g below 1": ('{kind = "lognormal", median_diameter_m = 300e-9, geometric_std = 0.9}',
                        "material.size_distribution.geometric_std"),
    "fractions": ('{kind = "bidisperse", diameters_m = [2e-7, 4e-7], number_fractions = [0.5, 0.6]}',
                  "number_fractions"),
    "negative diameter": ('{kind = "list", diameters_m = [2e-7, -4e-7]}', "material.size_distribution.diameters_m"),
    "list length": ('{kind = "list", diameters_m = [2e-7, 4e-7, 3e-7]}', "system.n_particles"),
    "missing median": ('{kind = "lognormal", geometric_std = 1.2}', "median_diameter_m is required"),
    "foreign field": ('{kind = "bidisperse", diameters_m = [2e-7, 4e-7], number_fractions = [0.5, 0.5], '
                      'geometric_std = 1.2}', "geometric_std"),
    "ratio": ('{kind = "bidisperse", diameters_m = [2e-8, 4e-7], number_fractions = [0.5, 0.5]}',
              "at most 10"),
}


def _bad_scene(tmp_path: Path, case: str) -> Path:
    value = BAD[case][0]
    scene = tmp_path / f"{case.replace(' ', '_')}.toml"
    n = 2 if case == "list length" else 400
    scene.write_text(f'[material]\nsize_distribution = {value}\n[system]\nn_particles = {n}\nvolume_fraction = 0.0005\n'
                     '[field]\nH_kA_per_m = 0.0\n')
    return scene


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_size_distribution_is_refused_in_one_line(case, tmp_path, capsys):
    from mrlammps.cli.main import main

    assert main(["validate", str(_bad_scene(tmp_path, case))]) == 2
    out = capsys.readouterr()
    lines = (out.out + out.err).splitlines()
    # one problem: one line "error: SOURCE: problem"; several: one "  - " line each
    problems = [line for line in lines if line.strip().startswith("- ")] or [line for line in lines
                                                                          if line.startswith("error: ")]
    assert len(lines) == 1 and len(problems) == 1 and BAD[case][1] in problems[0], out.out + out.err


def test_bad_size_distribution_exit_code_from_the_command_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "mrlammps.cli", "validate", str(_bad_scene(tmp_path, "fractions"))],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stdout + proc.stderr
    assert "number_fractions" in proc.stdout + proc.stderr


def test_options_for_equal_spheres_only_are_refused():
    dist = 'material.size_distribution = {kind = "bidisperse", diameters_m = [2e-7, 4e-7], number_fractions = [0.5, 0.5]}'
    for extra, needle in [("field.mutual_induction = true", "field.mutual_induction"),
                          ("kinetics.normal_force_cap = 10", "kinetics.normal_force_cap"),
                          ("material.diameter_m = 3e-7", "material.diameter_m")]:
        with pytest.raises(SceneError) as err:
            load_scene(None, [dist, extra])
        assert any(needle in p for p in err.value.problems), err.value.problems


def test_diameter_csv_relative_to_the_scene_and_hashed(tmp_path):
    rng = np.random.default_rng(1)
    (tmp_path / "sizes.csv").write_text("diameter_m\n" + "\n".join(f"{x:.6g}" for x in rng.uniform(2e-7, 4e-7, 400)))
    (tmp_path / "s.toml").write_text('[material.size_distribution]\nkind = "list"\ndiameters_csv = "sizes.csv"\n'
                                    "[system]\nn_particles = 400\n")
    scene = load_scene(tmp_path / "s.toml")
    assert scene.sizes.diameters_m.size == 400 and scene.sizes.n_classes == 5
    h0 = scene.content_hash()
    (tmp_path / "sizes.csv").write_text("diameter_m\n" + "\n".join(["3e-7"] * 400))
    again = load_scene(tmp_path / "s.toml")
    assert again.content_hash() != h0 and again.sizes.n_classes == 1
    (tmp_path / "sizes.csv").write_text("d\n3e-7\n")
    with pytest.raises(SceneError) as err:
        load_scene(tmp_path / "s.toml")
    assert "diameter_m" in err.value.problems[0]


def test_a_run_keeps_its_own_copy_of_the_diameter_list(tmp_path):
    """As for a magnetization table: the run directory names its copy of the CSV, so the
    user's later edit changes neither the run's diameters nor its scene hash."""
    from mrlammps.record.rundir import write_resolved_scene

    rng = np.random.default_rng(2)
    (tmp_path / "sizes.csv").write_text("diameter_m\n" + "\n".join(f"{x:.6g}" for x in rng.uniform(2e-7, 4e-7, 400)))
    (tmp_path / "s.toml").write_text('[material.size_distribution]\nkind = "list"\ndiameters_csv = "sizes.csv"\n'
                                    "[system]\nn_particles = 400\n")
    scene = load_scene(tmp_path / "s.toml")
    key, diameters = scene.content_hash(), scene.sizes.diameters_m.copy()
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    write_resolved_scene(scene, run_dir)
    (tmp_path / "sizes.csv").write_text("diameter_m\n" + "\n".join(["3e-7"] * 400))
    again = load_scene(run_dir / "scene.toml")
    assert Path(again.material.size_distribution.diameters_csv) == (run_dir / "diameters.csv").resolve()
    assert again.content_hash() == key
    assert np.array_equal(again.sizes.diameters_m, diameters)


# ------------------------------------------------------------------- end to end


def test_polydisperse_run_reports_the_distribution(tmp_path, plugin_path):
    from conftest import BASE_SCENE, _merge

    from mrlammps.scene.load import scene_from_dict
    from mrlammps.simulate import run_scene

    data = _merge(BASE_SCENE, {
        "material": {"size_distribution": {"kind": "bidisperse", "diameters_m": [D1, D2],
                                           "number_fractions": [0.75, 0.25]}, "hamaker_J": 3e-20},
        "field": {"H_kA_per_m": 34.0}, "shear": {"rate_per_s": 100.0}, "kinetics": {"rotation": "overdamped"},
        "system": {"n_particles": 40, "volume_fraction": 0.015}, "run": {"time_s": 5e-6}})
    del data["material"]["diameter_m"]
    scene = scene_from_dict(data, "bidisperse run")
    result = run_scene(scene, tmp_path / "run", plugin_path=plugin_path, min_window_samples=2)
    assert result.ok, result.summary["error"]
    dist = result.summary["size_distribution"]
    assert dist["kind"] == "bidisperse" and dist["classes_number_fraction"] == [0.75, 0.25]
    n1, n2 = 30, 10
    assert dist["d_ref_m"] == pytest.approx((n1 * D1**4 + n2 * D2**4) / (n1 * D1**3 + n2 * D2**3), rel=1e-12)
    assert dist["vdw_class_diameter_error"] == 0.0
    assert any(n.startswith("polydisperse spheres: bidisperse") for n in result.summary["notes"])
    assert result.summary["derived"]["d_min"] == pytest.approx(D1)
    assert result.timeseries["max_overlap_d"].max() < 0.05  # stable: no blow-up from the packing


def test_the_example_is_valid_and_builds():
    scene = load_scene(Path(__file__).resolve().parents[1] / "examples" / "polydisperse.toml")
    assert scene.sizes.kind == "lognormal" and scene.sizes.n_classes == 5
    deck = build_deck(scene, "/opt/mrlammps/mrlammps_plugin.so")
    assert "create_box      5 box" in deck.text and deck.text.count("pair_coeff      ") == 15 + 2
