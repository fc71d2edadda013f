"""Staged protocols (issue #26 item 2; scene [[stages]], mrlammps.scene.stages).

A staged run is one run whose stages set the shear rate and the field for a while: each stage
starts on a sample, the box tilt follows the stages' rates (and stands still at rate 0), a
field switched off removes every magnetic force at once and lets the stress relax, and a stage
that applies what a separate run applies from the start reproduces that run. What a staged run
cannot do is refused in one line before LAMMPS starts."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from mrlammps.cli.main import main
from run_helpers import StopAt, dump_tilts, folded_tilt
from mrlammps.deck.build import build_deck
from mrlammps.engine.plugin.build import resolve_plugin
from mrlammps.scene.load import load_scene
from mrlammps.scene.stages import Stage
from mrlammps.simulate import continue_run, run_scene

SMALL = """
name = "{name}"
[system]
n_particles = 100
seed = 3
[dipole]
cutoff_d = 3.0
[field]
H_kA_per_m = 171.0
[friction]
mu = 1.0
[run]
dump_frames = {frames}
"""

# shear with the field on, the field off (still shearing), the field on again at rest
STEPS = """
[[stages]]
duration_s = 0.004
[[stages]]
duration_s = 0.0015
H_kA_per_m = 0.0
[[stages]]
duration_s = 0.001
rate_per_s = 0.0
"""


def write_scene(tmp_path, text: str, name: str = "staged", frames: int = 0):
    path = tmp_path / f"{name}.toml"
    path.write_text(SMALL.format(name=name, frames=frames) + text)
    return path


@pytest.fixture(scope="module")
def staged_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("stages")
    scene = load_scene(write_scene(tmp, STEPS, frames=20))
    run = run_scene(scene, tmp / "run")
    assert run.ok, run.summary.get("error")
    return scene, run, tmp / "run"


def test_each_stage_starts_on_a_sample_and_the_tilt_follows_the_rates(staged_run):
    scene, run, run_dir = staged_run
    ts = run.timeseries
    assert scene.run.time_s == pytest.approx(0.0065, rel=1e-12)  # the stages' total
    times = ts["time_s"].to_numpy()
    for boundary in (0.004, 0.0055, 0.0065):
        assert np.abs(times - boundary).min() < 1e-12 * boundary  # a sample on every boundary
    # the sample on a boundary ends the earlier stage; the next one is of the next stage
    stage = ts["stage"].to_numpy()
    assert stage[0] == 0 and stage[-1] == 2
    assert set(np.unique(stage)) == {0, 1, 2} and (np.diff(stage) >= 0).all()
    assert ts.loc[ts["stage"] == 0, "time_s"].max() == pytest.approx(0.004, rel=1e-12)
    assert ts.loc[ts["stage"] == 1, "time_s"].max() == pytest.approx(0.0055, rel=1e-12)
    # the imposed strain: 100/s x 5.5 ms, then nothing
    expected = np.minimum(times, 0.0055) * 100.0
    assert np.abs(ts["strain"].to_numpy() - expected).max() < 1e-12
    # the box LAMMPS sheared: the tilt of each frame is strain x L_z (folded into [-L/2, L/2]
    # by the box flips), and it stands still in the stage at rate 0
    edge = build_deck(scene, resolve_plugin()[0]).derived.box_edge_red
    tilts = dump_tilts(run_dir / "dump.lammpstrj")
    strain_at_step = dict(zip(ts["step"].astype(int), ts["strain"]))
    checked = 0
    for step, tilt in tilts.items():
        if step in strain_at_step:
            want = folded_tilt(strain_at_step[step], edge)
            assert tilt == pytest.approx(want, abs=1e-9 * edge), step
            checked += 1
    assert checked >= 10
    resting = [tilt for step, tilt in tilts.items() if strain_at_step.get(step, 0) == pytest.approx(0.55)]
    assert len(resting) >= 3 and max(resting) - min(resting) < 1e-12 * edge


def test_a_field_switched_off_removes_the_magnetic_forces_and_the_stress_relaxes(staged_run):
    _, run, _ = staged_run
    ts = run.timeseries
    on = ts[(ts["stage"] == 0) & (ts["time_s"] > 0.003)]
    off = ts[(ts["stage"] == 1) & (ts["time_s"] > 0.00475)]
    assert (ts.loc[ts["stage"] == 1, "H_kA_per_m"] == 0).all()
    # no moments: no dipole force, no magnetic stress, no magnetic energy
    assert (ts.loc[ts["stage"] == 1, "tau_plate_magnetic_Pa"].abs() < 1e-12).all()
    assert (ts.loc[ts["stage"] == 1, "magnetic_energy_per_particle_J"] == 0).all()
    # the structure the field held relaxes: the stress falls to a small part of the sheared one
    assert off["tau_plate_total_Pa"].mean() < 0.3 * on["tau_plate_total_Pa"].mean()
    # the field on again: moments (and Zeeman energy) as at the start
    back = ts[ts["stage"] == 2]
    assert back["magnetic_energy_per_particle_J"].iloc[-1] == pytest.approx(
        ts["magnetic_energy_per_particle_J"].iloc[0], rel=0.2)
    summary = run.summary
    assert [s["index"] for s in summary["stages"]] == [0, 1, 2]
    assert summary["stages"][1]["H_kA_per_m"] == 0 and summary["stages"][2]["rate_per_s"] == 0
    window = summary["stages"][0]["window_s"]
    assert window == pytest.approx([0.002, 0.004], rel=1e-9)
    mean = summary["stages"][0]["tau_plate_total_Pa"]["mean"]
    inside = ts[(ts["time_s"] >= 0.002 - 1e-12) & (ts["time_s"] <= 0.004 + 1e-12)]["tau_plate_total_Pa"].mean()
    assert mean == pytest.approx(inside, rel=1e-9)


FIXED = """
name = "{name}"
[system]
n_particles = 100
seed = 3
[dipole]
cutoff_d = 3.0
every_steps = 1
[field]
H_kA_per_m = {H}
[shear]
rate_per_s = {rate}
[friction]
mu = 1.0
[run]
dump_frames = 0
timestep_s = 2.5e-07
{run}
"""


@pytest.mark.parametrize("what", ["rate", "field"])
def test_a_stage_reproduces_the_separate_run_it_applies(tmp_path, what):
    """A run whose one stage applies rate 40/s (or field 60 kA/m) against the scene's 100/s
    (171 kA/m) is the run of a scene at 40/s (60 kA/m), at the same time step and samples:
    the rate by fix deform redefined at the start, the field by the moments scaled to it in
    the units of the stronger field (which the staged run keeps)."""
    stage = {"rate": "rate_per_s = 40.0", "field": "H_kA_per_m = 60.0"}[what]
    (tmp_path / "staged.toml").write_text(FIXED.format(name="staged", H=171.0, rate=100.0, run="")
                                          + f"[[stages]]\nduration_s = 0.0015\n{stage}\n")
    staged = load_scene(tmp_path / "staged.toml")
    deck = build_deck(staged, resolve_plugin()[0])
    assert deck.timestep.dt_s == pytest.approx(2.5e-7, rel=1e-12)
    H, rate = (171.0, 40.0) if what == "rate" else (60.0, 100.0)
    (tmp_path / "separate.toml").write_text(FIXED.format(
        name="separate", H=H, rate=rate, run=f"time_s = 0.0015\nsample_every_steps = {deck.sample_every}"))
    a = run_scene(staged, tmp_path / "a").timeseries
    b = run_scene(load_scene(tmp_path / "separate.toml"), tmp_path / "b").timeseries
    assert len(a) == len(b) and (a["step"].to_numpy() == b["step"].to_numpy()).all()
    for column in ("strain", "tau_plate_total_Pa", "tau_plate_magnetic_Pa", "tau_xz_total_Pa",
                   "magnetic_energy_per_particle_J", "max_overlap_d", "W_zz_total_Pa"):
        x, y = a[column].to_numpy(float), b[column].to_numpy(float)
        scale = float(np.abs(y).max())
        assert scale > 0 and np.abs(x - y).max() <= 1e-6 * scale, (column, float(np.abs(x - y).max() / scale))


def test_the_standalone_deck_runs_the_stages(tmp_path):
    deck = build_deck(load_scene(write_scene(tmp_path, STEPS)), resolve_plugin()[0])
    trailer = deck.trailer
    parts = trailer.split("# stage ")[1:]
    assert len(parts) == 3
    assert "dipole" not in parts[0] and "deform" not in parts[0]
    assert "set             group all dipole 0.0 0.0 0.0\n" in parts[1] and "deform" not in parts[1]
    assert "erate 0.0 remap v" in parts[2] and f"dipole 0.0 0.0 {deck.context['dipole_moment']}" in parts[2]
    runs = [int(line.split()[1]) for line in trailer.splitlines() if line.startswith("run ")]
    assert sum(runs) == deck.total_steps and len(runs) == 3
    assert runs[0] * deck.timestep.dt_s == pytest.approx(0.004, rel=1e-9)


@pytest.mark.parametrize(("stages", "extra", "message"), [
    ("[[stages]]\nduration_s = 0.001\nH_kA_per_m = 300.0\n", "",
     "stages.0.H_kA_per_m = 300 exceeds field.H_kA_per_m = 171"),
    ("[[stages]]\nduration_s = 0.001\nrate_per_s = 150.0\n", "",
     "stages.0.rate_per_s = 150 exceeds shear.rate_per_s = 100"),
    ("[[stages]]\nduration_s = 0.001\n", "[kinetics]\nnormal_force_cap = 10.0\n", None),
    ("[[stages]]\nduration_s = 0.001\nH_kA_per_m = 34.0\n", "[kinetics]\nnormal_force_cap = 10.0\n",
     "not implemented with kinetics.normal_force_cap"),
    ("[[stages]]\nduration_s = 0.001\n[[stages]]\nduration_s = 0.0010000003\n", "",
     "the durations have no common interval"),
    ("[[stages]]\nduration_s = -0.001\n", "", "stages.0.duration_s = -0.001"),
    ("[[stages]]\nduration_s = true\n", "", "stages.0.duration_s = True"),
    ('[[stages]]\nduration_s = "0.01"\n', "", "stages.0.duration_s = '0.01'"),
    ("[[stages]]\nduration_s = 0.02\n[[stages]]\nduration_s = 0.0005\n", "",
     "stages.1.duration_s = 0.0005 s holds 10 samples, fewer than the 16"),
    ("[[stages]]\nduration_s = 0.02\n[[stages]]\nduration_s = 0.020001\n", "", "above 4000"),
    ("[[stages]]\nduration_s = 0.001\nrate = 5\n", "", "stages.0.rate"),
])
def test_what_a_staged_run_cannot_do_is_one_line(tmp_path, capsys, stages, extra, message):
    path = write_scene(tmp_path, extra + stages)
    code = main(["validate", str(path)])
    out, err = capsys.readouterr()
    if message is None:
        assert code == 0, err
        return
    assert code == 2
    assert message in err and "Traceback" not in err
    assert len([line for line in err.splitlines() if line.strip()]) == 1


def test_run_time_disagreeing_with_the_stages_is_refused(tmp_path, capsys):
    path = write_scene(tmp_path, "[[stages]]\nduration_s = 0.001\n")
    path.write_text(path.read_text().replace("[run]\n", "[run]\ntime_s = 0.05\n"))
    assert main(["validate", str(path)]) == 2
    assert "run.time_s = 0.05 s differs from the stages' total duration 0.001 s" in capsys.readouterr().err


def test_a_staged_run_continues_to_its_end_not_beyond(tmp_path, capsys):
    scene = load_scene(write_scene(tmp_path, STEPS))


    whole = run_scene(scene, tmp_path / "whole")
    part = run_scene(scene, tmp_path / "part", stop=StopAt(300))
    assert part.summary["status"] == "interrupted"
    cont = continue_run(tmp_path / "part", time_s=scene.run.time_s)
    assert cont.ok
    a, b = whole.timeseries, cont.timeseries
    assert len(a) == len(b)
    for column in ("strain", "stage", "tau_plate_total_Pa", "magnetic_energy_per_particle_J"):
        x, y = a[column].to_numpy(float), b[column].to_numpy(float)
        assert np.abs(x - y).max() <= 1e-7 * max(float(np.abs(x).max()), 1e-300), column
    code = main(["continue", str(tmp_path / "part"), "--time", "8ms"])
    err = capsys.readouterr().err
    # one line, the refusal alone (not the thread choice of a continuation that never starts)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith("error") and "a staged run is continued only to its own end (6.5 ms" in err
    assert json.loads((tmp_path / "part" / "summary.json").read_text())["status"] == "completed"
    assert math.isclose(pd.read_csv(tmp_path / "part" / "timeseries.csv")["time_s"].iloc[-1], 0.0065, rel_tol=1e-12)


def test_run_prints_each_stage_and_draws_them(tmp_path, capsys):
    path = write_scene(tmp_path, "[[stages]]\nduration_s = 0.001\n[[stages]]\nduration_s = 0.001\nH_kA_per_m = 0.0\n")
    assert main(["run", str(path), "-o", str(tmp_path / "run"), "--quiet"]) == 0
    out = capsys.readouterr().out
    lines = [line for line in out.splitlines() if line.startswith("stage ")]
    assert len(lines) == 2 and lines[1].startswith("stage 1: 1-2 ms at 100 1/s, 0 kA/m: tau_plate = ")
    png = tmp_path / "run" / "stages.png"
    assert f"wrote {png}" in out and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert "startup" not in summary and summary["averaging_window_s"][0] == pytest.approx(0.0015, rel=1e-9)


def test_the_structure_of_each_frame_sees_its_stages_field(staged_run):
    """`analyze` recomputes the magnetic energy of every frame from its moments: with the
    Zeeman energy of the stage the frame is in, it is the run's own column at that step."""
    from mrlammps.analyses.structure import analyze_run

    _, run, run_dir = staged_run
    frames = analyze_run(run_dir)
    common = frames.merge(run.timeseries[["step", "stage", "magnetic_energy_per_particle_J"]], on="step",
                          suffixes=("", "_run"))
    assert set(common["stage"]) == {0, 1, 2}
    assert np.allclose(common["magnetic_energy_per_particle_J"], common["magnetic_energy_per_particle_J_run"],
                       rtol=1e-3, atol=1e-30)
    assert (common.loc[common["stage"] == 1, "magnetic_energy_per_particle_J"] == 0).all()


def test_a_sweep_of_staged_runs_tabulates_each_stage(tmp_path, capsys):
    from mrlammps.studies.table import collect

    write_scene(tmp_path, "[[stages]]\nduration_s = 0.001\n[[stages]]\nduration_s = 0.001\nH_kA_per_m = 0.0\n",
                name="base")
    (tmp_path / "matrix.toml").write_text('name = "staged"\nbase = "base.toml"\n[axes]\n"friction.mu" = [0.5, 1.0]\n')
    assert main(["sweep", str(tmp_path / "matrix.toml"), "-o", str(tmp_path / "sweep"), "-j", "1", "--quiet"]) == 0
    table = collect(tmp_path / "sweep")
    assert len(table) == 2 and (table["status"] == "completed").all()
    for _, row in table.iterrows():
        run_dir = next(d for d in (tmp_path / "sweep" / "runs").iterdir() if d.name == row["key"])
        stages = json.loads((run_dir / "summary.json").read_text())["stages"]
        for st in stages:
            assert row[f"stage{st['index']}_tau_plate_total_Pa"] == st["tau_plate_total_Pa"]["mean"]
            assert row[f"stage{st['index']}_tau_xz_total_Pa_sem"] == st["tau_xz_total_Pa"]["sem"]


def test_a_polydisperse_staged_run_states_the_mean_moments_zeeman_energy():
    """Rate stages are allowed with unequal spheres: the Zeeman energy per particle is that of
    the mean moment (<d^3>), as in the same run without stages."""
    from mrlammps.deck.physics.dipoles import Dipoles
    from mrlammps.model.derived import zeeman_energy_J

    sets = ['material.size_distribution = {kind = "bidisperse", diameters_m = [200e-9, 500e-9], '
            'number_fractions = [0.7, 0.3]}', "system.n_particles = 300", "field.H_kA_per_m = 171.0"]
    plain = load_scene(None, sets)
    staged = plain.model_copy(update={"stages": [Stage(duration_s=0.001), Stage(duration_s=0.001, rate_per_s=0.0)]})
    deck = build_deck(plain, "/nonexistent/mrlammps_plugin.so")
    dipoles = next(c for c in deck.physics if isinstance(c, Dipoles))
    staged_dipoles = Dipoles(staged, deck.derived, deck.every_steps)
    want = zeeman_energy_J(deck.derived.mean_moment, 171.0)
    assert dipoles._zeeman_J(0) == pytest.approx(want, rel=1e-12)
    assert staged_dipoles._zeeman_J(1) == pytest.approx(want, rel=1e-12)


def test_no_single_mason_number_for_a_staged_run(staged_run):
    _, run, _ = staged_run
    assert run.summary["mason_number"] is None
    stages = run.summary["stages"]
    assert stages[1]["mason_number"] is None  # no field: no magnetic force scale
    assert stages[2]["mason_number"] == 0.0  # at rest
    assert stages[0]["mason_number"] > 0
