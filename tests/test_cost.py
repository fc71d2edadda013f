"""The cost estimate of `render` and `sweep --dry-run` (mrlammps/deck/cost.py, #25 item 7): the
model's fit recovers known constants, the package's calibration rests on measured runs of
every main class, and a real run takes the estimated time within the stated factor."""

from __future__ import annotations

import pytest

from mrlammps.deck.build import build_deck
from mrlammps.deck.cost import (
    calibration_class,
    cost_line,
    cost_model,
    estimate_cost,
    estimated_wall_s,
    fit_cost_model,
)
from mrlammps.scene.load import load_scene

# A real run's time against the estimate: within this factor of the central estimate (the
# calibration runs' own spread is 10-90 % of measured/estimated; a machine busier or quieter
# than the calibration's moves a run by up to ~3x: issue #25's quiet quick start ran 2.5x
# faster than the same run on the shared calibration machine, and on 2026-12-23 a quiet
# machine ran this scene in 1/3.1 of the estimate).
STATED_FACTOR = 4.0


def test_the_fit_recovers_known_constants():
    t0, per_sample, per_step, c_k8, c_k1 = 2.0, 0.01, 1e-4, 0.3e-6, 0.9e-6
    rows = []
    for cls, c in (("plugin, K>1", c_k8), ("plugin, K=1", c_k1)):
        for n, steps, samples in ((150, 2e4, 400), (400, 5e4, 400), (1000, 1e4, 200), (300, 3e3, 900)):
            wall = t0 + samples * per_sample + steps * (per_step + n * c)
            rows.append({"class": cls, "n": n, "steps": steps, "apriori": steps / 0.9, "adaptive": True,
                         "samples": samples, "wall": wall})
    model = fit_cost_model(rows)
    assert model.t0_s == pytest.approx(t0, rel=1e-6) and model.sample_s == pytest.approx(per_sample, rel=1e-6)
    assert model.step_s == pytest.approx(per_step, rel=1e-6)
    assert model.per_particle_step_s == pytest.approx({"plugin, K>1": c_k8, "plugin, K=1": c_k1}, rel=1e-6)
    assert model.wall_ratio == pytest.approx((1.0, 1.0)) and model.steps_ratio == pytest.approx((0.9, 0.9, 0.9))


def test_the_package_calibration_and_what_render_says():
    model = cost_model()
    assert model.n_runs >= 10
    for cls in ("plugin, K>1", "plugin, K=1", "fix-move, K=1"):
        assert model.runs.get(cls, 0) >= 1, (cls, model.runs)
    lo, hi = model.wall_ratio
    assert lo < 1 < hi
    deck = build_deck(load_scene(), "/opt/mrlammps/mrlammps_plugin.so")  # the quick start: adaptive step
    e = estimate_cost(deck)
    assert e.steps_estimated and e.steps_range[0] <= e.steps <= e.steps_range[1]
    assert e.wall_range_s[0] < e.wall_s < e.wall_range_s[1]
    line = cost_line(deck)
    assert "estimated: the adaptive step" in line and "measured runs" in line and f"{deck.total_steps} steps a priori" in line
    # issue #25: the quick start took 44.5 s on a quiet core (0.54 us per particle-step), where
    # the former estimate said ~19 s (0.2 us assumed); the quiet core is inside the stated range
    assert e.wall_range_s[0] <= 44.5 <= e.wall_range_s[1]


def test_a_real_run_takes_the_estimated_time(tmp_path, plugin_path):
    """The command `mrlammps run` of a small scene, its CPU time (the time on one core, however
    busy the machine; start-up and imports included, as in the calibration) against the
    estimate of its deck."""
    import json
    import os
    import resource
    import subprocess
    import sys
    from pathlib import Path

    overrides = ["system.n_particles=150", "run.time_s=0.002", "run.dump_frames=0"]
    deck = build_deck(load_scene(None, overrides), plugin_path)
    assert calibration_class(deck) == "plugin, K>1"
    estimate = estimate_cost(deck)
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")])))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, "-m", "mrlammps.cli", "run", "-o", str(tmp_path / "run"), "--quiet",
                           "--ranks", "1", *[x for o in overrides for x in ("--set", o)]],
                          capture_output=True, text=True, env=env, timeout=600, check=False)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert proc.returncode == 0, proc.stderr[-2000:]
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    assert estimated_wall_s(deck) / STATED_FACTOR <= cpu <= estimated_wall_s(deck) * STATED_FACTOR, (cpu, estimate)
    steps = json.loads((tmp_path / "run" / "summary.json").read_text())["provenance"]["steps"]
    assert estimate.steps / 1.3 <= steps <= estimate.steps * 1.3, (steps, estimate)  # the adaptive step's count
