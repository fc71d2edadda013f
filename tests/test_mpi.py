"""One simulation on several MPI ranks through the package (mpirun from the mpich wheel):
the same physics as on one rank, only the summation order differs; and the contact
diagnostics compute (mr/contacts) against compute pair/local on one rank."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mrlammps.engine.lammps_loader import lammps_module
from mrlammps.engine.sampler import read_contacts

ROOT = Path(__file__).resolve().parent.parent
MPIRUN = shutil.which("mpirun", path=str(Path(sys.executable).parent)) or shutil.which("mpirun")

# N = 150 at the base condition: ~6000 steps, sampled every 100. Dipoles every step: with
# multiple time stepping several ranks also refresh the stored forces on reneighbouring, so
# the trajectories differ slightly (tests/test_mts.py compares those statistically).
SCENE = """name = "mpi-test"
[system]
n_particles = 150
[dipole]
every_steps = 1
[run]
time_s = 0.0009
sample_every_steps = 100
dump_frames = 0
"""
SF = ["dipole.style='sf'", "field.multibody_correction=false", "kinetics.rotation='none'"]

needs_mpirun = pytest.mark.skipif(MPIRUN is None, reason="mpirun not found (pip install 'lammps[mpi]')")


def _run(tmp_path: Path, ranks: int, label: str, overrides: list[str],
         extra: list[str] = ()) -> subprocess.CompletedProcess:
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    cmd = [MPIRUN, "-np", str(ranks), sys.executable, "-m", "mrlammps.cli", "run", str(scene),
           "-o", str(tmp_path / label), "--quiet", *extra]
    for o in overrides:
        cmd += ["--set", o]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300, check=False)


@needs_mpirun
@pytest.mark.parametrize("overrides", [[], SF], ids=["point", "sf"])
def test_two_ranks_match_one_rank(tmp_path, plugin_path, overrides):
    series = {}
    for ranks in (1, 2):
        proc = _run(tmp_path, ranks, f"np{ranks}", overrides)
        assert proc.returncode == 0, proc.stderr[-2000:] + proc.stdout[-2000:]
        assert proc.stdout.count("headline shear stress") == 1, "only rank 0 reports"
        run = tmp_path / f"np{ranks}"
        series[ranks] = pd.read_csv(run / "timeseries.csv")
        summary = json.loads((run / "summary.json").read_text())
        assert summary["provenance"]["mpi_ranks"] == ranks
    one, two = series[1], series[2]
    assert len(one) == len(two) and (one["step"] == two["step"]).all()
    assert one["contact_number"].iloc[-1] > 0.3, "test set-up: contacts must form"
    # Early samples: identical physics, summation order only.
    cols = [c for c in one.columns if c.startswith("tau_plate_")] + ["contact_number", "max_overlap_d"]
    early = slice(0, 10)
    for c in cols:
        scale = max(one[c].abs().max(), 1e-300)
        np.testing.assert_allclose(two[c].iloc[early], one[c].iloc[early], rtol=0, atol=1e-6 * scale, err_msg=c)
    # Steady state (second half): means agree within the errors.
    half = len(one) // 2
    for c in ["tau_plate_total_Pa", "tau_plate_tangential_Pa", "contact_number"]:
        a, b = one[c].iloc[half:], two[c].iloc[half:]
        err = np.hypot(a.std() / np.sqrt(len(a)), b.std() / np.sqrt(len(b)))
        assert abs(a.mean() - b.mean()) <= 3 * err + 1e-9 * abs(a.mean()), c


@needs_mpirun
def test_one_rank_route_refused_on_two(tmp_path):
    """The no-plugin route reads contacts with compute pair/local (one rank's contacts): refused
    on two ranks before LAMMPS runs the deck. (The cap and mutual induction run on several
    ranks: tests/test_paper_ranks.py.)"""
    proc = _run(tmp_path, 2, "refused", SF, extra=["--no-plugin"])
    assert proc.returncode == 2
    assert "cannot run on 2 MPI ranks" in proc.stderr and "pair/local" in proc.stderr
    assert not (tmp_path / "refused" / "log.lammps").exists(), "refused before LAMMPS ran the deck"


def test_contacts_compute_matches_pair_local(make_scene, live_deck):
    """compute mr/contacts (the deck's `contacts`) against compute pair/local on one rank:
    same contacts, same tangential forces, and its global sums are those of its rows. (Rolling
    resistance: the scene that still takes pair granular where the plugin is there.)"""
    scene = make_scene({
        "field": {"H_kA_per_m": 34.0},
        "friction": {"mu": 0.5, "rolling_mu": 0.05},
        "shear": {"rate_per_s": 100.0},
        "kinetics": {"rotation": "overdamped"},
        "system": {"n_particles": 120, "volume_fraction": 0.2},
        "dipole": {"style": "point", "cutoff_d": 3.0},
    })
    lmp, deck = live_deck(scene, None, then="compute pl all pair/local dist dx dy dz p1 p2 p3 cutoff radius\n"
                                            "run 1500 post no")
    assert "all mr/contacts granular" in deck.body and "all pair/local" not in deck.body
    mod = lammps_module()
    rows = read_contacts(lmp)
    pl = np.array(lmp.numpy.extract_compute("pl", mod.LMP_STYLE_LOCAL, mod.LMP_TYPE_ARRAY), dtype=float).reshape(-1, 7)
    assert len(rows) >= 10, "test set-up: contacts must form"
    order = lambda a: a[np.lexsort(a[:, :4].T)]  # noqa: E731
    np.testing.assert_allclose(order(rows), order(pl), rtol=0, atol=1e-12 * np.abs(pl).max())
    assert np.abs(rows[:, 4:7]).max() > 0, "tangential forces must be present"
    v = np.array(lmp.numpy.extract_compute("contacts", mod.LMP_STYLE_GLOBAL, mod.LMP_TYPE_VECTOR)[:11])
    np.testing.assert_allclose(v[:9], np.einsum("pa,pb->ab", rows[:, 1:4], rows[:, 4:7]).ravel(),
                               rtol=1e-12, atol=1e-14)
    assert v[9] == len(rows)
    assert v[10] == pytest.approx(np.max(1.0 - rows[:, 0]), rel=1e-12)


@needs_mpirun
def test_ctrl_c_on_two_ranks_stops_both_at_one_sample_and_keeps_the_summary(tmp_path, plugin_path):
    """`mrlammps run --ranks 2` relaunches under mpirun; Ctrl-C (SIGINT to the terminal's
    process group) reaches every rank, they agree to stop at the same sample, write the
    summary and exit 1; a second Ctrl-C does not tear that down."""
    import signal
    import time

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    for var in ("PMI_RANK", "PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "SLURM_STEP_NUM_TASKS"):
        env.pop(var, None)
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "mrlammps.cli", "run", "--set", "system.n_particles=300", "--set", "run.time_s=0.05",
           "--set", "run.dump_frames=0", "--ranks", "2", "-o", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    series = out / "timeseries.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (series.exists() and len(series.read_text().splitlines()) > 5):
        time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 1, err[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["provenance"]["mpi_ranks"] == 2
    rows = pd.read_csv(series)
    assert 5 <= len(rows) < 400 and rows["step"].is_monotonic_increasing
