"""The physics contributions of a scene, one object each (docs/model.md, "Forces").

``contributions(scene, derived, every_steps, use_plugin)`` lists them in deck order:
dipoles, van der Waals, contacts, mutual induction, kinetics (only those the scene has).
See ``mrlammps.physics.base.Contribution`` for what each provides."""

from __future__ import annotations

from mrlammps.model import Derived
from mrlammps.physics.base import PLUGIN_MISSING, Contribution, PairTerm, Reading, SampleFrame, lammps_number
from mrlammps.physics.contacts import CONTACT_STYLE, CONTACT_STYLE_PLUGIN, Contacts, read_contacts
from mrlammps.physics.dipoles import DIPOLE_STYLES, Dipoles, MutualInduction
from mrlammps.physics.kinetics import Kinetics
from mrlammps.physics.vdw import TABLE_POINTS, VDW_STYLE, VDW_TABLE_FILE, VanDerWaals
from mrlammps.scene import Scene

__all__ = [
    "CONTACT_STYLE", "CONTACT_STYLE_PLUGIN", "DIPOLE_STYLES", "PLUGIN_MISSING", "TABLE_POINTS", "VDW_STYLE",
    "VDW_TABLE_FILE", "Contacts", "Contribution", "Dipoles", "Kinetics", "MutualInduction", "PairTerm",
    "Reading", "SampleFrame", "VanDerWaals", "contributions", "lammps_number", "read_contacts",
]


def contributions(scene: Scene, dv: Derived, every_steps: int, use_plugin: bool) -> list[Contribution]:
    """The scene's contributions in deck order (pair sub-styles, pressures and time-series
    columns follow it; the contact pair_coeff comes last, as compute pair/local needs)."""
    out: list[Contribution] = []
    if scene.has_dipoles:
        out.append(Dipoles(scene, dv, every_steps))
    if scene.material.hamaker_J > 0:
        out.append(VanDerWaals(scene, dv))
    out.append(Contacts(scene, dv, use_plugin))
    if scene.field.mutual_induction:
        out.append(MutualInduction())
    out.append(Kinetics(scene, use_plugin))
    return out
