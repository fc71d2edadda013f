"""Cost of the linearly implicit contact step: what the solve needs, and an estimate inside LAMMPS.

Part 1 (measured): from frame 0 of initial_frames.npz (N = 300) and its 2 x 2 x 2 periodic
replica (N = 2400, box 2 L, tilt 2 x; the contact network of the same sheared state, chains
twice as long across the box), a few implicit steps at each dt factor: contacts, unknowns,
non-zeros of A = M/dt + G^T B G, CG iterations per solve (block Jacobi, x0 = the previous
step's solution, rtol 1e-4), and the time of one compiled sparse matrix-vector product
(scipy's CSR kernel, C++) and of one block-Jacobi application: the two kernels of a CG
iteration as a C++ fix would run them.

Part 2 (estimate): the cost per unit simulated time of the base run (N = 2000, 1 core)
inside LAMMPS, from the package's measured per-step costs (bench/README.md: 796 steps/s with
dipoles every step, 2540 with every 8: one dipole evaluation 0.99 ms, everything else
0.27 ms per step) plus the solve (iterations x the CG-iteration kernels of the N = 2400
replica scaled to 2000 spheres, 2 dot products and 3 axpys per iteration, assembly as 2
matrix-vector products), against the package's explicit run (0.394 ms per step at the
adaptive dt, 1.11 dt_exp on average).

    nice -n 15 python bench/implicit/cost.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import overdamped as od  # noqa: E402

FACTORS = (2, 5, 10, 20, 50)
# bench/README.md, N = 2000, base condition, 1 core, lmp on the rendered deck
STEPS_PER_S_K1, STEPS_PER_S_K8 = 796.0, 2540.0
PKG_DT_OVER_DTEXP = (0.05 / 359504) / 1.25e-7  # mean adaptive dt of the default run / dt_exp (s)


def replicate(st: od.State, k: int = 2) -> od.State:
    L, tilt = st.box, st.tilt
    xs = [st.x + a * np.array([L[0], 0, 0]) + b * np.array([0, L[1], 0]) + c * np.array([tilt, 0, L[2]])
          for a in range(k) for b in range(k) for c in range(k)]
    box = k * L
    t = k * tilt
    t = (t + 0.5 * box[0]) % box[0] - 0.5 * box[0]
    return od.State(np.concatenate(xs), box, t)


def timeit(fn, reps: int) -> float:
    """Smallest time of single calls (the machine is shared: a call that was not preempted
    shows the kernel's own cost)."""
    fn()
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def measure(st: od.State, p: od.Params, dte: float, factor: int, steps: int = 12, warm: int = 4) -> dict:
    sim = od.Simulation(st.copy(), p, dte * factor, method="implicit")
    for _ in range(warm):
        sim.step()
    sim.tm = od.Timers()
    for _ in range(steps):
        sim.step()
    tm = sim.tm
    # kernels of one CG iteration on the last system
    c, Fc, _ = sim.evaluate()
    A, extra = od.assemble(c, len(sim.st.x), p.rotation, sim.mob / sim.dt)
    Dinv = np.linalg.inv(extra[-1])
    v = np.random.default_rng(0).normal(size=A.shape[0])
    reps = 300
    t_mv = timeit(lambda: A @ v, reps)
    t_pc = timeit(lambda: (Dinv @ v.reshape(-1, 3, 1)).ravel(), reps)
    w = v.copy()
    t_vec = timeit(lambda: v @ w, reps) * 2 + timeit(lambda: w.__iadd__(1e-9 * v), reps) * 3  # 2 dots, 3 axpys
    n = len(sim.st.x)
    t_con = timeit(lambda: od.contact_forces(od.contact_geometry(sim.st.x, sim.st.box, sim.st.tilt, sim.pl, p, sim.st),
                                             n, p.rotation), 20)
    t_dip = timeit(lambda: od.dipole_forces(sim.st, sim.pl), 3)
    return {"N": len(st.x), "factor": factor, "contacts": tm.n_contacts / tm.n_solve, "dof": A.shape[0],
            "nnz": A.nnz, "cg": tm.cg_iters / tm.n_solve, "cg_max": tm.max_cg, "t_matvec_ms": 1e3 * t_mv,
            "t_precond_ms": 1e3 * t_pc, "t_vector_ms": 1e3 * t_vec, "t_contact_numpy_ms": 1e3 * t_con, "t_dipole_numpy_ms": 1e3 * t_dip,
            "dipole_pairs": int(len(sim.pl.di))}


def main() -> None:
    p = od.Params.from_scene()
    dte = 0.005 / p.gdot / 400
    st = od.load_frames()[0]
    big = replicate(st)
    rows = [measure(s, p, dte, f) for s in (st, big) for f in FACTORS]
    print("Part 1: the implicit system and its CG kernels (measured)\n")
    print("| N | dt / dt_exp | contacts | unknowns | non-zeros of A | CG iterations per solve (max) "
          "| CSR mat-vec (ms) | block-Jacobi apply (ms) | 2 dots + 3 axpys (ms) |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['N']} | {r['factor']} | {r['contacts']:.0f} | {r['dof']} | {r['nnz']} | {r['cg']:.1f} ({r['cg_max']}) "
              f"| {r['t_matvec_ms']:.3f} | {r['t_precond_ms']:.3f} | {r['t_vector_ms']:.3f} |")
    # Part 2
    t_k1, t_k8 = 1e3 / STEPS_PER_S_K1, 1e3 / STEPS_PER_S_K8
    t_dip = (t_k1 - t_k8) * 8 / 7
    t_rest = t_k1 - t_dip
    scale = 2000 / 2400
    print(f"\nPart 2: estimate inside LAMMPS, N = 2000, 1 core. Package per step: one dipole evaluation "
          f"{t_dip:.3f} ms, the rest {t_rest:.3f} ms; explicit default {t_k8:.3f} ms per step at "
          f"{PKG_DT_OVER_DTEXP:.2f} dt_exp.\n")
    print("| dt / dt_exp | CG iterations (N 2400) | solve per step (ms) | implicit step (ms) | solve / dipole evaluation "
          "| speed-up over the package's explicit default | the same with a free solve |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    explicit_per_dtexp = t_k8 / PKG_DT_OVER_DTEXP
    for r in rows:
        if r["N"] != 2400:
            continue
        t_iter = scale * (r["t_matvec_ms"] + r["t_precond_ms"] + r["t_vector_ms"])
        t_solve = r["cg"] * t_iter + 2 * scale * r["t_matvec_ms"]
        t_step = t_dip + t_rest + t_solve
        speed = explicit_per_dtexp * r["factor"] / t_step
        free = explicit_per_dtexp * r["factor"] / (t_dip + t_rest)
        print(f"| {r['factor']} | {r['cg']:.1f} | {t_solve:.3f} | {t_step:.3f} | {t_solve / t_dip:.2f} | {speed:.2f}x | {free:.2f}x |")


if __name__ == "__main__":
    main()
