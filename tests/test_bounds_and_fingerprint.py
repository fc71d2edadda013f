"""The a-priori time-step bounds against values worked out by hand from docs/model.md ("Time
step"), and the engine fingerprint (the key of reusable sweep runs) against edits of the
templates and the plugin sources. No LAMMPS run."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest

import mrlammps

from mrlammps.model.derived import derive
from mrlammps.model.timestep import (
    choose_timestep,
    contact_bound_from_overlap,
    dipole_every_steps,
    timestep_bounds,
)
from mrlammps.scene.load import load_scene

MU0 = 4e-7 * math.pi


def hand_bounds(d, E, nu, h_d, Ms, eta, phi, n, gdot, rolling_ratio=None):
    """docs/model.md, "Time step", written out for the saturated law (m = Ms V_p)."""
    vp = math.pi * d**3 / 6
    m = Ms * vp
    F0 = 3 * MU0 * m**2 / (4 * math.pi * d**4)
    ch = (1 + 5.81 * phi) / (1 - phi) ** 3 + 0.48 * phi ** (1 / 3) / (1 - phi) ** 4
    xi = 3 * math.pi * eta * d * ch
    xi_r = math.pi * eta * d**3 * ch
    L = (n * vp / phi) ** (1 / 3)
    f = 10 * max(F0, xi * gdot * L**2 / (8 * d))
    K = (2 / 3) * E / (1 - nu**2) * math.sqrt(h_d * d)  # F_n = K delta^1.5, h = h_d d
    out = {
        "contact stiffness": 0.5 * xi / (1.5 * K ** (2 / 3) * f ** (1 / 3)),
        "dipolar motion": 0.01 * d * xi / F0,
        "shear strain per step": 1e-3 / gdot,
    }
    if rolling_ratio is not None:
        kt = (2 / 7) * (4 / 3) * E / (1 - nu**2) * math.sqrt(h_d)  # Mindlin coefficient, Pa
        out["rolling/twisting stiffness"] = 0.5 * xi_r / (rolling_ratio * kt * d * (d / 4) ** 2)
    return out, K, xi, F0


@pytest.mark.parametrize("overrides, args", [
    ([], dict(d=300e-9, E=1e9, nu=0.25, h_d=0.01, Ms=200e3, eta=0.1, phi=0.1, n=400, gdot=100.0)),
    (["material.preset='Fe3O4@SiO2'", "material.asperity_height_d=0.1", "shear.rate_per_s=60",
      "system.volume_fraction=0.2", "system.n_particles=500"],
     dict(d=280e-9, E=70e9, nu=0.17, h_d=0.1, Ms=200e3, eta=0.1, phi=0.2, n=500, gdot=60.0)),
    (["friction.rolling_mu=0.2", "friction.rolling_stiffness=3.0"],
     dict(d=300e-9, E=1e9, nu=0.25, h_d=0.01, Ms=200e3, eta=0.1, phi=0.1, n=400, gdot=100.0, rolling_ratio=3.0)),
])
def test_timestep_bounds_against_hand_values(overrides, args):
    scene = load_scene(overrides=overrides)
    expected, K, xi, F0 = hand_bounds(**args)
    bounds = timestep_bounds(scene)
    assert set(bounds) == set(expected)
    for name, value in expected.items():
        assert bounds[name] == pytest.approx(value, rel=1e-9), name
    choice = choose_timestep(scene)
    assert choice.limited_by == min(expected, key=expected.get)
    assert choice.dt_s == pytest.approx(min(expected.values()), rel=1e-9)
    # dipole.every_steps = "auto": K = min(8, floor(dipolar / min(contact, strain))), at least 1
    room = expected["dipolar motion"] / min(expected["contact stiffness"], expected["shear strain per step"])
    assert dipole_every_steps(scene) == max(1, min(8, int(room)))


def test_rolling_stiffness_sets_the_step_when_it_is_stiff():
    # a rolling spring 50x the Mindlin one per d: its bound falls below the contact bound
    scene = load_scene(overrides=["friction.rolling_mu=0.2", "friction.rolling_stiffness=50.0"])
    expected, *_ = hand_bounds(d=300e-9, E=1e9, nu=0.25, h_d=0.01, Ms=200e3, eta=0.1, phi=0.1, n=400,
                               gdot=100.0, rolling_ratio=50.0)
    assert expected["rolling/twisting stiffness"] < expected["contact stiffness"]
    choice = choose_timestep(scene)
    assert choice.limited_by == "rolling/twisting stiffness"
    assert choice.dt_s == pytest.approx(expected["rolling/twisting stiffness"], rel=1e-9)


def test_adaptive_contact_bound_against_hand_values():
    """model.contact_bound_from_overlap: the Hertz stiffness at 2x the force of the largest
    overlap reached, at least 2 force units (F0 here), times 0.5."""
    scene = load_scene()
    dv = derive(scene)
    _, K, xi, F0 = hand_bounds(d=300e-9, E=1e9, nu=0.25, h_d=0.01, Ms=200e3, eta=0.1, phi=0.1, n=400, gdot=100.0)
    for overlap_d in (0.0, 1e-4, 3e-3, 2e-2):
        f = 2 * max(K * (overlap_d * 300e-9) ** 1.5, 2 * F0)
        expected = 0.5 * xi / (1.5 * K ** (2 / 3) * f ** (1 / 3))
        assert contact_bound_from_overlap(dv, overlap_d) == pytest.approx(expected, rel=1e-9), overlap_d
    # deeper overlaps never allow a longer step
    assert contact_bound_from_overlap(dv, 2e-2) < contact_bound_from_overlap(dv, 3e-3)


def test_engine_fingerprint_follows_template_and_plugin_sources(tmp_path):
    import mrlammps.deck.rendering as rendering
    from mrlammps.engine.environment import engine_fingerprint

    original = engine_fingerprint()
    package = Path(mrlammps.__file__).resolve().parent
    copy = tmp_path / "checkout" / "mrlammps"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(rendering.template_dir(), copy.parent / "templates")
    (copy.parent / "pyproject.toml").write_text("")  # a source checkout: templates/ beside the package
    templates, sources = copy.parent / "templates", copy / "engine" / "plugin"
    assert engine_fingerprint(copy) == original  # the same files: the same key

    deck = templates / "scene.lmp.j2"
    deck.write_text(deck.read_text().replace("neigh_modify    every 1", "neigh_modify    every 2"))
    after_template = engine_fingerprint(copy)
    assert after_template != original

    cpp = next(p for p in sorted(sources.iterdir()) if p.suffix == ".cpp")
    cpp.write_text(cpp.read_text() + "\n// a changed plugin source\n")
    after_plugin = engine_fingerprint(copy)
    assert after_plugin not in (original, after_template)

    (sources / "notes.txt").write_text("not a source")  # files that are not sources do not count
    assert engine_fingerprint(copy) == after_plugin


def test_a_scene_held_together_by_van_der_waals_alone_bounds_dt_by_that_force():
    """docs/model.md: the contact bound's force is 10 max(F0, F_chain, F_vdW); no test had a
    scene where F_vdW is the largest (an audit found the hand values leave it out). No field, no
    shear, A = 1e-19 J: F_vdW = A d^6 / (6 R^3 (R^2 - d^2)^2) at R = 1.01 d, written out here."""
    s = load_scene(None, ["field.H_kA_per_m=0", "shear.rate_per_s=0", "material.hamaker_J=1e-19"])
    d, E, nu, h_d = (s.material.diameter_m, s.material.youngs_modulus_Pa, s.material.poisson_ratio,
                     s.material.asperity_height_d)
    A, r = 1e-19, 1.01 * d
    f_vdw = A * d**6 / (6 * r**3 * (r**2 - d**2) ** 2)
    phi = s.system.volume_fraction
    ch = (1 + 5.81 * phi) / (1 - phi) ** 3 + 0.48 * phi ** (1 / 3) / (1 - phi) ** 4
    xi = 3 * math.pi * s.fluid.viscosity_Pa_s * d * ch
    K = (2 / 3) * E / (1 - nu**2) * math.sqrt(h_d * d)
    f = 10 * f_vdw
    bounds = timestep_bounds(s)
    assert bounds["contact stiffness"] == pytest.approx(0.5 * xi / (1.5 * K ** (2 / 3) * f ** (1 / 3)), rel=1e-9)
    assert "dipolar motion" not in bounds and "shear strain per step" not in bounds
