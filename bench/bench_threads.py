"""OpenMP threads inside one run (issue #23, lever 2), against the baseline of the same run.

The base condition (the default scene) at N, from its initial configuration, with the `lmp`
binary on the rendered decks; the cost per step is the marginal one between a run of STEPS
and one of 3 x STEPS (start-up and set-up cancel). Rows:

- baseline: the plain-native-styles deck (lj/sf/dipole/sf, table, granular, fix move;
  rotation none; no plugin) on one core: the ratio column divides by its rate;
- the full model (plugin) on 1 thread, on 2 OpenMP threads (`-pk omp 2`: the plugin's styles
  and LAMMPS's neighbour builds use comm->nthreads), on 2 MPI ranks;
- each with the dipoles every step and every 8 steps (the default);
- the contact pair: the default deck (pair mr/contact on its own list to the contact
  distance) against the same deck with LAMMPS's `granular hertz ... tangential mindlin ...`
  (the route before issue #23; it walks the dipoles' 4 d list), 1 thread.

    python bench/bench_threads.py [--n 2000] [--steps 1000] [--reps 5]

Run on purpose on a quiet machine; never part of the tests.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout
sys.path.insert(0, str(ROOT / "bench"))
from bench_parallel import NATIVE, render, scene_for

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


def with_granular(deck_dir: Path, where: Path) -> Path:
    """The deck in ``deck_dir`` with LAMMPS's granular pair instead of mr/contact: the same
    hertz + mindlin law (tests/test_contact_options.py), the deck the package wrote before."""
    where.mkdir()
    for f in deck_dir.iterdir():
        if f.is_file():
            (where / f.name).write_bytes(f.read_bytes())
    lines = []
    for line in (deck_dir / "in.lammps").read_text().splitlines():
        if line.startswith("pair_coeff      * * mr/contact "):
            kn, kt, mu, fcap, spring = line.split()[4:]
            assert float(fcap) == 0.0 and spring == "accumulated", line
            line = f"pair_coeff      * * granular hertz {kn} 0.0 tangential mindlin {kt} 0.0 {mu}"
        elif line.startswith(("pair_style", "compute")):
            line = re.sub(r" mr/contact(?![s/])", " granular", line)
        lines.append(line)
    text = "\n".join(lines) + "\n"
    assert "mr/contact " not in text
    (where / "in.lammps").write_text(text)
    return where


def marginal_rate(short: Path, long: Path, steps: int, ranks: int, threads: int, tag: str) -> float:
    """Steps per second between the short run and the long one (2 x steps more)."""
    t_short = loop_time(short, ranks, threads, f"s{tag}")
    t_long = loop_time(long, ranks, threads, f"l{tag}")
    return 2 * steps / (t_long - t_short)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--reps", type=int, default=5)
    a = ap.parse_args()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        decks = {}
        for label, extra, plugin in (("native", NATIVE, False), ("K=1", ["dipole.every_steps=1"], True),
                                     ("K=8", ["dipole.every_steps=8"], True)):
            for length in (1, 3):
                scene, _, _ = scene_for(a.n, length * a.steps, extra)
                decks[label, length] = render(scene, plugin, tmp / f"{label}-{length}")
                if plugin:
                    decks[label + " granular", length] = with_granular(decks[label, length],
                                                                       tmp / f"{label}-g{length}")
        # (row label, deck, ranks, threads); every repetition measures every row in turn, so a
        # slow spell of a shared machine spreads over all of them
        rows = [("baseline: native styles, 1 core", "native", 1, 1)]
        for model in ("K=1", "K=8"):
            rows += [(f"full model, dipoles {model}, 1 thread", model, 1, 1),
                     (f"full model, dipoles {model}, 2 OpenMP threads", model, 1, 2),
                     (f"full model, dipoles {model}, 2 MPI ranks", model, 2, 1),
                     (f"  {model}, contact pair granular, 1 thread", f"{model} granular", 1, 1)]
        rates: dict[str, list[float]] = {label: [] for label, *_ in rows}
        for k in range(a.reps):
            for label, deck, ranks, threads in rows:
                rates[label].append(marginal_rate(decks[deck, 1], decks[deck, 3], a.steps, ranks, threads,
                                                  f"{k}{ranks}{threads}"))
        cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                    if ln.startswith("model name")), platform.processor())
        print(f"N = {a.n}; marginal cost per step between {a.steps} and {3 * a.steps} steps from the initial "
              f"configuration; median (min-max) of {a.reps} interleaved repetitions; {os.cpu_count()} cores, {cpu}")
        med = {label: statistics.median(v) for label, v in rates.items()}
        base = med[rows[0][0]]
        for label, deck, ranks, threads in rows:
            ref = med[f"full model, dipoles {deck.split()[0]}, 1 thread"] if deck != "native" else base
            print(f"  {label:<46} {med[label]:8.1f} steps/s ({min(rates[label]):.0f}-{max(rates[label]):.0f})"
                  f"  {med[label] / base:6.2f}x baseline  {med[label] / ref:5.2f}x the 1-thread mr/contact row")
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
