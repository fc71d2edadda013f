"""Mutual induction in a running LAMMPS instance (field.mutual_induction) without the plugin
(which solves it inside the run, fix mr/induction): the moments re-solved from the positions
every ``induction_every_steps`` between runs and written back into LAMMPS.

On any number of MPI ranks: every rank gathers all positions by atom id (collective), solves
the same system in the same order (so every rank holds the same moments, bit for bit, and a
run's moments do not depend on how many ranks it has), and writes the moments of the atoms it
owns. Ghost atoms receive them at the next run's setup, where LAMMPS rebuilds the ghosts
(Comm::borders packs atom->mu of atom_style dipole) before the first force evaluation; the
engine refreshes only between runs (``run N post no`` has ``pre yes``), and pair mr/dipole
evaluates afresh on every setup, so no force ever sees a ghost with an old moment
(tests/test_paper_ranks.py checks the ghosts after a refresh on two ranks)."""

from __future__ import annotations

import math
import time

import numpy as np

from mrlammps.model.constants import MU0
from mrlammps.model.induction import (
    DEFAULT_TOLERANCE,
    DipoleGeometry,
    InducedMoments,
    induction_every_steps,
    scene_law,
    solve_moments,
)


class LammpsInduction:
    """Refreshes the moments of a live LAMMPS instance running ``deck`` (every rank calls
    ``refresh`` at the same step)."""

    def __init__(self, deck):
        scene, dv = deck.scene, deck.derived
        f = scene.field
        self.every = induction_every_steps(scene, deck.every_steps)
        self.tol = f.induction_tolerance or DEFAULT_TOLERANCE
        self.H0 = np.array([0.0, 0.0, f.H_kA_per_m * 1e3])
        self.law = scene_law(scene)
        self.d = dv.d
        self.cutoff_d = scene.dipole.cutoff_d
        self.to_reduced = math.sqrt(MU0 / (4 * math.pi * dv.force_unit * dv.d**4))  # A m^2 -> reduced
        self._by_id: np.ndarray | None = None  # last moments (SI), row = atom id - 1
        self.wall_s: list[float] = []
        self.iterations: list[int] = []

    def positions_by_id(self, lmp) -> tuple[np.ndarray, tuple]:
        """All positions (units of d, relative to the box's lower corner), row = atom id - 1,
        and the box (lx, ly, lz, xy, xz, yz). Collective on several ranks."""
        n = int(lmp.get_natoms())
        boxlo, boxhi, xy, yz, xz, _, _ = lmp.extract_box()
        lx, ly, lz = (boxhi[k] - boxlo[k] for k in range(3))
        raw = lmp.gather_atoms("x", 1, 3)  # ordered by atom id (atom_modify map array), all ranks
        x = np.ctypeslib.as_array(raw).reshape(n, 3).astype(float) - np.asarray(boxlo)
        return x, (lx, ly, lz, xy, xz, yz)

    def adopt(self, lmp) -> None:
        """Take the instance's moments (a continued run's restart file) as the last solution,
        from which the next refresh starts (collective on several ranks)."""
        n = int(lmp.get_natoms())
        raw = lmp.gather_atoms("mu", 1, 3)  # ordered by atom id, all ranks
        self._by_id = np.ctypeslib.as_array(raw).reshape(n, 3).astype(float) / self.to_reduced

    def refresh(self, lmp) -> InducedMoments:
        t0 = time.perf_counter()
        x, box = self.positions_by_id(lmp)
        geometry = DipoleGeometry.build(x, box, self.d, self.cutoff_d)
        result = solve_moments(geometry, self.H0, self.law, tol=self.tol, initial=self._by_id)
        red = result.moments * self.to_reduced
        nlocal = lmp.extract_setting("nlocal")
        ids = np.array(lmp.numpy.extract_atom("id")[:nlocal], dtype=np.int64)
        mu = lmp.numpy.extract_atom("mu")
        mu[:nlocal, :3] = red[ids - 1]
        mu[:nlocal, 3] = np.linalg.norm(red[ids - 1], axis=1)
        self._by_id = result.moments
        self.wall_s.append(time.perf_counter() - t0)
        self.iterations.append(result.iterations)
        return result


def make_induction(deck) -> LammpsInduction | None:
    """The refresher for ``deck``, or None when the scene has no mutual induction or the deck
    solves it itself (the plugin's fix mr/induction: inside the run, no chunking)."""
    scene = deck.scene
    if not (scene.field.mutual_induction and scene.has_dipoles) or "induction_fix" in deck.context:
        return None
    return LammpsInduction(deck)
