"""Throughput of a sweep (issue #23, lever 6): runs per core-hour for jobs x ranks x threads.

A matrix of RUNS short runs of the base condition (N spheres, TIME_S simulated, dumps off,
seeds 1..RUNS: the same work in every row) is swept with each layout of the machine's cores
(`mrlammps sweep -j J --ranks R --threads T`, J x R x T = cores) and with no flags (the
sweep's own choice); each row's wall time is the whole sweep's, start-up included. The ratio
column divides each row's runs per core-hour by that of the first row, J = cores, one rank
and one thread each (every run on a core of its own), measured in the same script; rows are
interleaved over --reps repetitions and the median taken.

    python bench/bench_sweep_throughput.py [--n 2000] [--runs 4] [--time-s 0.003] [--reps 2]

Run on purpose on a quiet machine; never part of the tests.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "examples" / "paper" / "base.toml"


def matrix_text(n: int, runs: int, time_s: float) -> str:
    return (f'name = "throughput-n{n}"\nbase = "{BASE}"\n[set]\n"system.n_particles" = {n}\n'
            f'"run.time_s" = {time_s}\n"run.dump_frames" = 0\n[axes]\n"system.seed" = {list(range(1, runs + 1))}\n')


def sweep_once(matrix: Path, out: Path, flags: list[str]) -> tuple[float, int, str]:
    """Wall time of one whole sweep, the steps of its runs, the layout its runs used."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("OMP_NUM_THREADS", None)  # the layout under test sets the threads
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "mrlammps.cli", "sweep", str(matrix), "-o", str(out), "--quiet", *flags],
                   env=env, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    steps, layouts = 0, set()
    for summary in (out / "runs").glob("*/summary.json"):
        prov = json.loads(summary.read_text())["provenance"]
        steps += int(prov["steps"])
        layouts.add(f"{prov.get('mpi_ranks', 1)} rank(s) x {prov.get('omp_threads', 1)} thread(s)")
    return wall, steps, ", ".join(sorted(layouts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--time-s", type=float, default=0.003)
    ap.add_argument("--reps", type=int, default=2)
    args = ap.parse_args()
    cores = len(os.sched_getaffinity(0))
    layouts = {f"-j {cores} --ranks 1 --threads 1": ["-j", str(cores), "--ranks", "1", "--threads", "1"],
               f"-j 1 --ranks {cores} --threads 1": ["-j", "1", "--ranks", str(cores), "--threads", "1"],
               f"-j 1 --ranks 1 --threads {cores}": ["-j", "1", "--ranks", "1", "--threads", str(cores)],
               "no flags (the sweep's choice)": []}
    walls: dict[str, list[float]] = {k: [] for k in layouts}
    info: dict[str, tuple[int, str]] = {}
    with tempfile.TemporaryDirectory(prefix="mr-throughput-") as tmp:
        matrix = Path(tmp) / "matrix.toml"
        matrix.write_text(matrix_text(args.n, args.runs, args.time_s))
        for rep in range(args.reps):
            for i, (name, flags) in enumerate(layouts.items()):
                wall, steps, used = sweep_once(matrix, Path(tmp) / f"s{rep}-{i}", flags)
                walls[name].append(wall)
                info[name] = (steps, used)
                print(f"  rep {rep + 1} {name}: {wall:.1f} s ({used})", flush=True)
    print(f"\nmachine: {cores} cores, {platform.processor() or platform.machine()}; N = {args.n}, "
          f"{args.runs} runs of {args.time_s * 1e3:g} ms, median of {args.reps}")
    first = None
    print("| layout | runs used | wall (s), median (range) | runs per core-hour | ratio |\n|---|---|---:|---:|---:|")
    for name, w in walls.items():
        med = statistics.median(w)
        per_core_hour = args.runs / (med * cores) * 3600
        first = first or per_core_hour
        print(f"| {name} | {info[name][1]} | {med:.1f} ({min(w):.1f}-{max(w):.1f}) | {per_core_hour:.0f} | "
              f"{per_core_hour / first:.2f} |")


if __name__ == "__main__":
    main()
