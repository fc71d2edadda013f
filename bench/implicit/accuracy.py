"""Paired accuracy and stability of the linearly implicit contact step against explicit Euler.

From each initial frame (bench/implicit/initial_frames.npz: 3 seeds x 3 frames of N = 300
package runs of the base scene) the same strain window is run with
  ref      explicit Euler at dt_exp, dipoles every 8 steps (what the package does; the reference)
  exp K=1  (--with-every-step) the same with dipoles every step
  exp xF   explicit Euler at F dt_exp (stability only)
  imp xF   linearly implicit contacts at F dt_exp, dipoles every step (CG, block Jacobi, rtol 1e-4)
dt_exp = strain 0.01 / 800 = 1.74e-4 t_u (the package's a-priori contact bound is 1.99e-4 t_u,
its adaptive one at this condition 2.2e-4). Prints per scheme: runs that stayed stable, the
largest overlap, the mean paired difference of tau_plate over the window relative to the
reference (mean over frames +- standard error over frames; and the largest |difference|),
the rms position difference from the reference at the end of the window (in d), CG iterations
per solve and the prototype's wall per unit strain.

    nice -n 15 python bench/implicit/accuracy.py --strain 0.03 --csv bench/implicit/accuracy.csv
    nice -n 15 python bench/implicit/accuracy.py --strain 0.01 --frames 0,3,6 --factors 2,5,10,20,50 \
        --explicit-factors 2 --with-every-step
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import overdamped as od  # noqa: E402

SAMPLE_STRAIN = 0.005
STEPS_PER_SAMPLE = 400  # dt_exp = SAMPLE_STRAIN / gdot / 400


def rms_distance(a, b, box, tilt) -> float:
    d, _ = od.min_image(b - a, box, tilt)
    return float(np.sqrt((d**2).sum(1).mean()))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--strain", type=float, default=0.05)
    ap.add_argument("--frames", default="0,2,3,5,6,8", help="indices into initial_frames.npz (9 frames)")
    ap.add_argument("--factors", default="5,10,20,50")
    ap.add_argument("--explicit-factors", default="2,4")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--with-every-step", action="store_true", help="also explicit Euler with dipoles every step")
    a = ap.parse_args()
    p = od.Params.from_scene()
    sample = SAMPLE_STRAIN / p.gdot
    dte = sample / STEPS_PER_SAMPLE
    t_end = a.strain / p.gdot
    # the reference is the package's scheme; --with-every-step adds explicit with dipoles every step
    schemes = [("ref", dict(method="explicit", every=8), 1)]
    if a.with_every_step:
        schemes.append(("exp K=1", dict(method="explicit", every=1), 1))
    schemes += [(f"exp x{f}", dict(method="explicit", every=1), int(f)) for f in a.explicit_factors.split(",") if f]
    schemes += [(f"imp x{f}", dict(method="implicit"), int(f)) for f in a.factors.split(",")]
    allf = od.load_frames()
    frames = [allf[int(k)] for k in a.frames.split(",")]
    rows = []
    for fi, st in enumerate(frames):
        ref = None
        for name, kw, f in schemes:
            r = od.run(st, p, dte * f, t_end, sample, **kw)
            tm = r["timers"]
            row = {"frame": fi, "scheme": name, "factor": f, "ok": r["ok"], "max_overlap_d": r["max_overlap"],
                   "wall_per_strain_s": r["wall"] / max(r["steps"] * dte * f * p.gdot, 1e-12),
                   "cg_per_solve": tm.cg_iters / tm.n_solve if tm.n_solve else 0.0,
                   "contacts": tm.n_contacts / tm.n_solve if tm.n_solve else 0.0}
            if name == "ref":
                ref = r
            if r["ok"] and ref is not None and len(r["tau"]) == len(ref["tau"]):
                tau_ref = ref["tau"][1:].mean()
                diff = (r["tau"][1:] - ref["tau"][1:]) / tau_ref
                row.update(dtau_rel=float(diff.mean()), dtau_rel_max=float(np.abs(diff).max()),
                           tau_ref=float(tau_ref),
                           rms_dx_d=rms_distance(ref["state"].x, r["state"].x, st.box, ref["state"].tilt))
            rows.append(row)
            print(f"frame {fi} {name:8s} ok={r['ok']} ovl={r['max_overlap']:.4f} "
                  f"dtau={row.get('dtau_rel', float('nan')):+.2e} rms_dx={row.get('rms_dx_d', float('nan')):.2e} "
                  f"cg={row['cg_per_solve']:.1f} wall/strain={row['wall_per_strain_s']:.0f}s", file=sys.stderr, flush=True)
    if a.csv:
        with open(a.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=sorted({k for r in rows for k in r}))
            w.writeheader()
            w.writerows(rows)
    nf = len(frames)
    print(f"\nN = 300, base scene, {nf} initial frames, strain window {a.strain} from each, "
          f"dt_exp = {dte:.3g} t_u; differences against 'ref' (explicit, dipoles every 8 steps, as the package)\n")
    print("| scheme | dt / dt_exp | stable | largest overlap (d) | tau_plate difference (mean ± SE over frames) "
          "| largest |difference| | rms position difference at the end (d) | CG iterations per solve | prototype wall per unit strain (s) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, _, f in schemes:
        rs = [r for r in rows if r["scheme"] == name]
        good = [r for r in rs if r["ok"] and "dtau_rel" in r]
        ovl = max(r["max_overlap_d"] for r in rs)
        if good:
            d = np.array([r["dtau_rel"] for r in good])
            se = d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float("nan")
            dmax = max(r["dtau_rel_max"] for r in good)
            dx = np.mean([r["rms_dx_d"] for r in good])
            txt = f"{100 * d.mean():+.3f} % ± {100 * se:.3f} % | {100 * dmax:.2f} % | {dx:.2e}"
        else:
            txt = "- | - | -"
        cg = np.mean([r["cg_per_solve"] for r in rs])
        wall = np.mean([r["wall_per_strain_s"] for r in rs if r["ok"]] or [float("nan")])
        print(f"| {name} | {f} | {sum(r['ok'] for r in rs)}/{len(rs)} | {ovl:.4f} | {txt} | {cg:.1f} | {wall:.0f} |")


if __name__ == "__main__":
    main()
