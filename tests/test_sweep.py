"""Condition matrices end to end: table, optima, plots, reuse, failures, kill -9 and resume,
dry run, compare."""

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
from mrlammps.scene.load import SceneError
from mrlammps.studies.compare import compare_dumps
from mrlammps.studies.matrix import MatrixError, load_matrix
from mrlammps.studies.sweep import run_sweep
from mrlammps.studies.table import collect

TINY = """
name = "tiny"
[set]
"system.n_particles" = 50
"system.volume_fraction" = 0.05
"dipole.cutoff_d" = 3.0
"run.time_s" = {time_s}
"run.dump_frames" = 2
[axes]
"friction.mu" = {mus}
{extra}
"""


def write_matrix(path: Path, mus="[0.2, 1.0]", extra="", time_s=0.0005) -> Path:
    text = TINY.format(mus=mus, extra=extra, time_s=time_s)
    if '"field.H_kA_per_m" = [' in extra and "magnetization" not in extra:  # a field axis needs a law that follows it
        text = text.replace("[axes]", '"field.magnetization" = "langevin"\n[axes]')
    path.write_text(text)
    return path


def summary_mtimes(sweep_dir: Path) -> dict[str, float]:
    return {p.parent.name: p.stat().st_mtime_ns for p in (sweep_dir / "runs").glob("*/summary.json")}


def test_sweep_table_optima_plot_and_reuse(tmp_path):
    matrix = write_matrix(tmp_path / "m.toml", extra='[[zip]]\n"field.H_kA_per_m" = [34, 171]\n"system.seed" = [1, 2]')
    out = tmp_path / "sweep"
    assert main(["sweep", str(matrix), "-o", str(out), "-j", "2", "--quiet"]) == 0
    table = pd.read_parquet(out / "results.parquet")
    assert len(table) == 4 and set(table["status"]) == {"completed"}
    assert {"friction.mu", "field.H_kA_per_m", "system.seed", "tau_plate_total_Pa", "tau_plate_total_Pa_sem",
            "tau_plate_magnetic_Pa", "contact_number", "wall_s", "steps_per_s"} <= set(table.columns)
    assert pd.read_csv(out / "results.csv").shape == table.shape
    optima = pd.read_csv(out / "optima.csv")
    assert sorted(optima["field.H_kA_per_m"]) == [34, 171]
    assert set(optima["mu_opt"]) <= {0.2, 1.0}
    for _, row in optima.iterrows():
        assert row["mu_opt_p16"] <= row["mu_opt"] <= row["mu_opt_p84"] or row["mu_opt_p16"] <= row["mu_opt_p84"]
    assert main(["plot", str(out), "--x", "friction.mu", "--group", "field.H_kA_per_m", "-o", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["plot", str(out), "--timeseries", table["key"][0], "-o", str(tmp_path / "t.png")]) == 0
    assert main(["plot", str(out), "--x", "no.such"]) == 2
    assert main(["results", str(out)]) == 0

    # An overlapping matrix reuses the four finished runs and runs only the new one.
    before = summary_mtimes(out)
    matrix2 = write_matrix(tmp_path / "m2.toml", mus="[0.2, 1.0, 2.0]",
                           extra='[[zip]]\n"field.H_kA_per_m" = [34, 171]\n"system.seed" = [1, 2]')
    table2 = run_sweep(matrix2, out, jobs=2, progress=False, merge=True)  # another matrix: merged explicitly
    after = summary_mtimes(out)
    assert len(table2) == 6 and set(table2["status"]) == {"completed"}
    assert {k: after[k] for k in before} == before
    assert len(after) == 6


def test_a_changed_input_is_never_reused(tmp_path):
    out = tmp_path / "sweep"
    run_sweep(write_matrix(tmp_path / "a.toml", mus="[0.5]"), out, jobs=1, progress=False)
    run_sweep(write_matrix(tmp_path / "b.toml", mus="[0.5]", time_s=0.0006), out, jobs=1, progress=False, merge=True)
    assert len(summary_mtimes(out)) == 2  # a new key for the changed scene


def test_failed_run_is_recorded_others_finish_and_retry(tmp_path):
    matrix = write_matrix(tmp_path / "m.toml", mus="[0.3]", extra='"run.timestep_s" = [2e-5, "auto"]')
    out = tmp_path / "sweep"
    assert main(["sweep", str(matrix), "-o", str(out), "-j", "2", "--quiet"]) == 1
    table = collect(out)
    bad = table[table["run.timestep_s"] == 2e-5].iloc[0]
    good = table[table["run.timestep_s"] == "auto"].iloc[0]
    assert bad["status"] == "failed" and "timestep" in bad["error"]
    assert good["status"] == "completed"
    mtimes = summary_mtimes(out)
    run_sweep(matrix, out, jobs=1, progress=False)  # failed runs are not retried by default
    assert summary_mtimes(out) == mtimes
    run_sweep(matrix, out, jobs=1, progress=False, retry_failed=True)
    again = summary_mtimes(out)
    assert again[bad["key"]] != mtimes[bad["key"]] and again[good["key"]] == mtimes[good["key"]]


def test_kill_9_mid_sweep_then_resume(tmp_path):
    matrix = write_matrix(tmp_path / "m.toml", mus="[0.2, 0.5, 1.0, 2.0]", time_s=0.003)
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "mrlammps.cli", "sweep", str(matrix), "-o", str(out), "-j", "1", "--quiet"]
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    # the table is rewritten after each finished run; wait for it too (on a loaded machine it
    # can lag the first summary by a second), so the kill tests a resume, not that race
    while time.time() < deadline and not (out.exists() and summary_mtimes(out) and (out / "results.parquet").exists()):
        time.sleep(0.2)
    assert len(summary_mtimes(out)) >= 1, "no run finished in time"
    time.sleep(0.5)  # let the next run get going
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = summary_mtimes(out)
    assert 1 <= len(finished) < 4
    pd.read_parquet(out / "results.parquet")  # readable, not torn
    # A run in flight left a directory without a summary; the resumed sweep redoes it.
    table = run_sweep(matrix, out, jobs=2, progress=False)
    assert set(table["status"]) == {"completed"} and len(table) == 4
    now = summary_mtimes(out)
    assert {k: now[k] for k in finished} == finished


def test_dry_run_renders_decks_and_runs_nothing(tmp_path):
    out = tmp_path / "sweep"
    table = run_sweep(write_matrix(tmp_path / "m.toml"), out, dry_run=True, progress=False)
    decks = list((out / "runs").glob("*/deck/in.lammps"))
    assert len(decks) == 2 and not list((out / "runs").glob("*/summary.json"))
    assert sorted(table["friction.mu"]) == [0.2, 1.0] and set(table["status"]) == {"pending"}
    assert {d.parent.parent.name for d in decks} == set(table["key"])


def test_matrix_errors_name_the_run_and_field(tmp_path):
    bad = write_matrix(tmp_path / "m.toml", mus="[0.2, -1.0]")
    with pytest.raises(SceneError) as info:
        load_and_expand(bad)
    assert "[friction.mu=-1.0] friction.mu = -1.0" in str(info.value)
    (tmp_path / "z.toml").write_text('[[zip]]\n"friction.mu" = [1, 2]\n"system.seed" = [1]\n')
    assert main(["sweep", str(tmp_path / "z.toml"), "-o", str(tmp_path / "o")]) == 2


def load_and_expand(path):
    from mrlammps.studies.matrix import expand

    return expand(load_matrix(path))


def test_compare_identical_and_different_runs(tmp_path, capsys):
    m = write_matrix(tmp_path / "m.toml", mus="[0.5]")
    a, b = tmp_path / "a", tmp_path / "b"
    run_sweep(m, a, jobs=1, progress=False)
    run_sweep(m, b, jobs=1, progress=False)
    ra = next((a / "runs").iterdir())
    rb = next((b / "runs").iterdir())
    assert compare_dumps(ra, rb)["verdict"] == "identical"  # same seed, same machine
    other = write_matrix(tmp_path / "o.toml", mus="[2.0]")
    run_sweep(other, tmp_path / "c", jobs=1, progress=False)
    rc = next((tmp_path / "c" / "runs").iterdir())
    assert compare_dumps(ra, rc)["verdict"] == "different"
    assert main(["compare", str(ra), str(rb), str(rc), "-o", str(tmp_path / "cmp.png")]) == 0
    out = capsys.readouterr().out
    # runs named by what differs between them (#25 item 12)
    assert "run_0 (mu = 0.5) vs run_1 (mu = 0.5): identical" in out
    assert "run_0 (mu = 0.5) vs run_2 (mu = 2): different" in out
    assert (tmp_path / "cmp.png").exists()


def test_dask_scheduler_runs_the_same_code_path(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        out = tmp_path / "sweep"
        table = run_sweep(write_matrix(tmp_path / "m.toml"), out, scheduler=cluster.scheduler_address, progress=False)
    assert set(table["status"]) == {"completed"} and len(table) == 2


def test_analyze_a_sweep_adds_structure_to_the_table(tmp_path, capsys):
    out = tmp_path / "sweep"
    run_sweep(write_matrix(tmp_path / "m.toml"), out, jobs=2, progress=False)
    assert main(["analyze", str(out)]) == 0
    table = pd.read_parquet(out / "results.parquet")
    assert "structure_contact_number" in table.columns and table["structure_contact_number"].notna().all()
    runs = sorted((out / "runs").iterdir())
    # a second analyze keeps what was analysed from the same dump; --redo does it again
    stamps = [(r / "structure_summary.json").stat().st_mtime_ns for r in runs]
    capsys.readouterr()
    assert main(["analyze", str(out)]) == 0
    assert "analysed 0 runs (2 already analysed kept" in capsys.readouterr().out
    assert [(r / "structure_summary.json").stat().st_mtime_ns for r in runs] == stamps
    assert pd.read_parquet(out / "results.parquet")["structure_contact_number"].notna().all()
    assert main(["analyze", str(out), "--redo"]) == 0
    assert "analysed 2 runs;" in capsys.readouterr().out
    assert all((r / "structure_summary.json").stat().st_mtime_ns > t for r, t in zip(runs, stamps))
    assert main(["compare", str(runs[0]), str(runs[1]), "-o", str(tmp_path / "c.png")]) == 0
    assert (tmp_path / "c_gr.png").exists() and "structure (steady state)" in capsys.readouterr().out
    assert main(["plot", str(out), "--x", "friction.mu", "--y", "structure_contact_number",
                 "-o", str(tmp_path / "s.png")]) == 0


def test_several_mpi_ranks_per_simulation(tmp_path):
    import shutil as _shutil

    mpirun = Path(sys.executable).parent / "mpirun"
    if not mpirun.exists() and not _shutil.which("mpirun"):
        pytest.skip("no mpirun")
    out = tmp_path / "sweep"
    assert main(["sweep", str(write_matrix(tmp_path / "m.toml", mus="[0.5]")), "-o", str(out), "-j", "1",
                 "--ranks", "2", "--quiet"]) == 0
    run = next((out / "runs").iterdir())
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["provenance"]["mpi_ranks"] == 2
    one = run_sweep(write_matrix(tmp_path / "m1.toml", mus="[0.5]"), tmp_path / "one", jobs=1, progress=False)
    two = collect(out)
    assert two["tau_plate_total_Pa"][0] == pytest.approx(one["tau_plate_total_Pa"][0], rel=0.05)


def test_sweep_progress_counts_running_and_queued_runs_apart(capsys):
    """A pool of 2: of 5 submitted runs 2 run and 3 wait; on Dask the pool size is unknown."""
    from mrlammps.studies.sweep import SweepProgress

    class Spec:
        def __init__(self, k):
            self.label = f"friction.mu={k}"

    running = {str(k): Spec(k) for k in range(5)}
    local = SweepProgress(6, 0, True, slots=2)
    local.plain = True
    assert local.counts(running) == "running 2, queued 3, failed 0"
    local.finished("failed", dict(list(running.items())[:1]))
    assert "1/6 runs done (failed), running 1, queued 0, failed 1" in capsys.readouterr().err
    assert SweepProgress(6, 0, False, slots=None).counts(running) == "submitted 5, failed 0"


def tree(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` with its content."""
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_a_dry_run_writes_nothing_but_decks_not_even_with_merge(tmp_path, capsys):
    """#25 item 16: `sweep --merge --dry-run` wrote matrix-2.toml and changed sweep.json."""
    out = tmp_path / "sweep"
    first = write_matrix(tmp_path / "m1.toml", mus="[0.5]")
    assert main(["sweep", str(first), "-o", str(out), "--quiet"]) == 0
    before = tree(out)
    other = write_matrix(tmp_path / "m2.toml", mus="[0.5, 1.5]", extra='"field.H_kA_per_m" = [10.0]')
    capsys.readouterr()
    assert main(["sweep", str(other), "-o", str(out), "--dry-run", "--merge", "--quiet"]) == 0
    printed = capsys.readouterr().out
    after = tree(out)
    new = sorted(set(after) - set(before))
    assert {k: after[k] for k in before} == before  # sweep.json, matrix.toml, the finished run: untouched
    assert new and all(n.startswith("runs/") and "/deck/" in n for n in new), new  # only the new runs' decks
    assert not (out / "matrix-2.toml").exists()
    assert len({n.split("/")[1] for n in new}) == 2  # both runs of the second matrix would be new
    assert "3 runs" in printed and "field.H_kA_per_m" in printed  # the table as the merge would make it
    # A dry run into a new directory leaves no sweep behind: the next matrix is not refused there.
    fresh = tmp_path / "fresh"
    assert main(["sweep", str(first), "-o", str(fresh), "--dry-run", "--quiet"]) == 0
    assert not (fresh / "sweep.json").exists() and not (fresh / "matrix.toml").exists()
    assert list(fresh.glob("runs/*/deck/in.lammps"))
    assert main(["sweep", str(other), "-o", str(fresh), "--dry-run", "--quiet"]) == 0


def test_a_merged_sweep_labels_every_run_with_its_own_fixed_conditions(tmp_path):
    """Two matrices that fix a field to different values (one sets the normal-force cap, the
    other leaves it off; run times 0.5 and 0.6 ms), merged into one sweep: every row of the
    table carries its own run's values, finished or pending, never the last matrix's."""
    from mrlammps.studies.manifest import write_manifest
    from mrlammps.studies.matrix import expand

    out = tmp_path / "sweep"
    capped = write_matrix(tmp_path / "a.toml", mus="[0.5]", time_s=0.0005)
    capped.write_text(capped.read_text().replace('"run.dump_frames" = 2', '"run.dump_frames" = 2\n'
                                                 '"kinetics.normal_force_cap" = 10.0'))
    run_sweep(capped, out, jobs=1, progress=False)
    run_sweep(write_matrix(tmp_path / "b.toml", mus="[0.5]", time_s=0.0006), out, jobs=1, progress=False, merge=True)
    pending = write_matrix(tmp_path / "c.toml", mus="[0.7]", time_s=0.0007)
    (out / "runs").mkdir(exist_ok=True)
    write_manifest(out, load_matrix(pending), expand(load_matrix(pending)), merge=True)  # not run yet
    table = collect(out).set_index("friction.mu")
    assert table.loc[0.5, "status"].tolist() == ["completed", "completed"]
    runs = table.loc[0.5].set_index("run.time_s")
    assert sorted(runs.index) == [0.0005, 0.0006]
    assert runs.loc[0.0005, "kinetics.normal_force_cap"] == 10.0
    assert pd.isna(runs.loc[0.0006, "kinetics.normal_force_cap"])  # no cap: the base scene's
    assert table.loc[0.7, "status"] == "pending" and table.loc[0.7, "run.time_s"] == 0.0007
    assert pd.isna(table.loc[0.7, "kinetics.normal_force_cap"])


def test_a_merged_sweep_tells_apart_runs_whose_base_scenes_differ(tmp_path):
    """Two matrices over the same axis, merged, whose base scenes differ (seed 7 and cut-off 3 d
    against seed 8 and cut-off 2.6 d): the table had columns only for axes and [set] fields, so
    its two rows at mu 0.5 looked the same and plot and optima averaged different physics as
    seeds. Every scene field that differs between the runs is now a column of the table."""
    from mrlammps.analyses.plots import split_runs

    for name, seed, cutoff in (("s7", 7, 3.0), ("s8", 8, 2.6)):
        (tmp_path / f"{name}.toml").write_text(f'name = "{name}"\n[system]\nseed = {seed}\n[dipole]\ncutoff_d = {cutoff}\n')
    out = tmp_path / "sweep"
    for name in ("s7", "s8"):
        m = write_matrix(tmp_path / f"m_{name}.toml", mus="[0.5]")
        m.write_text(f'base = "{name}.toml"\n' + m.read_text().replace('"dipole.cutoff_d" = 3.0\n', ""))
        run_sweep(m, out, jobs=1, progress=False, merge=(name == "s8"))
    table = collect(out)
    assert sorted(table["system.seed"]) == [7, 8]
    assert sorted(table["dipole.cutoff_d"]) == [2.6, 3.0]
    rule = split_runs(table, "friction.mu")
    assert "dipole.cutoff_d" in rule.split  # two curves, never one average


def test_a_sweep_refuses_a_run_no_deck_can_run_before_anything_is_written(tmp_path, capsys):
    """An axis value that `run` refuses (a run shorter than one time step) was bad input found
    only when its run started: the sweep recorded a failed run (exit 1), and a dry run stopped
    half-way with a partial directory. Now one line naming the run, exit 2, nothing written."""
    m = write_matrix(tmp_path / "m.toml", extra='[[zip]]\n"run.time_s" = [1e-12, 0.0005]\n"system.seed" = [1, 2]')
    m.write_text(m.read_text().replace('"run.time_s" = 0.0005\n', ""))
    for extra in ([], ["--dry-run"]):
        out = tmp_path / f"s{len(extra)}"
        assert main(["sweep", str(m), "-o", str(out), "-j", "1", *extra]) == 2
        err = capsys.readouterr().err
        assert "shorter than one time step" in err and "run.time_s" in err and "Traceback" not in err, err
        assert not out.exists()


def test_a_merged_manifest_from_before_per_run_conditions_labels_runs_by_their_matrix(tmp_path):
    """sweep.json written before runs recorded their fixed conditions, two matrices merged
    (one with the cap 10, one without, told apart by the fields they vary): each pending row
    gets its own matrix's conditions, and a field two matching matrices disagree on is left
    empty rather than guessed."""
    import json

    def definition(axes, cap, time_s):
        return {"name": "m", "axes": axes, "zips": [], "fixed": ["kinetics.normal_force_cap", "run.time_s"],
                "base": {"kinetics": {"normal_force_cap": cap}, "run": {"time_s": time_s}}}

    manifest = {"name": "a+b", "axes": ["friction.mu", "kinetics.rotation"],
                "set": {"kinetics.normal_force_cap": 10.0, "run.time_s": 0.05},
                "definitions": [definition({"friction.mu": [0.5, 2.5], "kinetics.rotation": ["none"]}, 10.0, 0.05),
                                definition({"friction.mu": [0.5, 2.5]}, None, 0.05),
                                definition({"friction.mu": [2.5]}, None, 0.1)],
                "runs": [{"key": "k1", "values": {"friction.mu": 0.5, "kinetics.rotation": "none"}, "dir": "runs/k1"},
                         {"key": "k2", "values": {"friction.mu": 0.5}, "dir": "runs/k2"},
                         {"key": "k3", "values": {"friction.mu": 2.5}, "dir": "runs/k3"}]}
    (tmp_path / "sweep.json").write_text(json.dumps(manifest))
    table = collect(tmp_path).set_index("key")
    assert table.loc["k1", "kinetics.normal_force_cap"] == 10.0 and table.loc["k1", "run.time_s"] == 0.05
    assert pd.isna(table.loc["k2", "kinetics.normal_force_cap"]) and table.loc["k2", "run.time_s"] == 0.05
    assert pd.isna(table.loc["k3", "run.time_s"])  # 0.05 or 0.1: two matching matrices disagree
    assert set(table["status"]) == {"pending"}


def test_a_run_and_a_sweep_never_share_a_directory(tmp_path, capsys):
    """`run -o` into a sweep's directory wrote a run beside sweep.json (analyze then saw a sweep
    of the same runs and ignored it), and `sweep -o` into a run's directory made a sweep around
    it: one directory, two kinds. Each is refused, one line, exit 2, nothing written."""
    m = write_matrix(tmp_path / "m.toml", mus="[0.5]")
    sweep = tmp_path / "sweep"
    assert main(["sweep", str(m), "-o", str(sweep), "-j", "1"]) == 0
    capsys.readouterr()
    before = sorted(p.name for p in sweep.iterdir())
    tiny = ["--set", "system.n_particles=50", "--set", "system.volume_fraction=0.05", "--set", "dipole.cutoff_d=3.0",
            "--set", "run.time_s=0.0005"]
    for flag in ([], ["--overwrite"]):
        assert main(["run", "-o", str(sweep), "--quiet", *tiny, *flag]) == 2
        err = capsys.readouterr().err
        assert "sweep" in err and len(err.strip().splitlines()) == 1, err
    assert sorted(p.name for p in sweep.iterdir()) == before
    run = tmp_path / "run"
    assert main(["run", "-o", str(run), "--quiet", *tiny]) == 0
    before = sorted(p.name for p in run.iterdir())
    for extra in ([], ["--dry-run"]):
        assert main(["sweep", str(m), "-o", str(run), "-j", "1", *extra]) == 2
        err = capsys.readouterr().err
        assert "holds a run" in err and len(err.strip().splitlines()) == 1, err
    assert sorted(p.name for p in run.iterdir()) == before


def test_a_field_axis_that_changes_nothing_is_refused(tmp_path, capsys):
    """Under the saturated law (moments Ms V_p at any field) without mutual induction, a field
    axis gives runs identical to the bit: the user guide's own example matrix was such a sweep,
    with no word. It is refused before anything runs, saying what makes the field count."""
    m = write_matrix(tmp_path / "m.toml", mus="[0.5]", extra='"field.H_kA_per_m" = [34, 171]')
    m.write_text(m.read_text().replace('"field.magnetization" = "langevin"\n', ""))  # the default: saturated
    out = tmp_path / "s"
    assert main(["sweep", str(m), "-o", str(out), "-j", "1", "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "field.H_kA_per_m" in err and "saturated" in err and "frohlich-kennelly" in err, err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
    law = m.read_text().replace("[axes]", '"field.magnetization" = "frohlich-kennelly"\n'
                                           '"field.initial_susceptibility" = 10.5\n[axes]')
    m.write_text(law)
    assert main(["sweep", str(m), "-o", str(out), "-j", "1", "--dry-run"]) == 0


@pytest.mark.parametrize("jobs", ["0", "-1"])
def test_a_job_count_below_one_is_refused(tmp_path, capsys, jobs):
    """`-j 0` and `-j -1` were accepted (and then ran on the default count)."""
    m = write_matrix(tmp_path / "m.toml", mus="[0.5]")
    assert main(["sweep", str(m), "-o", str(tmp_path / "s"), "-j", jobs, "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert f"--jobs {jobs}" in err and "at least 1" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("text, says", [
    ('[axes]\n"friction.mu" = [0.5, 0.5]\n', "twice"),
])
def test_a_matrix_that_says_a_field_twice_is_refused(tmp_path, text, says):
    """An axis listing a value twice (one run, counted once) was accepted without a word. (A
    field in [set] and on an axis is allowed: the axis wins, as documented, and quick studies
    rely on it.)"""
    m = tmp_path / "m.toml"
    m.write_text('name = "m"\n' + text)
    with pytest.raises(MatrixError, match=says):
        load_matrix(m)
