"""The normal-force cap and the per-step tangential spring (issues #5, #6): the package pair
style mr/contact against LAMMPS granular, against docs/model.md's formulas, through the deck and
through whole runs. Real LAMMPS; expected values are written out here by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mrlammps.deck.build import build_deck
from mrlammps.deck.errors import DeckError
from mrlammps.engine.lammps_loader import new_instance
from mrlammps.engine.sampler import read_contacts
from mrlammps.scene.load import load_scene
from mrlammps.simulate import run_scene

KN = 3000.0
KT = 2 / 7 * KN


def c_m_contact_head_to_tail() -> float:
    """c_m(r = d, theta = 0) of docs/model.md (Forces), written out."""
    return 1 + (3 - 2) ** 2 * (0.6017 / (1 + math.exp((0 - 34.55) / 12.52)) - 0.2279)


def hertz(delta: float, kn: float = KN) -> float:
    """LAMMPS hertz for two unit-diameter spheres: kn a delta, a = sqrt(delta / 4)."""
    return kn * math.sqrt(0.25 * delta) * delta


# ------------------------------------------------------------ raw two/three-sphere scripts


def _header(plugin_path: str, dt: float) -> str:
    return f"""
units           lj
dimension       3
boundary        p p p
atom_style      sphere
atom_modify     map array
newton          on
plugin          load {plugin_path}
region          box prism 0 6 0 6 0 6 0 0 0 units box
create_box      1 box
timestep        {dt!r}
"""


def _pair(style: str, coeff: str) -> str:
    return f"""
set             type 1 diameter 1.0
set             type 1 density 1.9
pair_style      {style}
pair_coeff      * * {coeff}
comm_modify     vel yes
neighbor        0.3 bin
neigh_modify    every 1 delay 0 check yes
compute         contacts all pair/local dist dx dy dz p1 p2 p3 cutoff radius
compute         pc all pressure NULL pair
thermo_style    custom step c_pc[1] c_pc[2] c_pc[3] c_pc[4] c_pc[5] c_pc[6]
thermo          1
"""


def _sorted(lmp, name: str, n: int) -> np.ndarray:
    ids = np.array(lmp.numpy.extract_atom("id")[:n])
    return np.array(lmp.numpy.extract_atom(name)[:n], dtype=float)[np.argsort(ids)]


def _sliding_cluster(plugin_path: str, style: str, coeff: str, steps: int) -> list[tuple]:
    """Three spheres pressed together, sheared, rotating (overdamped): the contacts slide,
    roll and turn. Returns (f, torque, contacts, pair virial) after every step."""
    lmp = new_instance()
    try:
        lmp.commands_string(
            _header(plugin_path, 2e-4)
            + """
create_atoms    1 single 3.0 3.0 2.5 units box
create_atoms    1 single 3.1 3.05 3.49 units box
create_atoms    1 single 3.9 3.0 2.6 units box
"""
            + _pair(style, coeff)
            + """
group           a id 1
group           b id 2
group           c id 3
fix             push_a a addforce 0.3 0.0 2.0
fix             push_b b addforce 0.0 0.1 -2.0
fix             push_c c addforce -0.6 0.0 0.0
fix             kinetics all mr/overdamped 1.0 0.3333333333333333 overdamped
fix             shear all deform 1 xz erate 0.5 remap v
run             0 post no
"""
        )
        out = []
        for _ in range(steps):
            lmp.command("run 1 post no")
            virial = np.array([lmp.get_thermo(f"c_pc[{k}]") for k in range(1, 7)])
            out.append((_sorted(lmp, "f", 3), _sorted(lmp, "torque", 3), read_contacts(lmp), virial))
        return out
    finally:
        lmp.close()


@pytest.mark.parametrize("mu", [0.5, 50.0], ids=["slipping", "sticking"])
def test_accumulated_uncapped_mr_contact_is_lammps_granular(plugin_path, mu):
    steps = 300
    ref = _sliding_cluster(plugin_path, "granular", f"hertz {KN!r} 0.0 tangential mindlin {KT!r} 0.0 {mu!r}", steps)
    got = _sliding_cluster(plugin_path, "mr/contact", f"{KN!r} {KT!r} {mu!r} 0 accumulated", steps)
    slipped = 0
    for (fa, ta, ca, wa), (fb, tb, cb, wb) in zip(ref, got):
        assert len(ca) == len(cb) == 2  # two contacts all along
        scale = np.abs(fa).max()
        np.testing.assert_allclose(fb, fa, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(tb, ta, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(cb, ca, rtol=0, atol=1e-9 * scale)  # dist, dx, F_t on i
        np.testing.assert_allclose(wb, wa, rtol=0, atol=1e-9 * np.abs(wa).max())
        # Coulomb clip reached? |F_t| = mu |F_n| with |F_n| = hertz(1 - dist)
        ft = np.linalg.norm(ca[:, 4:7], axis=1)
        fn = np.array([hertz(1 - r) for r in ca[:, 0]])
        assert (ft <= mu * fn * (1 + 1e-9)).all()
        slipped += int(np.isclose(ft, mu * fn, rtol=1e-9).any())
    assert np.abs(ref[-1][2][:, 4:7]).max() > 0.1  # friction really acts
    if mu < 1:
        assert slipped >= 10  # sliding at the Coulomb limit, truncating the history
    else:
        assert slipped == 0


# ------------------------------------------------------------------------ the cap


def _pair_at(plugin_path: str, coeff: str, separation: float, axis: int = 0) -> np.ndarray:
    lmp = new_instance()
    try:
        b = [3.0, 3.0, 3.0]
        b[axis] += separation
        lmp.commands_string(
            _header(plugin_path, 1e-4)
            + f"create_atoms 1 single 3.0 3.0 3.0 units box\ncreate_atoms 1 single {b[0]} {b[1]} {b[2]} units box\n"
            + _pair("mr/contact", coeff)
            + "run 0\n"
        )
        return _sorted(lmp, "f", 2)
    finally:
        lmp.close()


def test_cap_clips_the_normal_force_exactly_and_leaves_hertz_below(plugin_path):
    fcap = 5.0
    deep, shallow = 0.9, 0.99  # overlaps 0.1 d and 0.01 d
    assert hertz(1 - deep) > fcap > hertz(1 - shallow)
    f = _pair_at(plugin_path, f"{KN!r} {KT!r} 0.5 {fcap!r} accumulated", deep)
    assert f[0, 0] == pytest.approx(-fcap, rel=1e-14) and f[1, 0] == pytest.approx(fcap, rel=1e-14)
    assert np.abs(f[:, 1:]).max() == 0.0
    f = _pair_at(plugin_path, f"{KN!r} {KT!r} 0.5 {fcap!r} accumulated", shallow)
    assert f[1, 0] == pytest.approx(hertz(1 - shallow), rel=1e-12)
    uncapped = _pair_at(plugin_path, f"{KN!r} {KT!r} 0.5 0 accumulated", deep)
    assert uncapped[1, 0] == pytest.approx(hertz(1 - deep), rel=1e-12)


@pytest.mark.parametrize("correction", [True, False], ids=["cm-on", "cm-off"])
def test_deck_cap_is_c_cap_times_the_largest_dipolar_force(make_scene, live_deck, correction):
    """Through the package deck: two side-by-side spheres pressed to an overlap of 0.08 d;
    the contact virial (compute pressure ... pair/hybrid mr/contact) is r F_n / V with F_n
    = c_cap * 2 F0 c_m(d, 0) (reduced force unit F0)."""
    c_cap = 0.5
    scene = make_scene({"field": {"H_kA_per_m": 34.0, "multibody_correction": correction},
                        "kinetics": {"normal_force_cap": c_cap}})
    dv_edge = (2 * math.pi / 6 / scene.system.volume_fraction) ** (1 / 3)
    r = 0.92
    pos = np.array([[dv_edge / 2 - r / 2, dv_edge / 2, dv_edge / 2], [dv_edge / 2 + r / 2, dv_edge / 2, dv_edge / 2]])
    lmp, deck = live_deck(scene, pos)
    assert "mr/contact" in deck.text and "granular" not in deck.text
    fmax = 2 * (c_m_contact_head_to_tail() if correction else 1.0)
    cap = c_cap * fmax
    assert deck.derived.force_unit == pytest.approx(deck.derived.F0, rel=1e-15)
    hertz_here = (4 / 3) * scene.material.youngs_modulus_Pa / (1 - scene.material.poisson_ratio**2) * math.sqrt(
        scene.material.asperity_height_d) * deck.derived.d**2 / deck.derived.force_unit * math.sqrt(0.25 * (1 - r)) * (1 - r)
    assert hertz_here > cap
    boxlo, boxhi, *_ = lmp.extract_box()
    volume = np.prod(np.array(boxhi) - np.array(boxlo))
    w = np.array(lmp.numpy.extract_compute("pres_contact", 0, 1)[:6])
    assert w[0] * volume == pytest.approx(r * cap, rel=1e-12)
    assert np.abs(w[1:]).max() * volume < 1e-12


# -------------------------------------------------------------------- per-step spring


def _sliding_pair_per_step(plugin_path: str, mu: float, v: float, dt: float, steps: int):
    """Sphere 1 moves along x at speed v past sphere 2 (fixed), centres 0.99 d apart along z
    at the start; no rotation. Rows: (x1, x2, f1, contacts) after run 0 and each step."""
    lmp = new_instance()
    try:
        lmp.commands_string(
            _header(plugin_path, dt)
            + "create_atoms 1 single 3.0 3.0 3.0 units box\ncreate_atoms 1 single 3.0 3.0 3.99 units box\n"
            + _pair("mr/contact", f"{KN!r} {KT!r} {mu!r} 0 per-step")
            + f"""
group           a id 1
group           b id 2
velocity        a set {v!r} 0.0 0.0
fix             move_a a move linear {v!r} 0.0 0.0
fix             move_b b move linear 0.0 0.0 0.0
run             0 post no
"""
        )
        rows = []
        for k in range(steps + 1):
            if k:
                lmp.command("run 1 post no")
            rows.append((_sorted(lmp, "x", 2), _sorted(lmp, "f", 2), read_contacts(lmp)))
        return rows
    finally:
        lmp.close()


def _expected_per_step(x: np.ndarray, v: float, dt: float, mu: float) -> tuple[np.ndarray, float]:
    """docs/model.md (Decisions), per-step reading: tangential force on sphere 1, F_t = -k_t v_t dt with
    k_t = KT a, clipped at mu F_n; and F_n."""
    dx = x[0] - x[1]
    r = np.linalg.norm(dx)
    n = dx / r
    delta = 1 - r
    a = math.sqrt(0.25 * delta)
    vr = np.array([v, 0.0, 0.0])
    vt = vr - (vr @ n) * n
    ft = -KT * a * vt * dt
    fn = KN * a * delta
    if np.linalg.norm(ft) > mu * fn:
        ft *= mu * fn / np.linalg.norm(ft)
    return ft, fn


@pytest.mark.parametrize("mu, v, clipped", [(5.0, 2.0, False), (0.001, 2.0, True)], ids=["spring", "clip"])
def test_per_step_spring_is_k_t_v_t_dt_below_the_clip_and_mu_f_n_at_it(plugin_path, mu, v, clipped):
    dt = 1e-4
    for x, f, contacts in _sliding_pair_per_step(plugin_path, mu, v, dt, 20):
        ft, fn = _expected_per_step(x, v, dt, mu)
        dx = x[0] - x[1]
        n = dx / np.linalg.norm(dx)
        np.testing.assert_allclose(f[0], fn * n + ft, rtol=0, atol=1e-12 * fn)
        assert np.isclose(np.linalg.norm(ft), mu * fn, rtol=1e-12) == clipped
        # compute pair/local: the tangential force on atom i (dx = x_i - x_j)
        assert len(contacts) == 1
        sign = 1.0 if np.allclose(contacts[0, 1:4], dx) else -1.0
        np.testing.assert_allclose(sign * contacts[0, 4:7], ft, rtol=0, atol=1e-12 * fn)


def test_per_step_spring_scales_with_the_time_step(plugin_path):
    """At the same configuration and velocity, halving dt halves F_t below the clip (the
    accumulated spring would not care); at the clip it stays mu F_n."""
    for mu, v, ratio in [(5.0, 2.0, 0.5), (0.001, 2.0, 1.0)]:
        (_, f1, c1), = _sliding_pair_per_step(plugin_path, mu, v, 1e-4, 0)
        (_, f2, c2), = _sliding_pair_per_step(plugin_path, mu, v, 5e-5, 0)
        assert np.linalg.norm(c1[0, 4:7]) > 0
        np.testing.assert_allclose(c2[0, 4:7], ratio * c1[0, 4:7], rtol=1e-12)
        assert f2[0, 2] == pytest.approx(f1[0, 2], rel=1e-14)  # normal force unchanged


# ------------------------------------------------------------------ decks and whole runs

SMALL = ["system.n_particles=150", "run.time_s=0.001", "run.dump_frames=0"]


@pytest.mark.parametrize(
    "option",
    [None, "friction.spring='per-step'", "kinetics.normal_force_cap=10"],
    ids=["default", "per-step", "cap"],
)
def test_the_plugin_deck_uses_mr_contact(plugin_path, option):
    scene = load_scene(None, SMALL + ([option] if option else []))
    deck = build_deck(scene, plugin_path)
    text = deck.text
    assert "granular" not in text
    assert "pair_coeff      * * mr/contact " in text and "pair/hybrid mr/contact" in text
    assert text.index("mr/contact") > text.index("mr/dipole")  # contact pair_coeff last
    coeff = next(line for line in text.splitlines() if line.startswith("pair_coeff      * * mr/contact"))
    kn, kt, mu, fcap, spring = coeff.split()[4:]
    assert float(kt) == pytest.approx(2 / 7 * float(kn), rel=1e-15) and float(mu) == scene.friction.mu
    if option is None:  # granular's hertz + mindlin law, uncapped
        assert spring == "accumulated" and float(fcap) == 0.0
        plain = load_scene(None, SMALL + ["dipole.style='sf'", "field.multibody_correction=false",
                                          "kinetics.rotation='none'"])
        no_plugin = build_deck(plain, None).text  # the plain route: LAMMPS granular
        assert "granular hertz" in no_plugin and "pair/hybrid granular" in no_plugin
        assert "mr/contact" not in no_plugin
    elif "per-step" in option:
        assert spring == "per-step" and float(fcap) == 0.0
    else:
        assert spring == "accumulated"
        assert float(fcap) == pytest.approx(10 * 2 * c_m_contact_head_to_tail(), rel=1e-12)
    if option is not None:
        with pytest.raises(DeckError, match="plugin is not available"):
            build_deck(scene, None)


@pytest.mark.parametrize("option", ["friction.rolling_mu=0.1", "friction.twisting='marshall'"])
def test_rolling_and_twisting_resistance_use_granular(plugin_path, option):
    text = build_deck(load_scene(None, SMALL + [option]), plugin_path).text
    assert "granular hertz" in text and "mr/contact" not in text.replace("mr/contacts", "")


def test_cap_without_moments_is_refused():
    scene = load_scene(None, SMALL + ["kinetics.normal_force_cap=10", "field.H_kA_per_m=0"])
    with pytest.raises(DeckError, match="normal_force_cap"):
        build_deck(scene, "unused.so")


@pytest.mark.parametrize(
    "options",
    [["friction.spring='per-step'"], ["kinetics.normal_force_cap=10"]],
    ids=["per-step", "cap"],
)
def test_a_small_scene_runs_with_each_option(plugin_path, tmp_path, options):
    scene = load_scene(None, SMALL + options)
    result = run_scene(scene, tmp_path / "run", plugin_path=plugin_path)
    assert result.status == "completed", result.summary["error"]
    assert result.summary["contributions"] == ["magnetic", "vdw", "normal", "tangential"]
    ss = result.summary["steady_state"]
    for kind in ("plate", "xz", "paper"):
        for c in result.summary["contributions"] + ["total"]:
            assert np.isfinite(ss[f"tau_{kind}_{c}_Pa"]["mean"])
    assert (result.timeseries["contact_number"] > 0).any()
    assert np.abs(result.timeseries["tau_plate_tangential_Pa"]).max() > 0
    notes = " ".join(result.summary["notes"])
    assert ("time step" in notes) if "per-step" in options[0] else ("normal_force_cap" in notes)
    assert "mr/contact" in (tmp_path / "run" / "in.lammps").read_text()
