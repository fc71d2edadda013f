"""Van der Waals forces: the Hamaker interaction of two equal spheres, tabulated
(docs/model.md, "Van der Waals")."""

from __future__ import annotations

from mrlammps import stress
from mrlammps.hamaker import TABLE_KEYWORD, table_text
from mrlammps.model import Derived
from mrlammps.physics.base import Contribution, PairTerm, Reading, SampleFrame, lammps_number, syntax
from mrlammps.scene import Scene

VDW_STYLE = "table"
VDW_TABLE_FILE = "vdw.table"
TABLE_POINTS = 4000


class VanDerWaals(Contribution):
    labels = ("vdw",)

    def __init__(self, scene: Scene, dv: Derived):
        self.scene, self.dv = scene, dv
        self.energy_scale = scene.material.hamaker_J / dv.energy_unit

    def files(self) -> dict[str, str]:
        run = self.scene.run
        note = f"A = {self.scene.material.hamaker_J:g} J = {self.energy_scale:.6g} reduced energy units."
        return {VDW_TABLE_FILE: table_text(energy_scale=self.energy_scale, cutoff_d=run.vdw_cutoff_d,
                                           s_min=run.vdw_min_separation_d, points=TABLE_POINTS, note=note)}

    def pair_terms(self) -> list[PairTerm]:
        run = self.scene.run
        return [PairTerm(
            name=VDW_STYLE,
            style_args=syntax("table_style", points=TABLE_POINTS),
            file=VDW_TABLE_FILE,  # read by LAMMPS from beside the deck
            coeff_args=syntax("table_coeff", keyword=TABLE_KEYWORD, cutoff=lammps_number(run.vdw_cutoff_d)),
            comment=(
                f"van der Waals (Hamaker, A = {self.scene.material.hamaker_J:g} J) at max(r, "
                f"{run.vdw_min_separation_d:g} d), cut off at {run.vdw_cutoff_d:g} d"
            ),
        )]

    def pressure_computes(self) -> list[dict[str, str]]:
        return [{"id": "pres_vdw", "substyle": VDW_STYLE}]

    def notes(self, deck) -> list[str]:
        run = self.scene.run
        return [f"van der Waals evaluated at max(r, {run.vdw_min_separation_d} d) and cut off at {run.vdw_cutoff_d} d"]

    def read(self, sampler, lmp, frame: SampleFrame) -> Reading:
        return Reading(tensors={"vdw": stress.tensor_from_lammps6(sampler.vector(lmp, "pres_vdw", 6))})
