"""An elongated box (issue #26 item 5, system.box_aspect): the edges in a stated ratio at the
cube's volume, in the deck, the run and its checks."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from mrlammps.deck.build import build_deck
from mrlammps.model.derived import derive
from mrlammps.model.timestep import expected_contact_force
from mrlammps.scene.load import SceneError, load_scene
from mrlammps.simulate import run_scene
from tests.run_helpers import dump_tilts


def box_line(deck) -> list[float]:
    line = next(x for x in deck.text.splitlines() if x.startswith("region") and " prism " in x)
    return [float(v) for v in line.split()[3:9]]


def test_the_deck_stretches_the_cube_at_its_volume(make_scene, plugin_path):
    over = {"system": {"n_particles": 500, "volume_fraction": 0.1}, "field": {"H_kA_per_m": 34.0}}
    cube = build_deck(make_scene(over), plugin_path)
    tall = build_deck(make_scene({**over, "system": {**over["system"], "box_aspect": [1.0, 1.0, 2.0]}}), plugin_path)
    edge = (500 * math.pi / 6 / 0.1) ** (1 / 3)  # 17.37 d
    assert box_line(cube) == pytest.approx([0, edge, 0, edge, 0, edge], rel=1e-12)
    lo_x, hi_x, lo_y, hi_y, lo_z, hi_z = box_line(tall)
    lx, ly, lz = hi_x - lo_x, hi_y - lo_y, hi_z - lo_z
    assert lx * ly * lz == pytest.approx(edge**3, rel=1e-12)  # the same volume, so the same phi
    assert (lx, ly, lz) == pytest.approx((edge / 2 ** (1 / 3), edge / 2 ** (1 / 3), 2 * edge / 2 ** (1 / 3)), rel=1e-12)
    assert "elongated periodic box" in tall.text and "elongated" not in cube.text


def test_a_run_in_a_tall_box_keeps_its_edges_and_flips_at_half_Lx_over_Lz(make_scene, tmp_path):
    """Sheared past the flip of an x : z = 1 : 2 box (strain L_x / (2 L_z) = 0.25): every frame
    has the deck's edges, the tilt is strain x L_z folded into [-L_x/2, L_x/2], and the run's
    stress volume is the box's."""
    scene = make_scene({"system": {"n_particles": 150, "volume_fraction": 0.1, "box_aspect": [1.0, 1.0, 2.0]},
                        "field": {"H_kA_per_m": 34.0}, "dipole": {"cutoff_d": 3.0}, "shear": {"rate_per_s": 1000.0},
                        "run": {"time_s": 0.0004, "dump_frames": 8}})
    lx, ly, lz = derive(scene).box_lengths_red
    assert lz == pytest.approx(2 * lx)
    result = run_scene(scene, tmp_path / "tall", progress=False)
    assert result.status == "completed", result.summary.get("error")
    text = (tmp_path / "tall" / "dump.lammpstrj").read_text()
    tilts = dump_tilts(tmp_path / "tall" / "dump.lammpstrj")
    bounds = [line.split() for block in text.split("ITEM: BOX BOUNDS")[1:] for line in block.splitlines()[1:4]]
    edges = np.array([[float(b[1]) - float(b[0]) for b in bounds[k:k + 3]] for k in range(0, len(bounds), 3)])
    assert np.allclose(edges[:, 2], lz, rtol=1e-9) and np.allclose(edges[:, 1], ly, rtol=1e-9)
    strain = 1000.0 * np.array(sorted(result.timeseries.set_index("step")["time_s"].reindex(sorted(tilts)).to_numpy()))
    folded = [s * lz - lx * round(s * lz / lx) for s in strain]
    # LAMMPS's bounding box in x widens by |xz|; the tilt itself is the folded strain x L_z
    assert np.allclose([tilts[k] for k in sorted(tilts)], folded, atol=1e-3 * lz)
    assert max(strain) > 0.3 and min(tilts.values()) < -0.1 * lx  # it flipped at strain 0.25, not at a cube's 0.5
    assert np.isfinite(result.timeseries["tau_plate_total_Pa"]).all()


def test_the_chain_force_of_the_time_step_spans_the_box_height(make_scene):
    """No field: the largest force is the viscous one on a chain across L_z, xi gdot L_z^2 / (8 d)."""
    over = {"system": {"n_particles": 500, "volume_fraction": 0.1}, "shear": {"rate_per_s": 100.0},
            "field": {"H_kA_per_m": 0.0}}
    cube = make_scene(over)
    tall = make_scene({**over, "system": {**over["system"], "box_aspect": [1.0, 1.0, 4.0]}})
    ratio = expected_contact_force(tall, derive(tall)) / expected_contact_force(cube, derive(cube))
    assert ratio == pytest.approx((4 / 4 ** (1 / 3)) ** 2, rel=1e-12)  # L_z grows by 4^(2/3)


def test_bad_box_shapes_are_one_line_each(make_scene):
    with pytest.raises(SceneError, match=r"system.box_aspect.*\[0.25, 8\]"):
        make_scene({"system": {"box_aspect": [1.0, 1.0, 10.0]}})
    with pytest.raises(SceneError, match=r"system.box_aspect.*8x the shortest"):
        make_scene({"system": {"box_aspect": [0.5, 1.0, 5.0]}})
    with pytest.raises(SceneError, match=r"box_aspect \[1.0, 1.0, 8.0\] gives a box of 5.81 d at its narrowest edge"):
        make_scene({"system": {"n_particles": 300, "volume_fraction": 0.1, "box_aspect": [1.0, 1.0, 8.0]},
                    "field": {"H_kA_per_m": 34.0}})
    with pytest.raises(SceneError, match="system.box_aspect: unequal spheres are packed in a cube only"):
        load_scene(None, ['material.size_distribution = {kind = "bidisperse", diameters_m = [200e-9, 400e-9], '
                          'number_fractions = [0.5, 0.5]}', "system.n_particles = 500", "system.box_aspect = [1, 1, 2]"])
    proc = subprocess.run([sys.executable, "-m", "mrlammps.cli", "validate", "--set", "system.box_aspect=[1, 1, 20]"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "system.box_aspect" in proc.stderr


def test_a_cube_keeps_its_scene_hash(make_scene):
    assert make_scene().content_hash() == make_scene({"system": {"box_aspect": None}}).content_hash()
    assert make_scene().content_hash() != make_scene({"system": {"box_aspect": [1.0, 1.0, 1.0]}}).content_hash()


def test_a_sweep_over_box_shapes_tabulates_and_aggregates_them(tmp_path):
    """A box shape is a list; in the results table it is a label ("1:1:2"), so that tables,
    plots and means over seeds group by it (a list is unhashable)."""
    from mrlammps.analyses.plots import split_runs
    from mrlammps.studies.sweep import run_sweep
    from mrlammps.studies.table import replicate_means

    matrix = tmp_path / "m.toml"
    matrix.write_text('name = "shapes"\n[set]\n"system.n_particles" = 500\n"run.time_s" = 0.001\n'
                      '[axes]\n"system.box_aspect" = [[1.0, 1.0, 1.0], [1.0, 1.0, 2.0]]\n"system.seed" = [1, 2]\n')
    table = run_sweep(matrix, tmp_path / "s", dry_run=True, progress=False)
    assert sorted(table["system.box_aspect"].unique()) == ["1:1:1", "1:1:2"]
    tall = (table["system.box_aspect"] == "1:1:2").to_numpy()
    done = table.assign(status="completed", tau_plate_total_Pa=np.where(tall, 20.0, 10.0) + table["system.seed"],
                        tau_plate_total_Pa_sem=0.1)
    split = split_runs(done).split
    assert split == ["system.box_aspect"]
    means = replicate_means(done, split, "tau_plate_total_Pa").set_index("system.box_aspect")["mean"]
    assert means.to_dict() == {"1:1:1": 11.5, "1:1:2": 21.5}
