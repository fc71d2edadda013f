"""How long a sweep has left (mrlammps.studies.eta), against a hand computation on a constructed
sweep directory, and in the progress lines of a real sweep."""

from __future__ import annotations

import json

import pytest

from mrlammps.studies.eta import RunEstimate, time_left
from mrlammps.studies.matrix import RunSpec


def _spec(key: str) -> RunSpec:
    return RunSpec(key=key, values={"friction.mu": key}, scene_data={})


def test_time_left_is_the_scaled_remaining_work_over_the_slots(tmp_path):
    """Two runs finished at 2x and 3x their estimates (scale: the median, 2.5); one ran 1/4 of
    its 0.04 s when it was interrupted (a checkpoint, no summary); two never started. Estimates
    (one core) 100, 100, 400, 200 and 300 s; 2 slots."""
    runs = tmp_path / "runs"
    for key, wall in (("a", 200.0), ("b", 300.0)):
        (runs / key).mkdir(parents=True)
        (runs / key / "summary.json").write_text(json.dumps({"status": "completed", "provenance": {"wall_s": wall}}))
    (runs / "c").mkdir()
    (runs / "c" / "checkpoint.json").write_text("{}")
    (runs / "c" / "timeseries.csv").write_text("time_s,x\n0.005,1\n0.01,1\n")
    estimates = {"a": RunEstimate(100.0, 0.04), "b": RunEstimate(100.0, 0.04), "c": RunEstimate(400.0, 0.04),
                 "d": RunEstimate(200.0, 0.04), "e": RunEstimate(300.0, 0.04)}
    specs = [_spec(k) for k in "abcde"]
    left = time_left(tmp_path, specs, estimates, slots=2)
    # remaining one-core work: c 400 x 3/4 = 300, d 200, e 300 -> 800 s; over 2 slots 400 s,
    # above the longest single run (300 s); x 2.5
    assert left.scale == pytest.approx(2.5) and left.finished == 2
    assert left.seconds == pytest.approx(2.5 * 400.0)
    assert "about" in left.text() and "x 2.5, from 2 finished runs" in left.text()
    # one slot: all of it in turn; many slots: the longest run
    assert time_left(tmp_path, specs, estimates, slots=1).seconds == pytest.approx(2.5 * 800.0)
    assert time_left(tmp_path, specs, estimates, slots=8).seconds == pytest.approx(2.5 * 300.0)
    # no pool size (a cluster), a run without an estimate, nothing left: no estimate at all
    assert time_left(tmp_path, specs, estimates, slots=None) is None
    assert time_left(tmp_path, specs, {k: v for k, v in estimates.items() if k != "d"}, slots=2) is None
    assert time_left(tmp_path, specs[:2], estimates, slots=2) is None


def test_without_a_finished_run_the_estimate_is_the_cost_model_s(tmp_path):
    estimates = {"a": RunEstimate(120.0, 0.01)}
    left = time_left(tmp_path, [_spec("a")], estimates, slots=2)
    assert left.scale == 1.0 and left.seconds == pytest.approx(120.0) and "no run finished yet" in left.text()


def test_a_sweep_s_progress_lines_say_how_long_is_left(tmp_path, capsys):
    """A real sweep (plain progress lines, as in a log): every line but the last says how long
    the rest should take."""
    from mrlammps.studies.sweep import run_sweep

    (tmp_path / "s.toml").write_text('name = "eta"\n[system]\nn_particles = 150\n[run]\ntime_s = 0.0003\n'
                                     'dump_frames = 0\n')
    matrix = tmp_path / "m.toml"
    matrix.write_text('name = "eta"\nbase = "s.toml"\n[axes]\n"friction.mu" = [0.5, 1.0, 1.5]\n')
    run_sweep(matrix, tmp_path / "sw", jobs=1, progress=True)
    lines = [x for x in capsys.readouterr().err.splitlines() if x.startswith("sweep:")]
    assert len(lines) >= 3, lines
    assert all("to go (the cost estimate x" in x for x in lines[-3:-1]), lines
    assert "to go" not in lines[-1], lines


def test_a_sweep_resumed_by_another_engine_says_it_reuses_none_of_the_runs(tmp_path, capsys, monkeypatch):
    """A run key hashes the engine's files, so after an upgrade the same sweep command ran every
    run anew and the table listed only the new ones, without a word: 18 finished runs of the
    claims-7-8 sweep would have been run again for 7 hours. The sweep now says so first."""
    import mrlammps.studies.matrix as matrix_module
    from mrlammps.studies.sweep import run_sweep

    (tmp_path / "s.toml").write_text('name = "eng"\n[system]\nn_particles = 150\n[run]\ntime_s = 0.0003\n'
                                     'dump_frames = 0\n')
    matrix = tmp_path / "m.toml"
    matrix.write_text('name = "eng"\nbase = "s.toml"\n[axes]\n"friction.mu" = [0.5, 1.0]\n')
    run_sweep(matrix, tmp_path / "sw", jobs=1, progress=False)
    capsys.readouterr()
    run_sweep(matrix, tmp_path / "sw", dry_run=True, progress=True)  # the same engine: nothing to say
    assert "another engine" not in capsys.readouterr().err
    real = matrix_module.engine_fingerprint
    monkeypatch.setattr(matrix_module, "engine_fingerprint", lambda *a: real(*a) + "-upgraded")
    run_sweep(matrix, tmp_path / "sw", dry_run=True, progress=True)
    err = capsys.readouterr().err
    assert "2 finished runs of this matrix" in err and "another engine" in err and "not reused" in err, err
