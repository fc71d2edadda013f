"""Nothing lost, nothing stale (issue 14): output directories, interrupts and bad input.

Every test here uses tiny systems (50 spheres, a few thousand steps) and real files; the
Ctrl-C tests send real SIGINTs to real subprocesses, bounded in time."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from mrlammps.cli.main import main
from mrlammps.scene.load import SceneError, load_scene, scene_from_dict

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT))
TINY = ["system.n_particles=50", "system.volume_fraction=0.05", "dipole.cutoff_d=3.0", "run.time_s=0.0005"]


def sets(*items: str) -> list[str]:
    return sum((["--set", s] for s in items), [])


def cli(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "mrlammps.cli", *args], env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def wait_for(predicate, timeout_s: float, what: str) -> None:
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def one_error_line(err: str) -> str:
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert "Traceback" not in err, err
    assert len(lines) >= 1 and lines[0].startswith("error:"), err
    return err


@pytest.fixture(scope="module")
def dumped_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("rel") / "a"
    assert main(["run", "-o", str(out), "--quiet", *sets(*TINY, "run.dump_frames=2")]) == 0
    return out


# 1 -------------------------------------------------------------------------------------------

def test_overwrite_leaves_nothing_of_the_earlier_run(tmp_path):
    out = tmp_path / "r"
    assert main(["run", "-o", str(out), "--quiet", *sets(*TINY, "run.dump_frames=2")]) == 0
    assert (out / "dump.lammpstrj").exists()
    assert main(["analyze", str(out)]) == 0 and (out / "structure.parquet").exists()
    assert main(["run", "-o", str(out), "--quiet", "--overwrite", *sets(*TINY, "run.dump_frames=0")]) == 0
    assert not (out / "dump.lammpstrj").exists() and not (out / "structure.parquet").exists()
    assert json.loads((out / "summary.json").read_text())["files"]["dump"] is None


def test_overwrite_never_empties_a_directory_holding_other_files(tmp_path, capsys):
    out = tmp_path / "r"
    out.mkdir()
    # a run of mrlammps from before the file lists (its summary names the package), and a file of the user's
    (out / "summary.json").write_text('{"status": "completed", "provenance": {"mrlammps": "0.1.0"}}\n')
    (out / "notes.txt").write_text("mine\n")
    assert main(["run", "-o", str(out), "--quiet", "--overwrite", *sets(*TINY, "run.dump_frames=0")]) == 2
    err = one_error_line(capsys.readouterr().err)
    assert "notes.txt" in err
    assert (out / "notes.txt").read_text() == "mine\n"


# 5 -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["..", ".", ".hidden", "a/b", ""])
def test_scene_names_are_file_name_safe(name):
    with pytest.raises(SceneError) as info:
        scene_from_dict({"name": name})
    assert "name" in str(info.value)


def test_a_run_never_writes_over_its_input_file(tmp_path, capsys):
    folder = tmp_path / "exp"
    folder.mkdir()
    scene = folder / "scene.toml"
    text = 'name = "exp"\n[system]\nn_particles = 50\nvolume_fraction = 0.05\n[run]\ntime_s = 0.0005\n'
    scene.write_text(text)
    assert main(["run", str(scene), "-o", str(folder), "--quiet"]) == 2
    assert "scene.toml" in one_error_line(capsys.readouterr().err)
    assert main(["render", str(scene), "-o", str(folder)]) == 2
    assert scene.read_text() == text and sorted(p.name for p in folder.iterdir()) == ["scene.toml"]


# 6 -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("section, key, value", [
    ("system", "n_particles", "60"), ("system", "n_particles", 60.0), ("friction", "mu", "0.5"),
    ("friction", "mu", True), ("field", "multibody_correction", "off"), ("field", "multibody_correction", 1),
    ("run", "timestep_s", "1e-7"),
])
def test_scene_types_are_strict(section, key, value):
    with pytest.raises(SceneError) as info:
        scene_from_dict({section: {key: value}})
    assert f"{section}.{key}" in str(info.value)


def test_overrides_from_text_are_typed_toml_values():
    s = load_scene(overrides=["system.n_particles=600", "friction.mu=1", "field.multibody_correction=false",
                              "kinetics.rotation=none", "run.timestep_s=auto", "run.time_s=2e-3",
                              "dipole.style='sf'", "field.multibody_correction=false", "kinetics.rotation=none"])
    assert s.system.n_particles == 600 and s.friction.mu == 1.0 and isinstance(s.friction.mu, float)
    assert s.field.multibody_correction is False and s.kinetics.rotation == "none" and s.dipole.style == "sf"
    with pytest.raises(SceneError, match="field.multibody_correction"):
        load_scene(overrides=["field.multibody_correction=off"])
    with pytest.raises(SceneError, match="system.n_particles"):
        load_scene(overrides=["system.n_particles=60.5"])


# 8 -------------------------------------------------------------------------------------------

def test_bad_input_and_wrong_paths_give_one_line_and_rc_2(tmp_path, capsys, dumped_run):
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"name = \"\xff\xfe\"\n")
    plain_file = tmp_path / "file"
    plain_file.write_text("x")
    not_a_sweep = tmp_path / "empty"
    not_a_sweep.mkdir()
    cases = [
        (["validate", *sets("friction=1")], "friction"),
        (["validate", str(binary)], "UTF-8"),
        (["validate", str(tmp_path)], "directory"),
        (["render", "-o", "/proc/x", *sets(*TINY)], "/proc/x"),
        (["render", "-o", str(plain_file / "sub"), *sets(*TINY)], "file"),
        (["run", "-o", str(plain_file / "sub"), "--quiet", *sets(*TINY)], "file"),
        (["results", str(not_a_sweep)], "sweep"),
        (["snapshot", str(dumped_run), "--frame", "99"], "frame"),
        (["snapshot", str(dumped_run), "--time", "20xs"], "20xs"),
        (["snapshot", str(dumped_run), "--time", "0.0001"], "unit"),
        (["snapshot", str(dumped_run), "--time", "1s"], "ms"),
    ]
    for argv, needle in cases:
        assert main(argv) == 2, argv
        err = one_error_line(capsys.readouterr().err)
        assert needle in err, (argv, err)


def test_results_into_a_closed_pipe_is_quiet(tmp_path):
    matrix = tmp_path / "m.toml"
    matrix.write_text('name = "p"\n[set]\n"system.n_particles" = 50\n"system.volume_fraction" = 0.05\n'
                      '"dipole.cutoff_d" = 3.0\n[axes]\n"friction.mu" = [0.1, 0.2, 0.3]\n')
    from mrlammps.studies.manifest import write_manifest
    from mrlammps.studies.matrix import expand, load_matrix

    spec = load_matrix(matrix)  # a sweep of three pending runs (a dry run writes no sweep.json)
    (tmp_path / "s").mkdir()
    write_manifest(tmp_path / "s", spec, expand(spec))
    proc = cli("results", str(tmp_path / "s"))
    proc.stdout.close()  # the reader went away before anything was written (`| head`)
    err = proc.stderr.read()
    assert proc.wait(timeout=60) == 1
    assert "Traceback" not in err and "BrokenPipe" not in err, err


# 2 -------------------------------------------------------------------------------------------

MATRIX = """
name = "{name}"
[set]
"system.n_particles" = 50
"system.volume_fraction" = 0.05
"dipole.cutoff_d" = 3.0
"run.time_s" = {time_s}
"run.dump_frames" = 0
[axes]
{axes}
"""


def matrix_file(path: Path, axes: str = '"friction.mu" = [0.5]', time_s: float = 0.0005, name: str = "m") -> Path:
    path.write_text(MATRIX.format(axes=axes, time_s=time_s, name=name))
    return path


def test_a_damaged_summary_makes_the_run_pending_with_a_warning(tmp_path, capsys):
    from mrlammps.studies.sweep import run_sweep
    from mrlammps.studies.table import collect

    out = tmp_path / "s"
    matrix = matrix_file(tmp_path / "m.toml")
    table = run_sweep(matrix, out, jobs=1, progress=False)
    key = table["key"][0]
    summary = out / "runs" / key / "summary.json"
    summary.write_text(summary.read_text()[:100])  # truncated: a crash or a full disk
    capsys.readouterr()
    assert collect(out)["status"][0] == "pending"
    assert main(["results", str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and key in err and "Traceback" not in err
    table = run_sweep(matrix, out, jobs=1, progress=False)  # the sweep goes on: the run is redone
    assert table["status"][0] == "completed"
    assert json.loads(summary.read_text())["status"] == "completed"


# 3 -------------------------------------------------------------------------------------------

def test_another_matrix_into_a_sweep_dir_is_refused_or_merged(tmp_path, capsys):
    out = tmp_path / "s"
    m1 = matrix_file(tmp_path / "m1.toml", '"friction.mu" = [0.2, 0.5]', name="one")
    m2 = matrix_file(tmp_path / "m2.toml", '"field.H_kA_per_m" = [10, 20]', name="two")
    m2.write_text(m2.read_text().replace("[axes]", '"field.magnetization" = "langevin"\n[axes]'))  # H counts
    assert main(["sweep", str(m1), "-o", str(out), "--quiet"]) == 0
    manifest = (out / "sweep.json").read_text()
    capsys.readouterr()
    for dry in ([], ["--dry-run"]):
        assert main(["sweep", str(m2), "-o", str(out), "--quiet", *dry]) == 2
        err = one_error_line(capsys.readouterr().err)
        assert "--merge" in err and "another -o" in err
    assert (out / "sweep.json").read_text() == manifest
    assert (out / "matrix.toml").read_text() == m1.read_text()
    # The same matrix again resumes (no refusal).
    assert main(["sweep", str(m1), "-o", str(out), "--quiet"]) == 0
    # An explicit merge: both matrices' runs in one table, both matrix files kept.
    assert main(["sweep", str(m2), "-o", str(out), "--quiet", "--merge"]) == 0
    runs = json.loads((out / "sweep.json").read_text())["runs"]
    assert len(runs) == 4
    assert main(["results", str(out)]) == 0
    shown = capsys.readouterr().out
    assert "friction.mu" in shown and "field.H_kA_per_m" in shown
    assert (out / "matrix.toml").read_text() == m1.read_text()
    assert (out / "matrix-2.toml").read_text() == m2.read_text()


# 7 -------------------------------------------------------------------------------------------

def test_a_run_shorter_than_a_step_or_with_too_few_samples_is_refused(tmp_path, capsys):
    assert main(["render", "-o", str(tmp_path / "a"), *sets(*TINY, "run.time_s=1e-9")]) == 2
    err = one_error_line(capsys.readouterr().err)
    assert "run.time_s" in err and "time step" in err
    # 5083 steps sampled every 2000: the second half holds 2 samples, too few for an error bar.
    assert main(["render", "-o", str(tmp_path / "b"), *sets(*TINY, "run.sample_every_steps=2000")]) == 2
    err = one_error_line(capsys.readouterr().err)
    assert "run.sample_every_steps" in err and "samples" in err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


# 9 -------------------------------------------------------------------------------------------

def test_render_refuses_a_directory_holding_a_run(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "-o", str(out), "--quiet", *sets(*TINY, "run.dump_frames=0")]) == 0
    deck = (out / "in.lammps").read_text()
    assert main(["render", "-o", str(out), *sets(*TINY, "friction.mu=2.0")]) == 2
    assert "--overwrite" in one_error_line(capsys.readouterr().err)
    assert (out / "in.lammps").read_text() == deck
    assert main(["render", "-o", str(out), "--overwrite", *sets(*TINY, "friction.mu=2.0")]) == 0
    assert not (out / "summary.json").exists() and not (out / "timeseries.csv").exists()
    assert (out / "in.lammps").read_text() != deck


# 11 ------------------------------------------------------------------------------------------

def test_analyze_and_compare_say_that_a_run_failed(tmp_path, capsys, dumped_run):
    bad = tmp_path / "boom"
    argv = ["run", "-o", str(bad), "--quiet", *sets(*TINY, "run.dump_frames=2", "run.timestep_s=2e-5")]
    assert main(argv) == 1
    capsys.readouterr()
    assert main(["analyze", str(bad)]) == 0
    out = capsys.readouterr().out
    assert "failed" in out and "frame" in out
    assert main(["compare", str(dumped_run), str(bad), "-o", str(tmp_path / "c.png")]) == 0
    out = capsys.readouterr().out
    assert "run_1" in out and "failed" in out


# 12 ------------------------------------------------------------------------------------------

def test_the_api_refuses_an_existing_run_like_the_cli(tmp_path):
    from mrlammps.record.rundir import RunDirectoryError
    from mrlammps.simulate import run_scene

    scene = load_scene(overrides=[*TINY, "run.dump_frames=0"])
    assert run_scene(scene, tmp_path / "r").ok
    first = (tmp_path / "r" / "summary.json").read_text()
    with pytest.raises(RunDirectoryError, match="overwrite"):
        run_scene(scene, tmp_path / "r")
    assert (tmp_path / "r" / "summary.json").read_text() == first
    assert run_scene(scene, tmp_path / "r", overwrite=True).ok


def test_an_error_during_deck_setup_writes_a_failed_summary(tmp_path, make_scene, plugin_path):
    from mrlammps.simulate import run_scene

    # Two spheres 0.3 d apart with van der Waals on: inside the vdW table's inner end, so
    # LAMMPS stops in the setup of the first `run 0`, before any chunk.
    scene = make_scene({"material": {"hamaker_J": 3e-20}, "field": {"H_kA_per_m": 34.0}})
    result = run_scene(scene, tmp_path / "r", plugin_path=plugin_path, positions_d=[[2, 2, 2], [2.3, 2, 2]])
    assert result.status == "failed"
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["status"] == "failed" and "0.5 d" in summary["error"]


def test_a_second_run_into_a_busy_directory_is_refused(tmp_path, capsys):
    out = tmp_path / "r"
    proc = cli("run", "-o", str(out), "--quiet", *sets(*TINY, "run.time_s=0.02", "run.dump_frames=0"))
    try:
        wait_for(lambda: (out / "timeseries.csv").exists(), 60, "the first run to start")
        assert main(["run", "-o", str(out), "--quiet", "--overwrite", *sets(*TINY)]) == 2
        err = one_error_line(capsys.readouterr().err)
        assert "another" in err and str(proc.pid) in err
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"


# 13 ------------------------------------------------------------------------------------------

def test_progress_without_a_terminal_is_a_few_plain_lines(tmp_path):
    proc = cli("run", "-o", str(tmp_path / "r"), *sets(*TINY, "run.dump_frames=0"))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "\r" not in err
    lines = [line for line in err.splitlines() if "%" in line]
    assert 2 <= len(lines) <= 12, err
    assert "100%" in lines[-1]


# 4 -------------------------------------------------------------------------------------------

def start_sweep_until_its_second_run(tmp_path):
    """(process, sweep dir, matrix) of a 3-run sweep in its own session, once the first run
    has finished and the second has started."""
    out = tmp_path / "s"
    matrix = matrix_file(tmp_path / "m.toml", '"friction.mu" = [0.2, 0.5, 1.0]', time_s=0.003)
    proc = cli("sweep", str(matrix), "-o", str(out), "-j", "1", "--quiet", start_new_session=True)

    def second_run_going() -> bool:
        runs = out / "runs"
        return (runs.exists() and len(list(runs.glob("*/summary.json"))) == 1
                and len(list(runs.glob("*/timeseries.csv"))) == 2)
    try:
        wait_for(second_run_going, 120, "the second run to start")
    except BaseException:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    return proc, out, matrix


def test_ctrl_c_on_a_sweep_stops_marks_and_writes_the_table(tmp_path):
    proc, out, matrix = start_sweep_until_its_second_run(tmp_path)
    try:
        time.sleep(0.3)
        sent = time.time()
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does: the whole group
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert time.time() - sent < 15
    assert proc.returncode == 1, err
    assert "Traceback" not in err
    assert "interrupted" in err.strip().splitlines()[-1]
    table = pd.read_csv(out / "results.csv")
    assert sorted(table["status"]) == ["completed", "interrupted", "pending"]
    pending = table[table["status"] == "pending"]["key"].iloc[0]
    assert not (out / "runs" / pending / "summary.json").exists()  # the queued run never started
    # A resume finishes what was interrupted.
    from mrlammps.studies.sweep import run_sweep
    assert set(run_sweep(matrix, out, jobs=2, progress=False)["status"]) == {"completed"}


def test_repeated_ctrl_c_on_a_run_still_leaves_a_summary(tmp_path):
    out = tmp_path / "r"
    proc = cli("run", "-o", str(out), "--quiet", *sets(*TINY, "run.time_s=0.02", "run.dump_frames=0"))
    _stop_after_samples_and_check(proc, out, _sigint_four_times, 30)


# 10 ------------------------------------------------------------------------------------------

def test_runs_beyond_2_to_the_31_steps_are_split_and_every_render_says_the_cost(tmp_path, capsys):
    out = tmp_path / "d"
    argv = ["render", "-o", str(out), *sets(*TINY, "run.time_s=100", "material.youngs_modulus_Pa=5e11",
                                         "run.dump_frames=0")]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    deck = (out / "in.lammps").read_text()
    runs = [int(line.split()[1]) for line in deck.splitlines() if line.startswith("run ")]
    from mrlammps.deck.build import build_deck
    total = build_deck(load_scene(overrides=[*TINY, "run.time_s=100", "material.youngs_modulus_Pa=5e11",
                                             "run.dump_frames=0"]), "x").total_steps
    assert total > 2**31 and len(runs) >= 2
    assert sum(runs) == total and max(runs) <= 2**31 - 1
    assert f"{total} steps" in printed and "wall time" in printed
    matrix = matrix_file(tmp_path / "m.toml", '"friction.mu" = [0.2, 0.5]')
    assert main(["sweep", str(matrix), "-o", str(tmp_path / "s"), "--dry-run", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "steps" in printed and "wall time" in printed


def test_a_split_deck_runs_under_plain_lammps_with_the_same_step_count(tmp_path):
    """The split trailer is valid LAMMPS: force a tiny split and run the standalone deck."""
    from mrlammps.deck import build as deck_mod
    from mrlammps.engine.lammps_loader import new_instance
    from mrlammps.simulate import prepare

    scene = load_scene(overrides=[*TINY, "run.time_s=2e-5", "run.dump_frames=0", "dipole.style='sf'",
                                  "field.multibody_correction=false", "kinetics.rotation='none'"])
    old = deck_mod.MAX_RUN_STEPS
    deck_mod.MAX_RUN_STEPS = 70
    try:
        d = prepare(scene, tmp_path, None)
    finally:
        deck_mod.MAX_RUN_STEPS = old
    runs = [int(line.split()[1]) for line in d.text.splitlines() if line.startswith("run ")]
    assert len(runs) >= 2 and max(runs) <= 70 and sum(runs) == d.total_steps
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        lmp = new_instance(log=tmp_path / "log.lammps")
        lmp.file("in.lammps")
        assert int(lmp.get_thermo("step")) == d.total_steps
        lmp.close()
    finally:
        os.chdir(cwd)


def test_sigterm_to_a_sweep_alone_stops_it_like_ctrl_c(tmp_path):
    # a batch scheduler's time limit, or `kill PID`: the process alone, not its group; and a
    # job started in the background has SIGINT ignored, so SIGTERM is the signal that reaches it
    proc, out, _ = start_sweep_until_its_second_run(tmp_path)
    try:
        time.sleep(0.3)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 1, err
    assert "Traceback" not in err and "interrupted" in err.strip().splitlines()[-1]
    assert sorted(pd.read_csv(out / "results.csv")["status"]) == ["completed", "interrupted", "pending"]


def test_sigterm_to_a_run_writes_its_summary(tmp_path):
    out = tmp_path / "r"
    proc = cli("run", "-o", str(out), "--quiet", *sets(*TINY, "run.time_s=0.02", "run.dump_frames=0"))
    _stop_after_samples_and_check(proc, out, lambda p: p.send_signal(signal.SIGTERM), 60)


def _stop_after_samples_and_check(proc, out, stop, timeout: float) -> None:
    """Once the run has written a few samples, ``stop(proc)``; the run must end with exit
    code 1, no traceback, and an 'interrupted' summary of the steps it made."""
    try:
        wait_for(lambda: (out / "timeseries.csv").exists()
                 and (out / "timeseries.csv").read_text().count("\n") > 3, 60, "samples")
        stop(proc)
        _, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, err
    assert "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["provenance"]["steps"] > 0


def _sigint_four_times(proc) -> None:
    for _ in range(4):
        proc.send_signal(signal.SIGINT)
        time.sleep(0.05)


def test_a_signal_with_the_last_sample_keeps_the_finished_run(tmp_path):
    """Issue #24 item 1: SIGINT or SIGTERM just after timeseries.csv gains its last row (while
    the run writes its parquet and summary) used to end with rc 1, 'interrupted (Ctrl-C)' and
    no summary.json. Every path out of a run with samples writes its summary, and a run whose
    last sample was taken is complete."""
    scene = sets(*TINY, "run.time_s=0.004", "run.dump_frames=0")
    first = tmp_path / "whole"
    assert main(["run", "-o", str(first), "--quiet", *scene]) == 0
    rows = (first / "timeseries.csv").read_text().count("\n")
    for sig in (signal.SIGINT, signal.SIGTERM):
        out = tmp_path / f"stopped_{sig.name}"
        proc = cli("run", "-o", str(out), "--quiet", *scene)
        try:
            wait_for(lambda: (out / "timeseries.csv").exists()
                     and (out / "timeseries.csv").read_text().count("\n") >= rows, 60, "the last sample")
            proc.send_signal(sig)
            _, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert "Traceback" not in err, err
        summary = json.loads((out / "summary.json").read_text())
        assert summary["status"] == "completed", (sig, summary["status"], err)
        assert proc.returncode == 0, (sig, proc.returncode, err)


def test_results_tell_a_running_run_and_a_killed_one_from_a_pending_one(tmp_path, capsys):
    """A run without a summary is not always queued: one a process is writing into (its run
    directory's lock is held) is "running", one whose process died without a summary (a
    SIGKILL, a session's end) but left a checkpoint is "interrupted" (the sweep continues it).
    Both with the simulated time they reached; a run never started stays "pending"."""
    from mrlammps.studies.sweep import run_sweep
    from mrlammps.studies.table import collect

    out = tmp_path / "s"
    matrix = matrix_file(tmp_path / "m.toml", axes='"friction.mu" = [0.5, 0.6]')
    keys = list(run_sweep(matrix, out, jobs=1, progress=False)["key"])
    for key in keys:
        (out / "runs" / key / "summary.json").unlink()
    reached = float(pd.read_csv(out / "runs" / keys[0] / "timeseries.csv")["time_s"].iloc[-1])
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom mrlammps.record.rundir import run_dir_lock\n"
         "with run_dir_lock(sys.argv[1]):\n    print('held', flush=True)\n    time.sleep(120)",
         str(out / "runs" / keys[0])], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        table = collect(out).set_index("key")
        assert table.loc[keys[0], "status"] == "running"
        assert table.loc[keys[1], "status"] == "interrupted"
        assert table.loc[keys[0], "simulated_s"] == pytest.approx(reached)
        capsys.readouterr()
        assert main(["results", str(out)]) == 0
        printed = capsys.readouterr().out
        assert "running" in printed and "interrupted" in printed and "pending" not in printed
    finally:
        holder.kill()
        holder.wait()
    assert collect(out).set_index("key").loc[keys[0], "status"] == "interrupted"  # its process is gone


def test_compare_refuses_a_figure_format_it_cannot_write_and_a_truncated_time_series(tmp_path, capsys, dumped_run):
    """`compare -o x.txt` printed its whole table, then a traceback (exit 1); a time series cut
    mid-row was read without a word, its last row half empty. Both: one line, exit 2, first."""
    import shutil

    assert main(["compare", str(dumped_run), str(dumped_run), "-o", str(tmp_path / "x.txt")]) == 2
    captured = capsys.readouterr()
    err = one_error_line(captured.err)
    assert ".txt" in err and ".png" in err and "steady-state" not in captured.out, err
    broken = tmp_path / "broken"
    shutil.copytree(dumped_run, broken)
    (broken / "timeseries.parquet").unlink()
    text = (broken / "timeseries.csv").read_text()
    (broken / "timeseries.csv").write_text(text[: len(text) - len(text.splitlines()[-1]) // 2 - 1])
    assert main(["compare", str(dumped_run), str(broken), "-o", str(tmp_path / "c.png")]) == 2
    err = one_error_line(capsys.readouterr().err)
    assert "timeseries.csv" in err and "truncated" in err, err


@pytest.mark.parametrize("law, lower", [("saturated", "material.saturation_magnetization_A_per_m"),
                                        ("langevin", "field.H_kA_per_m")])
def test_the_advice_to_weaken_the_forces_names_what_sets_them(law, lower):
    """'Contacts too soft: ... or lower the field' under the saturated law, where the moments do
    not depend on the field: lowering it changes nothing. The advice names the saturation
    magnetization there, the field where the law follows it."""
    from types import SimpleNamespace

    from mrlammps.engine.health import contact_advice
    from mrlammps.engine.summary import _overlap_warning as overlap_notes

    scene = load_scene(None, [f'field.magnetization="{law}"'])
    advice = contact_advice(SimpleNamespace(scene=scene))
    assert lower in advice, advice
    if law == "saturated":
        assert "lower field" not in advice and "lower the field" not in advice, advice
    notes = overlap_notes(scene, pd.DataFrame({"max_overlap_d": [0.5]}))
    assert notes and lower in notes[0], notes


# review9 leftovers --------------------------------------------------------------------------

SMALL_BOX = ["system.n_particles=60", "system.volume_fraction=0.1", "dipole.cutoff_d=3.0", "run.time_s=0.0005",
             "run.dump_frames=2"]  # a 6.8 d box: half its width (3.4 d) is short of g(r)'s 4 d


def test_a_box_too_small_for_g_r_says_so_in_the_summary_the_figure_and_compare(tmp_path, capsys):
    """g(r) is skipped where its 4 d range exceeds half the box: structure.png had an empty
    g(r) panel (and matplotlib's 'No artists' warning), and compare ended in an IndexError."""
    import warnings

    runs = [tmp_path / "a", tmp_path / "b"]
    for k, run in enumerate(runs):
        assert main(["run", "-o", str(run), "--quiet", *sets(*SMALL_BOX, f"friction.mu={0.5 + k}")]) == 0
    capsys.readouterr()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["analyze", str(runs[0])]) == 0
    assert not [w for w in caught if "artists" in str(w.message)], [str(w.message) for w in caught]
    out = capsys.readouterr().out
    assert "g(r)" in out and "half the box" in out and "3.4" in out
    summary = json.loads((runs[0] / "structure_summary.json").read_text())
    assert "half the box" in summary["g_r_note"] and list(summary["g_r"]) == ["r_d"]
    assert main(["analyze", str(runs[1])]) == 0
    capsys.readouterr()
    assert main(["compare", *map(str, runs), "-o", str(tmp_path / "c.png")]) == 0
    out = capsys.readouterr().out
    assert "no g(r) figure" in out and "half the box" in out
    assert not (tmp_path / "c_gr.png").exists()


def test_compare_with_a_failed_reference_run_names_it_instead_of_an_empty_table(tmp_path, capsys, dumped_run):
    """A reference run that failed before its averaging window has no steady-state values:
    compare printed pandas' 'Empty DataFrame / Columns: []'."""
    bad = tmp_path / "boom"
    assert main(["run", "-o", str(bad), "--quiet", *sets(*TINY, "run.dump_frames=2", "run.timestep_s=2e-5")]) == 1
    capsys.readouterr()
    assert main(["compare", str(bad), str(dumped_run), "-o", str(tmp_path / "c.png")]) == 0
    out = capsys.readouterr().out
    assert "Empty DataFrame" not in out and "Columns: []" not in out
    assert "run_0" in out and "has no steady-state values" in out and "in any run" not in out
    assert "tau_plate_total_Pa" in out  # the other run's observables are listed


def test_analyze_of_a_sweep_says_where_g_r_was_not_computed(tmp_path, capsys):
    """analyze of a single run said so; analyze of a sweep did not."""
    matrix = tmp_path / "m.toml"
    matrix.write_text('name = "small"\n[set]\n' + "".join(
        f'"{k}" = {v}\n' for k, v in (item.split("=") for item in SMALL_BOX)) + '[axes]\n"friction.mu" = [0.5]\n')
    assert main(["sweep", str(matrix), "-o", str(tmp_path / "s"), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["analyze", str(tmp_path / "s")]) == 0
    out = capsys.readouterr().out
    assert "note:" in out and "g(r) not computed" in out and "half the box" in out, out
