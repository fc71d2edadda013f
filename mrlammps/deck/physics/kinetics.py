"""Overdamped kinetics, Stokes drag and rotation (docs/model.md, "Drag", "Kinetics and rotation").

In reduced units the translational drag is 1 and the rotational drag 1/3 (model.py)."""

from __future__ import annotations

from typing import Any

from mrlammps.deck.physics.base import Contribution, lammps_number
from mrlammps.model.derived import derive
from mrlammps.scene.schema import Scene


class Kinetics(Contribution):
    """fix mr/overdamped of the plugin (translation and rotation), or without the plugin
    fix move with atom-style variables (exact for translation, no rotation)."""

    def __init__(self, scene: Scene, use_plugin: bool):
        self.scene, self.use_plugin = scene, use_plugin

    def plugin_needs(self) -> list[str]:
        rotation = self.scene.kinetics.rotation
        needs = [f"kinetics.rotation = {rotation!r} (use 'none')"] if rotation != "none" else []
        if self.scene.material.size_distribution is not None:  # fix mr/overdamped ... scale diameter
            needs.append("material.size_distribution (the per-sphere drag 3 pi eta d_i)")
        return needs

    def context(self) -> dict[str, Any]:
        return {
            "integrator": "plugin" if self.use_plugin else "fix-move",
            # xi_r / (xi d^2): 1/3 for Stokes drag (docs/model.md, "Drag"), scaled by the factor
            "drag_rot": lammps_number(self.scene.kinetics.rotational_drag_factor / 3),
            "rotation": self.scene.kinetics.rotation,
            "drag_rot_factor": self.scene.kinetics.rotational_drag_factor,
            # inertial rotation: m d^2 / 10 of the reference sphere in F_u d t_u^2 (docs/model.md)
            "inertia": (lammps_number(derive(self.scene).inertia_red())
                        if self.scene.kinetics.rotation == "inertial" else None),
        }

    def one_rank_reasons(self) -> list[str]:
        if not self.use_plugin:
            return ["without the package plugin the contact diagnostics come from compute pair/local, "
                    "which sees one rank's contacts only"]
        return []
