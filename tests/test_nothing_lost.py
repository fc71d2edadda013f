"""Nothing lost, nothing stale, round two (issue 24, items 3-10): the user's own files in an
output directory, a damaged sweep manifest, Ctrl-C of a Dask sweep, the automatic step at
the schema's extremes, MPI ranks beyond the cores, bad input as one line, and the smaller
items (quotes in -o, a full disk, truncated dumps, deep overlaps, a corrupt plugin).

Tiny systems (50 spheres, a fraction of a millisecond) and real files, real LAMMPS."""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mrlammps.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT))
TINY = ["system.n_particles=50", "system.volume_fraction=0.05", "dipole.cutoff_d=3.0", "run.time_s=0.0005",
        "run.dump_frames=0"]
TABLE = "H_A_per_m,M_A_per_m\n0,0\n1e5,2e5\n1e6,4e5\n"


def sets(*items: str) -> list[str]:
    return sum((["--set", s] for s in items), [])


def one_line(err: str) -> str:
    """The error output is one line starting with "error:" (and no traceback)."""
    assert "Traceback" not in err, err
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), err
    return lines[0]


# 3 -------------------------------------------------------------------------------------------

def test_a_users_table_in_the_output_directory_is_never_deleted(tmp_path, capsys):
    """The scene names the user's magnetization_table.csv lying in -o: the run reads it where
    it is (no copy over it), and neither the run nor --overwrite deletes it."""
    out = tmp_path / "o"
    out.mkdir()
    table = out / "magnetization_table.csv"
    table.write_text(TABLE)
    law = ['field.magnetization="table"', f'field.magnetization_table="{table}"']
    assert main(["run", "-o", str(out), "--quiet", *sets(*TINY, *law)]) == 0
    assert table.read_text() == TABLE
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"
    assert main(["run", "-o", str(out), "--quiet", "--overwrite", *sets(*TINY, *law)]) == 0
    assert table.read_text() == TABLE
    # the resolved scene names the user's file, and the run directory alone loads again
    assert main(["validate", str(out / "scene.toml")]) == 0


def test_a_users_diameter_list_in_the_output_directory_is_never_deleted(tmp_path):
    out = tmp_path / "deck"
    out.mkdir()
    sizes = out / "diameters.csv"
    text = "diameter_m\n" + "\n".join(["2.8e-7", "3.2e-7"] * 25) + "\n"
    sizes.write_text(text)
    dist = f'material.size_distribution={{kind = "list", diameters_csv = "{sizes}"}}'
    assert main(["render", "-o", str(out), "--set", dist, *sets(*TINY)]) == 0
    assert sizes.read_text() == text
    assert main(["render", "-o", str(out), "--set", dist, *sets(*TINY)]) == 0  # a second render: the deck replaced
    assert sizes.read_text() == text and (out / "in.lammps").exists()


def test_a_users_scene_file_in_the_output_directory_is_refused_not_replaced(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "scene.toml").write_text('name = "mine"\n')
    assert main(["run", "-o", str(out), "--quiet", *sets(*TINY)]) == 2
    line = one_line(capsys.readouterr().err)
    assert "scene.toml" in line and "did not write" in line
    assert (out / "scene.toml").read_text() == 'name = "mine"\n'
    assert sorted(p.name for p in out.iterdir()) == ["scene.toml"]  # no deck left behind
    assert main(["render", "-o", str(out), *sets(*TINY)]) == 2
    assert sorted(p.name for p in out.iterdir()) == ["scene.toml"]


# 4 -------------------------------------------------------------------------------------------

def test_overwrite_deletes_only_what_the_run_wrote(tmp_path):
    out = tmp_path / "r"
    assert main(["run", "-o", str(out), "--quiet", *sets(*TINY, "run.dump_frames=2")]) == 0
    assert (out / "dump.lammpstrj").exists()
    mine = {"my_data.csv": "a,b\n1,2\n", "my_notes.json": "{}\n", "fig.png": "not a png\n",
            "my_params.toml": "x = 1\n"}
    for name, text in mine.items():
        (out / name).write_text(text)
    assert main(["run", "-o", str(out), "--quiet", "--overwrite", *sets(*TINY)]) == 0
    for name, text in mine.items():
        assert (out / name).read_text() == text, name
    assert not (out / "dump.lammpstrj").exists()  # the earlier run's dump is gone
    listed = json.loads((out / ".mrlammps-files.json").read_text())["files"]
    assert "summary.json" in listed and not set(mine) & set(listed)


def test_overwrite_never_takes_a_users_own_lammps_files_for_an_old_run(tmp_path, capsys):
    """A directory without mrlammps's file list counted as a run from before the lists when it
    held any log.lammps, summary.json, time series or dump, and --overwrite then emptied it: a
    user's own LAMMPS log and everything beside it were deleted. Only a directory whose deck or
    summary names mrlammps is such a run; anything else stops the command, and nothing goes."""
    out = tmp_path / "mylammps"
    out.mkdir()
    mine = {"log.lammps": "LAMMPS (22 Jul 2025)\nmy own run\n", "in.my.lammps": "units lj\n",
            "rheometer_data.csv": "H,M\n", "my_settings.json": "{}\n", "fig.png": "x\n"}
    for name, text in mine.items():
        (out / name).write_text(text)
    for command in (["run", "-o", str(out), "--quiet"], ["render", "-o", str(out)]):
        for flag in ([], ["--overwrite"]):
            assert main([*command, *flag, *sets(*TINY)]) == 2
            line = one_line(capsys.readouterr().err)
            assert "log.lammps" in line and "did not write" in line, line
            assert "use --overwrite" not in line  # it would not help: nothing of the user's is deleted
            for name, text in mine.items():
                assert (out / name).read_text() == text, (command, flag, name)


# 5 -------------------------------------------------------------------------------------------

MATRIX = """
name = "tiny"
[set]
"system.n_particles" = 50
"system.volume_fraction" = 0.05
"dipole.cutoff_d" = 3.0
"run.time_s" = 0.0005
"run.dump_frames" = 2
[axes]
"friction.mu" = [0.2, 1.0]
"""


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    from mrlammps.studies.sweep import run_sweep

    base = tmp_path_factory.mktemp("sweep5")
    (base / "m.toml").write_text(MATRIX)
    run_sweep(base / "m.toml", base / "s", jobs=2, progress=False)
    return base, (base / "s" / "sweep.json").read_text()


@pytest.mark.parametrize("damage", ["truncated", "no runs", "runs not a list"])
def test_a_damaged_sweep_manifest_is_rebuilt_from_the_run_directories(small_sweep, damage, capsys):
    base, good = small_sweep
    sweep, manifest = base / "s", base / "s" / "sweep.json"
    bad = {"truncated": good[:200], "no runs": '{"name": "tiny", "axes": ["friction.mu"]}\n',
           "runs not a list": '{"name": "tiny", "runs": 3}\n'}[damage]
    for command in (["results", str(sweep)], ["plot", str(sweep), "--x", "friction.mu", "-o", str(base / "p.png")],
                    ["analyze", str(sweep)], ["sweep", str(base / "m.toml"), "-o", str(sweep), "--quiet"]):
        manifest.write_text(bad)
        capsys.readouterr()
        assert main(command) == 0, command
        err = capsys.readouterr().err
        assert "Traceback" not in err
        warnings = [line for line in err.splitlines() if "sweep.json" in line]
        assert len(warnings) == 1 and "rebuilt from its 2 run directories" in warnings[0], err
        rebuilt = json.loads(manifest.read_text())
        assert sorted(r["values"]["friction.mu"] for r in rebuilt["runs"]) == [0.2, 1.0]
    assert "definitions" in json.loads(manifest.read_text())  # the sweep wrote the full manifest again
    import pandas as pd

    table = pd.read_csv(sweep / "results.csv")
    assert sorted(table["friction.mu"]) == [0.2, 1.0] and set(table["status"]) == {"completed"}


def test_a_damaged_manifest_without_runs_to_rebuild_from_says_what_to_do(tmp_path, capsys):
    (tmp_path / "s" / "runs").mkdir(parents=True)
    (tmp_path / "s" / "sweep.json").write_text('{"name": "x", "ru')
    for command in (["results", str(tmp_path / "s")], ["plot", str(tmp_path / "s"), "--x", "friction.mu"]):
        assert main(command) == 2
        line = one_line(capsys.readouterr().err)
        assert "sweep.json is damaged" in line and "mrlammps sweep MATRIX -o" in line


# 6 -------------------------------------------------------------------------------------------

def wait_for(predicate, timeout_s: float, what: str) -> None:
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        if predicate():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def lock_is_free(run_dir: Path) -> bool:
    """No process holds the run directory's lock (.run.lock absent, or flock-able)."""
    try:
        fh = open(run_dir / ".run.lock")
    except FileNotFoundError:
        return True
    with fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        fcntl.flock(fh, fcntl.LOCK_UN)
        return True


def test_ctrl_c_of_a_dask_sweep_really_stops_the_runs_on_the_cluster(tmp_path):
    """The workers get no signal: Ctrl-C of the sweep must stop the run in flight there (its
    lock released, its summary "interrupted" and staying so), and say what it did."""
    distributed = pytest.importorskip("distributed")
    (tmp_path / "m.toml").write_text(MATRIX.replace('"run.time_s" = 0.0005', '"run.time_s" = 0.02')
                                     .replace('"run.dump_frames" = 2', '"run.dump_frames" = 0'))
    out = tmp_path / "s"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        proc = subprocess.Popen([sys.executable, "-m", "mrlammps.cli", "sweep", str(tmp_path / "m.toml"), "-o",
                                 str(out), "--scheduler", cluster.scheduler_address, "--quiet"], env=ENV,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            def sampling() -> bool:
                series = list(out.glob("runs/*/timeseries.csv"))
                return bool(series) and len(series[0].read_text().splitlines()) >= 4
            wait_for(sampling, 240, "the first run to take samples")
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=120)
        finally:
            proc.kill()
        assert proc.returncode == 1, err
        assert "Traceback" not in err and "1 run(s) in flight stopped" in err, err
        running = next(p.parent for p in out.glob("runs/*/timeseries.csv"))
        wait_for(lambda: lock_is_free(running), 20, "the run on the cluster to stop")
        status = json.loads((running / "summary.json").read_text())["status"]
        assert status == "interrupted"
        time.sleep(3)
        assert json.loads((running / "summary.json").read_text())["status"] == "interrupted"
        assert [p for p in (out / "runs").iterdir() if p != running and (p / "summary.json").exists()] == []


# 7 -------------------------------------------------------------------------------------------

STRONG = ['field.magnetization="linear"', "field.particle_permeability=1000", "field.H_kA_per_m=5000"]


def test_contacts_too_soft_for_the_magnetic_forces_are_refused_before_lammps(tmp_path, capsys):
    """Linear law, mu_p = 1000, H = 5000 kA/m at E = 1 GPa: no time step can run it (the
    dipolar force of a chain presses the contacts ~2 d deep); `validate` and `run` say so in
    one line naming the field and the value it needs, before LAMMPS starts."""
    assert main(["validate", *sets(*TINY, *STRONG)]) == 2
    line = capsys.readouterr().err
    assert "Traceback" not in line and "material.youngs_modulus_Pa = 1e+09" in line and "at least" in line
    assert main(["run", "-o", str(tmp_path / "r"), "--quiet", *sets(*TINY, *STRONG)]) == 2
    err = one_line(capsys.readouterr().err)
    assert "too soft for the magnetic forces" in err and "run.timestep_s" not in err
    assert not (tmp_path / "r").exists()


def test_at_the_stiffness_it_asks_for_the_automatic_step_holds(tmp_path, capsys):
    """The value the refusal names is enough: the same field at that Young modulus runs to
    its end on the automatic step, its contacts below the runaway limit."""
    from mrlammps.deck.build import deck_problems
    from mrlammps.model.timestep import RUNAWAY_OVERLAP_D
    from mrlammps.scene.load import load_scene

    problems = deck_problems(load_scene(None, [*TINY, *STRONG]))
    needed = float(problems[0].split("at least ")[1].split(" Pa")[0])
    out = tmp_path / "r"
    assert main(["run", "-o", str(out), "--quiet", *sets(*TINY, *STRONG, f"material.youngs_modulus_Pa={needed * 1.01:.4g}")]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["timestep"]["max_overlap_d_seen"] < RUNAWAY_OVERLAP_D


def test_a_failure_names_the_step_that_ran_and_the_field_to_change(make_scene, plugin_path):
    from mrlammps.deck.build import build_deck
    from mrlammps.engine.health import explain_lammps_error

    deck = build_deck(make_scene({"field": {"H_kA_per_m": 34.0}, "run": {"time_s": 1e-4}}), plugin_path)
    dt = deck.timestep.dt_s * 0.37  # the adaptive step of the interval that failed
    what, advice = explain_lammps_error("ERROR: Pair distance < table inner cutoff", deck, dt)
    assert f"{dt:.3g} s" in advice and f"run.timestep_s = {dt / 2:.3g}" in advice
    assert "material.youngs_modulus_Pa" in advice and "reduce run.timestep_s" not in advice  # never set by the user
    fixed = build_deck(make_scene({"field": {"H_kA_per_m": 34.0}, "run": {"time_s": 1e-4, "timestep_s": 1e-8}}),
                       plugin_path)
    _, advice = explain_lammps_error("ERROR: Lost atoms: original 2 current 1", fixed, 1e-8)
    assert "reduce run.timestep_s (now 1e-08 s" in advice


def test_without_field_and_shear_the_step_comes_from_the_van_der_waals_force(tmp_path, capsys, plugin_path):
    from mrlammps.deck.build import build_deck
    from mrlammps.scene.load import load_scene

    deck = build_deck(load_scene(None, [*TINY, "field.H_kA_per_m=0", "shear.rate_per_s=0"]), plugin_path)
    assert 1e-9 < deck.timestep.dt_s < 1e-6, deck.timestep
    out = tmp_path / "r"
    assert main(["run", "-o", str(out), "--quiet", *sets(*TINY, "field.H_kA_per_m=0", "shear.rate_per_s=0")]) == 0
    capsys.readouterr()
    assert main(["render", "-o", str(tmp_path / "d"),
                 *sets(*TINY, "field.H_kA_per_m=0", "shear.rate_per_s=0", "material.hamaker_J=0")]) == 2
    assert "no force acts on the spheres" in one_line(capsys.readouterr().err)


# 9, 10 (bad input), and issue 25 item 15 -------------------------------------------------------

def scene_problems(capsys) -> list[str]:
    """The problems a refused scene command listed (stderr: one line "error: SOURCE: problem";
    with several, "error: SOURCE: N problems", then one "  - " line each), after checking there
    is no traceback."""
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.startswith("error:"), err
    lines = err.splitlines()
    if len(lines) == 1:
        return [lines[0].split(": ", 2)[2]]
    return [line.strip()[2:] for line in lines if line.startswith("  - ")]


@pytest.mark.parametrize("argv", [["validate", "--set", "friction.mu=-1"],
                                  ["run", "--threads", "x", "--quiet"]])
def test_one_bad_input_is_one_line_naming_the_field_and_its_range(tmp_path, capsys, argv):
    # the standard: one clear line naming the field and the allowed range, exit code 2
    if argv[0] == "run":
        argv = [*argv, "-o", str(tmp_path / "r")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1, err
    field = "friction.mu = -1" if argv[0] == "validate" else "--threads: 'x'"
    assert err.startswith("error: ") and field in err
    assert ("allowed range [0, 10]" in err) if argv[0] == "validate" else ("whole number" in err)
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("command", ["validate", "run"])
def test_a_table_with_an_impossible_magnetization_is_refused(tmp_path, capsys, command):
    table = tmp_path / "big.csv"
    table.write_text("H_A_per_m,M_A_per_m\n0,0\n1e5,1e30\n1e6,1e30\n")
    law = ['field.magnetization="table"', f'field.magnetization_table="{table}"']
    args = ["-o", str(tmp_path / "r"), "--quiet"] if command == "run" else []
    assert main([command, *args, *sets(*TINY, *law)]) == 2
    (problem,) = scene_problems(capsys)
    assert "M_A_per_m = 1e+30" in problem and "[0, 2e+06] A/m" in problem


@pytest.mark.parametrize("field", ["material.saturation_magnetization_A_per_m", "field.H_kA_per_m"])
def test_a_vanishing_moment_is_refused_not_a_traceback(tmp_path, capsys, field):
    assert main(["run", "-o", str(tmp_path / "r"), "--quiet", *sets(*TINY, f"{field}=1e-300")]) == 2
    (problem,) = scene_problems(capsys)
    assert problem.startswith(f"{field} = 1e-300") and "or [" in problem
    assert not (tmp_path / "r").exists()


def test_nan_is_not_a_number_and_the_range_is_the_real_one(capsys):
    assert main(["validate", *sets(*TINY, "system.volume_fraction=nan")]) == 2
    (problem,) = scene_problems(capsys)
    assert "NaN is not allowed" in problem and "(0, 0.3]" in problem and "<= " not in problem
    assert main(["validate", *sets(*TINY, "system.volume_fraction=0.8")]) == 2
    (problem,) = scene_problems(capsys)
    assert "(0, 0.3]" in problem and "0.5" not in problem
    assert main(["validate", *sets(*TINY, "run.time_s=inf")]) == 2
    (problem,) = scene_problems(capsys)
    assert "run.time_s = inf" in problem and "not a finite number" in problem


def test_validate_lists_every_problem_at_once(capsys):
    """Field checks and the checks across fields together (issue 25 item 15): a bad
    volume fraction, a bad friction coefficient and a window past the end of the run."""
    assert main(["validate", *sets(*TINY, "system.volume_fraction=0.4", "friction.mu=-1",
                                   "run.average_from_s=0.001")]) == 2
    problems = scene_problems(capsys)
    assert len(problems) == 3, problems
    assert any(p.startswith("system.volume_fraction = 0.4") for p in problems)
    assert any(p.startswith("friction.mu = -1") for p in problems)
    assert any(p.startswith("run.average_from_s = 0.001") for p in problems)


# 8 -------------------------------------------------------------------------------------------

def test_more_ranks_than_cores_are_refused_unless_forced(tmp_path, capsys, monkeypatch):
    from mrlammps.engine import parallel

    cores = parallel.available_cores()
    many = str(cores + 1)
    out = tmp_path / "r"
    assert main(["run", "-o", str(out), "--quiet", "--ranks", many, *sets(*TINY)]) == 2
    line = one_line(capsys.readouterr().err)
    assert f"--ranks {many} is more than the {cores} core(s)" in line and "--force-ranks" in line
    assert not out.exists()
    (tmp_path / "m.toml").write_text(MATRIX)
    assert main(["sweep", str(tmp_path / "m.toml"), "-o", str(tmp_path / "s"), "--ranks", many, "--quiet"]) == 2
    assert "--force-ranks" in one_line(capsys.readouterr().err)
    assert not (tmp_path / "s").exists()  # refused before anything is written
    # asked for explicitly, it runs (one core pretended, two ranks)
    monkeypatch.setattr(parallel, "available_cores", lambda: 1)
    monkeypatch.setattr("mrlammps.cli.run.available_cores", lambda: 1)
    assert main(["run", "-o", str(out), "--quiet", "--ranks", "2", *sets(*TINY)]) == 2
    capsys.readouterr()
    assert main(["run", "-o", str(out), "--quiet", "--ranks", "2", "--force-ranks", *sets(*TINY)]) == 0
    assert json.loads((out / "summary.json").read_text())["provenance"]["mpi_ranks"] == 2


def test_ranks_with_less_box_than_the_interaction_range_are_refused():
    """200 spheres (a 10.2 d box) on 64 ranks (a cluster, cores unknown): LAMMPS's grid of
    4 x 4 x 4 leaves each rank 2.5 d, less than the 4 d dipole cut-off. The check follows
    LAMMPS's processor grid (the least sub-domain surface), not a cube root: 16 ranks are a
    2 x 2 x 4 grid with 2.5 d slabs (a cube root would say 4.03 d), 7 ranks a 1 x 1 x 7 one
    (1.45 d slabs), while 8 ranks are 2 x 2 x 2 with 5.1 d each."""
    from mrlammps.engine.parallel import processor_grid, rank_count_problem
    from mrlammps.scene.load import load_scene

    scene = load_scene(None, ["system.n_particles=200"])
    problem = rank_count_problem(scene, 64, None)
    assert problem and "less than the interaction range 4 d" in problem and "use --ranks 8" in problem
    assert "2.5 d" in problem and "4 x 4 x 4" in problem
    assert rank_count_problem(scene, 16, None) and rank_count_problem(scene, 7, None)
    assert rank_count_problem(scene, 8, None) is None and rank_count_problem(scene, 2, None) is None
    assert processor_grid((10.0, 10.0, 10.0), 16) == (2, 2, 4)
    # an elongated box is cut across its long edge first: 1 x 1 x 4 on a 1:1:8 box
    assert processor_grid((5.0, 5.0, 40.0), 4) == (1, 1, 4)


def test_ranks_of_an_elongated_box_count_its_cut_edges_only():
    """A 1:1:8 box of 2000 spheres (10.95 x 10.95 x 87.6 d): 64 ranks are a 2 x 2 x 16 grid
    of 5.5 d cubes (allowed), 128 ranks a 2 x 2 x 32 grid of 2.7 d slabs (refused), although
    the cube-equivalent edge, 21.9 d / 128^(1/3) = 4.35 d, would pass; 84 ranks (2 x 2 x 21,
    4.2 d slabs) are the most below 128 that pass."""
    from mrlammps.engine.parallel import rank_count_problem
    from mrlammps.scene.load import load_scene

    scene = load_scene(None, ["system.n_particles=2000", "system.box_aspect=[1, 1, 8]"])
    assert rank_count_problem(scene, 64, None) is None
    problem = rank_count_problem(scene, 128, None)
    assert problem and "less than the interaction range 4 d" in problem and "use --ranks 84" in problem
    assert "2 x 2 x 32 grid" in problem and rank_count_problem(scene, 96, None)


# 9: matrices, schedulers, Ctrl-C at start-up ------------------------------------------------------

@pytest.mark.parametrize("body, needle", [("axes = 5", "axes is a table"), ("zip = 5", "zip is an array of tables"),
                                          ("set = [1, 2]", "set is a table"), ("zip = [5]", "zip group 1"),
                                          ("base = 5", "base is a scene file name")])
def test_a_matrix_of_the_wrong_shape_is_one_line(tmp_path, capsys, body, needle):
    (tmp_path / "m.toml").write_text(body + "\n")
    assert main(["sweep", str(tmp_path / "m.toml"), "-o", str(tmp_path / "s"), "--dry-run"]) == 2
    assert needle in one_line(capsys.readouterr().err)
    assert not (tmp_path / "s").exists()


def test_a_wrong_or_unreachable_scheduler_is_one_line_and_leaves_no_sweep(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    from mrlammps.studies import sweep

    (tmp_path / "m.toml").write_text(MATRIX)
    monkeypatch.setattr(sweep, "CONNECT_TIMEOUT_S", "2s", raising=False)
    for address in ("not a url", "tcp://127.0.0.1:1"):
        out = tmp_path / "s"
        assert main(["sweep", str(tmp_path / "m.toml"), "-o", str(out), "--scheduler", address, "--quiet"]) == 2
        line = one_line(capsys.readouterr().err)
        assert f"--scheduler {address!r}: cannot reach a Dask scheduler" in line
        assert not out.exists()


def test_ctrl_c_while_the_command_line_starts_is_never_a_traceback(tmp_path):
    """SIGINT from 0.2 s to 1.5 s after `python -m mrlammps.cli run` starts (the imports take
    about that long): one line, exit code 130 while starting (1 once the run has begun, 0 if it
    already finished). Earlier than ~0.1 s the interpreter itself is still starting (site),
    before any mrlammps code: not tested."""
    for k, delay in enumerate((0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.5)):
        proc = subprocess.Popen([sys.executable, "-m", "mrlammps.cli", "run", "-o", str(tmp_path / f"r{k}"), "--quiet",
                                 *sets(*TINY)], env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        assert "Traceback" not in err, (delay, err)
        assert proc.returncode in (130, 1, 0), (delay, proc.returncode, err)
        if proc.returncode == 130:
            assert err.strip().splitlines()[-1].startswith("interrupted (Ctrl-C)"), err


# 10 ------------------------------------------------------------------------------------------

def test_a_quote_or_line_break_in_the_run_directory_leaves_nothing_behind(tmp_path, capsys):
    for name in ('a"b', "a\nb"):
        out = tmp_path / name
        assert main(["run", "-o", str(out), "--quiet", *sets(*TINY)]) == 2
        assert "double quote or a line break" in one_line(capsys.readouterr().err)
        assert not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.fixture
def small_disk(tmp_path):
    """A 450 kB file system (tmpfs): the deck fits, the time series of a tiny run does not."""
    where = tmp_path / "disk"
    where.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=450k", "tmpfs", str(where)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    yield where
    subprocess.run(["umount", str(where)], check=False)


def test_a_full_disk_is_a_failed_run_with_what_could_be_written(small_disk):
    out = small_disk / "r"
    proc = subprocess.run([sys.executable, "-m", "mrlammps.cli", "run", "-o", str(out), "--quiet", *sets(*TINY)],
                          env=ENV, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and "No space left on device" in proc.stdout, proc.stdout + proc.stderr
    sizes = {p.name: p.stat().st_size for p in out.iterdir()}
    assert all(sizes.values()), sizes  # never an empty (half-written) file
    assert not [n for n in sizes if n.endswith(".tmp") or n.startswith(".timeseries")], sizes
    on_disk = int(proc.stdout.split(" sample(s) on disk")[0].rsplit(" ", 1)[1])
    assert len((out / "timeseries.csv").read_text().splitlines()) - 1 == on_disk > 0


def test_a_truncated_dump_says_how_many_frames_were_read(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "-o", str(out), "--quiet", *sets(*TINY[:-1], "run.dump_frames=4")]) == 0
    dump = out / "dump.lammpstrj"
    frames = dump.read_text().count("ITEM: TIMESTEP")
    text = dump.read_text()
    dump.write_text(text[: int(len(text) * (frames - 0.5) / frames)])  # cut within the last frame
    capsys.readouterr()
    assert main(["analyze", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"cut short within frame {frames}" in printed and f"only its {frames - 1} whole frame(s) are read" in printed
    assert f"{frames - 1} frames analysed" in printed
    structure = json.loads((out / "structure_summary.json").read_text())
    assert structure["frames_read"] == frames - 1 and "cut short" in structure["dump_note"]


def test_contacts_deeper_than_the_asperities_are_flagged(tmp_path):
    """Linear law, mu_p = 1000, 700 kA/m: the run completes with contacts ~0.1 d deep, ten
    times the asperity height 0.01 d, where the Hertz asperity law no longer holds."""
    deep, plain = tmp_path / "deep", tmp_path / "plain"
    assert main(["run", "-o", str(deep), "--quiet", *sets(*TINY, 'field.magnetization="linear"',
                                                        "field.particle_permeability=1000", "field.H_kA_per_m=700")]) == 0
    notes = json.loads((deep / "summary.json").read_text())["notes"]
    flagged = [n for n in notes if n.startswith("WARNING: contacts reached an overlap")]
    assert len(flagged) == 1 and "x the asperity height material.asperity_height_d = 0.01" in flagged[0], notes
    assert main(["run", "-o", str(plain), "--quiet", *sets(*TINY)]) == 0
    assert not [n for n in json.loads((plain / "summary.json").read_text())["notes"] if "overlap" in n]


def test_a_damaged_cached_plugin_is_rebuilt_not_loaded(tmp_path):
    """A truncated mrlammps_plugin.so in the cache (a full disk, a copy cut short) killed the
    run that loaded it with SIGBUS; now its checksum fails and it is rebuilt first."""
    cache = tmp_path / "cache"
    env = dict(ENV, MRLAMMPS_CACHE=str(cache))
    build = [sys.executable, "-c", "from mrlammps.engine.plugin.build import ensure_plugin; print(ensure_plugin())"]
    library = Path(subprocess.run(build, env=env, capture_output=True, text=True, check=True).stdout.strip())
    whole = library.read_bytes()
    library.write_bytes(whole[: len(whole) // 2])
    proc = subprocess.run([sys.executable, "-m", "mrlammps.cli", "run", "-o", str(tmp_path / "r"), "--quiet",
                           *sets(*TINY)], env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["status"] == "completed"
    assert len(library.read_bytes()) == len(whole)  # rebuilt whole


# An interrupted command called in-process (a test, a notebook) -----------------------------

def test_an_interrupted_command_in_process_leaves_the_callers_signals_alone(tmp_path):
    """The command line ignores and blocks further Ctrl-Cs once a command was interrupted (it
    only reports and exits). Called in-process, it must not do that to its caller: the
    caller's SIGINT handler stays, nothing is blocked, and its later subprocesses (which
    inherit the signal mask and ignored signals) can still be stopped."""
    import threading

    out = tmp_path / "r"
    handler = signal.getsignal(signal.SIGINT)

    def interrupt_once_sampling() -> None:
        deadline = time.time() + 60
        while time.time() < deadline:
            if (out / "timeseries.csv").exists() and (out / "timeseries.csv").read_text().count("\n") > 3:
                break
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGINT)

    sender = threading.Thread(target=interrupt_once_sampling)
    sender.start()
    try:
        assert main(["run", "-o", str(out), "--quiet", *sets(*TINY, "run.time_s=0.02")]) == 1
    finally:
        sender.join()
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    assert signal.getsignal(signal.SIGINT) is handler
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])
    assert signal.SIGTERM not in signal.pthread_sigmask(signal.SIG_BLOCK, [])
    # and a subprocess started now still stops on SIGTERM
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    child.send_signal(signal.SIGTERM)
    assert child.wait(timeout=10) == -signal.SIGTERM
