"""Oscillatory shear (docs/model.md, "Oscillatory shear"): the scene options, the deck, the
affine motion of free spheres in the oscillating box on both integrator routes, and the
first-harmonic analysis (G', G'') and the amplitude sweep's linear range on constructed
responses; and the start-up overshoot of steady shear on a constructed time series."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from conftest import scene_with
from mrlammps.scene import SceneError, load_scene

# Three far-apart non-magnetic spheres at different heights (field off, no van der Waals):
# nothing acts on them but the flow, so each must follow x(t) = x0 + gamma(t) (z - zlo).
OSC = {"mode": "oscillatory", "strain_amplitude": 0.2, "frequency_Hz": 50.0, "periods": 2}
FREE = {"system": {"n_particles": 3, "volume_fraction": 0.002}, "shear": OSC,
        "run": {"dump_frames": 32}}


def _free_positions(scene):
    from mrlammps.model import derive

    edge = derive(scene).box_edge_red
    return np.array([[0.2 * edge, 0.3 * edge, 0.15 * edge],
                     [0.5 * edge, 0.6 * edge, 0.5 * edge],
                     [0.3 * edge, 0.1 * edge, 0.85 * edge]]), edge


def _affine_check(tmp_path, scene, plugin):
    from mrlammps.analyses.dumps import iter_frames
    from mrlammps.simulation import run_scene

    positions, edge = _free_positions(scene)
    result = run_scene(scene, tmp_path / "run", plugin_path=plugin, positions_d=positions)
    assert result.ok, result.summary["error"]
    ts = result.timeseries
    times = dict(zip(ts["step"].astype(int), ts["time_s"]))
    gamma0, omega = scene.shear.strain_amplitude, scene.shear.angular_frequency
    # the time series' strain is gamma0 sin(omega t), and the rate column its derivative
    np.testing.assert_allclose(ts["strain"], gamma0 * np.sin(omega * ts["time_s"]), atol=1e-12)
    np.testing.assert_allclose(ts["strain_rate_per_s"], gamma0 * omega * np.cos(omega * ts["time_s"]), atol=1e-9)
    worst, seen = 0.0, []
    for step, box, columns, data in iter_frames(tmp_path / "run" / "dump.lammpstrj"):
        t = times[step]
        xlo_bound, xhi_bound, xy = (float(v) for v in box[1].split())
        xz = float(box[2].split()[2])
        zlo = float(box[3].split()[0])
        gamma = gamma0 * math.sin(omega * t)
        # the box tilt is the strain: xz = gamma L_z (no flip below strain 0.5)
        assert xz == pytest.approx(gamma * edge, abs=1e-9 * edge)
        x, z = data[:, columns.index("x")], data[:, columns.index("z")]
        expected = positions[:, 0] + gamma * (positions[:, 2])  # zlo = 0 at the start
        assert np.allclose(z, positions[:, 2], atol=1e-12)  # no force: heights never change
        assert zlo == pytest.approx(0.0, abs=1e-12)
        worst = max(worst, float(np.abs(x - expected).max()))
        seen.append(abs(gamma) * positions[:, 2].max())
    # the displacement reaches gamma0 z ~ 0.17 L; the error is set by the rate taken at the
    # middle of each step: far below a sign or factor-2 error (~ 0.1-0.3 d here)
    assert max(seen) > 0.15 * edge
    # (measured 6e-11 of the 1.6 d reached; 5e-4 when the first step of each run sees no flow)
    assert worst < 1e-4 * max(seen), (worst, max(seen))
    return result


def test_free_spheres_follow_the_oscillating_box_plugin(tmp_path, plugin_path):
    scene = scene_with({**FREE, "kinetics": {"rotation": "overdamped"}})
    result = _affine_check(tmp_path, scene, plugin_path)
    assert result.summary["timestep"]["policy"] == "adaptive"  # dt changes between runs: the phase holds


def test_free_spheres_follow_the_oscillating_box_native(tmp_path):
    scene = scene_with(FREE)
    _affine_check(tmp_path, scene, False)
