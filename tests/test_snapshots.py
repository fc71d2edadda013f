"""Dumps through MDAnalysis (times, radii, no leaking warnings), snapshots and movies of a
tiny real run."""

import json
import sys
import warnings

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from mrlammps.analyses import snapshots
from mrlammps.analyses.dumps import open_dump
from mrlammps.analyses.structure import CLASSES, write_lammps_dump
from mrlammps.cli.main import main
from mrlammps.scene.load import load_scene
from mrlammps.simulate import run_scene


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("snap_run") / "r"
    run_scene(load_scene(overrides=["system.n_particles=150", "run.time_s=0.001", "run.dump_frames=3"]), run_dir)
    return run_dir


def test_open_dump_time_in_seconds_radii_and_no_warnings(tiny_run):
    import MDAnalysis  # noqa: F401  (its own import-time filters are not ours)

    dt_s = json.loads((tiny_run / "summary.json").read_text())["timestep"]["dt_s"]
    before = list(warnings.filters)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning from opening or reading fails the test
        u = open_dump(tiny_run)
        times = [(int(ts.data["step"]), ts.time) for ts in u.trajectory]
    assert warnings.filters == before  # no global filter left behind
    assert u.trajectory.units["time"] == "s"
    assert len(times) == 4 and times[-1][0] > 0
    series = pd.read_csv(tiny_run / "timeseries.csv")
    for step, t in times:  # the sample's simulated time (the adaptive step: not step x dt)
        assert t == pytest.approx(float(series.loc[series["step"] == step, "time_s"].iloc[0]), rel=1e-12)
    assert times[-1][1] > times[-1][0] * dt_s  # the step grew past the first dt
    assert times[-1][1] == pytest.approx(1e-3, rel=0.01)  # the run's 1 ms
    assert np.allclose(u.atoms.radii, 0.5)  # d = 1


def test_open_dump_without_a_summary_counts_steps(tmp_path):
    pos = np.array([[1.0, 1.0, 1.0], [2.0, 1.0, 1.0]])
    write_lammps_dump(tmp_path / "dump.lammpstrj", [{"step": s, "box": (5, 5, 5, 0, 0, 0), "positions": pos}
                                                    for s in (0, 100)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        u = open_dump(tmp_path)
        assert [ts.time for ts in u.trajectory] == [0.0, 100.0]
    assert u.trajectory.units["time"] == "step"


def test_matplotlib_snapshot_spheres_to_scale_box_and_time(tiny_run, tmp_path):
    view = snapshots.frame_view(tiny_run, -1)
    png, axs = snapshots.render_matplotlib(view, tmp_path / "s.png", size=(640, 320))
    assert Image.open(png).size == (640, 320)
    side, top = axs
    for ax, (h, v) in ((side, (0, 2)), (top, (0, 1))):
        (spheres,) = [c for c in ax.collections if c.get_gid() == "spheres"]
        paths = spheres.get_paths()
        assert len(paths) == 150
        verts = [p.vertices for p in paths]
        radii = np.array([(vx.max(axis=0) - vx.min(axis=0)) / 2 for vx in verts])
        assert np.allclose(radii, 0.5, atol=1e-6)  # radius d/2 in data units, both directions
        centres = np.array([(vx.max(axis=0) + vx.min(axis=0)) / 2 for vx in verts])
        assert np.allclose(np.sort(centres[:, 0]), np.sort(view.positions[:, h]), atol=1e-6)
        assert np.allclose(np.sort(centres[:, 1]), np.sort(view.positions[:, v]), atol=1e-6)
        assert ax.get_aspect() == 1.0
    # the sliding box: in the side view an edge runs from the origin to (xz, lz)
    a, b, c = view.cell
    assert c[0] > 0.05  # sheared by then
    box = [c for c in side.collections if c.get_gid() != "spheres"][0]
    ends = {tuple(np.round(seg[1], 6)) for seg in box.get_segments() if np.allclose(seg[0], 0)}
    assert (round(c[0], 6), round(c[2], 6)) in ends
    title = side.figure._suptitle.get_text()
    assert f"t = {view.time_s * 1e3:.3g} ms" in title and f"step {view.step}" in title
    counts = [int(t.get_text().rsplit("(", 1)[1].rstrip(")")) for t in side.figure.legends[0].get_texts()]
    assert len(counts) == len(CLASSES) and sum(counts) == 150


def test_snapshot_by_time_writes_png_of_the_size_asked(tiny_run, tmp_path):
    out = tmp_path / "t.png"
    assert main(["snapshot", str(tiny_run), "--time", "0.5ms", "--renderer", "matplotlib", "--size", "500x300",
                 "-o", str(out)]) == 0
    assert Image.open(out).size == (500, 300)
    assert main(["snapshot", str(tiny_run), "--frame", "7", "--renderer", "matplotlib"]) == 2
    assert main(["snapshot", str(tiny_run), "--time", "soon"]) == 2
    assert main(["snapshot", str(tiny_run / "nothing")]) == 2
    # a frame by time and by index at once: refused (the time won, silently)
    for bad in (["--renderer", "povray"], ["--size", "100x50"], ["--size", "big"], ["--time", "0.3ms", "--frame", "1"]):
        with pytest.raises(SystemExit) as exc:
            main(["snapshot", str(tiny_run), *bad])
        assert exc.value.code == 2


def test_ovito_renderer(tiny_run, tmp_path):
    reason = snapshots.ovito_unavailable()
    if reason:
        pytest.skip(reason)
    out = snapshots.snapshot(tiny_run, -1, tmp_path / "o.png", renderer="ovito", size=(480, 240))
    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert img.shape == (240, 480, 3)
    # spheres drawn in the class colours: some pixels near tab:blue (chains) or grey (singles)
    near = lambda rgb: (np.abs(img - np.array(rgb)).sum(axis=2) < 60).sum()  # noqa: E731
    assert near((31, 119, 180)) + near((179, 179, 179)) > 200


def test_ovito_missing_is_one_clear_error(monkeypatch):
    monkeypatch.setattr(snapshots, "ovito_unavailable", lambda: "ovito cannot be imported (test)")
    with pytest.raises(snapshots.SnapshotError, match="renderer 'ovito': ovito cannot be imported"):
        snapshots.choose_renderer("ovito")
    assert snapshots.choose_renderer("auto") == "matplotlib"


def test_movie_gif_and_mp4(tiny_run, tmp_path):
    gif = snapshots.movie(tiny_run, tmp_path / "m.gif", size=(400, 200), fps=5)
    assert Image.open(gif).n_frames == 4 and Image.open(gif).size == (400, 200)
    assert main(["movie", str(tiny_run), "-o", str(tmp_path / "m.avi")]) == 2
    iio = pytest.importorskip("imageio.v2", reason="MP4 needs imageio (pip install imageio imageio-ffmpeg)")
    pytest.importorskip("imageio_ffmpeg", reason="MP4 needs imageio-ffmpeg")
    assert main(["movie", str(tiny_run), "-o", str(tmp_path / "m.mp4"), "--size", "400x200"]) == 0
    reader = iio.get_reader(tmp_path / "m.mp4")
    assert reader.count_frames() == 4 and reader.get_meta_data()["size"] == (400, 200)


def test_snapshot_by_time_says_which_frame_it_took(tiny_run, tmp_path, capsys):
    """#25 item 19: `snapshot --time 14ms` took the 13.6 ms frame without a word."""
    u = open_dump(tiny_run)
    frames = [(int(ts.data["step"]), ts.time) for ts in u.trajectory]
    asked = 0.45e-3  # between two frames: the nearest is taken, and named
    k = int(np.argmin([abs(t - asked) for _, t in frames]))
    step, t = frames[k]
    assert abs(t - asked) > 1e-5  # the frame taken is not the time asked for
    assert main(["snapshot", str(tiny_run), "--time", "0.45ms", "--renderer", "matplotlib", "--size", "400x200",
                 "-o", str(tmp_path / "t.png")]) == 0
    out = capsys.readouterr().out
    assert f"frame {k}" in out and f"step {step}" in out and f"t = {t * 1e3:.4g} ms" in out, out
    assert "nearest to 0.45 ms" in out, out
    assert main(["snapshot", str(tiny_run), "--renderer", "matplotlib", "--size", "400x200",
                 "-o", str(tmp_path / "last.png")]) == 0
    out = capsys.readouterr().out
    assert f"frame {len(frames) - 1}" in out and f"step {frames[-1][0]}" in out, out


def test_movie_without_imageio_fails_before_drawing_a_frame(tiny_run, tmp_path, monkeypatch, capsys):
    """#25 item 17: an MP4 without imageio drew every frame before failing, and named an
    install (``pip install "mrlammps[movie]"``) that does not exist for a source checkout."""
    drawn = []
    monkeypatch.setattr(snapshots, "render_matplotlib", lambda *a, **k: drawn.append(a) or (a[1], None))
    for missing in ("imageio", "imageio_ffmpeg"):
        with monkeypatch.context() as m:
            m.setitem(sys.modules, missing, None)  # import fails as if not installed
            if missing == "imageio":
                m.setitem(sys.modules, "imageio.v2", None)
            assert main(["movie", str(tiny_run), "-o", str(tmp_path / "m.mp4")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
        assert "pip install imageio imageio-ffmpeg" in err and 'pip install ".[movie]"' in err, err
        assert "mrlammps[movie]" not in err, err
        assert not drawn and not (tmp_path / "m.mp4").exists()


def test_a_snapshot_states_the_fields_its_run_sets_away_from_the_default_scene(tmp_path):
    """The title said N, phi, H, rate and mu only: a picture of the literal preset (rotation
    none, the cap, Ms 366 kA/m) read as one of the default model."""
    from mrlammps.analyses.snapshots import _conditions
    from mrlammps.scene.load import scene_from_dict
    from mrlammps.scene.tomlio import dumps_toml

    scene = scene_from_dict({"kinetics": {"rotation": "none", "normal_force_cap": 10.0},
                             "material": {"saturation_magnetization_A_per_m": 366e3}}).resolved()
    (tmp_path / "scene.toml").write_text(dumps_toml(scene))
    text = _conditions(tmp_path)
    assert text.startswith("N = 2000, phi = 0.1, H = 34 kA/m, rate = 100 1/s, mu = 0.27"), text
    for part in ("rotation = none", "c_cap = 10", "Ms = 366 kA/m"):
        assert part in text, text
    assert "seed" not in text and "dump" not in text
