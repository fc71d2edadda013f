"""OpenMP threads inside one run (issue #23, lever 2), against the baseline of the same run.

The base condition (the default scene) at N, from its initial configuration, with the `lmp`
binary on the rendered decks; the cost per step is the marginal one between a run of STEPS
and one of 3 x STEPS (start-up and set-up cancel). Rows:

- baseline: the plain-native-styles deck (lj/sf/dipole/sf, table, granular, fix move;
  rotation none; no plugin) on one core: the ratio column divides by its rate;
- the full model (plugin) on 1 thread, on 2 OpenMP threads (`-pk omp 2`: the plugin's styles
  and LAMMPS's neighbour builds use comm->nthreads), on 2 MPI ranks;
- each with the dipoles every step and every 8 steps (the default).

    python bench/bench_threads.py [--n 2000] [--steps 1500] [--reps 2]

Run on purpose on a quiet machine; never part of the tests.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout
sys.path.insert(0, str(ROOT / "bench"))
from bench_parallel import NATIVE, render, scene_for  # noqa: E402

BIN = Path(sys.executable).parent
LMP, MPIRUN = str(BIN / "lmp"), str(BIN / "mpirun")
LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps")


def loop_time(deck_dir: Path, ranks: int, threads: int, tag: str) -> float:
    """``lmp -in in.lammps`` on ``ranks`` MPI ranks of ``threads`` OpenMP threads: its Loop time."""
    cmd = ([MPIRUN, "-np", str(ranks)] if ranks > 1 else []) + [
        LMP, "-in", "in.lammps", "-log", f"log.{tag}", "-screen", "none", "-nocite"]
    if threads > 1:
        cmd += ["-pk", "omp", str(threads)]  # comm->nthreads; no -sf: the deck's own styles
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    proc = subprocess.run(cmd, cwd=deck_dir, env=env, capture_output=True, text=True, check=False)
    log = (deck_dir / f"log.{tag}").read_text() if (deck_dir / f"log.{tag}").exists() else ""
    if proc.returncode != 0:
        raise RuntimeError(next((ln for ln in log.splitlines() if "ERROR" in ln), proc.stderr.strip()[-300:]))
    return float(LOOP.search(log).group(1))


def marginal_rate(short: Path, long: Path, steps: int, ranks: int, threads: int, reps: int) -> float:
    """Steps per second between the short run and the long one (2 x steps more), best of reps."""
    best = 0.0
    for k in range(reps):
        t_short = loop_time(short, ranks, threads, f"s{ranks}{threads}{k}")
        t_long = loop_time(long, ranks, threads, f"l{ranks}{threads}{k}")
        best = max(best, 2 * steps / (t_long - t_short))
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--reps", type=int, default=2)
    a = ap.parse_args()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        decks = {}
        for label, extra, plugin in (("native", NATIVE, False), ("K=1", ["dipole.every_steps=1"], True),
                                     ("K=8", ["dipole.every_steps=8"], True)):
            for length in (1, 3):
                scene, dt, _ = scene_for(a.n, length * a.steps, extra)
                decks[label, length] = render(scene, plugin, tmp / f"{label}-{length}")
        cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                    if ln.startswith("model name")), platform.processor())
        print(f"N = {a.n}; marginal cost per step between {a.steps} and {3 * a.steps} steps from the initial "
              f"configuration; best of {a.reps}; {os.cpu_count()} cores, {cpu}")
        base = marginal_rate(decks["native", 1], decks["native", 3], a.steps, 1, 1, a.reps)
        print(f"  {'baseline: native styles, 1 core':<44} {base:8.1f} steps/s   1.00x")
        for model in ("K=1", "K=8"):
            one = None
            for ranks, threads, what in ((1, 1, "1 rank, 1 thread"), (1, 2, "1 rank, 2 OpenMP threads"),
                                         (2, 1, "2 MPI ranks")):
                rate = marginal_rate(decks[model, 1], decks[model, 3], a.steps, ranks, threads, a.reps)
                one = one or rate
                print(f"  {f'full model, dipoles {model}, {what}':<44} {rate:8.1f} steps/s {rate / base:6.2f}x "
                      f"({rate / one:.2f}x its 1 thread)")
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
