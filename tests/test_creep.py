"""Stress-controlled shear (creep; issue #26 item 3; shear.mode = "stress", engine.control).

The imposed stress is carried by the liquid and the particles, sigma = eta gdot + tau_p: the
controller sets each interval's rate so that the error goes to zero. Without particle forces
the rate is the Newtonian sigma / eta and the box LAMMPS shears follows the strain the run
records; in the field a stress far below what the chains hold creeps to a stop, one far above
it flows; a continued run goes on as the uninterrupted one; bad input is one line."""

from __future__ import annotations

import numpy as np
import pytest

from mrlammps.cli.main import main
from run_helpers import StopAt, dump_tilts, folded_tilt
from mrlammps.deck.build import build_deck
from mrlammps.engine.plugin.build import resolve_plugin
from mrlammps.scene.load import load_scene
from mrlammps.simulate import continue_run, run_scene

FIELD = ["system.n_particles=100", "dipole.cutoff_d=3.0", "field.H_kA_per_m=171", "shear.mode=\"stress\"",
         "run.dump_frames=0"]


def test_without_particle_forces_the_rate_is_the_newtonian_one_and_the_box_follows(tmp_path):
    # 30 spheres at 1 vol%, no field, no van der Waals: no force unless two spheres meet
    scene = load_scene(None, ["system.n_particles=30", "system.volume_fraction=0.01", "field.H_kA_per_m=0",
                              "material.hamaker_J=0", "shear.mode=\"stress\"", "shear.stress_Pa=5.0",
                              "shear.rate_per_s=100", "fluid.viscosity_Pa_s=0.1", "run.time_s=0.01",
                              "run.dump_frames=10"])
    run = run_scene(scene, tmp_path / "run")
    assert run.ok, run.summary.get("error")
    ts = run.timeseries
    # the spheres hardly meet: the particles carry under 1e-3 of the stress
    assert (ts["tau_plate_total_Pa"].abs() < 1e-3 * 5.0).all()
    late = ts[ts["time_s"] > 0.002]
    assert np.allclose(late["strain_rate_per_s"], 50.0, rtol=1e-3)  # sigma / eta
    assert ts["strain"].iloc[-1] == pytest.approx(50.0 * 0.01, rel=0.02)  # the approach from rate 0 is short
    creep = run.summary["creep"]
    assert creep["state"] == "flowing" and creep["apparent_viscosity_Pa_s"] == pytest.approx(0.1, rel=1e-3)
    # LAMMPS's box: the tilt of each frame is the recorded strain x L (folded by the flips)
    edge = build_deck(scene, resolve_plugin()[0]).derived.box_edge_red
    strain_at = dict(zip(ts["step"].astype(int), ts["strain"]))
    tilts = dump_tilts(tmp_path / "run" / "dump.lammpstrj")
    checked = 0
    for step, tilt in tilts.items():
        if step in strain_at:
            want = folded_tilt(strain_at[step], edge)
            assert tilt == pytest.approx(want, abs=1e-9 * edge)
            checked += 1
    assert checked >= 8


@pytest.fixture(scope="module")
def creep_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("creep")
    out = {}
    for stress in (3.0, 300.0):
        scene = load_scene(None, FIELD + [f"shear.stress_Pa={stress}", f"shear.rate_per_s={10 * stress + 1}",
                                          "run.time_s=0.01"])
        run = run_scene(scene, tmp / f"s{stress:g}")
        assert run.ok, run.summary.get("error")
        out[stress] = run
    return out


def test_in_the_field_a_small_stress_creeps_to_a_stop_and_a_large_one_flows(creep_runs):
    """N = 100, 171 kA/m, 10 ms, eta = 0.1 Pa s: at 3 Pa (the liquid alone would strain by
    0.3) the strain stays below 0.1 and hardly moves over the window; at 300 Pa the suspension
    flows, far slower than the liquid alone (apparent viscosity > 10 eta)."""
    small, large = creep_runs[3.0], creep_runs[300.0]
    assert small.timeseries["strain"].abs().max() < 0.1
    assert abs(small.summary["creep"]["window_strain"]) < 0.1 * 30.0 * 0.005
    c = large.summary["creep"]
    assert c["window_strain"] > 0.3 and c["mean_rate_per_s"] > 2 * c["rate_sem_per_s"] > 0
    assert c["apparent_viscosity_Pa_s"] > 10 * 0.1
    # the controller carries the stress: over the window, eta gdot + tau_p is sigma on average
    ts = large.timeseries
    window = ts[ts["time_s"] >= 0.005]
    carried = 0.1 * window["strain_rate_per_s"] + window["tau_plate_total_Pa"]
    assert carried.mean() == pytest.approx(300.0, rel=0.05)


def test_a_continued_creep_run_is_the_uninterrupted_one(tmp_path):
    scene = load_scene(None, FIELD + ["shear.stress_Pa=30.0", "shear.rate_per_s=301", "run.time_s=0.002"])


    whole = run_scene(scene, tmp_path / "whole")
    part = run_scene(scene, tmp_path / "part", stop=StopAt(300))
    assert part.summary["status"] == "interrupted"
    cont = continue_run(tmp_path / "part", time_s=scene.run.time_s)
    a, b = whole.timeseries, cont.timeseries
    assert cont.ok and len(a) == len(b)
    for column in ("strain", "strain_rate_per_s", "control_gain", "tau_plate_total_Pa"):
        x, y = a[column].to_numpy(float), b[column].to_numpy(float)
        assert np.abs(x - y).max() <= 1e-7 * float(np.abs(x).max()), column


@pytest.mark.parametrize(("sets", "message"), [
    (["shear.mode=\"stress\""], "shear.stress_Pa is required for shear.mode = 'stress'"),
    (["shear.stress_Pa=5.0"], "shear.stress_Pa = 5.0 applies only to shear.mode = 'stress' (now 'steady')"),
    (["shear.mode=\"stress\"", "shear.stress_Pa=50.0", "shear.rate_per_s=100"],
     "shear.stress_Pa / fluid.viscosity_Pa_s = 500 1/s (the rate without particles) exceeds shear.rate_per_s = 100"),
    (["shear.mode=\"stress\"", "shear.stress_Pa=-1.0"], "shear.stress_Pa = -1.0"),
    (["shear.mode=\"stress\"", "shear.stress_Pa=5.0", "field.H_kA_per_m=171", "run.sample_every_steps=500"],
     "run.sample_every_steps = 500: with shear.mode = 'stress' the controller needs a sample every"),
])
def test_bad_stress_input_is_one_line(capsys, sets, message):
    code = main(["validate", *[arg for s in sets for arg in ("--set", s)]])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err
    assert len([line for line in err.splitlines() if line.strip()]) == 1


def test_the_plate_stress_by_class_of_a_creeping_run_adds_up_to_its_own(tmp_path):
    """The analysis recomputes tau_plate per cluster class from the dumps with the one-step
    tilt lag of the step that ended at the frame. In stress control that step ran at the
    controller's rate (the strain_rate_per_s of the sample), not at the cap shear.rate_per_s:
    with the cap 100x the creep rate, the cap's lag would shift the pairs across the z boundary
    by 100x their real lag, and the classes would no longer add up to the run's tau_plate."""
    from mrlammps.analyses import structure as an  # noqa: PLC0415

    scene = load_scene(None, ["system.n_particles=100", "dipole.cutoff_d=3.0", "field.H_kA_per_m=171",
                              "friction.mu=1.0", "shear.mode=\"stress\"", "shear.stress_Pa=3.0",
                              "shear.rate_per_s=3000", "run.time_s=0.002", "run.dump_frames=4"])
    run = run_scene(scene, tmp_path / "run")
    assert run.ok, run.summary.get("error")
    df = an.analyze_run(tmp_path / "run", plot=False)
    merged = df.merge(run.timeseries, on="step")
    late = merged[merged["step"] > 0]
    assert len(late) >= 3
    # the controller's rate is far below the cap, so a lag from the cap would be far off
    assert (late["strain_rate_per_s"].abs() < 0.2 * 3000).all()
    by_class = late[[f"tau_plate_{c}_Pa" for c in an.CLASSES]].sum(axis=1)
    np.testing.assert_allclose(by_class, late["tau_plate_total_Pa"], rtol=1e-6,
                               atol=1e-9 * late["tau_plate_total_Pa"].abs().max())
