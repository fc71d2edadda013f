"""Files that other tools read (#25, "Files other tools read"): the dump as OVITO and
MDAnalysis read it (the simulated time, the radii), the provenance in every summary, and a
rendered deck that runs with the plain `lmp` binary elsewhere, without the user's cache."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import MDAnalysis as mda
import numpy as np
import pandas as pd
import pytest

from mrlammps.analyses.dumps import DumpParser, DumpReader, open_dump
from mrlammps.scene.load import load_scene
from mrlammps.simulate import run_scene

TINY = ["system.n_particles=60", "system.volume_fraction=0.05", "dipole.cutoff_d=3.0", "run.time_s=0.0008",
        "run.dump_frames=3"]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("tools") / "run"
    result = run_scene(load_scene(overrides=TINY), run_dir)
    assert result.ok
    return run_dir


def series_time_s(run_dir) -> pd.Series:
    return pd.read_csv(run_dir / "timeseries.csv").set_index("step")["time_s"]


# 10 ------------------------------------------------------------------------------------------

def test_ovito_reads_the_simulated_time_and_the_radii_of_a_dump(tiny_run):
    """OVITO's own reader: `ITEM: TIME` (dump_modify time yes) is its "Time" attribute, in the
    run's reduced time unit t_u (summary.json units.time_s); the radii are its Radius property."""
    io = pytest.importorskip("ovito.io", reason='pip install ovito')
    summary = json.loads((tiny_run / "summary.json").read_text())
    t_u, dt_s = summary["units"]["time_s"], summary["timestep"]["dt_s"]
    series = series_time_s(tiny_run)
    text = (tiny_run / "dump.lammpstrj").read_text()
    assert text.count("ITEM: TIME\n") == text.count("ITEM: TIMESTEP\n") == 4
    pipeline = io.import_file(str(tiny_run / "dump.lammpstrj"), multiple_frames=True)
    assert pipeline.source.num_frames == 4
    for frame in range(4):
        data = pipeline.source.compute(frame)
        step, time_s = data.attributes["Timestep"], data.attributes["Time"] * t_u
        assert time_s == pytest.approx(series[step], rel=1e-9, abs=1e-15)
        assert np.allclose(data.particles["Radius"], 0.5)
    assert 0.9 * 0.8e-3 < time_s <= 0.8e-3 * (1 + 1e-9)  # the last frame, near the end of the 0.8 ms run
    assert abs(time_s - step * dt_s) > 0.05 * time_s  # the adaptive step: the time is no multiple of the step


def test_mdanalysis_reads_the_simulated_time_and_the_radii_of_a_dump(tiny_run, tmp_path):
    """MDAnalysis 2.11's own LAMMPSDUMP reader cannot parse `ITEM: TIME`; its reader and parser
    as extended in mrlammps.analyses.dumps read the time (x time_unit_s: seconds) and give the
    radius column as atoms.radii, and otherwise the very frames MDAnalysis reads."""
    summary = json.loads((tiny_run / "summary.json").read_text())
    t_u = summary["units"]["time_s"]
    series = series_time_s(tiny_run)
    dump = tiny_run / "dump.lammpstrj"
    u = mda.Universe(str(dump), topology_format=DumpParser, format=DumpReader, time_unit_s=t_u,
                     additional_columns=True)
    assert u.trajectory.n_frames == 4 and len(u.atoms) == 60
    assert np.allclose(u.atoms.radii, 0.5)
    times = [(int(ts.data["step"]), ts.time, ts.positions.copy(), ts.dimensions.copy()) for ts in u.trajectory]
    for step, t, _, _ in times:
        assert t == pytest.approx(series[step], rel=1e-9, abs=1e-15)
    assert np.allclose(u.trajectory.ts.data["radius"], 0.5)
    # The same frames as MDAnalysis's own reader gives for the dump without its time items.
    plain = tmp_path / "plain.lammpstrj"
    lines = dump.read_text().splitlines(keepends=True)
    keep = [line for k, line in enumerate(lines) if line != "ITEM: TIME\n" and (k == 0 or lines[k - 1] != "ITEM: TIME\n")]
    plain.write_text("".join(keep))
    v = mda.Universe(str(plain), format="LAMMPSDUMP")
    for (step, _, pos, dims), ts in zip(times, v.trajectory):
        assert int(ts.data["step"]) == step
        assert np.array_equal(ts.positions, pos) and np.allclose(ts.dimensions, dims)
    # open_dump: the same time, read from the dump (no time series needed)
    copy = tmp_path / "copy"
    shutil.copytree(tiny_run, copy)
    for name in ("timeseries.csv", "timeseries.parquet"):
        (copy / name).unlink()
    w = open_dump(copy)
    assert w.trajectory.units["time"] == "s"
    assert [ts.time for ts in w.trajectory] == pytest.approx([t for _, t, _, _ in times], rel=1e-12)


def test_each_sphere_gets_its_own_radius_from_the_dump(tmp_path):
    """Radii that differ (a polydisperse dump with its time): per atom, sorted by id, in both readers."""
    radii = {3: 0.25, 1: 0.5, 2: 0.75}
    rows = "".join(f"{i} 1 {radii[i]} {i}.0 1.0 1.0\n" for i in (3, 1, 2))
    frame = ("ITEM: TIME\n{t}\nITEM: TIMESTEP\n{s}\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS pp pp pp\n"
             "0 5\n0 5\n0 5\nITEM: ATOMS id type radius x y z\n") + rows
    path = tmp_path / "dump.lammpstrj"
    path.write_text(frame.format(t=0.0, s=0) + frame.format(t=0.125, s=70))
    u = mda.Universe(str(path), topology_format=DumpParser, format=DumpReader)
    assert list(u.atoms.ids) == [1, 2, 3] and list(u.atoms.radii) == [0.5, 0.75, 0.25]
    assert u.trajectory.units["time"] == "lj"  # no unit given: the dump's own (reduced) time
    assert [ts.time for ts in u.trajectory] == [0.0, 0.125]
    io = pytest.importorskip("ovito.io", reason='pip install ovito')
    pipeline = io.import_file(str(path), multiple_frames=True)
    assert pipeline.source.num_frames == 2  # the file scanned before a frame is asked for (snapshots.py)
    data = pipeline.source.compute(1)
    assert data.attributes["Time"] == 0.125
    by_id = dict(zip(np.asarray(data.particles["Particle Identifier"]).tolist(), np.asarray(data.particles["Radius"]).tolist()))
    assert by_id == radii


# 14 ------------------------------------------------------------------------------------------

def plain_lammps(deck_dir):
    """The command that runs ``deck_dir/in.lammps`` with the wheel's own `lmp` binary, from
    the deck's directory (or the `lammps` Python module running the file, if there is no lmp)."""
    lmp = shutil.which("lmp", path=str(Path(sys.executable).parent))
    if lmp:
        return [lmp, "-in", "in.lammps", "-log", "none"]
    code = ("from mrlammps.engine.lammps_loader import new_instance; "
            "lmp = new_instance(screen=True); lmp.file('in.lammps'); lmp.close()")
    return [sys.executable, "-c", code]


def test_a_rendered_deck_runs_with_plain_lmp_elsewhere_without_the_cache(tmp_path, monkeypatch, capsys):
    """#25 item 14: the deck loaded the plugin by its absolute path in the user's cache, so it
    did not run on a cluster node. `render` copies the plugin beside the deck."""
    from mrlammps.cli.main import main
    from mrlammps.engine.plugin.build import PluginUnavailable, ensure_plugin

    try:
        built = ensure_plugin()
    except PluginUnavailable as exc:
        pytest.skip(f"package plugin unavailable: {exc}")
    cache = tmp_path / "cache"  # a cache of this test's own, moved away after the render
    shutil.copytree(built.parents[2], cache)
    monkeypatch.setenv("MRLAMMPS_CACHE", str(cache))
    here = tmp_path / "here"
    argv = ["render", "-o", str(here), *[a for s in TINY[:3] for a in ("--set", s)],
            "--set", "run.time_s=0.0002", "--set", "run.dump_frames=2"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    text = (here / "in.lammps").read_text()
    assert str(cache) not in text and str(tmp_path) not in text  # no path of this machine
    assert 'plugin          load "./mrlammps_plugin.so"' in text
    assert (here / "mrlammps_plugin.so").read_bytes() == built.read_bytes()
    assert "mrlammps_plugin.so" in printed and "another LAMMPS" in printed, printed
    cache.rename(tmp_path / "moved")  # the cache is gone ...
    node = tmp_path / "node" / "deck"  # ... and the deck is elsewhere ("a cluster node")
    shutil.copytree(here, node)
    shutil.rmtree(here)
    env = {k: v for k, v in os.environ.items() if k not in ("MRLAMMPS_CACHE",)}
    proc = subprocess.run(plain_lammps(node), cwd=node, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "Loading plugin" in proc.stdout and "Total wall time" in proc.stdout
    assert (node / "dump.lammpstrj").read_text().count("ITEM: TIMESTEP") >= 2
    # rendered again without the plugin, the directory keeps no stale copy of it
    (tmp_path / "moved").rename(cache)
    assert main(argv) == 0 and (here / "mrlammps_plugin.so").exists()
    assert main([*argv, "--no-plugin", "--set", "dipole.style='sf'", "--set", "kinetics.rotation='none'",
                 "--set", "field.multibody_correction=false"]) == 0
    assert not (here / "mrlammps_plugin.so").exists() and "plugin load" not in (here / "in.lammps").read_text()


# 13 ------------------------------------------------------------------------------------------

def git(*args) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=True).stdout.strip()


ROOT = Path(__file__).resolve().parents[1]


def test_every_summary_records_what_ran_and_no_lock_stays(tiny_run):
    """#25 item 13: the package's version and git commit (clean or dirty), LAMMPS's version and
    build, the plugin's hashes; and a finished run leaves no .run.lock behind."""
    import importlib.metadata
    import hashlib

    import mrlammps
    from mrlammps.engine.lammps_loader import new_instance
    from mrlammps.engine.plugin.build import SOURCES_DIR

    prov = json.loads((tiny_run / "summary.json").read_text())["provenance"]
    assert prov["mrlammps"] == mrlammps.__version__
    source = prov["source"]
    package_dir = Path(mrlammps.__file__).resolve().parent
    if package_dir.parent == ROOT:  # run from this checkout (an editable install)
        assert source["path"] == str(ROOT) and source["installed"] == "run from its git checkout"
    else:  # installed from this checkout (pip install ., as CI does): the commit recorded at the build
        assert source["path"] == str(package_dir) and source["installed"] == "built from a git checkout"
    assert source["git_commit"] == git("rev-parse", "HEAD") and len(source["git_commit"]) == 40
    assert source["git_dirty"] == bool(git("status", "--porcelain", "--untracked-files=no"))
    lmp = new_instance()
    try:
        lam = prov["lammps"]
        assert lam["version"] == lmp.version() == prov["lammps_version"]
        assert lam["wheel"] == importlib.metadata.version("lammps")
        assert lam["installed_packages"] == list(lmp.installed_packages) and "GRANULAR" in lam["installed_packages"]
        assert lam["mpi_support"] is lmp.has_mpi_support and lam["exceptions"] is lmp.has_exceptions
        assert lam["gzip_support"] is lmp.has_gzip_support and lam["png_support"] is lmp.has_png_support
        assert lam["accelerators"] == lmp.accelerator_config
        assert lam["integer_sizes"] == {"bigint": 8, "tagint": 4, "imageint": 4}  # -DLAMMPS_SMALLBIG
    finally:
        lmp.close()
    so = Path(prov["plugin"])
    assert prov["plugin_sha256"] == hashlib.sha256(so.read_bytes()).hexdigest()
    digest = hashlib.sha256()
    for src in sorted(p for p in SOURCES_DIR.iterdir() if p.suffix in (".cpp", ".h")):
        digest.update(src.name.encode() + b"\0" + src.read_bytes() + b"\0")
    assert prov["plugin_sources_sha256"] == digest.hexdigest()
    assert not (tiny_run / ".run.lock").exists()


def test_a_package_built_from_a_checkout_keeps_its_commit(tmp_path, monkeypatch):
    """`pip install .` copies the package out of the checkout: its build (setup.py's build_py,
    run here by setuptools itself on the package) records the commit, which the provenance reads."""
    import runpy

    import setuptools
    from setuptools.dist import Distribution

    from mrlammps.engine.environment import package_source

    monkeypatch.setattr(setuptools, "setup", lambda **kw: None)  # setup.py's classes, not its setup() call
    monkeypatch.chdir(ROOT)
    build_py = runpy.run_path(str(ROOT / "setup.py"))["BuildPyWithPth"]
    cmd = build_py(Distribution({"name": "mrlammps", "packages": ["mrlammps", "mrlammps.engine"],
                                 "script_name": "setup.py"}))
    cmd.build_lib = str(tmp_path / "build")
    cmd.ensure_finalized()
    cmd.run()
    built = tmp_path / "build" / "mrlammps"
    recorded = json.loads((built / "_source.json").read_text())
    assert recorded == {"git_commit": git("rev-parse", "HEAD"),
                        "git_dirty": bool(git("status", "--porcelain", "--untracked-files=no"))}
    assert str(built / "_source.json") in cmd.get_outputs()  # it goes into the wheel
    assert (tmp_path / "build" / "mrlammps-lammps-mpi.pth").exists()
    source = package_source(built)  # the installed copy: no checkout around it
    assert source["git_commit"] == recorded["git_commit"] and source["git_dirty"] == recorded["git_dirty"]
    assert source["path"] == str(built) and source["installed"] == "built from a git checkout"
    bare = tmp_path / "bare" / "mrlammps"
    bare.mkdir(parents=True)
    assert package_source(bare)["git_commit"] is None
