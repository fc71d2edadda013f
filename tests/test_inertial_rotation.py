"""Inertial rotation (issue #22 item 2): spheres that turn by their real moment of inertia with
no rotational drag (kinetics.rotation = "inertial", what fix nve/sphere beside a translational
fix viscous gives), against hand values and real LAMMPS runs."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys

import numpy as np
import pytest
from test_rotation import far_pair

from mrlammps.model.derived import derive
from mrlammps.model.timestep import (
    MINDLIN_RATIO,
    contact_bound_from_overlap,
    contact_law,
    timestep_bounds,
)
from mrlammps.scene.load import SceneError
from mrlammps.simulate import run_scene

IRON = 7870.0  # kg/m^3


def inertial(extra: dict | None = None) -> dict:
    out = {"kinetics": {"rotation": "inertial"}, "material": {"density_kg_per_m3": IRON}}
    for key, value in (extra or {}).items():
        out[key] = {**out.get(key, {}), **value}
    return out


def test_the_moment_of_inertia_is_that_of_a_solid_sphere(make_scene):
    dv = derive(make_scene(inertial()))
    d = 300e-9
    mass = IRON * math.pi * d**3 / 6
    assert dv.inertia == pytest.approx(0.4 * mass * (d / 2) ** 2, rel=1e-12)  # (2/5) m R^2
    # reduced: torque F_u d over angular acceleration 1 / t_u^2
    assert dv.inertia_red() == pytest.approx(dv.inertia / (dv.force_unit * d * dv.time_unit**2), rel=1e-12)
    assert derive(make_scene()).inertia is None


def test_a_constant_torque_spins_a_free_sphere_up_at_T_over_I_and_nothing_slows_it(make_scene, live_deck, by_id):
    """A torque T = p x E on each moment (fix efield on point dipoles, no charge) accelerates a
    free sphere: after n steps omega_y = n dt p E / I exactly (symplectic Euler of a constant
    torque), with no drag and no flow; without the torque omega stays as it is."""
    scene = make_scene(inertial({"field": {"H_kA_per_m": 34.0}, "run": {"timestep_s": 1e-9, "time_s": 1e-9}}))
    dv = derive(scene)
    dt = 1e-9 / dv.time_unit
    E, n = 0.01, 7
    lmp, _ = live_deck(scene, far_pair(scene), then=f"fix torque all efield {E} 0.0 0.0\nrun {n}")
    p = by_id(lmp, "mu")[:, 2]
    w = by_id(lmp, "omega")
    np.testing.assert_allclose(w[:, 1], n * dt * p * E / dv.inertia_red(), rtol=1e-9)
    np.testing.assert_allclose(w[:, [0, 2]], 0.0, atol=1e-12 * abs(w[:, 1]).max())
    # a setup (every `run` chunk) does not advance omega; free spinning keeps it, step after step
    lmp.commands_string("unfix torque\nrun 0\nrun 5")
    np.testing.assert_allclose(by_id(lmp, "omega"), w, rtol=1e-12)


def test_unequal_spheres_turn_by_their_own_moment_of_inertia(make_scene, live_deck, by_id):
    """A 200 and a 400 nm sphere under the same field torque per moment: p_i x E with
    p_i ~ d_i^3 over I_i = I (d_i / d)^5 (m d^2 / 10 with m ~ d^3): after n steps omega_y =
    n dt p_i E / I_i, so the small sphere spins 4x faster than the large one."""
    from test_polydisperse import dimer

    scene = dimer(make_scene, {"field": {"H_kA_per_m": 34.0}, "kinetics": {"rotation": "inertial"},
                               "material": {"density_kg_per_m3": IRON}, "run": {"timestep_s": 1e-9, "time_s": 1e-9}})
    dv = derive(scene)
    half = dv.box_edge_red / 2
    lmp, _ = live_deck(scene, np.array([[0.3, half, half], [0.3 + half, half, half]]),
                       then="fix torque all efield 0.01 0.0 0.0\nrun 5")
    ratio = np.array([200e-9, 400e-9]) / dv.d
    p = by_id(lmp, "mu")[:, 2]
    w = by_id(lmp, "omega")[:, 1]
    np.testing.assert_allclose(w, 5 * (1e-9 / dv.time_unit) * p * 0.01 / (dv.inertia_red() * ratio**5), rtol=1e-9)
    assert w[0] / w[1] == pytest.approx(4.0, rel=1e-9)


def dumped_omega_y(path) -> np.ndarray:
    """frames x atoms: omega_y of each ITEM: ATOMS block (id omegay, sorted by id)."""
    blocks = path.read_text().split("ITEM: ATOMS id omegay\n")[1:]
    return np.array([[float(line.split()[1]) for line in block.splitlines()[:2]] for block in blocks])


def test_two_touching_spheres_set_spinning_ring_at_the_damped_frequency_of_their_stuck_spring(
        make_scene, live_deck, by_id, tmp_path):
    """Two spheres held head to tail by their moments (along z), set spinning about y at the
    same omega: the stuck Mindlin spring s (k_t = (2/7) K sqrt(delta) at their overlap) turns
    them back, I d omega/dt = -R k_t s on each, while it also pulls their centres apart along x
    against the Stokes drag, v = -+k_t s / xi: s'' + (2 k_t / xi) s' + (2 R^2 k_t / I) s = 0, a
    damped oscillator. Its half period pi / w_d and the decay of each half swing exp(-gamma pi /
    (2 w_d)) against the hand values: a missing factor 2 in w0 or gamma moves them by 40 %."""
    dt = 1e-10
    scene = make_scene(inertial({"field": {"H_kA_per_m": 171.0, "multibody_correction": False},
                                 "friction": {"mu": 10.0}, "run": {"timestep_s": dt, "time_s": dt}}))
    dv = derive(scene)
    lmp, _ = live_deck(scene, np.array([[4.0, 4.0, 3.5], [4.0, 4.0, 4.499]]), then="run 20000")  # settle
    z = by_id(lmp, "x")[:, 2]
    delta = (1 - abs(z[1] - z[0])) * dv.d
    assert 0.0005 * dv.d < delta < 0.01 * dv.d  # pressed together by the moments, a Hertz overlap
    k_t = MINDLIN_RATIO * dv.k_hertz * math.sqrt(delta)
    R = dv.d / 2
    w0, gamma = math.sqrt(2 * R**2 * k_t / dv.inertia), 2 * k_t / dv.drag
    w_d = math.sqrt(w0**2 - gamma**2 / 4)
    # a swing whose spring force stays at 1 % of the normal one: far below Coulomb's mu F_n
    w_start = 0.01 * dv.k_hertz * delta**1.5 * w0 / (2 * R * k_t)
    w_red = float(w_start * dv.time_unit)
    dump = tmp_path / "omega.txt"
    lmp.commands_string(f"set atom 1 omega 0.0 {w_red!r} 0.0\nset atom 2 omega 0.0 {w_red!r} 0.0\n"
                        f"dump w all custom 1 {dump} id omegay\ndump_modify w sort id format float %.15g\nrun 3000")
    w = dumped_omega_y(dump) / dv.time_unit
    np.testing.assert_allclose(w[:, 0], w[:, 1], rtol=1e-12)  # the pair turns as one
    assert w[0, 0] == pytest.approx(w_start, rel=1e-12)
    t = np.arange(len(w)) * dt
    w = w[:, 0]
    cross = np.flatnonzero(np.sign(w[1:]) != np.sign(w[:-1]))
    assert len(cross) >= 8  # 3000 steps hold about 5 periods
    at = t[cross] - w[cross] * dt / (w[cross + 1] - w[cross])
    np.testing.assert_allclose(np.diff(at), math.pi / w_d, rtol=0.01)
    swings = np.array([np.abs(w[a:b]).max() for a, b in itertools.pairwise(cross)])
    np.testing.assert_allclose(swings[1:] / swings[:-1], math.exp(-gamma * math.pi / (2 * w_d)), rtol=1e-3)


def test_a_sheared_sphere_alone_does_not_turn_with_the_flow(make_scene, live_deck, by_id):
    """No rotational drag: the flow's vorticity exerts no torque (overdamped would give gdot/2)."""
    scene = make_scene(inertial({"shear": {"rate_per_s": 100.0}, "run": {"timestep_s": 1e-8, "time_s": 1e-7}}))
    lmp, _ = live_deck(scene, far_pair(scene), then="run 10")
    np.testing.assert_array_equal(by_id(lmp, "omega"), 0.0)


def test_the_step_is_bounded_by_the_rotational_oscillation_of_a_stuck_spring(make_scene):
    """Two touching spheres that turn freely: I d omega/dt = -R k_t xi, d xi/dt = 2 R omega, so
    w0 = sqrt(2 k_t R^2 / I) and dt = 0.5 / sqrt(2) / w0 (a close-packed sphere's w is 2.8 w0), with
    k_t = (2/7) F / delta at the expected force."""
    scene = make_scene(inertial({"field": {"H_kA_per_m": 171.0}, "friction": {"mu": 2.5}}))
    dv = derive(scene)
    bounds = timestep_bounds(scene, dv)
    none = timestep_bounds(make_scene({"field": {"H_kA_per_m": 171.0}, "friction": {"mu": 2.5}}))
    f = 10 * dv.F0  # EXPECTED_FORCE_FACTOR x F0 at this field (the viscous chain force is far smaller)
    delta = (f / dv.k_hertz) ** (2 / 3)
    k_t = (2 / 7) * f / delta
    R = dv.d / 2
    w0 = math.sqrt(2 * k_t * R**2 / dv.inertia)
    assert bounds["rotational inertia"] == pytest.approx(0.5 / math.sqrt(2) / w0, rel=1e-9)
    assert bounds["contact stiffness"] == pytest.approx(none["contact stiffness"], rel=1e-12)
    assert bounds["rotational inertia"] < bounds["contact stiffness"] / 10  # iron spheres: ~30x shorter
    # the adaptive bound applies the same law at the overlap reached (Mindlin at the margin's force)
    law = contact_law(scene, dv)
    overlap = 0.01
    f_est = 2.0 * dv.k_hertz * (overlap * dv.d) ** 1.5
    d_est = (f_est / dv.k_hertz) ** (2 / 3)
    expected = 0.5 / math.sqrt(2) * math.sqrt(dv.inertia / (2 * R**2) / (MINDLIN_RATIO * f_est / d_est))
    assert contact_bound_from_overlap(dv, overlap, law) == pytest.approx(expected, rel=1e-9)
    # lighter spheres turn faster: the bound goes as sqrt(rho)
    light = make_scene(inertial({"field": {"H_kA_per_m": 171.0}, "friction": {"mu": 2.5},
                                 "material": {"density_kg_per_m3": IRON / 4}}))
    assert timestep_bounds(light)["rotational inertia"] == pytest.approx(bounds["rotational inertia"] / 2, rel=1e-9)
    # without friction no tangential spring turns them: no bound
    assert "rotational inertia" not in timestep_bounds(make_scene(inertial({"field": {"H_kA_per_m": 171.0}})))


def test_a_frictional_suspension_of_inertial_spheres_runs_stably_under_shear(make_scene, tmp_path):
    scene = make_scene(inertial({"field": {"H_kA_per_m": 34.0}, "friction": {"mu": 2.0},
                                 "shear": {"rate_per_s": 100.0},
                                 "system": {"n_particles": 150, "volume_fraction": 0.1}, "dipole": {"cutoff_d": 3.0},
                                 "run": {"time_s": 0.0005}}))
    result = run_scene(scene, tmp_path / "inertial", progress=False)
    assert result.status == "completed", result.summary.get("error")
    ts = result.timeseries
    assert np.isfinite(ts["tau_plate_total_Pa"]).all()
    assert (ts["contact_number"].iloc[-5:] > 0).all()  # contacts formed: their springs turned the spheres
    timestep = result.summary["timestep"]
    assert timestep["limited_by"] == "rotational inertia"
    dv = derive(scene)
    # the adaptive step never exceeds the inertial bound at zero overlap
    assert timestep["dt_max_s"] <= contact_bound_from_overlap(dv, 0.0, contact_law(scene, dv)) * (1 + 1e-9)
    assert ts["max_overlap_d"].max() < 0.05  # no runaway: the step held the contacts


def test_inertial_rotation_needs_a_density_and_no_drag_or_rolling_springs(make_scene):
    with pytest.raises(SceneError, match="material.density_kg_per_m3"):
        make_scene({"kinetics": {"rotation": "inertial"}})
    with pytest.raises(SceneError, match="rotational_drag_factor = 2 .*inertial"):
        make_scene(inertial({"kinetics": {"rotational_drag_factor": 2.0}}))
    with pytest.raises(SceneError, match="rolling_mu.*'inertial'"):
        make_scene(inertial({"friction": {"mu": 0.5, "rolling_mu": 0.1}}))
    with pytest.raises(SceneError, match="density_kg_per_m3"):
        make_scene(inertial({"material": {"density_kg_per_m3": 50.0}}))
    proc = subprocess.run([sys.executable, "-m", "mrlammps.cli", "validate", "--set", "kinetics.rotation=inertial"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "material.density_kg_per_m3" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_a_density_enters_the_scene_hash_only_where_it_acts(make_scene):
    """Unset keeps existing hashes; a density with rotation 'none' or 'overdamped' changes no
    physics, so no hash (a sweep setting it beside a rotation axis keeps its runs' keys); with
    inertial rotation every density is its own scene."""
    plain = make_scene({"kinetics": {"rotation": "none"}})
    assert plain.content_hash() == make_scene({"kinetics": {"rotation": "none"},
                                               "material": {"density_kg_per_m3": None}}).content_hash()
    for rotation in ("none", "overdamped"):
        bare = make_scene({"kinetics": {"rotation": rotation}})
        dense = make_scene({"kinetics": {"rotation": rotation}, "material": {"density_kg_per_m3": IRON}})
        assert bare.content_hash() == dense.content_hash()
    assert make_scene(inertial()).content_hash() != make_scene(
        inertial({"material": {"density_kg_per_m3": IRON / 2}})).content_hash()


@pytest.mark.parametrize("mindlin", ["capped", "uncapped"])
def test_under_the_cap_the_adaptive_bound_covers_the_stiffest_spring_passed(make_scene, mindlin):
    """With the normal-force cap, the capped Mindlin spring k_t = (2/7) min(K delta^1.5, F_cap) /
    delta is stiffest at the cap overlap and softer beyond it. Every contact pushed deeper passes
    the cap overlap, so the bound after a deep overlap must hold there: 0.34 d (the depth the
    literal preset reached through the cap) gave a step 6.8x the stuck pair's bound at the cap
    overlap (dt w0 = 2.4 > 2, unstable). And at small overlaps the force is taken at least
    MIN_FORCE_FACTOR force units, as without the cap (the cap branch had no floor: 1.9e-7 s at
    overlap 0, 90x the a-priori rotational-inertia bound)."""
    from mrlammps.model.timestep import FORCE_MARGIN, MIN_FORCE_FACTOR, inertial_bound  # noqa: PLC0415

    s = make_scene(inertial({"kinetics": {"normal_force_cap": 10.0, "mindlin_stiffness": mindlin},
                             "field": {"H_kA_per_m": 171.0}, "friction": {"mu": 2.5}}))
    dv = derive(s)
    law = contact_law(s, dv)
    k = dv.smallest_k_hertz
    d_cap = (law.cap_N / k) ** (2 / 3)
    at_cap = inertial_bound(law.rotational_mass_kg, MINDLIN_RATIO * k * math.sqrt(d_cap))
    for overlap_d in (0.02, 0.05, 0.1, 0.34):
        bound = contact_bound_from_overlap(dv, overlap_d, law)
        if mindlin == "capped":  # the cap overlap is passed: the bound there, not at the deepest overlap
            assert bound == pytest.approx(at_cap, rel=1e-9), overlap_d
        else:  # uncapped Mindlin stiffens with the overlap: the bound at the margin's overlap
            deep = FORCE_MARGIN ** (2 / 3) * overlap_d * dv.d
            assert bound == pytest.approx(inertial_bound(law.rotational_mass_kg, MINDLIN_RATIO * k * math.sqrt(deep)),
                                          rel=1e-9), overlap_d
    # small overlaps: the force of MIN_FORCE_FACTOR force units, with the margin
    f_floor = FORCE_MARGIN * MIN_FORCE_FACTOR * dv.force_unit
    delta_floor = (f_floor / k) ** (2 / 3)
    floor = inertial_bound(law.rotational_mass_kg, MINDLIN_RATIO * k * math.sqrt(min(delta_floor, d_cap)))
    assert contact_bound_from_overlap(dv, 0.0, law) == pytest.approx(floor, rel=1e-9)
    assert contact_bound_from_overlap(dv, 0.0, law) <= 1.5 * timestep_bounds(s, dv)["rotational inertia"]


def test_a_density_that_acts_on_nothing_is_said_so(tmp_path):
    """material.density_kg_per_m3 acts on inertial rotation only; a run that sets it with
    another rotation (a matrix whose base sets it beside a rotation axis) says so in its notes,
    so no one reads the density as part of that run's physics."""
    from mrlammps.scene.load import load_scene  # noqa: PLC0415

    scene = load_scene(None, ["system.n_particles=60", "dipole.cutoff_d=3.0", "run.time_s=0.0002",
                              "run.dump_frames=0", f"material.density_kg_per_m3={IRON}"])
    run = run_scene(scene, tmp_path / "run")
    assert run.ok
    note = next((n for n in run.summary["notes"] if "density_kg_per_m3" in n), "")
    assert "unused" in note and "inertial" in note
    plain = run_scene(load_scene(None, ["system.n_particles=60", "dipole.cutoff_d=3.0", "run.time_s=0.0002",
                                        "run.dump_frames=0"]), tmp_path / "plain")
    assert not any("density" in n for n in plain.summary["notes"])
