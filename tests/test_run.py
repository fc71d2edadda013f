"""End-to-end runs through the package: files on disk, summary, dumps, failure handling."""

import json

import numpy as np
import pytest

from mrlammps.analyses.dumps import open_dump, per_atom_stress_totals
from mrlammps.cli.main import main
from mrlammps.record.results import format_table, steady_state
from mrlammps.record.run_record import read_timeseries
from mrlammps.scene.load import load_scene
from mrlammps.simulate import run_scene

SMALL = ["system.n_particles=150", "run.time_s=0.002", "run.dump_frames=4"]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "a"
    assert main(["run", "-o", str(out), "--quiet", *sum((["--set", s] for s in SMALL), [])]) == 0
    return out


def test_run_directory_holds_every_promised_file(small_run):
    for name in ["scene.toml", "in.lammps", "vdw.table", "log.lammps", "timeseries.csv",
                 "timeseries.parquet", "dump.lammpstrj", "summary.json"]:
        assert (small_run / name).is_file(), name
    summary = json.loads((small_run / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["contributions"] == ["magnetic", "vdw", "normal", "tangential"]
    prov = summary["provenance"]
    assert prov["integrator"] == "plugin" and prov["seed"] == 2020 and prov["steps_per_s"] > 0
    assert len(prov["deck_sha256"]) == 64
    ss = summary["steady_state"]
    for kind in ("plate", "xz", "paper"):
        for c in summary["contributions"] + ["total"]:
            entry = ss[f"tau_{kind}_{c}_Pa"]
            assert np.isfinite(entry["mean"]) and entry["sem"] >= 0
            assert {"ci95_halfwidth", "n_eff", "stationary", "drift_per_window", "steady_start_s"} <= set(entry)
    # The total is the sum of its parts.
    parts = sum(ss[f"tau_plate_{c}_Pa"]["mean"] for c in summary["contributions"])
    assert parts == pytest.approx(ss["tau_plate_total_Pa"]["mean"], rel=1e-9)


def test_the_deck_is_the_one_that_ran_and_says_what_it_does(small_run):
    deck = (small_run / "in.lammps").read_text()
    assert "plugin          load" in deck and "mr/overdamped" in deck and "deform 1 xz erate" in deck
    assert "remap v" in deck and "pair_coeff      * * mr/contact " in deck  # hertz + mindlin (docs/model.md)
    assert deck.rstrip().splitlines()[-1].startswith("run ")
    log = (small_run / "log.lammps").read_text()
    assert "ERROR" not in log


def test_per_atom_stress_sums_to_the_pair_virial(small_run):
    """sum_i stress/atom / V (from the dump, read with MDAnalysis) = the run's pair virial."""
    dump = per_atom_stress_totals(small_run)
    series = read_timeseries(small_run)
    merged = dump.merge(series, on="step")
    assert len(merged) >= 3
    scale = np.abs(merged["W_xx_total_Pa"]).max()
    np.testing.assert_allclose(merged["W_xx_Pa"], merged["W_xx_total_Pa"], atol=1e-6 * scale)
    np.testing.assert_allclose(merged["W_zz_Pa"], merged["W_zz_total_Pa"], atol=1e-6 * scale)
    # LAMMPS's xz entry is sum dx F_z: minus the tau_xz number.
    np.testing.assert_allclose(merged["W_xz_Pa"], -merged["tau_xz_total_Pa"], atol=1e-6 * scale)


def test_dump_is_readable_by_mdanalysis_with_the_sheared_box(small_run):
    u = open_dump(small_run)
    assert u.atoms.n_atoms == 150
    ts = u.trajectory[-1]
    assert {"mux", "muy", "muz", "omegay", "c_atom_stress[5]"} <= set(ts.data)
    assert np.allclose(ts.data["muz"], ts.data["muz"][0]) and np.allclose(ts.data["mux"], 0)
    assert ts.has_forces
    # The box tilts as the strain grows (gamma = xz / Lz), so the cell is no longer orthogonal.
    assert ts.dimensions[4] != pytest.approx(90.0)


def test_steady_state_reports_uncertainty_and_flags_a_drifting_window():
    """A constructed time series: one column stationary, one still rising through the window."""
    import pandas as pd
    from scipy.signal import lfilter

    rng = np.random.default_rng(3)
    n = 400
    noise = lfilter([np.sqrt(1 - 0.9**2)], [1, -0.9], rng.standard_normal(n))  # tau_int = 19 samples
    t = np.linspace(0.0, 0.004, n)
    frame = pd.DataFrame({"step": np.arange(n), "time_s": t, "strain": t,
                          "tau_plate_total_Pa": 100.0 + 3.0 * noise,
                          "tau_plate_magnetic_Pa": 40.0 + 30.0 * t / t[-1] + 3.0 * noise})
    ss = steady_state(frame, 0.002)
    flat, rising = ss["tau_plate_total_Pa"], ss["tau_plate_magnetic_Pa"]
    assert flat["n_samples"] == (t >= 0.002).sum()
    assert flat["mean"] == pytest.approx(100.0, abs=3 * flat["sem"])
    # true sem of the window mean: 3 sqrt(19 / 200) = 0.92 Pa; the naive one is 0.21 Pa
    assert 0.5 < flat["sem"] < 1.6
    assert flat["ci95_halfwidth"] > 1.96 * flat["sem"]
    assert flat["stationary"] and 5 < flat["n_eff"] < 25 and type(flat["stationary"]) is bool
    assert not rising["stationary"]
    assert rising["drift_per_window"] == pytest.approx(15.0, abs=3 * rising["drift_sem"] + 1)
    table = format_table(ss, ["magnetic"])
    assert "tau_plate_total_Pa is not stationary" not in table
    stats_only_rising = {"tau_plate_total_Pa": rising}
    assert "WARNING: the headline tau_plate_total_Pa is not stationary" in format_table(stats_only_rising, [])


def test_blow_up_stops_with_a_diagnostic_and_keeps_the_data(tmp_path):
    scene = load_scene(overrides=["system.n_particles=150", "run.time_s=0.002", "run.dump_frames=0",
                                  "run.timestep_s=2e-5"])
    result = run_scene(scene, tmp_path / "boom")
    assert result.status == "failed"
    msg = result.summary["error"]
    assert "timestep" in msg and "reduce" in msg.lower()
    assert (tmp_path / "boom" / "timeseries.csv").read_text().count("\n") >= 2
    assert json.loads((tmp_path / "boom" / "summary.json").read_text())["status"] == "failed"


def test_plain_lammps_route_runs_without_the_plugin(tmp_path):
    scene = load_scene(overrides=SMALL[:2] + ["run.dump_frames=0", "dipole.style='sf'",
                                              "field.multibody_correction=false", "kinetics.rotation='none'"])
    result = run_scene(scene, tmp_path / "plain", plugin_path=False)
    assert result.ok and result.summary["provenance"]["integrator"] == "fix-move"
    assert "fix             kinetics all move variable" in (tmp_path / "plain" / "in.lammps").read_text()


def test_installed_package_renders_outside_the_source_tree(tmp_path):
    """The installed copy (not this checkout) must find its templates and scenes."""
    import subprocess
    import sys

    probe = subprocess.run([sys.executable, "-c", "import mrlammps, sys; print(mrlammps.__file__)"],
                           cwd=tmp_path, capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip("mrlammps is not installed in this environment (source checkout only)")
    proc = subprocess.run([sys.executable, "-m", "mrlammps.cli", "render", "-o", str(tmp_path / "deck"),
                           "--set", "system.n_particles=150"], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    deck_lines = (tmp_path / "deck" / "in.lammps").read_text().splitlines()
    assert sum(line.startswith("pair_coeff") for line in deck_lines) == 3


def test_without_the_plugin_a_scene_that_needs_it_is_refused_clearly(tmp_path):
    from mrlammps.deck.errors import DeckError

    with pytest.raises(DeckError) as info:
        run_scene(load_scene(overrides=SMALL), tmp_path / "x", plugin_path=False)
    msg = str(info.value)
    assert "plugin is not available" in msg and "rotation = 'overdamped'" in msg and "'point'" in msg
    assert not (tmp_path / "x" / "summary.json").exists()


def test_analyze_and_snapshot_commands(small_run):
    assert main(["analyze", str(small_run)]) == 0
    summary = json.loads((small_run / "summary.json").read_text())
    assert "structure" in summary and summary["status"] == "completed"
    assert (small_run / "structure.parquet").is_file() and (small_run / "structure.png").is_file()
    out = small_run / "snap.png"
    assert main(["snapshot", str(small_run), "--time", "1ms", "--renderer", "matplotlib", "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["analyze", str(small_run / "missing")]) == 2


def test_a_time_step_above_the_bound_is_warned_about_at_the_start(tmp_path, capsys):
    scene = load_scene(overrides=["system.n_particles=150", "run.time_s=0.00002", "run.dump_frames=0",
                                  "run.timestep_s=2e-7"])
    result = run_scene(scene, tmp_path / "w")
    err = capsys.readouterr().err
    assert "exceeds the stability bound" in err and "auto" in err
    assert any("exceeds the stability bound" in n for n in result.summary["notes"])


def _stat(mean, sem, n_eff, stationary, drift=0.0, drift_sem=1.0, start=0.015):
    return {"mean": mean, "sem": sem, "n_eff": n_eff, "stationary": stationary, "trustworthy": n_eff >= 10,
            "drift_per_window": drift, "drift_sem": drift_sem, "steady_start_s": start, "ci95_halfwidth": 4 * sem}


def test_an_uncertain_result_gets_one_plain_line_on_what_and_what_to_do():
    """#25 item 9: the quick start printed five WARNING lines (the statistics of its first run,
    main 18da4db). What is uncertain and what to do fit in one line."""
    stats = {"tau_plate_total_Pa": _stat(244.0, 9.7, 5.1, True),
             "tau_xz_total_Pa": _stat(52.6, 9.5, 2.5, False, 27.4, 9.5, 0.0217),
             "tau_paper_total_Pa": _stat(52.4, 9.7, 2.5, False, 27.9, 9.7, 0.0221)}
    text = format_table(stats, [], window_s=(0.015, 0.03))
    warnings = [ln for ln in text.splitlines() if "WARNING" in ln]
    assert len(warnings) == 1, text
    (line,) = warnings
    assert "tau_plate_total_Pa" in line and "5.1 independent samples" in line  # what is uncertain
    assert "tau_xz_total_Pa" in line and "tau_paper_total_Pa" in line
    assert "--set run.time_s=" in line  # what to do
    # 15 independent samples wanted: the window (15 ms) three times as long, from 15 ms
    assert "--set run.time_s=0.06 " in line
