"""OpenMP threads inside one run (issue #23, lever 2): the plugin's pair and fix styles split
their loops over LAMMPS's comm->nthreads threads (mr_threads.h), with private force buffers
summed in thread order. A run on 2 threads follows the 1-thread trajectory to round-off; the
summary says how many threads ran; a bad thread count is refused before LAMMPS starts. Real
LAMMPS, real runs through the command line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mrlammps.deck.build import build_deck
from mrlammps.engine.parallel import MIN_PARTICLES_PER_THREAD, threads_supported, threads_that_pay
from mrlammps.engine.plugin.build import plugin_has_openmp
from mrlammps.scene.load import load_scene

ROOT = Path(__file__).resolve().parent.parent

# N = 520: above 2 x 256 spheres, so that fix mr/overdamped's per-atom loop also takes 2 threads
SCENE = """name = "threads"
[system]
n_particles = 520
volume_fraction = 0.2
[dipole]
cutoff_d = 3.0
[run]
time_s = 0.0009
sample_every_steps = 100
dump_frames = 0
"""


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    env.pop("OMP_NUM_THREADS", None)
    env.update(extra)
    return env


def _run(tmp_path: Path, label: str, threads: str, overrides: list[str]) -> subprocess.CompletedProcess:
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE)
    cmd = [sys.executable, "-m", "mrlammps.cli", "run", str(scene), "-o", str(tmp_path / label), "--quiet",
           "--ranks", "1", "--threads", threads]
    for o in overrides:
        cmd += ["--set", o]
    return subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=600, cwd=tmp_path, check=False)


def _series(tmp_path: Path, label: str, threads: str, overrides: list[str]) -> tuple[pd.DataFrame, dict]:
    proc = _run(tmp_path, label, threads, overrides)
    assert proc.returncode == 0, proc.stderr[-2000:] + proc.stdout[-2000:]
    summary = json.loads((tmp_path / label / "summary.json").read_text())
    return pd.read_csv(tmp_path / label / "timeseries.csv"), summary


def _agree_early(one: pd.DataFrame, two: pd.DataFrame, cols: list[str], rows: int, tol: float) -> None:
    """The first ``rows`` samples to ``tol`` of each series' scale (the summation order of the
    forces on an atom is all that differs; the run is chaotic, so the agreement is asked where
    round-off has not grown yet), all of them to 1e-6."""
    assert len(one) == len(two) and (one["step"] == two["step"]).all()
    for c in cols:
        scale = max(one[c].abs().max(), 1e-300)
        np.testing.assert_allclose(two[c].iloc[:rows], one[c].iloc[:rows], rtol=0, atol=tol * scale, err_msg=c)
        np.testing.assert_allclose(two[c], one[c], rtol=0, atol=1e-6 * scale, err_msg=c)


def test_the_plugin_is_built_with_openmp(plugin_path):
    assert plugin_has_openmp(plugin_path)
    assert threads_supported(plugin_path)


def test_two_threads_follow_one_thread_with_the_cap_and_the_fast_defaults(tmp_path, plugin_path):
    """The cap (c_cap = 2 at 1000 1/s: contacts reach it), the capped Mindlin stiffness, dipoles
    every K = 8 steps and the adaptive step, rotation: 1 and 2 threads agree to 1e-9 of each
    series' scale over the first 5 samples; the summaries record the threads that ran."""
    opts = ["kinetics.normal_force_cap=2.0", "kinetics.mindlin_stiffness='capped'", "friction.mu=0.5",
            "shear.rate_per_s=1000.0"]
    one, s1 = _series(tmp_path, "t1", "1", opts)
    two, s2 = _series(tmp_path, "t2", "2", opts)
    assert s1["provenance"]["omp_threads"] == 1 and s2["provenance"]["omp_threads"] == 2
    assert (one["contacts_at_cap_fraction"] > 0).sum() >= 2, "test set-up: contacts must reach the cap"
    cols = [c for c in one.columns if c.startswith("tau_plate_")] + [
        "contact_number", "max_overlap_d", "overlap_p99_d", "contacts_at_cap_fraction", "dt_s"]
    _agree_early(one, two, cols, 5, 1e-9)
    assert np.abs(one["tau_plate_tangential_Pa"]).max() > 0
    assert "mr/dipole 3.0 every 8" in (tmp_path / "t2" / "in.lammps").read_text()


def test_two_threads_follow_one_thread_with_mutual_induction(tmp_path, plugin_path):
    opts = ["field.mutual_induction=true", "field.magnetization='frohlich-kennelly'",
            "field.initial_susceptibility=10.5", "field.H_kA_per_m=34.0", "friction.mu=0.5", "run.time_s=0.0004"]
    one, _ = _series(tmp_path, "t1", "1", opts)
    two, s2 = _series(tmp_path, "t2", "2", opts)
    assert s2["provenance"]["omp_threads"] == 2
    cols = [c for c in one.columns if c.startswith("tau_plate_")] + ["contact_number", "magnetic_energy_per_particle_J"]
    _agree_early(one, two, cols, 5, 1e-9)


@pytest.mark.parametrize("value", ["0", "two"])
def test_a_bad_thread_count_is_refused_before_lammps_starts(tmp_path, value):
    proc = _run(tmp_path, "bad", value, [])
    assert proc.returncode == 2
    assert "--threads" in proc.stderr and "whole number of OpenMP threads >= 1" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "bad" / "log.lammps").exists()


def test_threads_that_pay(plugin_path, monkeypatch):
    """Threads up to the cores, at least MIN_PARTICLES_PER_THREAD spheres each; OMP_NUM_THREADS
    when it is set."""
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    big = build_deck(load_scene(None, ["system.n_particles=2000"]), plugin_path)
    small = build_deck(load_scene(None, [f"system.n_particles={2 * MIN_PARTICLES_PER_THREAD - 1}"]), plugin_path)
    assert threads_that_pay(big, 2)[0] == 2
    assert threads_that_pay(big, 1)[0] == 1
    assert threads_that_pay(small, 2)[0] == 1
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    n, why = threads_that_pay(small, 2)
    assert n == 3 and "OMP_NUM_THREADS" in why
