"""Continuing a run (issue #26 item 1; mrlammps.simulate.continue_run, `mrlammps continue`).

A run of 2T and a run of T continued by T are the same run: sample for sample, to round-off,
on one rank, with the adaptive step, dipoles every K steps, dump frames, the contact springs
(pair mr/contact's history in the restart file), and with the normal-force cap and mutual
induction (fix mr/induction's moments kept from the restart). An interrupted run continued to
its planned end is the uninterrupted run (also with inertial rotation, whose spins are state); samples and frames a killed run wrote after its last
checkpoint are dropped and written again; what cannot be continued is refused in one line."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from mrlammps.cli.main import main
from mrlammps.engine.interrupts import StopRequest
from mrlammps.engine.plugin.build import resolve_plugin
from mrlammps.deck.build import build_deck
from mrlammps.scene.load import load_scene
from mrlammps.simulate import continue_run, run_scene
from mrlammps.studies.sweep import execute_run

BASE = ["system.n_particles=60", "system.volume_fraction=0.1", "dipole.cutoff_d=3.0", "run.sample_every_steps=40",
        "field.H_kA_per_m=171", "friction.mu=1.0"]
PAPER = ["kinetics.rotation=none", "kinetics.normal_force_cap=10", "kinetics.mindlin_stiffness=capped",
         "field.mutual_induction=true"]
# omega is state (the restart keeps it); its step is ~40x shorter: samples far enough apart for contacts to form
INERTIAL = ["kinetics.rotation=inertial", "material.density_kg_per_m3=7870", "run.sample_every_steps=1500"]
INTERVALS = 20  # samples of the first part


def scene(extra, intervals: int, frames: int):
    """The scene ``intervals`` sample intervals long (a whole number: the continuation goes on
    on the same grid of sample times), with ``frames`` dump frames."""
    probe = load_scene(None, BASE + extra + ["run.time_s=0.001"])
    interval = build_deck(probe, resolve_plugin()[0]).sample_interval_s
    return load_scene(None, BASE + extra + [f"run.time_s={intervals * interval!r}", f"run.dump_frames={frames}"])


def frames(path) -> dict[int, np.ndarray]:
    """Dump frames by step: the atom rows (x y z ... as numbers)."""
    out = {}
    for block in path.read_text().split("ITEM: TIME\n")[1:]:
        lines = block.splitlines()
        start = next(k for k, line in enumerate(lines) if line.startswith("ITEM: ATOMS")) + 1
        out[int(lines[2])] = np.array([[float(v) for v in line.split()] for line in lines[start:]])
    return out


def assert_same_series(a: pd.DataFrame, b: pd.DataFrame, rel: float = 1e-9) -> None:
    assert len(a) == len(b)
    assert (a["step"].to_numpy() == b["step"].to_numpy()).all()
    for column in a.columns:
        x, y = a[column].to_numpy(float), b[column].to_numpy(float)
        scale = max(float(np.abs(x).max()), 1e-300)
        assert np.abs(x - y).max() <= rel * scale, (column, float(np.abs(x - y).max() / scale))


@pytest.mark.parametrize("extra", [[], PAPER, INERTIAL], ids=["default", "paper-cap-induction", "inertial-rotation"])
def test_a_run_continued_is_the_longer_run_sample_for_sample(tmp_path, extra):
    whole = run_scene(scene(extra, 2 * INTERVALS, 10), tmp_path / "whole")
    first = run_scene(scene(extra, INTERVALS, 5), tmp_path / "part")
    assert whole.ok and first.ok and len(first.timeseries) == INTERVALS + 1
    end = float(whole.timeseries["time_s"].iloc[-1])
    continued = continue_run(tmp_path / "part", time_s=end)
    assert continued.ok
    assert_same_series(whole.timeseries, continued.timeseries)
    # the tangential springs carried over: the friction stress right after the restart
    assert continued.timeseries["tau_plate_tangential_Pa"].abs().iloc[INTERVALS + 1] > 0
    # the same frames, at the same steps, with the same spheres
    fw, fc = frames(tmp_path / "whole" / "dump.lammpstrj"), frames(tmp_path / "part" / "dump.lammpstrj")
    assert sorted(fw) == sorted(fc) and len(fw) == 11
    last = max(fw)
    assert np.abs(fw[last] - fc[last]).max() <= 1e-9 * np.abs(fw[last]).max()
    # the record: the longer scene (its cadence stated), the parts, the statistics of the new window
    summary = json.loads((tmp_path / "part" / "summary.json").read_text())
    assert [p["to_time_s"] for p in summary["continued"]] == pytest.approx([end / 2, end], rel=1e-12)
    assert summary["averaging_window_s"] == pytest.approx([end / 2, end], rel=1e-12)
    assert summary["steady_state"]["tau_plate_total_Pa"]["mean"] == pytest.approx(
        whole.summary["steady_state"]["tau_plate_total_Pa"]["mean"], rel=1e-9)
    rescene = load_scene(tmp_path / "part" / "scene.toml")
    assert rescene.run.time_s == pytest.approx(end)
    assert rescene.run.sample_every_steps == scene(extra, INTERVALS, 5).run.sample_every_steps
    # and the dump cadence that ran: 5 frames in the first half are 10 in the whole (it kept 5,
    # so the scene run from the start wrote frames half as often as the continued run)
    assert rescene.run.dump_frames == 10


def test_a_continued_run_records_its_dump_cadence_when_no_frame_count_gives_it(tmp_path):
    """3 frames over 20 sample intervals of 40 steps dump every 240 steps (6 samples); continued
    to 28 intervals (1120 steps) no frame count gives that cadence (4 gives 280, 5 gives 200):
    the recorded scene kept dump_frames = 3 (every 360 steps), so the scene run from the start
    wrote other frames than the continued run (docs: the scene gives the same samples and frames)."""
    first = run_scene(scene([], INTERVALS, 3), tmp_path / "part")
    interval = float(first.timeseries["time_s"].iloc[1])
    continued = continue_run(tmp_path / "part", time_s=28 * interval)
    assert continued.ok
    rescene = load_scene(tmp_path / "part" / "scene.toml")
    assert build_deck(rescene, resolve_plugin()[0]).dump_every == 240
    again = run_scene(rescene, tmp_path / "again")
    assert again.ok
    assert sorted(frames(tmp_path / "again" / "dump.lammpstrj")) == sorted(frames(tmp_path / "part" / "dump.lammpstrj"))


def test_an_interrupted_run_continued_to_its_end_is_the_uninterrupted_run(tmp_path):
    planned = scene([], INTERVALS, 0)
    whole = run_scene(planned, tmp_path / "whole")
    stopped = run_scene(planned, tmp_path / "stopped", stop=StopRequest(requested=True))  # Ctrl-C at once
    assert stopped.status == "interrupted" and len(stopped.timeseries) == 2
    continued = continue_run(tmp_path / "stopped", time_s=planned.run.time_s)
    assert continued.ok
    assert_same_series(whole.timeseries, continued.timeseries)


def test_an_interrupted_run_says_where_it_stopped_and_how_to_go_on(tmp_path, capsys):
    """`mrlammps run` of an interrupted run printed "interrupted" and its step count, but not
    where it stopped nor that a checkpoint keeps it: the report names the time reached, the
    planned end and the command that goes on, and that command does."""
    import shlex

    from mrlammps.record.report import report

    planned = scene([], INTERVALS, 0)
    out = tmp_path / "a run"  # a path that needs quoting
    stopped = run_scene(planned, out, stop=StopRequest(requested=True))
    text = report(stopped)
    reached_ms = stopped.summary["checkpoint"]["time_s"] * 1e3
    line = next(x for x in text.splitlines() if "mrlammps continue" in x)
    assert f"{reached_ms:.3g} ms of {planned.run.time_s * 1e3:.4g} ms" in text, text
    command = shlex.split(line.split(": ", 1)[1])
    assert command[:3] == ["mrlammps", "continue", str(out)], command
    assert main([*command[1:], "--quiet"]) == 0
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"
    assert "mrlammps continue" not in report(continue_run(out, time_s=2 * planned.run.time_s))


def test_samples_and_frames_after_the_last_checkpoint_are_written_again(tmp_path):
    whole = run_scene(scene([], 2 * INTERVALS, 10), tmp_path / "whole")
    run_scene(scene([], INTERVALS, 5), tmp_path / "part")
    part = tmp_path / "part"
    # a run killed after its checkpoint: a sample and a frame the checkpoint does not know
    series = (part / "timeseries.csv").read_text().splitlines()
    (part / "timeseries.csv").write_text("\n".join(series + [series[-1].replace(series[-1].split(",")[0], "99999", 1)])
                                         + "\n")
    dump = (part / "dump.lammpstrj").read_text()
    last = "ITEM: TIME\n" + dump.split("ITEM: TIME\n")[-1]
    step = last.splitlines()[3]
    (part / "dump.lammpstrj").write_text(dump + last.replace(f"TIMESTEP\n{step}\n", f"TIMESTEP\n{int(step) + 7}\n"))
    continued = continue_run(part, time_s=float(whole.timeseries["time_s"].iloc[-1]))
    assert_same_series(whole.timeseries, continued.timeseries)
    assert sorted(frames(part / "dump.lammpstrj")) == sorted(frames(tmp_path / "whole" / "dump.lammpstrj"))


def test_the_command_continues_and_refuses_what_it_cannot_continue(tmp_path, capsys):
    run = tmp_path / "r"
    first = run_scene(scene([], INTERVALS, 0), run)
    t_ms = float(first.timeseries["time_s"].iloc[-1]) * 1e3

    def refused(*argv) -> str:
        assert main(["continue", *argv, "--quiet"]) == 2
        err = capsys.readouterr().err
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
        return err

    assert "already" in refused(str(run), "--time", f"{t_ms / 2}ms")
    assert "with a unit" in refused(str(run), "--time", "5")
    assert "no such run directory" in refused(str(tmp_path / "nothing"), "--time", "1ms")
    (tmp_path / "empty").mkdir()
    assert "holds no checkpoint" in refused(str(tmp_path / "empty"), "--time", "1ms")
    assert main(["continue", str(run), "--time", f"{2 * t_ms!r}ms", "--quiet"]) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "completed" and len(summary["continued"]) == 2
    assert len(pd.read_parquet(run / "timeseries.parquet")) == 2 * INTERVALS + 1
    # the run's wall time is that of all its parts (it was the last part's: a continued run
    # looked twice as cheap in the results table and the cost calibration)
    parts = [part["wall_s"] for part in summary["continued"]]
    assert summary["provenance"]["wall_s"] == pytest.approx(sum(parts))
    assert summary["provenance"]["wall_s_last_part"] == pytest.approx(parts[-1])
    assert summary["provenance"]["steps_per_s"] == pytest.approx(summary["provenance"]["steps"] / sum(parts))
    # a checkpoint of another plugin build or physics version: its restart data are not this one's
    point = json.loads((run / "checkpoint.json").read_text())
    (run / "checkpoint.json").write_text(json.dumps({**point, "plugin_sources_sha256": "0" * 64}))
    assert "another build of the package plugin" in refused(str(run), "--time", f"{4 * t_ms}ms")
    (run / "checkpoint.json").write_text(json.dumps({**point, "physics_version": -1}))
    assert "physics version -1" in refused(str(run), "--time", f"{4 * t_ms}ms")
    (run / "checkpoint.json").write_text(json.dumps(point))
    # a scene edited since the checkpoint is not the run that stopped there
    text = (run / "scene.toml").read_text()
    (run / "scene.toml").write_text(text.replace("mu = 1.0", "mu = 2.0"))
    assert "not the scene of the checkpoint" in refused(str(run), "--time", f"{4 * t_ms}ms")


def test_a_continuation_whose_window_is_too_short_is_refused_before_it_runs(tmp_path, capsys):
    """`continue --average-from` set the window without the rule every run keeps: at least 8
    samples in it (MIN_WINDOW_SAMPLES), before anything runs. A window of one sample ran and
    was called completed and stationary, and its scene.toml was one `run` refuses."""
    run = tmp_path / "r"
    first = run_scene(scene([], INTERVALS, 0), run)
    times = first.timeseries["time_s"].to_numpy()
    interval_ms = float(times[1] - times[0]) * 1e3
    end_ms = 2 * float(times[-1]) * 1e3
    before = (run / "timeseries.csv").read_text()
    assert main(["continue", str(run), "--time", f"{end_ms!r}ms", "--average-from",
                 f"{end_ms - 0.5 * interval_ms!r}ms", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "averaging window" in err and "fewer than the 8" in err and "--average-from" in err, err
    assert (run / "timeseries.csv").read_text() == before  # nothing ran
    # a window of 8 sample intervals, all in the continuation, is enough
    assert main(["continue", str(run), "--time", f"{end_ms!r}ms", "--average-from",
                 f"{end_ms - 8 * interval_ms!r}ms", "--quiet"]) == 0


def test_a_resumed_sweep_continues_its_interrupted_runs_instead_of_starting_them_again(tmp_path):
    planned = scene([], INTERVALS, 0)
    whole = run_scene(planned, tmp_path / "whole")
    run_scene(planned, tmp_path / "key", stop=StopRequest(requested=True))  # a session ended here
    outcome = execute_run(planned.resolved(), str(tmp_path / "key"))
    assert outcome["status"] == "completed" and outcome.get("continued") is True
    summary = json.loads((tmp_path / "key" / "summary.json").read_text())
    assert len(summary["continued"]) == 2 and summary["continued"][0]["status"] == "interrupted"
    assert summary["scene_hash"] == whole.summary["scene_hash"]  # the same scene: its key still holds
    assert_same_series(whole.timeseries, pd.read_parquet(tmp_path / "key" / "timeseries.parquet"))


def test_a_sweeps_run_is_not_extended_behind_its_back(tmp_path, capsys):
    """`continue` of a run inside a sweep's runs/ to a new time changed the run under its key
    (the key hashes the planned scene): the table showed the new time, and the next sweep reused
    the longer run as the planned one. It is refused, saying how to extend a sweep; continued
    to its own planned end (what the sweep does with an interrupted run) it goes on."""
    sweep = tmp_path / "sweep"
    run = sweep / "runs" / "0123456789abcdef"
    (sweep / "runs").mkdir(parents=True)
    (sweep / "sweep.json").write_text("{}")
    planned = scene([], INTERVALS, 0)
    run_scene(planned, run, stop=StopRequest(requested=True))  # interrupted at its first chunk
    end_ms = planned.run.time_s * 1e3
    assert main(["continue", str(run), "--time", f"{2 * end_ms!r}ms", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "sweep" in err and "matrix" in err, err
    assert main(["continue", str(run), "--time", f"{end_ms!r}ms", "--quiet"]) == 0
    assert json.loads((run / "summary.json").read_text())["status"] == "completed"


def test_an_oscillatory_run_continues_by_whole_periods(tmp_path, capsys):
    osc = ['shear.mode="oscillatory"', "shear.strain_amplitude=0.2", "shear.frequency_Hz=200", "run.dump_frames=0"]
    base = [b for b in BASE if not b.startswith("run.sample_every_steps")]
    whole = run_scene(load_scene(None, base + osc + ["shear.periods=4"]), tmp_path / "whole")
    part = run_scene(load_scene(None, base + osc + ["shear.periods=2"]), tmp_path / "part")
    assert whole.ok and part.ok
    continued = continue_run(tmp_path / "part", time_s=4 / 200)
    assert continued.ok
    # the restart adds nothing: the first samples after it agree as the two runs did before it
    # (1e-11 here); over two more periods the oscillating flow grows that round-off to ~1e-9
    n = len(part.timeseries)
    assert_same_series(whole.timeseries.iloc[: n + 3], continued.timeseries.iloc[: n + 3], rel=1e-10)
    assert_same_series(whole.timeseries, continued.timeseries, rel=1e-7)
    assert load_scene(tmp_path / "part" / "scene.toml").shear.periods == 4
    assert main(["continue", str(tmp_path / "part"), "--time", "27ms", "--quiet", "--threads", "1"]) == 2
    assert "whole number of periods" in capsys.readouterr().err


def test_a_plain_lammps_run_with_a_fixed_step_continues_on_its_route(tmp_path):
    # no plugin: fix move, granular's own contact history, the fixed a-priori step, frames
    # every few samples (a new LAMMPS writes a frame at the setup of a dump step: not twice)
    plain = ["system.n_particles=150", "dipole.style='sf'", "field.multibody_correction=false",
             "kinetics.rotation='none'", "run.sample_every_steps=40"]
    probe = build_deck(load_scene(None, plain + ["run.time_s=0.001"]), None)
    interval = probe.sample_interval_s
    whole = run_scene(load_scene(None, plain + [f"run.time_s={40 * interval!r}", "run.dump_frames=10"]),
                      tmp_path / "whole", plugin_path=False)
    run_scene(load_scene(None, plain + [f"run.time_s={20 * interval!r}", "run.dump_frames=5"]),
              tmp_path / "part", plugin_path=False)
    continued = continue_run(tmp_path / "part", time_s=40 * interval)
    assert continued.ok and continued.summary["provenance"]["integrator"] == "fix-move"
    # the same run up to the checkpoint and just after it; this small frictional system
    # without rotation then grows the round-off of the restart (write_restart maps the
    # positions of the tilted box to box coordinates and back) by orders of magnitude
    assert_same_series(whole.timeseries.iloc[:INTERVALS + 1], continued.timeseries.iloc[:INTERVALS + 1], rel=0.0)
    assert_same_series(whole.timeseries.iloc[:INTERVALS + 3], continued.timeseries.iloc[:INTERVALS + 3], rel=1e-10)
    assert len(continued.timeseries) == len(whole.timeseries)
    fw, fc = frames(tmp_path / "whole" / "dump.lammpstrj"), frames(tmp_path / "part" / "dump.lammpstrj")
    assert sorted(fw) == sorted(fc)  # the frame at the checkpoint's step once, not twice


@pytest.mark.parametrize("flip_strain", [0.3, 0.6], ids=["flip-after-the-checkpoint", "flip-before-it"])
def test_the_box_flip_is_continued(tmp_path, flip_strain):
    # fix deform flips the tilted box at strain 0.5 (xz -> xz - L): the first part ends at
    # strain 0.4 (the flip in the continued part) or 0.7 (the flip in the restart file)
    fast = BASE[:3] + ["run.sample_every_steps=250", "field.H_kA_per_m=171", "friction.mu=1.0",
                       "shear.rate_per_s=1000", "run.dump_frames=0"]
    interval = build_deck(load_scene(None, fast + ["run.time_s=0.001"]), resolve_plugin()[0]).sample_interval_s
    n = int(np.ceil((flip_strain + 0.1) / 1000 / interval))
    whole = run_scene(load_scene(None, fast + [f"run.time_s={2 * n * interval!r}"]), tmp_path / "whole")
    run_scene(load_scene(None, fast + [f"run.time_s={n * interval!r}"]), tmp_path / "part")
    continued = continue_run(tmp_path / "part", time_s=2 * n * interval)
    strain = whole.timeseries["strain"]
    assert (strain.iloc[n] < 0.5 < strain.iloc[-1]) if flip_strain < 0.5 else (0.5 < strain.iloc[n])
    assert_same_series(whole.timeseries, continued.timeseries)
    log = (tmp_path / "part" / "log.lammps").read_text()
    assert any(line.split()[2].startswith("-") for line in log.splitlines()
               if len(line.split()) > 3 and line.split()[0].isdigit())  # the tilt went negative: flipped


def test_a_checkpoint_of_before_a_new_field_is_still_its_scene():
    """A field added to the scene later, at its default, leaves the continuation identity alone:
    a checkpoint written before it existed is continued (and a sweep resumes it). The values are
    those commit e7f1d65 (before material.density_kg_per_m3 and system.box_aspect) wrote."""
    from mrlammps.record.checkpoint import is_scene_of

    assert is_scene_of(load_scene(), "dab20d825081479c")
    assert is_scene_of(load_scene(None, ["kinetics.rotation=none", "friction.mu=2.5"]), "b37f6b7e0dc208cc")
    # set, a new field makes another scene
    assert not is_scene_of(load_scene(None, ["system.box_aspect=[1, 1, 2]"]), "dab20d825081479c")
    assert not is_scene_of(load_scene(None, ["friction.mu=2.5"]), "dab20d825081479c")


def test_a_run_that_reads_a_user_file_continues(tmp_path):
    """A run with a magnetization table keeps its own copy of the table, and its scene.toml
    names the copy; the checkpoint was taken with the user's path. The identity is of the
    table's content, not of where it lies, so the run continues (it was refused: 'scene.toml
    is not the scene of the checkpoint', and a resumed sweep started it again from zero). The
    same for the diameter list of a polydisperse scene."""
    from mrlammps.record.checkpoint import continuation_identity  # noqa: PLC0415
    from mrlammps.record.rundir import write_resolved_scene  # noqa: PLC0415
    from mrlammps.record.run_record import RunRecord  # noqa: PLC0415

    H = np.linspace(0.0, 400e3, 41)
    table = tmp_path / "fk.csv"
    table.write_text("H_A_per_m,M_A_per_m\n" + "".join(f"{float(h)!r},{float(1.6e6 * h / (h + 50e3))!r}\n" for h in H))
    extra = ['field.magnetization="table"', f'field.magnetization_table="{table}"']
    planned = scene(extra, INTERVALS, 0)
    whole = run_scene(planned, tmp_path / "whole")
    stopped = run_scene(planned, tmp_path / "first", stop=StopRequest(requested=True))  # Ctrl-C at once
    assert whole.ok and stopped.status == "interrupted"
    continued = continue_run(tmp_path / "first", time_s=planned.run.time_s)
    assert continued.ok
    assert_same_series(whole.timeseries, continued.timeseries)

    rng = np.random.default_rng(3)
    sizes = tmp_path / "sizes.csv"
    sizes.write_text("diameter_m\n" + "\n".join(f"{x:.6g}" for x in rng.uniform(2e-7, 4e-7, 400)))
    poly = load_scene(None, ["system.n_particles=400",
                             f'material.size_distribution={{kind = "list", diameters_csv = "{sizes}"}}'])
    (tmp_path / "poly").mkdir()
    write_resolved_scene(poly, tmp_path / "poly")
    assert continuation_identity(RunRecord(tmp_path / "poly", {}).scene) == continuation_identity(poly)


def test_an_oscillatory_continuation_killed_before_its_first_checkpoint_continues_again(tmp_path):
    """continue writes the longer scene (shear.periods = 4) as scene.toml before LAMMPS starts;
    killed before its first new checkpoint, the directory holds that scene beside the old
    checkpoint (periods = 2). The number of periods is the run's length, as run.time_s is, so
    the run still continues (it was refused: 'scene.toml is not the scene of the checkpoint')."""
    from mrlammps.record.checkpoint import Checkpoint  # noqa: PLC0415
    from mrlammps.record.rundir import write_resolved_scene  # noqa: PLC0415
    from mrlammps.record.run_record import RunRecord  # noqa: PLC0415
    from mrlammps.simulate import check_continuation, continued_scene  # noqa: PLC0415

    osc = ['shear.mode="oscillatory"', "shear.strain_amplitude=0.2", "shear.frequency_Hz=200", "run.dump_frames=0"]
    base = [b for b in BASE if not b.startswith("run.sample_every_steps")]
    part = run_scene(load_scene(None, base + osc + ["shear.periods=2"]), tmp_path / "part")
    assert part.ok
    # what continue_run does before LAMMPS starts, and where a SIGKILL would leave it
    longer = continued_scene(RunRecord(tmp_path / "part", {}).scene, Checkpoint.load(tmp_path / "part"),
                             4 / 200, None, resolve_plugin()[0])
    write_resolved_scene(longer, tmp_path / "part")
    assert check_continuation(tmp_path / "part", 4 / 200).shear.periods == 4
    continued = continue_run(tmp_path / "part", time_s=4 / 200)
    assert continued.ok and len(continued.timeseries) > len(part.timeseries)


def test_a_checkpoint_of_another_engine_is_refused(tmp_path, capsys):
    """A sweep never reuses a run after any module, template or the LAMMPS version changed
    (the run key's engine fingerprint); a continuation must not silently go on under other
    rules either (a changed time-step policy or deck would make one run of two engines). The
    checkpoint keeps the fingerprint; another one is refused in one line; a checkpoint written
    before it was kept (no fingerprint) still continues."""
    from mrlammps.engine.environment import engine_fingerprint  # noqa: PLC0415

    planned = scene([], INTERVALS, 0)
    stopped = run_scene(planned, tmp_path / "run", stop=StopRequest(requested=True))
    assert stopped.status == "interrupted"
    path = tmp_path / "run" / "checkpoint.json"
    point = json.loads(path.read_text())
    assert point["engine_fingerprint"] == engine_fingerprint()
    path.write_text(json.dumps({**point, "engine_fingerprint": "0" * 64}))
    end = f"{planned.run.time_s * 1e3!r}ms"
    assert main(["continue", str(tmp_path / "run"), "--time", end, "--quiet", "--threads", "1"]) == 2
    err = capsys.readouterr().err
    assert "another version of the engine" in err and "Traceback" not in err
    path.write_text(json.dumps({k: v for k, v in point.items() if k != "engine_fingerprint"}))
    assert main(["continue", str(tmp_path / "run"), "--time", end, "--quiet", "--threads", "1"]) == 0


def test_a_run_that_failed_before_its_first_checkpoint_says_so(tmp_path, capsys):
    """`continue` of a run that failed before writing a checkpoint said it "holds no checkpoint:
    a run writes one ... from this version on", as if it were a run of an old version."""
    run = tmp_path / "boom"
    assert main(["run", "-o", str(run), "--quiet", "--set", "system.n_particles=50", "--set",
                 "system.volume_fraction=0.05", "--set", "dipole.cutoff_d=3.0", "--set", "run.time_s=0.0005",
                 "--set", "run.timestep_s=2e-5"]) == 1
    capsys.readouterr()
    if (run / "checkpoint.json").exists():
        pytest.skip("this failure came after a checkpoint")
    assert main(["continue", str(run), "--time", "1ms", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "failed before its first checkpoint" in err and "this version" not in err, err


def test_a_dump_cadence_without_frames_is_refused(capsys):
    from mrlammps.scene.load import SceneError

    with pytest.raises(SceneError, match="run.dump_every_samples is the cadence of the dump frames"):
        load_scene(None, ["run.dump_every_samples=5", "run.dump_frames=0"])
    assert load_scene(None, ["run.dump_every_samples=5"]).run.dump_every_samples == 5
