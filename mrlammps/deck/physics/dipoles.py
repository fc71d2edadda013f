"""Dipole-dipole forces (docs/model.md, "Dipoles, with the multibody correction c_m") and
mutual induction ("Magnetization laws")."""

from __future__ import annotations

from typing import Any

import numpy as np

from mrlammps.deck.physics.base import (
    Contribution,
    PairTerm,
    Reading,
    SampleFrame,
    lammps_number,
    syntax,
)
from mrlammps.model import stress
from mrlammps.model.derived import Derived, in_field, moment_magnitude, zeeman_energy_J
from mrlammps.model.induction import (
    DEFAULT_TOLERANCE,
    MAX_ITERATIONS,
    STALL_ACCEPT,
    STALL_DRIFT_FRACTION,
    induction_every_steps,
    law_table,
)
from mrlammps.scene.schema import Scene
from mrlammps.scene.stages import Protocol

# LAMMPS pair sub-style of each dipole.style.
DIPOLE_STYLES = {"point": "mr/dipole", "cut": "lj/cut/dipole/cut", "sf": "lj/sf/dipole/sf"}


# With the normal-force cap spheres can be pushed into each other (docs/model.md, "Running
# through the cap"); pairs closer than this fraction of the contact distance feel the dipole
# force at it (pair mr/dipole inner F). At 0.9 d a head-to-tail pair attracts with
# 2 F0 c_m(0.9 d, 0) / 0.9^4 = 4.53 F0, below the cap for any c_cap >= 1.7 (the paper's 5..20),
# so a pair can no longer collapse onto itself; contacts short of 0.1 d overlap are untouched.
CAPPED_DIPOLE_INNER = 0.9


class Dipoles(Contribution):
    """Point dipoles along z: the package's pair mr/dipole (with c_m and multiple time stepping)
    or a native LAMMPS dipole style (cut, sf), with its 3x3 virial."""

    labels = ("magnetic",)

    def __init__(self, scene: Scene, dv: Derived, every_steps: int):
        self.scene, self.dv, self.every_steps = scene, dv, every_steps
        self.style = scene.dipole.style
        self.substyle = DIPOLE_STYLES[self.style]

    def pair_terms(self) -> list[PairTerm]:
        scene, rc = self.scene, self.scene.dipole.cutoff_d
        coeff = syntax("dipole_coeff", point=self.style == "point", multibody=scene.field.multibody_correction)
        if self.style == "point":
            comment = (
                f"Point dipoles (docs/model.md, Forces), hard cut at {rc:g} d"
                + (", multibody correction c_m(r, theta) for r <= 1.5 d" if scene.field.multibody_correction else "")
            )
        else:
            comment = f"LAMMPS {self.substyle}, epsilon 0 (dipole terms only), cut-off {rc:g} d"
        # every K > 1: multiple time stepping (pair mr/dipole only: scene.Dipole refuses others)
        inner = CAPPED_DIPOLE_INNER if self.style == "point" and scene.kinetics.normal_force_cap is not None else None
        style_args = syntax("dipole_style", substyle=self.substyle, cutoff=lammps_number(rc), every=self.every_steps,
                            inner=lammps_number(inner) if inner else None)
        if self.every_steps > 1:
            comment += f"; evaluated every {self.every_steps} steps, reused (forces and virial) in between"
        if inner:
            comment += (f"; pairs closer than {inner:g} d (pushed through the normal-force cap) feel the force "
                        f"at {inner:g} d")
        return [PairTerm(self.substyle, style_args, coeff, comment)]

    def pressure_computes(self) -> list[dict[str, str]]:
        return [{"id": "pres_magnetic", "substyle": self.substyle}]

    def thermo_computes(self) -> list[str]:
        return ["c_mag_energy"] + (["c_mag_virial[7]"] if self.style == "point" else [])

    def context(self) -> dict[str, Any]:
        return {
            "atom_style": "hybrid sphere dipole",
            "dipole_style": self.style,
            "dipole_moment": lammps_number(self.dv.moment_red()),
            "magnetic_virial_compute": self.style == "point",
            "magnetic_energy_compute": self.substyle,
        }

    def plugin_needs(self) -> list[str]:
        if self.style == "point":
            return ["dipole.style = 'point' (use 'sf', with field.multibody_correction = false)"]
        if self.style == "cut":
            # without the plugin the contact forces come from compute pair/local, which needs
            # single() of every sub-style; lj/cut/dipole/cut has none
            return ["dipole.style = 'cut' with the contact-force readout (use 'sf')"]
        return []

    def notes(self, deck) -> list[str]:
        scene = self.scene
        out = [
            f"dipoles: style {scene.dipole.style!r}, cut-off {scene.dipole.cutoff_d} d, multibody correction "
            + ("on" if scene.field.multibody_correction else "off")
            + "; the magnetic energy excludes c_m"
        ]
        if scene.kinetics.normal_force_cap is not None:
            out.append(
                f"with the normal-force cap, spheres pushed closer than {CAPPED_DIPOLE_INNER:g} d feel the dipole force "
                f"at {CAPPED_DIPOLE_INNER:g} d" if self.style == "point" else
                f"dipole.style {self.style!r} with the normal-force cap: spheres pushed into each other feel the full "
                "point-dipole force (no inner limit; use 'point'), which can pull a pair onto itself"
            )
        return out

    def read(self, sampler, lmp, frame: SampleFrame) -> Reading:
        if self.style == "point":
            tensor = sampler.vector(lmp, "mag_virial", 9).reshape(3, 3) / frame.volume
        else:
            x = sampler.gather(lmp, "x")  # all atoms, on every rank
            mu = sampler.gather(lmp, "mu")
            # Forces of the last step saw the tilt before fix deform's end-of-step update.
            # (At step 0 the forces come from setup, with the current tilt.)
            # tilt strain of the last step (steady: gdot dt; oscillatory: the increment of gamma(t))
            xz_forces = frame.xz - sampler.last_step_strain * frame.lz
            tensor = stress.native_dipole_tensor(
                self.style, x - np.asarray(frame.boxlo), mu, (frame.lx, frame.ly, frame.lz, frame.xy, xz_forces, frame.yz),
                self.scene.dipole.cutoff_d, frame.volume,
            )
        # the magnetic energy per particle (J): Zeeman plus the dipole pair energy (without c_m)
        pair_energy = lmp.numpy.extract_compute("mag_energy", sampler.GLOBAL, sampler.SCALAR)
        zeeman = self._zeeman_J(sampler.stage)
        energy = zeeman + float(pair_energy) * self.dv.energy_unit / sampler.n
        return Reading(tensors={"magnetic": tensor}, columns={"magnetic_energy_per_particle_J": energy})

    def _zeeman_J(self, stage: int) -> float:
        """-m.B0 per sphere in the field of ``stage`` (a staged run's; else the scene's)."""
        protocol = Protocol(self.scene)
        if not protocol.staged:
            return zeeman_energy_J(self.dv.mean_moment, self.scene.field.H_kA_per_m)
        H = protocol.field_of(stage)
        reference = moment_magnitude(self.scene)
        ratio = moment_magnitude(in_field(self.scene, H)) / reference if reference > 0 else 0.0
        return zeeman_energy_J(self.dv.mean_moment * ratio, H)  # the mean moment (polydisperse: <d^3>)


INDUCTION_TABLE_FILE = "induction.table"


class MutualInduction(Contribution):
    """Moments that follow the local field. With the plugin: its fix mr/induction, which solves
    them inside the run every field.induction_every_steps steps on every MPI rank (the law
    tabulated beside the deck, model.induction.law_table). Without it: the engine's Python
    refresh between runs (mrlammps.engine.induction)."""

    def __init__(self, scene: Scene, dv: Derived, every_steps: int, use_plugin: bool):
        self.scene, self.dv, self.use_plugin = scene, dv, use_plugin
        self.every = induction_every_steps(scene, every_steps)
        self._table = law_table(scene, dv) if use_plugin else None
        self._stalled_seen = 0.0  # fix mr/induction's count at the last sample (read)

    def files(self) -> dict[str, str]:
        return {INDUCTION_TABLE_FILE: self._table.text} if self._table else {}

    def context(self) -> dict[str, Any]:
        if not self._table:
            return {}
        f, scene = self.scene.field, self.scene
        inner = CAPPED_DIPOLE_INNER if scene.kinetics.normal_force_cap is not None else None
        return {"induction_fix": {
            "every": self.every,
            "tolerance": lammps_number(f.induction_tolerance or DEFAULT_TOLERANCE),
            "cutoff": lammps_number(scene.dipole.cutoff_d),
            "h0": lammps_number(self._table.h0),
            "file": INDUCTION_TABLE_FILE,
            "inner": lammps_number(inner) if inner else None,
            "points": self._table.points,
            "law_error": f"{self._table.max_relative_error:.2g}",
            "accept": lammps_number(STALL_ACCEPT),
            "accept_drift": lammps_number(STALL_DRIFT_FRACTION),
            "maxiter": MAX_ITERATIONS,
        }}

    def read(self, sampler, lmp, frame: SampleFrame) -> Reading:
        """The refreshes of fix mr/induction taken stalled (STALL_ACCEPT) since the last sample,
        and the largest last change among all of this LAMMPS instance's."""
        if not self._table:
            return Reading()
        stalled = float(lmp.extract_fix("induction", sampler.GLOBAL, sampler.VECTOR, 8))
        worst = float(lmp.extract_fix("induction", sampler.GLOBAL, sampler.VECTOR, 9))
        since, self._stalled_seen = stalled - self._stalled_seen, stalled
        return Reading(columns={"induction_stalled_refreshes": since, "induction_stalled_max_change": worst})

    def notes(self, deck) -> list[str]:
        where = ("inside the run by the plugin's fix mr/induction (any number of MPI ranks)" if self._table
                 else "between runs in Python")
        return [f"mutual induction: moments solved self-consistently every {self.every} steps {where}, "
                f"tolerance {self.scene.field.induction_tolerance or DEFAULT_TOLERANCE:g}"]
