"""Long-range dipoles as a reference on a run's frames (docs/model.md, "What the dipole
cut-off costs"): the magnetic energy and shear stress of each dump frame by Ewald summation
(LAMMPS's kspace_style ewald/disp with pair lj/long/dipole/long, which take dipoles in a
triclinic box, where ewald/dipole and pppm/dipole refuse one), against the truncated sums the
package can run (point dipoles cut at r_c, LAMMPS's lj/cut/dipole/cut; shifted force,
lj/sf/dipole/sf), with the time of one force evaluation of each.

Point dipoles throughout (no multibody correction c_m, which has no Ewald form): the
comparison isolates what the cut-off leaves out. The Ewald sum is that of the periodic
system with conducting ("tin-foil") boundaries, LAMMPS's default. LAMMPS's pressure gives the
upper triangle of the pair virial, W_xz = sum dx F_z, for every method; that is the component
compared, tau_xz = -W_xz / V. The plate stress -W_zx needs the other triangle, which the
k-space virial does not give. The truncated sums give it in Python
(model.stress.native_dipole_tensor), so it is reported against the longest cut-off.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from mrlammps.analyses.dumps import iter_frames
from mrlammps.analyses.structure import dump_box
from mrlammps.deck.physics.base import lammps_number
from mrlammps.deck.rendering import macros
from mrlammps.engine.lammps_loader import lammps_module, new_instance
from mrlammps.model import stress
from mrlammps.record.files import DUMP_FILE
from mrlammps.record.run_record import RunRecord

METHODS = ("ewald", "cut", "sf")
EWALD_REAL_CUTOFF_D = 4.0  # the real-space part of the Ewald sum; k-space takes the rest
EWALD_ACCURACY = 1e-6  # relative force accuracy of ewald/disp
TIMED_EVALUATIONS = 5  # force evaluations timed per method (a `run` without integrator)


@dataclass(frozen=True)
class DipoleSums:
    """One method's result on one configuration (reduced units: p^2 / r^3 energies, volume
    in d^3): energy per particle, W_xz / V (LAMMPS's pxz of the pair virial) and the wall
    time of one force evaluation."""

    energy_per_particle: float
    w_xz_per_volume: float
    seconds_per_evaluation: float


def dipole_sums(positions, moments, box: tuple, lower=(0.0, 0.0, 0.0), *, method: str = "ewald",
                cutoff_d: float = EWALD_REAL_CUTOFF_D, accuracy: float = EWALD_ACCURACY) -> DipoleSums:
    """The point-dipole energy and W_xz of N dipoles (``moments``, reduced p) at ``positions``
    (units of d) in the periodic triclinic box ``box`` = (lx, ly, lz, xy, xz, yz) with its lower
    corner at ``lower``, by ``method``: "ewald" (ewald/disp, real space to ``cutoff_d``),
    "cut" (point dipoles within ``cutoff_d``) or "sf" (shifted force to ``cutoff_d``)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    positions, moments = np.asarray(positions, dtype=float), np.asarray(moments, dtype=float)
    half = half_width(box)
    if cutoff_d >= half:
        raise ValueError(f"cutoff_d = {cutoff_d:g} must be below half the box ({half:.4g} d, its narrowest width)")
    lo = [float(v) for v in lower]
    lx, ly, lz, xy, xz, yz = (float(v) for v in box)
    commands, num = macros("long_range.lmp.j2"), lammps_number
    mod = lammps_module()
    LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR = mod.LMP_STYLE_GLOBAL, mod.LMP_TYPE_VECTOR
    lmp = new_instance(log=None, screen=False)
    try:
        lmp.commands_string(str(commands.frame_box(
            [num(v) for v in lo], [num(lo[0] + lx), num(lo[1] + ly), num(lo[2] + lz)], [num(xy), num(xz), num(yz)])))
        n = len(positions)
        lmp.create_atoms(n, list(range(1, n + 1)), [1] * n, positions.ravel().tolist())
        if lmp.get_natoms() != n:
            raise ValueError(f"only {lmp.get_natoms()} of {n} positions lie in the box")
        mu = lmp.numpy.extract_atom("mu")
        ids = lmp.numpy.extract_atom("id")
        mu[:n, :3] = moments[ids[:n] - 1]
        mu[:n, 3] = np.linalg.norm(moments[ids[:n] - 1], axis=1)
        lmp.commands_string(str(commands.dipole_sums(method, num(float(cutoff_d)), num(accuracy))))
        energy = float(lmp.get_thermo("pe"))
        # W_xz / V: the pressure vector is xx yy zz xy xz yz (no kinetic part: the velocities are 0)
        pxz = float(lmp.numpy.extract_compute("w", LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR)[4])
        start = time.perf_counter()
        lmp.command(str(commands.timed_run(TIMED_EVALUATIONS)))
        seconds = (time.perf_counter() - start) / TIMED_EVALUATIONS
    finally:
        lmp.close()
    return DipoleSums(energy_per_particle=energy, w_xz_per_volume=pxz, seconds_per_evaluation=seconds)


def half_width(box: tuple) -> float:
    """Half the narrowest width of the triclinic box (lx, ly, lz, xy, xz, yz): the longest
    cut-off at which every pair is counted once (the minimum image)."""
    lx, ly, lz, xy, xz, yz = (float(v) for v in box)
    a, b, c = np.array([lx, 0.0, 0.0]), np.array([xy, ly, 0.0]), np.array([xz, yz, lz])
    volume = lx * ly * lz
    return 0.5 * min(volume / np.linalg.norm(np.cross(b, c)), volume / np.linalg.norm(np.cross(c, a)),
                     volume / np.linalg.norm(np.cross(a, b)))


def cutoff_table(run_dir: str | Path, *, frames: int = 5, cutoffs_d=(2.0, 3.0, 4.0, 6.0, 8.0),
                 methods=("cut", "sf")) -> pd.DataFrame:
    """Per frame (the last ``frames`` of the run's dump) and per method and cut-off: the
    magnetic energy per particle (J) and tau_xz (Pa) of point dipoles, against the Ewald
    sum of the same frame, and the time of one evaluation against that of the Ewald sum.
    Also tau_xz and the plate stress -W_zx of the truncated sums against the longest
    cut-off's point sum (Python, model.stress): their convergence at a fixed boundary, apart
    from the difference between the spherical truncation's boundary and Ewald's conducting
    one, which a net moment across the field (``net_transverse_moment``) brings into the
    conditionally convergent dipolar virial. Cut-offs at or above half the box are left out."""
    run_dir = Path(run_dir)
    record = RunRecord.load(run_dir)
    units = record.units
    wanted = list(iter_frames(run_dir / DUMP_FILE))[-frames:]
    rows = []
    for step, box_lines, columns, data in wanted:
        lower, box = dump_box(box_lines)
        col = {name: k for k, name in enumerate(columns)}
        pos = data[:, [col["x"], col["y"], col["z"]]]
        mom = data[:, [col["mux"], col["muy"], col["muz"]]]
        # below half the box's narrowest width, with MDAnalysis's margin (model.kernels.pairs_in_box)
        usable = [rc for rc in cutoffs_d if rc * (1 + 1e-4) < half_width(box)]
        # the real-space split does not change the Ewald sum; it only has to fit the frame
        reference = dipole_sums(pos, mom, box, lower, method="ewald",
                                cutoff_d=min(EWALD_REAL_CUTOFF_D, 0.99 * half_width(box)))
        volume = box[0] * box[1] * box[2]
        longest = stress.native_dipole_tensor("cut", pos - lower, mom, box, max(usable), volume)
        # the net moment across the field per sphere, in units of the mean moment: where it is not
        # zero, the conditionally convergent dipolar virial depends on the boundary at infinity
        transverse = float(np.linalg.norm(mom[:, :2].mean(axis=0)) / np.linalg.norm(mom, axis=1).mean())
        frame = {"step": step, "net_transverse_moment": transverse, "longest_cutoff_d": max(usable)}
        rows.append(_row(frame, "ewald", EWALD_REAL_CUTOFF_D, reference, reference, units, None, longest))
        for method in methods:
            for rc in usable:
                sums = dipole_sums(pos, mom, box, lower, method=method, cutoff_d=rc)
                plate = -stress.native_dipole_tensor(method, pos - lower, mom, box, rc, volume)[2, 0]
                rows.append(_row(frame, method, rc, sums, reference, units, plate, longest))
    return pd.DataFrame(rows)


def _row(frame: dict, method, rc, sums: DipoleSums, reference: DipoleSums, units, plate, longest) -> dict:
    tau_xz = units.stress_to_Pa(-sums.w_xz_per_volume)
    tau_xz_ref = units.stress_to_Pa(-reference.w_xz_per_volume)
    plate_longest, xz_longest = -longest[2, 0], -longest[0, 2]
    return {
        **frame, "method": method, "cutoff_d": rc,
        "energy_per_particle_J": sums.energy_per_particle * units.energy_J,
        "energy_error_relative": sums.energy_per_particle / reference.energy_per_particle - 1.0,
        "tau_xz_Pa": tau_xz, "tau_xz_ewald_Pa": tau_xz_ref,
        "tau_xz_error_relative": tau_xz / tau_xz_ref - 1.0 if tau_xz_ref else float("nan"),
        "tau_xz_vs_longest_cut_relative": -sums.w_xz_per_volume / xz_longest - 1.0,
        "tau_plate_Pa": None if plate is None else units.stress_to_Pa(plate),
        "tau_plate_vs_longest_cut_relative": None if plate is None else plate / plate_longest - 1.0,
        "seconds_per_evaluation": sums.seconds_per_evaluation,
        "time_vs_ewald": sums.seconds_per_evaluation / reference.seconds_per_evaluation,
    }
