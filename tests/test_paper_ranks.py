"""The paper's ingredients on several MPI ranks (issue #22, item 1): the normal-force cap and
its capped Mindlin stiffness (pair mr/contact, whose contact history now follows the atoms
across ranks), mutual induction with moments gathered and solved over all ranks, and the run
through the cap (the adaptive step's contact bound, the health rules). Real LAMMPS, real
files; expected values are written out here by hand."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mrlammps.deck.build import build_deck
from mrlammps.engine.health import (
    MAX_STEP_DISPLACEMENT_D,
    PASS_THROUGH_OVERLAP_D,
    SimulationFailed,
    check_health,
)
from mrlammps.model.derived import derive, normal_force_cap_N
from mrlammps.model.timestep import ContactLaw, contact_bound_from_overlap, contact_law
from mrlammps.scene.load import load_scene

ROOT = Path(__file__).resolve().parent.parent
MPIRUN = shutil.which("mpirun", path=str(Path(sys.executable).parent)) or shutil.which("mpirun")
needs_mpirun = pytest.mark.skipif(MPIRUN is None, reason="mpirun not found (pip install 'lammps[mpi]')")

KN = 3000.0
KT = 2 / 7 * KN


def c_m_contact_head_to_tail() -> float:
    """c_m(r = d, theta = 0) of docs/model.md (Forces), written out."""
    return 1 + (3 - 2) ** 2 * (0.6017 / (1 + math.exp((0 - 34.55) / 12.52)) - 0.2279)


def _env() -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    for var in ("PMI_RANK", "PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "SLURM_STEP_NUM_TASKS"):
        env.pop(var, None)
    return env


def _mpi(ranks: int, script: str, *args: str) -> subprocess.CompletedProcess:
    cmd = [MPIRUN, "-np", str(ranks), sys.executable, str(ROOT / "tests" / script), *map(str, args)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:] + proc.stdout[-3000:]
    return proc


# --------------------------------------------- contact history across ranks (two spheres)

OMEGA = 0.05  # spin of both spheres about y: the contact point slides at OMEGA (R_1 + R_2) = OMEGA
DT, CHUNK, CHUNKS = 1e-3, 250, 24  # 6000 steps at speed 1: the pair travels once around the 6 d box
OVERLAP = 0.1


def _carried_pair(tmp_path: Path, plugin_path: str, ranks: int, style: str, newton: str, coeff: str) -> dict:
    out = tmp_path / f"{style.replace('/', '_')}-{newton}-{ranks}-{abs(hash(coeff))}.npz"
    _mpi(ranks, "mpi_contact_history.py", out, plugin_path, style, newton, OMEGA, CHUNK, CHUNKS, *coeff.split())
    return dict(np.load(out))


def _expected_carried_pair(fcap: float, mu: float, capped_mindlin: bool) -> tuple[np.ndarray, np.ndarray, float]:
    """Force and torque on atom 1 (the left sphere) after each chunk, docs/model.md: normal
    F_n = min(Hertz, cap) along -x; the Mindlin spring k_t = KT a (uncapped) or KT a F_n / F_hertz
    (capped) loads by OMEGA dt per step, F_t = min(k_t xi, mu F_n) along +z; torque -(n x F_t)
    (R - delta/2) with n = -x."""
    a = math.sqrt(0.25 * OVERLAP)
    f_hertz = KN * a * OVERLAP
    fn = min(f_hertz, fcap) if fcap > 0 else f_hertz
    k_t = KT * a * (fn / f_hertz if capped_mindlin else 1.0)
    steps = CHUNK * np.arange(1, CHUNKS + 1)
    ft = np.minimum(k_t * OMEGA * DT * steps, mu * fn)
    f = np.zeros((CHUNKS, 3))
    f[:, 0], f[:, 2] = -fn, ft
    torque = np.zeros((CHUNKS, 3))
    torque[:, 1] = -ft * (0.5 - OVERLAP / 2)
    return f, torque, fn


@needs_mpirun
@pytest.mark.parametrize("newton", ["on", "off"])
@pytest.mark.parametrize("mindlin", ["uncapped", "capped"])
def test_contact_history_follows_the_pair_across_ranks(tmp_path, plugin_path, newton, mindlin):
    """Two spheres in contact carried around the box across the rank boundary (x = 3) and the
    periodic one (x = 6), side by side: for part of the way their atoms are owned by different
    ranks. The tangential spring loads linearly (stick), with the capped k_t when asked, until
    mu times the *capped* normal force (slip), on 2 ranks exactly as on 1 and as written out.
    Without the history travelling with the atoms (and, newton on, from ghost to owner) the
    spring restarts from zero when the other rank takes the pair over."""
    fcap, mu = 15.0, 0.5
    coeff = f"{KN!r} {KT!r} {mu!r} {fcap!r} accumulated mindlin {mindlin}"
    two = _carried_pair(tmp_path, plugin_path, 2, "mr/contact", newton, coeff)
    one = _carried_pair(tmp_path, plugin_path, 1, "mr/contact", newton, coeff)
    f_exp, t_exp, fn = _expected_carried_pair(fcap, mu, mindlin == "capped")
    assert fn == fcap < KN * math.sqrt(0.25 * OVERLAP) * OVERLAP / 3  # the cap is what acts
    x1 = two["x"][:, 0, 0]
    assert (x1 > 3.0).any() and (x1 < 3.0).any() and (np.diff(x1) < 0).any(), "the pair crosses x = 3 and wraps"
    straddles = (two["x"][:, 0, 0] < 3.0) & (two["x"][:, 1, 0] > 3.0)
    assert straddles.any(), "test set-up: the two atoms must sit on different ranks for a while"
    for run in (one, two):
        np.testing.assert_allclose(run["f"][:, 0], f_exp, rtol=0, atol=1e-10 * fcap)
        np.testing.assert_allclose(run["f"][:, 1], -f_exp, rtol=0, atol=1e-10 * fcap)
        np.testing.assert_allclose(run["torque"][:, 0], t_exp, rtol=0, atol=1e-10 * fcap)
    stick = f_exp[:, 2] < mu * fcap * (1 - 1e-12)
    assert stick.sum() >= 3 and (~stick).sum() >= 3, "test set-up: both stick and slip are seen"
    np.testing.assert_array_equal(two["f"], one["f"])  # the same numbers on 1 and 2 ranks


@needs_mpirun
def test_mr_contact_without_cap_is_lammps_granular_on_two_ranks(tmp_path, plugin_path):
    mu = 0.5
    got = _carried_pair(tmp_path, plugin_path, 2, "mr/contact", "on", f"{KN!r} {KT!r} {mu!r} 0 accumulated")
    ref = _carried_pair(tmp_path, plugin_path, 2, "granular", "on",
                        f"hertz {KN!r} 0.0 tangential mindlin {KT!r} 0.0 {mu!r}")
    np.testing.assert_allclose(got["f"], ref["f"], rtol=0, atol=1e-12 * np.abs(ref["f"]).max())
    np.testing.assert_allclose(got["torque"], ref["torque"], rtol=0, atol=1e-12 * np.abs(ref["f"]).max())
    f_exp, _, _ = _expected_carried_pair(0.0, mu, False)
    np.testing.assert_allclose(got["f"][:, 0], f_exp, rtol=0, atol=1e-10 * np.abs(f_exp).max())


# ------------------------------------------------------- the cap through the package deck


def test_deck_cap_is_ten_times_the_head_to_tail_contact_force(make_scene, live_deck):
    """c_cap = 10 (the paper's): two spheres side by side pressed to 0.1 d overlap, where Hertz
    is above the cap: the contact virial is r F_cap / V with F_cap = 10 x 2 F0 c_m(d, 0), and
    compute mr/contacts counts that one contact as at the cap, with its overlap as the 99th
    percentile."""
    scene = make_scene({"field": {"H_kA_per_m": 34.0}, "kinetics": {"normal_force_cap": 10.0}})
    edge = derive(scene).box_edge_red
    r = 0.9
    pos = np.array([[edge / 2 - r / 2, edge / 2, edge / 2], [edge / 2 + r / 2, edge / 2, edge / 2]])
    lmp, deck = live_deck(scene, pos)
    cap = 10 * 2 * c_m_contact_head_to_tail()  # F0 units = reduced force units
    assert deck.derived.force_unit == pytest.approx(deck.derived.F0, rel=1e-15)
    kn = float(next(line for line in deck.text.splitlines() if "* * mr/contact" in line).split()[4])
    assert kn * math.sqrt(0.25 * (1 - r)) * (1 - r) > 3 * cap  # Hertz would push three times harder
    assert normal_force_cap_N(scene, deck.derived) / deck.derived.F0 == pytest.approx(cap, rel=1e-12)
    boxlo, boxhi, *_ = lmp.extract_box()
    volume = np.prod(np.array(boxhi) - np.array(boxlo))
    w = np.array(lmp.numpy.extract_compute("pres_contact", 0, 1)[:6])
    assert w[0] * volume == pytest.approx(r * cap, rel=1e-12)
    v = np.array(lmp.numpy.extract_compute("contacts", 0, 1)[:13])
    assert v[9] == 1 and v[11] == 1  # one contact, at the cap
    assert v[10] == pytest.approx(1 - r, rel=1e-12) and v[12] == pytest.approx(1 - r, rel=1e-12)


def test_deck_capped_mindlin_option(make_scene, tmp_path):
    base = {"field": {"H_kA_per_m": 34.0}, "kinetics": {"normal_force_cap": 10.0}}
    plain = build_deck(make_scene(base), "unused.so")
    capped = build_deck(make_scene({**base, "kinetics": {"normal_force_cap": 10.0, "mindlin_stiffness": "capped"}}),
                        "unused.so")
    line = lambda d: next(x for x in d.text.splitlines() if "* * mr/contact" in x)  # noqa: E731
    assert line(plain).endswith(" accumulated") and line(capped).endswith(" accumulated mindlin capped")
    assert line(plain).split()[4:9] == line(capped).split()[4:9]
    # hash-neutral at its default: a scene that does not name it keeps its hash
    assert make_scene(base).content_hash() == make_scene(
        {**base, "kinetics": {"normal_force_cap": 10.0, "mindlin_stiffness": "uncapped"}}).content_hash()
    assert make_scene(base).content_hash() != capped.scene.content_hash()


def test_capped_mindlin_without_cap_is_refused_before_lammps(tmp_path):
    out = tmp_path / "refused"
    proc = subprocess.run([sys.executable, "-m", "mrlammps.cli", "run", "--set", "kinetics.mindlin_stiffness='capped'",
                           "-o", str(out), "--quiet"], capture_output=True, text=True, env=_env(), timeout=120,
                          cwd=tmp_path, check=False)
    assert proc.returncode == 2
    lines = [x for x in proc.stderr.splitlines() if "mindlin_stiffness" in x]
    assert len(lines) == 1 and "normal_force_cap" in lines[0], proc.stderr
    assert not (out / "log.lammps").exists()


def test_dipole_force_inside_a_pushed_through_pair_is_held_at_0_9_d(make_scene, live_deck, by_id):
    """With the cap, two spheres head to tail at r = 0.7 d (pushed 0.3 d into each other) attract
    with the dipole force at 0.9 d, 2 F0 c_m(0.9 d, 0) / 0.9^4 (= 4.532 F0), against the cap
    pushing them apart: the pair cannot pull itself onto itself. Without the inner limit the
    attraction would be 2 F0 c_m(0.7 d, 0) / 0.7^4 = 16.5 F0."""
    scene = make_scene({"field": {"H_kA_per_m": 34.0}, "kinetics": {"normal_force_cap": 2.0}})
    edge = derive(scene).box_edge_red
    r = 0.7
    pos = np.array([[edge / 2, edge / 2, edge / 2 - r / 2], [edge / 2, edge / 2, edge / 2 + r / 2]])
    lmp, deck = live_deck(scene, pos)
    assert "inner 0.9" in deck.text
    c_m_09 = 1 + (3 - 2 * 0.9) ** 2 * (0.6017 / (1 + math.exp((0 - 34.55) / 12.52)) - 0.2279)
    attraction = 2 * c_m_09 / 0.9**4
    cap = 2.0 * 2 * c_m_contact_head_to_tail()
    assert attraction == pytest.approx(4.5319, abs=1e-4) and attraction < cap
    f = by_id(lmp, "f")
    # on the lower sphere: the dipole pulls it up (+z), the capped contact pushes it down
    # (1e-7: theta = acos(|n_z|) of a pair along z is ~1e-8 rad from rounding, c_m moves with it)
    assert f[0, 2] == pytest.approx(attraction - cap, rel=1e-7)
    assert np.abs(f[:, :2]).max() < 1e-12


# ----------------------------------------------------- the step and the health through the cap


def _push_through(plugin_path: str, dt: float, fcap: float, push: float, steps: int) -> np.ndarray:
    """Two spheres side by side along x, touching, pushed into each other by +-push (fix
    addforce) against the capped contact (pair mr/contact, mu = 0), overdamped with xi = 1 and
    no rotation (fix mr/overdamped): their centre distance x_B - x_A after every step."""
    from mrlammps.engine.lammps_loader import new_instance

    lmp = new_instance()
    try:
        lmp.commands_string(f"""
units           lj
dimension       3
boundary        p p p
atom_style      sphere
atom_modify     map array
newton          on
plugin          load "{plugin_path}"
region          box prism 0 8 0 8 0 8 0 0 0 units box
create_box      1 box
create_atoms    1 single 3.5 4.0 4.0 units box
create_atoms    1 single 4.5 4.0 4.0 units box
set             type 1 diameter 1.0
set             type 1 density 1.9
pair_style      mr/contact
pair_coeff      * * {KN!r} {KT!r} 0.0 {fcap!r} accumulated
comm_modify     vel yes
neighbor        0.3 bin
neigh_modify    every 1 delay 0 check yes
timestep        {dt!r}
group           a id 1
group           b id 2
fix             push_a a addforce {push!r} 0.0 0.0
fix             push_b b addforce {-push!r} 0.0 0.0
fix             kinetics all mr/overdamped 1.0 0.3333333333333333 none
run             0 post no
""")
        out = []
        for _ in range(steps):
            lmp.command("run 1 post no")
            x = np.ctypeslib.as_array(lmp.gather_atoms("x", 1, 3)).reshape(2, 3)
            out.append(x[1, 0] - x[0, 0])
        return np.array(out)
    finally:
        lmp.close()


@pytest.mark.parametrize("dt", [1e-3, 5e-4])
def test_spheres_pushed_above_the_cap_pass_through_each_other_at_the_flow_s_pace(plugin_path, dt):
    """The model's yielding, written out: pushed by 8 against a cap of 5, each sphere advances
    at (8 - 5) / xi once the contact force has reached the cap (a few steps), so the overlap grows
    by 6 dt per step exactly (no dependence on dt, no jump); the centres cross at t = 1/6, and on
    the other side the cap pushes with the load: they part at 2 (8 + 5) / xi, out of contact at
    t = 1/6 + 1/26 (within the first steps' head start, below the cap, and a step or two), for
    both steps; then free, at 2 x 8 / xi."""
    fcap, push = 5.0, 8.0
    t_cross, t_out = 1 / 6, 1 / 6 + 1 / 26
    steps = int(round(0.3 / dt))
    sep = _push_through(plugin_path, dt, fcap, push, steps)
    t = dt * np.arange(1, steps + 1)
    delta_cap = (fcap / (KN * 0.5)) ** (2 / 3)  # Hertz KN sqrt(delta / 4) delta = cap
    start = np.concatenate([[1.0], sep[:-1]])  # the separation each step started from
    capped = (1 - start > delta_cap) & (sep > 0) & (start > 0)
    assert capped.sum() > 0.1 / dt
    np.testing.assert_allclose(np.diff(np.concatenate([[1.0], sep]))[capped], -2 * (push - fcap) * dt,
                               rtol=0, atol=1e-12)
    head_start = delta_cap / (2 * (push - fcap))  # at most the time the free steps gained
    crossed = np.argmax(sep < 0)
    assert abs(t[crossed] - t_cross) <= 2 * dt + head_start
    out = np.argmax(sep < -1.0)  # the spheres have swapped sides and separated
    assert abs(t[out] - t_out) <= 3 * dt + head_start
    after = slice(out + 2, None)  # free again: each at 8 / xi
    np.testing.assert_allclose(np.diff(sep[after]), -2 * push * dt, rtol=1e-9)
    # at no step does a sphere move more than (push + cap) dt / xi: far below a blow-up's step
    assert np.abs(np.diff(sep)).max() <= 2 * (push + fcap) * dt * (1 + 1e-9) < MAX_STEP_DISPLACEMENT_D



def _capped_deck(*extra: str):
    return build_deck(load_scene(None, ["system.n_particles=300", "kinetics.normal_force_cap=10", *extra]), "unused.so")


def test_capped_contact_bound_does_not_shrink_with_the_overlap():
    """Above the cap the normal spring has no stiffness: the bound stays that of Hertz at the cap
    force whatever the overlap (capped Mindlin), or follows the uncapped Mindlin spring, which
    grows as sqrt(delta) only (written out: 0.5 xi / ((2/7) K sqrt(delta') 1.75), delta' = 2^(2/3) delta)."""
    deck = _capped_deck()
    dv = deck.derived
    cap = normal_force_cap_N(deck.scene, dv)
    k = dv.k_hertz
    at_cap = 0.5 * dv.drag / (1.5 * k ** (2 / 3) * cap ** (1 / 3))
    capped = ContactLaw(cap_N=cap, capped_mindlin=True, tangential_rate=1.75)
    uncapped = ContactLaw(cap_N=cap, capped_mindlin=False, tangential_rate=1.75)
    delta_cap = (cap / k) ** (2 / 3) / dv.d
    for overlap in (0.02, 0.1, 0.3, 0.49):
        assert overlap > 1.5 * delta_cap
        assert contact_bound_from_overlap(dv, overlap, capped) == pytest.approx(at_cap, rel=1e-12)
        tangential = 0.5 * dv.drag / ((2 / 7) * k * math.sqrt(2 ** (2 / 3) * overlap * dv.d) * 1.75)
        assert contact_bound_from_overlap(dv, overlap, uncapped) == pytest.approx(min(at_cap, tangential), rel=1e-12)
    # without the cap the same overlap shrinks the step as Hertz does, k ~ sqrt(delta): at 0.49 d
    # (2^(2/3) 0.49 d against the cap's delta) about 8 times below the capped bound
    expected = 0.5 * dv.drag / (1.5 * k * math.sqrt(2 ** (2 / 3) * 0.49 * dv.d))
    assert contact_bound_from_overlap(dv, 0.49) == pytest.approx(expected, rel=1e-12)
    assert expected < at_cap / 5
    assert contact_law(deck.scene, dv) == uncapped  # the scene's law: uncapped Mindlin, rotating


def test_capped_health_tells_yielding_from_blow_up(plugin_path, make_scene, live_deck):
    """With the cap a deep overlap (0.3 d, beyond the uncapped runaway limit of 0.15 d), even
    spheres passing through each other (0.9 d), is the model's yielding and the run goes on; a
    sphere moved more than MAX_STEP_DISPLACEMENT_D in one step stops it as a blow-up. The same
    0.3 d overlap without the cap is a runaway."""
    scene = make_scene({"field": {"H_kA_per_m": 34.0}, "kinetics": {"normal_force_cap": 10.0},
                        "run": {"time_s": 1e-6, "dump_frames": 0}})
    edge = derive(scene).box_edge_red
    pos = np.array([[edge / 2 - 0.35, edge / 2, edge / 2], [edge / 2 + 0.35, edge / 2, edge / 2]])
    lmp, deck = live_deck(scene, pos)
    row = {"step": 0, "dt_s": deck.timestep.dt_s, "max_overlap_d": 0.3, "contacts_at_cap_fraction": 1.0}
    check_health(lmp, row, deck, 2)  # the model's yielding: no failure
    check_health(lmp, {**row, "max_overlap_d": 0.9}, deck, 2)  # passing through: no failure either
    # the force on these spheres is the cap minus the dipoles (about 22 F0): a dt that moves
    # them by more than MAX_STEP_DISPLACEMENT_D in one step is a blow-up
    f = np.array(lmp.numpy.extract_atom("f")[:2])
    fmax = float(np.linalg.norm(f, axis=1).max())
    assert 15 < fmax < 30
    dt_blow = 2 * MAX_STEP_DISPLACEMENT_D / fmax * deck.derived.time_unit
    check_health(lmp, {**row, "dt_s": dt_blow / 4}, deck, 2)  # half the limit: fine
    with pytest.raises(SimulationFailed, match="blew up.*spheres passing through"):
        check_health(lmp, {**row, "dt_s": dt_blow, "max_overlap_d": PASS_THROUGH_OVERLAP_D + 0.1}, deck, 2)
    uncapped = make_scene({"field": {"H_kA_per_m": 34.0}, "run": {"time_s": 1e-6, "dump_frames": 0}})
    plain = build_deck(uncapped, plugin_path)
    with pytest.raises(SimulationFailed, match="runaway overlap"):
        check_health(lmp, row, plain, 2)


def test_capped_vdw_table_reaches_coincidence_with_the_same_force():
    """With the cap the van der Waals table starts at 0.001 d instead of 0.5 d (spheres may pass
    through each other) at about the same spacing; where both tables are defined they hold the
    same force law (frozen below 1.01 d)."""
    plain, capped = (build_deck(load_scene(None, ["system.n_particles=300", *extra]), "unused.so")
                     for extra in ([], ["kinetics.normal_force_cap=10"]))

    def table(deck):
        lines = deck.files["vdw.table"].splitlines()
        head = next(i for i, x in enumerate(lines) if x.startswith("N "))
        rows = np.array([[float(v) for v in x.split()] for x in lines[head + 2:] if x.strip()])
        return lines[head], rows

    (h0, t0), (h1, t1) = table(plain), table(capped)
    assert h0 == "N 4000 R 0.5 1.5" and h1 == "N 5996 R 0.001 1.5"
    assert "table linear 5996" in capped.text and "table linear 4000" in plain.text
    assert abs(np.diff(t1[:, 1]).mean() - np.diff(t0[:, 1]).mean()) < 1e-6
    # both hold F = -A d^6 / (6 R^3 (R^2 - d^2)^2) at R = max(r, 1.01 d), with the same A
    for t in (t0, t1):
        s_ = np.maximum(t[:, 1], 1.01)
        law = -1 / (6 * s_**3 * (s_**2 - 1) ** 2)
        # (1e-7: the r column is printed with 10 digits, the force is steep above 1.01 d)
        np.testing.assert_allclose(t[:, 3] / law, t0[0, 3] / (-1 / (6 * 1.01**3 * (1.01**2 - 1) ** 2)), rtol=1e-7)
    below = t1[t1[:, 1] < 1.01]
    assert np.ptp(below[:, 3]) == 0.0 and below[0, 1] == pytest.approx(0.001)


# --------------------------------------------------- whole runs: 1 against 2 ranks


RUN_SCENE = """name = "paper-ranks"
[system]
n_particles = 150
volume_fraction = 0.2
[dipole]
every_steps = 1
cutoff_d = 3.0
[run]
time_s = 0.0009
sample_every_steps = 100
dump_frames = 0
"""


def _run(tmp_path: Path, ranks: int, label: str, overrides: list[str]) -> pd.DataFrame:
    scene = tmp_path / "scene.toml"
    scene.write_text(RUN_SCENE)
    cmd = [MPIRUN, "-np", str(ranks), sys.executable, "-m", "mrlammps.cli", "run", str(scene),
           "-o", str(tmp_path / label), "--quiet"]
    for o in overrides:
        cmd += ["--set", o]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=600, cwd=tmp_path, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:] + proc.stdout[-2000:]
    return pd.read_csv(tmp_path / label / "timeseries.csv")


def _agree_early(one: pd.DataFrame, two: pd.DataFrame, cols: list[str], rows: int, tol: float) -> None:
    """The first ``rows`` samples to ``tol`` of each series' scale, all of them to 1e-6 (measured
    on this machine: every sample of both runs below to 4e-12)."""
    assert len(one) == len(two) and (one["step"] == two["step"]).all()
    for c in cols:
        scale = max(one[c].abs().max(), 1e-300)
        np.testing.assert_allclose(two[c].iloc[:rows], one[c].iloc[:rows], rtol=0, atol=tol * scale, err_msg=c)
        np.testing.assert_allclose(two[c], one[c], rtol=0, atol=1e-6 * scale, err_msg=c)


@needs_mpirun
def test_capped_run_on_two_ranks_matches_one_rank(tmp_path, plugin_path):
    """The package run with the cap (c_cap = 2 at 1000 1/s: contacts reach it) and the capped
    Mindlin stiffness, on 1 and 2 ranks: the same samples to 1e-9 of each series' scale over
    the first 20 samples (the summation order is all that differs; the run is chaotic, so the
    agreement is asked where round-off has not grown yet)."""
    opts = ["kinetics.normal_force_cap=2.0", "kinetics.mindlin_stiffness='capped'", "friction.mu=0.5",
            "shear.rate_per_s=1000.0"]
    one, two = _run(tmp_path, 1, "np1", opts), _run(tmp_path, 2, "np2", opts)
    assert (one["contacts_at_cap_fraction"] > 0).sum() >= 2, "test set-up: contacts must reach the cap"
    cols = [c for c in one.columns if c.startswith("tau_plate_")] + [
        "contact_number", "max_overlap_d", "overlap_p99_d", "contacts_at_cap_fraction", "dt_s"]
    _agree_early(one, two, cols, 20, 1e-9)
    assert np.abs(one["tau_plate_tangential_Pa"]).max() > 0


@needs_mpirun
def test_multiple_time_stepping_on_two_ranks_matches_one_rank(tmp_path, plugin_path):
    """The default model with its fast settings (dipoles every K = 8 steps, adaptive step): the
    stored dipole forces travel with their atoms from rank to rank, so 2 ranks follow the 1-rank
    trajectory to round-off (before, several ranks re-evaluated the dipoles on every
    reneighbouring step: this run's stresses differed by up to 4e-3 of their scale)."""
    opts = ["dipole.every_steps='auto'", "friction.mu=0.5"]
    one, two = _run(tmp_path, 1, "np1", opts), _run(tmp_path, 2, "np2", opts)
    cols = [c for c in one.columns if c.startswith("tau_plate_")] + ["contact_number", "max_overlap_d", "dt_s"]
    _agree_early(one, two, cols, 20, 1e-9)
    log = (tmp_path / "np1" / "in.lammps").read_text()
    assert "mr/dipole 3.0 every 8" in log


@needs_mpirun
def test_induction_run_on_two_ranks_matches_one_rank(tmp_path, plugin_path):
    """Mutual induction (Froehlich-Kennelly, chi0 = 10.5, at 34 kA/m, where it turns the
    moments most) on 1 and 2 ranks, with the fast defaults (adaptive step, dipoles every K):
    the same samples to 1e-9 over the first 20."""
    opts = ["field.mutual_induction=true", "field.magnetization='frohlich-kennelly'",
            "field.initial_susceptibility=10.5", "dipole.every_steps='auto'", "friction.mu=0.5"]
    one, two = _run(tmp_path, 1, "np1", opts), _run(tmp_path, 2, "np2", opts)
    cols = [c for c in one.columns if c.startswith("tau_plate_")] + ["contact_number", "max_overlap_d",
                                                                     "magnetic_energy_per_particle_J"]
    _agree_early(one, two, cols, 20, 1e-9)
    assert one["contact_number"].iloc[-1] > 0.3


@needs_mpirun
def test_induced_moments_reach_the_ghosts_before_the_next_force(tmp_path, plugin_path):
    """On 2 ranks, fix mr/induction solves the moments at the first setup and in the run (every
    10 steps, in pre_force): every ghost atom carries its owner's new moment, the dipole forces
    are those of the new moments (the 3x3 virial of pair mr/dipole after the refresh against the
    point-dipole sum with the gathered moments), and the moments are the Python solver's (solve_moments) for
    the same positions, at step 0 and at step 20 (a refresh step, after 20 steps of motion)."""
    proc = _mpi(2, "mpi_induction_ghosts.py", tmp_path / "ghosts.txt", plugin_path)
    rows = [line.split() for line in (tmp_path / "ghosts.txt").read_text().splitlines()]
    assert [int(r[0]) for r in rows] == [0, 20], proc.stdout
    for step, ghosts, ghost_err, force_err, solver_err, turned, refreshes in rows:
        assert int(ghosts) > 50
        assert float(ghost_err) == 0.0
        assert float(force_err) < 1e-10
        assert float(solver_err) < 1e-8  # tolerance 1e-10 on the relative change
        assert float(turned) > 1e-2  # the moments really turned off the field
    assert [int(r[6]) for r in rows] == [1, 3]  # solved at 0, refreshed at 10 and 20
