"""Full backward Euler (Newton iterations, contacts re-evaluated at the iterate, also those that
form during the step) against the linearly implicit step, at dt = 20 and 50 dt_exp, paired
against the package's explicit scheme from the same frames (strain 0.03).

    nice -n 15 python bench/implicit/newton.py [--frames 2,5]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parent))
import overdamped as od  # noqa: E402
from accuracy import SAMPLE_STRAIN, STEPS_PER_SAMPLE, rms_distance  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", default="2,5")
    ap.add_argument("--strain", type=float, default=0.03)
    a = ap.parse_args()
    p = od.Params.from_scene()
    sample = SAMPLE_STRAIN / p.gdot
    dte = sample / STEPS_PER_SAMPLE
    allf = od.load_frames()
    print("| frame | dt / dt_exp | Newton iterations | largest overlap (d) | tau_plate difference | rms position difference (d) | solves per step | CG iterations per step |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for k in (int(v) for v in a.frames.split(",")):
        st = allf[k]
        ref = od.run(st, p, dte, a.strain / p.gdot, sample, method="explicit", every=8)
        for f in (20, 50):
            for newton in (1, 2, 3):
                r = od.run(st, p, dte * f, a.strain / p.gdot, sample, method="implicit", newton=newton)
                tm = r["timers"]
                d = (r["tau"][1:] - ref["tau"][1:]).mean() / ref["tau"][1:].mean()
                print(f"| {k} | {f} | {newton} | {r['max_overlap']:.4f} | {100 * d:+.3f} % | "
                      f"{rms_distance(ref['state'].x, r['state'].x, st.box, ref['state'].tilt):.2e} | "
                      f"{tm.n_solve / r['steps']:.0f} | {tm.cg_iters / r['steps']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
