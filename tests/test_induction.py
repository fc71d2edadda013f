"""Mutual induction (issue #6, mrlammps/model/induction.py, mrlammps/engine/induction.py): the iterative solver against a direct
numpy solution of the same linear system for the linear law, self-consistency for nonlinear
laws, minimum image in a tilted box, and through a live LAMMPS run (the moments LAMMPS holds
after a refresh are the solver's; the chunked engine refreshes on schedule)."""

from __future__ import annotations

import contextlib
import math

import numpy as np
import pytest

from mrlammps.deck.build import build_deck
from mrlammps.engine.induction import LammpsInduction
from mrlammps.model import kernels
from mrlammps.model.derived import derive
from mrlammps.model.induction import DipoleGeometry, solve_moments

MU0 = 4e-7 * math.pi
D = 300e-9
R = D / 2
MS = 200e3
VP = math.pi * D**3 / 6


def beta(mu_p, mu_f=1.0):
    return (mu_p - mu_f) / (mu_p + 2 * mu_f)


def dipole_T(x_d: np.ndarray) -> np.ndarray:
    """(3N, 3N) matrix of H_i = sum_j (3 (m_j.n) n - m_j) / (4 pi r^3), written out here."""
    n = len(x_d)
    t = np.zeros((3 * n, 3 * n))
    for i in range(n):
        for j in range(n):
            if i != j:
                dr = (x_d[j] - x_d[i]) * D
                r = np.linalg.norm(dr)
                u = dr / r
                t[3 * i:3 * i + 3, 3 * j:3 * j + 3] = (3 * np.outer(u, u) - np.eye(3)) / (4 * math.pi * r**3)
    return t


def direct_linear(x_d, alpha, H0):
    """Solve (I - alpha T) m = alpha H0 with numpy.linalg.solve."""
    n = len(x_d)
    a = np.eye(3 * n) - alpha * dipole_T(x_d)
    return np.linalg.solve(a, alpha * np.tile(H0, n)).reshape(n, 3)


CONFIGS = {
    "pair-z-2d": [[0, 0, 0], [0, 0, 2.0]],
    "pair-z-contact": [[0, 0, 0], [0, 0, 1.0]],
    "chain3-z": [[0, 0, 0], [0, 0, 1.0], [0, 0, 2.0]],
    "pair-x-contact": [[0, 0, 0], [1.0, 0, 0]],
    "tilted-triplet": [[0, 0, 0], [0.6, 0.0, 0.8], [1.5, 0.3, 1.2]],
}


@pytest.mark.parametrize("mu_p", [5.0, 1000.0])
@pytest.mark.parametrize("config", list(CONFIGS))
def test_linear_law_matches_direct_solution(config, mu_p):
    x = np.array(CONFIGS[config], dtype=float)
    alpha = 4 * math.pi * R**3 * beta(mu_p)
    H0 = np.array([0.0, 0.0, 34e3])
    expected = direct_linear(x, alpha, H0)
    geom = DipoleGeometry.build(x, None, D, cutoff_d=4.0)
    assert np.allclose(geom.matrix(), dipole_T(x), rtol=1e-12, atol=0)
    got = solve_moments(geom, H0, lambda h: alpha * h, tol=1e-13)
    scale = alpha * 34e3
    assert np.max(np.abs(got.moments - expected)) <= 1e-8 * scale, (got.moments, expected)
    if config == "pair-z-contact":  # closed form: m = alpha H0 / (1 - 2 alpha / (4 pi d^3))
        assert got.moments[0, 2] == pytest.approx(alpha * 34e3 / (1 - 2 * alpha / (4 * math.pi * D**3)), rel=1e-10)
        assert got.moments[0, 2] > 1.1 * scale  # head-to-tail neighbours strengthen each other
    if config == "pair-x-contact":  # side by side: m = alpha H0 / (1 + alpha / (4 pi d^3))
        assert got.moments[0, 2] == pytest.approx(alpha * 34e3 / (1 + alpha / (4 * math.pi * D**3)), rel=1e-10)


@pytest.mark.parametrize("law", ["frohlich-kennelly", "saturated"])
def test_nonlinear_law_is_self_consistent(law):
    """m_i = |m|(|H_i|) H_i / |H_i| with H_i recomputed here from the returned moments."""
    x = np.array(CONFIGS["tilted-triplet"], dtype=float)
    chi0 = 20.0

    def mag(h):
        h = np.asarray(h, float)
        return (chi0 * MS * h / (MS + chi0 * h) if law == "frohlich-kennelly" else np.full_like(h, MS)) * VP

    H0 = np.array([0.0, 0.0, 34e3])
    got = solve_moments(DipoleGeometry.build(x, None, D, 4.0), H0, mag, tol=1e-13)
    h = H0[None, :] + (dipole_T(x) @ got.moments.reshape(-1)).reshape(-1, 3)
    hn = np.linalg.norm(h, axis=1)
    expected = mag(hn)[:, None] * h / hn[:, None]
    assert np.max(np.abs(got.moments - expected)) <= 1e-10 * mag(np.array([34e3]))[0]
    assert np.allclose(got.fields, h, rtol=1e-9)
    # Not parallel any more: the tilted pair axes turn the moments off z.
    assert np.max(np.abs(got.moments[:, 0])) > 1e-3 * mag(np.array([34e3]))[0]


def test_minimum_image_in_a_tilted_box():
    """A chain across the sliding boundary of a tilted box equals the same chain in free space."""
    L, xz = 9.0, 2.5
    box = (L, L, L, 0.0, xz, 0.0)
    # Sphere b sits just above the top face; its image below it is b - (xz, 0, L).
    a = np.array([4.0, 4.0, L - 0.5])
    b_image = a + np.array([0.3, 0.0, 1.0])  # above the box
    b = b_image - np.array([xz, 0.0, L])  # inside the box, at the bottom
    alpha = 4 * math.pi * R**3 * beta(100.0)
    H0 = np.array([0.0, 0.0, 34e3])
    periodic = solve_moments(DipoleGeometry.build(np.array([a, b]), box, D, 4.0), H0, lambda h: alpha * h, tol=1e-13)
    free = direct_linear(np.array([a, b_image]), alpha, H0)
    assert np.max(np.abs(periodic.moments - free)) <= 1e-8 * alpha * 34e3


def chain_scene(make_scene, **field):
    return make_scene(
        {
            "field": {"H_kA_per_m": 34.0, "magnetization": "linear", "particle_permeability": 1000.0,
                      "mutual_induction": True, **field},
            "system": {"n_particles": 3, "volume_fraction": 0.002},
        }
    )


def chain_positions(scene):
    L = derive(scene).box_edge_red
    return np.array([[L / 2, L / 2, L / 2 - 1.0], [L / 2 + 0.2, L / 2, L / 2], [L / 2 + 0.2, L / 2, L / 2 + 1.05]])


def test_live_refresh_sets_the_solvers_moments(make_scene, live_deck, by_id):
    scene = chain_scene(make_scene)
    x0 = chain_positions(scene)
    lmp, deck = live_deck(scene, x0)
    induction = LammpsInduction(deck)
    induction.refresh(lmp)
    lmp.command("run 0 post no")
    alpha = 4 * math.pi * R**3 * beta(1000.0)
    expected = direct_linear(x0, alpha, np.array([0.0, 0.0, 34e3]))
    to_si = math.sqrt(4 * math.pi * deck.derived.force_unit * D**4 / MU0)
    mu = by_id(lmp, "mu")
    assert np.max(np.abs(mu[:, :3] * to_si - expected)) <= 1e-8 * alpha * 34e3
    assert np.allclose(mu[:, 3], np.linalg.norm(mu[:, :3], axis=1), rtol=1e-14)
    # pair mr/dipole uses the new moments: forces equal the point-dipole sum with them (c_m on).
    red = mu[:, :3]
    f = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            if i != j:
                dr = (x0[i] - x0[j])[None]
                r = np.linalg.norm(dr)
                theta = math.degrees(math.acos(abs(dr[0, 2]) / r))
                from mrlammps.model.derived import multibody_correction

                cm = np.atleast_1d(multibody_correction(r, theta))
                f[i] += kernels.point_dipole_forces(dr, red[i][None], red[j][None], cm)[0]
    assert np.allclose(by_id(lmp, "f"), f, rtol=1e-9, atol=1e-12)


def test_fix_refreshes_on_schedule_across_runs(make_scene, plugin_path, tmp_path, monkeypatch):
    """The plugin's fix mr/induction (the deck's route with the plugin: the engine no longer
    chunks runs for it) refreshes every 4 steps inside the runs, whatever the run lengths:
    runs of 10, 10 and 5 steps refresh at 0 (the first setup), 4, 8, 12, 16, 20, 24; a setup
    at a step already refreshed does not refresh again. At step 20, a refresh step, LAMMPS holds
    the solver's moments for the positions of that step."""
    dt = 2e-7
    scene = chain_scene(make_scene, induction_every_steps=4, induction_tolerance=1e-12)
    scene = scene.model_copy(update={"run": scene.run.model_copy(update={
        "timestep_s": dt, "time_s": 25 * dt, "sample_every_steps": 10})})
    deck = build_deck(scene, plugin_path, positions_d=chain_positions(scene))
    assert "fix             induction all mr/induction 4 1e-12" in deck.text
    from mrlammps.engine.induction import make_induction

    assert make_induction(deck) is None  # nothing for the engine to do between runs
    deck.write(tmp_path)
    monkeypatch.chdir(tmp_path)
    from mrlammps.engine.lammps_loader import new_instance

    lmp = new_instance()
    try:
        lmp.commands_string(deck.body)
        counts = []
        for n in (0, 10, 10, 5):
            lmp.command(f"run {n} post no")
            counts.append(int(lmp.numpy.extract_fix("induction", 0, 1, 2)))
            if n and int(lmp.get_thermo("step")) == 20:
                nlocal = lmp.extract_setting("nlocal")
                order = np.argsort(np.array(lmp.numpy.extract_atom("id")[:nlocal]))
                x = np.array(lmp.numpy.extract_atom("x")[:nlocal])[order]
                mu = np.array(lmp.numpy.extract_atom("mu")[:nlocal])[order]
        assert counts == [1, 3, 6, 7]
        alpha = 4 * math.pi * R**3 * beta(1000.0)
        expected = direct_linear(x, alpha, np.array([0.0, 0.0, 34e3]))
        to_si = math.sqrt(4 * math.pi * deck.derived.force_unit * D**4 / MU0)
        assert np.max(np.abs(mu[:, :3] * to_si - expected)) <= 1e-9 * alpha * 34e3
    finally:
        lmp.close()


@pytest.mark.parametrize("anderson", [0, 5])
def test_fix_solves_as_the_python_solver(make_scene, plugin_path, tmp_path, monkeypatch, anderson):
    """fix mr/induction against mrlammps.model.induction.solve_moments on 200 random spheres in a
    tilted box (Froehlich-Kennelly at 34 kA/m, where the moments turn most): the same moments to
    1e-11 at tolerance 1e-12; with anderson 0 the very same iterations (their number too)."""
    scene = make_scene({"field": {"H_kA_per_m": 34.0, "magnetization": "frohlich-kennelly",
                                  "initial_susceptibility": 10.5, "mutual_induction": True,
                                  "induction_tolerance": 1e-12},
                        "system": {"n_particles": 200, "volume_fraction": 0.1}})
    deck = build_deck(scene, plugin_path)
    deck.write(tmp_path)
    monkeypatch.chdir(tmp_path)
    from mrlammps.engine.lammps_loader import new_instance

    fix = next(x for x in deck.text.splitlines() if x.startswith("fix             induction"))
    lmp = new_instance()
    try:
        lmp.commands_string(deck.body.replace(fix, fix + f" anderson {anderson}"))
        lmp.command("change_box all xz final 2.0 remap units box")  # a tilted (sheared) box
        lmp.command("run 0 post no")
        induction = LammpsInduction(deck)
        x, box = induction.positions_by_id(lmp)
        assert box[4] == pytest.approx(2.0)
        result = solve_moments(DipoleGeometry.build(x, box, D, 4.0), induction.H0, induction.law, tol=1e-12)
        n = lmp.get_natoms()
        mu = np.ctypeslib.as_array(lmp.gather_atoms("mu", 1, 4)).reshape(n, 4)
        red = result.moments * induction.to_reduced
        assert np.abs(mu[:, :3] - red).max() <= 1e-11 * np.abs(red).max()
        assert np.abs(red[:, 0]).max() > 0.01 * np.abs(red).max()  # the moments did turn
        iterations = int(lmp.numpy.extract_fix("induction", 0, 1, 0))
        if anderson == 0:
            assert iterations == result.iterations
        else:
            assert iterations < result.iterations
    finally:
        lmp.close()


def stall_scene(make_scene):
    """200 random spheres, Froehlich-Kennelly at 34 kA/m (the moments turn most), tolerance 1e-12."""
    return make_scene({"field": {"H_kA_per_m": 34.0, "magnetization": "frohlich-kennelly",
                                 "initial_susceptibility": 10.5, "mutual_induction": True,
                                 "induction_tolerance": 1e-12},
                       "system": {"n_particles": 200, "volume_fraction": 0.1}})


def test_a_stalled_refresh_is_taken_below_the_accepted_change_and_stops_above_it(make_scene, plugin_path, tmp_path,
                                                                                 monkeypatch):
    """fix mr/induction ... maxiter N accept A: a refresh not at the tolerance after N Anderson
    iterations goes on with N plain under-relaxed ones (Anderson can cycle between near-solutions),
    then is taken (the last targets, counted in vector entries 9-10) when its last change is at
    most A, else the run stops saying so."""
    deck = build_deck(stall_scene(make_scene), plugin_path)
    deck.write(tmp_path)
    monkeypatch.chdir(tmp_path)
    from mrlammps.engine.lammps_loader import new_instance

    fix = next(x for x in deck.text.splitlines() if x.startswith("fix             induction"))
    assert "maxiter 2000 accept 0.001" in fix
    lmp = new_instance()
    try:
        lmp.commands_string(deck.body.replace(fix, fix + " maxiter 3"))
        with pytest.raises(Exception, match=r"did not converge in 6 iterations .*accepted up to 0.001"):
            lmp.command("run 0 post no")
    finally:
        lmp.close()
    lmp = new_instance()
    try:
        lmp.commands_string(deck.body.replace(fix, fix + " maxiter 3 accept 0.9"))
        lmp.command("run 0 post no")
        vector = [float(lmp.extract_fix("induction", 0, 1, k)) for k in range(10)]
        # 3 Anderson iterations, then 3 under-relaxed plain ones from there, then taken stalled
        assert vector[0] == 6 and vector[8] == 1
        assert 1e-3 < vector[9] == vector[1] <= 0.9  # its last change, above the old accept
        n = lmp.get_natoms()
        mu = np.ctypeslib.as_array(lmp.gather_atoms("mu", 1, 4)).reshape(n, 4)
        assert np.abs(mu[:, 0]).max() > 0.01 * np.abs(mu[:, 2]).max()  # the moments did turn
        np.testing.assert_allclose(mu[:, 3], np.linalg.norm(mu[:, :3], axis=1), rtol=1e-12)
    finally:
        lmp.close()


def test_a_run_with_stalled_refreshes_counts_them_and_says_so(make_scene, tmp_path, monkeypatch):
    from mrlammps.deck.physics import dipoles
    from mrlammps.engine import summary
    from mrlammps.simulate import run_scene

    monkeypatch.setattr(dipoles, "MAX_ITERATIONS", 3)
    monkeypatch.setattr(dipoles, "STALL_ACCEPT", 0.9)
    monkeypatch.setattr(summary, "STALL_ACCEPT", 0.9)
    scene = stall_scene(make_scene)
    scene = scene.model_copy(update={"run": scene.run.model_copy(update={"time_s": 2e-5})})
    result = run_scene(scene, tmp_path / "stalled", progress=False)
    assert result.status == "completed", result.summary.get("error")
    ts = result.timeseries
    assert ts["induction_stalled_refreshes"].sum() >= 1 and (ts["induction_stalled_max_change"] <= 0.9).all()
    note = next(n for n in result.summary["notes"] if "stalled" in n)
    assert f"{int(ts['induction_stalled_refreshes'].sum())} refresh(es) stalled" in note and "accepted up to 0.9" in note


def test_a_run_stopped_by_a_stalled_refresh_says_what_to_change(make_scene, tmp_path, monkeypatch):
    """A refresh that stalls above STALL_ACCEPT stops the run (fix mr/induction's error); the
    summary says what blew up in words and what to change (the tolerance, the refresh interval,
    another seed), not only 'see log.lammps'."""
    from mrlammps.deck.physics import dipoles
    from mrlammps.simulate import run_scene

    monkeypatch.setattr(dipoles, "MAX_ITERATIONS", 3)
    monkeypatch.setattr(dipoles, "STALL_ACCEPT", 0.0)
    scene = stall_scene(make_scene)
    scene = scene.model_copy(update={"run": scene.run.model_copy(update={"time_s": 2e-5})})
    result = run_scene(scene, tmp_path / "stopped", progress=False)
    assert result.status == "failed"
    error = result.summary["error"]
    assert "mutual induction stalled" in error and "after 6 iterations" in error  # 3 accelerated, 3 damped
    assert "field.induction_tolerance" in error and "field.induction_every_steps" in error
    assert "See log.lammps" not in error


def test_a_stalled_refresh_is_also_taken_below_a_fraction_of_its_own_drift(make_scene, plugin_path, tmp_path,
                                                                          monkeypatch):
    """accept_drift F: a warm refresh that stalls is also taken when its last change is at most F
    times its first one, the drift of the moments since the last refresh (the error the steps
    before it ran with): it leaves the moments 1/F times nearer their solution than the schedule
    had them. Not for the first solve of a run (its first change is from the uniform moments)."""
    from mrlammps.engine.lammps_loader import new_instance

    deck = build_deck(stall_scene(make_scene), plugin_path)
    deck.write(tmp_path)
    monkeypatch.chdir(tmp_path)
    fix = next(x for x in deck.text.splitlines() if x.startswith("fix             induction"))
    assert "accept_drift 0.5" in fix
    base = fix.replace(" maxiter 2000 accept 0.001", "").replace(" accept_drift 0.5", "")

    @contextlib.contextmanager
    def solved_then(options: str):
        """LAMMPS with the deck's moments solved (maxiter 2000), then the same fix refitted on
        them (keep yes) with ``options``."""
        lmp = new_instance()
        try:
            lmp.commands_string(deck.body.replace(fix, base + " maxiter 2000 accept 0"))
            lmp.command("run 0 post no")
            lmp.command("unfix induction")
            lmp.command(f"{base} {options} keep yes")
            yield lmp
        finally:
            lmp.close()

    # 50 steps of warm refreshes stalling after 3 iterations, taken below their drift
    with solved_then("maxiter 3 accept 0 accept_drift 1.0") as lmp:
        lmp.command("run 50 post no")
        vector = [float(lmp.extract_fix("induction", 0, 1, k)) for k in range(10)]
        assert vector[8] >= 1 and vector[9] > 1e-8  # refreshes taken stalled, below their drift
    with solved_then("maxiter 3 accept 0 accept_drift 0.0") as lmp, \
            pytest.raises(Exception, match=r"did not converge in 6 iterations"):
        lmp.command("run 50 post no")
    lmp = new_instance()
    try:  # the first solve has no drift to measure against: a stall there stops
        lmp.commands_string(deck.body.replace(fix, base + " maxiter 3 accept 0 accept_drift 1.0"))
        with pytest.raises(Exception, match=r"did not converge in 6 iterations"):
            lmp.command("run 0 post no")
    finally:
        lmp.close()


@pytest.mark.parametrize("law, H", [("langevin", 34.0), ("langevin", 171.0), ("frohlich-kennelly", 34.0),
                                    ("saturated", 171.0)])
def test_the_law_table_the_fix_reads_is_within_its_stated_error_of_the_law(make_scene, law, H):
    """docs/model.md says the table handed to fix mr/induction is within 1e-10 of the law (relative
    to the moment in the external field); the construction checks it only at the midpoints of
    its grid, and no test read the table as the fix does. Here: the table text parsed as the fix
    parses it, its cubic Hermite evaluated at 20 000 random fields from 0.05 H0 to its end, against
    the law itself (the literal preset's Langevin law included)."""
    from mrlammps.model.induction import LAW_TABLE_CHECK_FROM, hermite, law_table, scene_law

    extra = {"initial_susceptibility": 10.5} if law == "frohlich-kennelly" else {}
    scene = make_scene({"field": {"H_kA_per_m": H, "magnetization": law, "mutual_induction": True, **extra},
                        "material": {"saturation_magnetization_A_per_m": 366e3}})
    dv = derive(scene)
    table = law_table(scene, dv)
    rows = [line.split() for line in table.text.splitlines() if line and not line.startswith("#")]
    n, h_max = int(rows[0][1]), float(rows[0][3])
    p, dp = np.array([[float(a), float(b)] for a, b in rows[1:]]).T
    assert len(p) == n == table.points
    s = math.sqrt(4 * math.pi * dv.force_unit * dv.d**4 / 4e-7 / math.pi)  # A m^2 per reduced moment (mu0 = 4 pi 1e-7)
    law_of = scene_law(scene)
    h = np.random.default_rng(3).uniform(LAW_TABLE_CHECK_FROM * table.h0, h_max, 20_000)
    exact = np.asarray(law_of(h * table.field_unit_A_per_m), dtype=float) / s
    p0 = float(np.asarray(law_of(np.array([table.h0 * table.field_unit_A_per_m])))[0]) / s
    error = np.max(np.abs(hermite(p, dp, h_max / (n - 1), h) - exact)) / p0
    assert error <= 1e-10, error
    assert table.max_relative_error <= 1e-10
