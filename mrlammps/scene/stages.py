"""Staged protocols (docs/model.md, "Staged protocols"): one run made of stages that each set
the shear rate and the field for a duration, so that start-up, stop and recovery, field on/off
and rate or field steps are one run with one time series (the rheologist's step tests).

The scene's ``[shear]`` and ``[field]`` are the reference of a staged run: a stage that does
not name a rate or a field keeps them, and no stage may go above them. They set the reduced
units, the time step and the dipole evaluation interval of the whole run, so a lower rate or
a weaker field in a stage only makes those bounds conservative there (never too loose).
"""

from __future__ import annotations

import math
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

# A mrlammps.scene.schema.Scene, which imports this module (for Stage): not imported here.
Scene = Any


class Stage(BaseModel):
    """One stage: its duration, and the shear rate and field it applies (default: the scene's)."""

    # strict as every scene section (schema._Section): true or "0.01" for a number is a mistake
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

    duration_s: float = Field(gt=0.0, le=100.0, description="how long the stage lasts, s")
    rate_per_s: float | None = Field(
        None, ge=0.0, le=1e6, description="shear rate of the stage, 1/s (default: shear.rate_per_s; at most it)"
    )
    H_kA_per_m: float | None = Field(
        None, ge=0.0, le=5000.0,
        description="field of the stage, kA/m (default: field.H_kA_per_m; at most it; 0: off)",
    )


# Stage boundaries must fall on a common sample grid: the longest interval dividing every
# duration is searched among the shortest duration / m for m up to this.
MAX_GRID_DIVISOR = 100_000
MAX_SAMPLES = 10 * 400  # a finer grid than this many samples in the run is refused
GRID_TOLERANCE = 1e-9  # of an interval: a duration this close to a whole number of intervals is one


def stage_problems(scene: Scene) -> list[str]:
    """What a scene's stages ask that a staged run cannot do, one line each (empty without
    stages). Sets run.time_s to the stages' total when it was not given."""
    stages = scene.stages
    if stages is None:
        return []
    if not stages:
        return ["stages: give at least one [[stages]] table, or none"]
    problems = []
    total = sum(s.duration_s for s in stages)
    if "time_s" in scene.run.model_fields_set and abs(scene.run.time_s - total) > 1e-9 * total:
        problems.append(f"run.time_s = {scene.run.time_s:g} s differs from the stages' total duration {total:g} s: "
                        "remove run.time_s (the stages set it)")
    elif total > 100.0:
        problems.append(f"the stages last {total:g} s in all, above the longest run (100 s)")
    else:
        scene.run.__dict__["time_s"] = total
    for i, s in enumerate(stages):
        if s.rate_per_s is not None and s.rate_per_s > scene.shear.rate_per_s * (1 + 1e-12):
            problems.append(f"stages.{i}.rate_per_s = {s.rate_per_s:g} exceeds shear.rate_per_s = "
                            f"{scene.shear.rate_per_s:g}, the largest rate of a staged run (it sets the time step): "
                            f"allowed range [0, {scene.shear.rate_per_s:g}] 1/s, or raise shear.rate_per_s")
        if s.H_kA_per_m is not None and s.H_kA_per_m > scene.field.H_kA_per_m * (1 + 1e-12):
            problems.append(f"stages.{i}.H_kA_per_m = {s.H_kA_per_m:g} exceeds field.H_kA_per_m = "
                            f"{scene.field.H_kA_per_m:g}, the strongest field of a staged run (it sets the units "
                            f"and the time step): allowed range [0, {scene.field.H_kA_per_m:g}] kA/m, or raise "
                            "field.H_kA_per_m")
        if s.H_kA_per_m is not None and 0 < s.H_kA_per_m < 1e-3:
            problems.append(f"stages.{i}.H_kA_per_m = {s.H_kA_per_m:g}: allowed 0 (off) or [0.001, "
                            f"{scene.field.H_kA_per_m:g}] kA/m")
    field_changes = any(s.H_kA_per_m is not None and s.H_kA_per_m != scene.field.H_kA_per_m for s in stages)
    rate_changes = any(s.rate_per_s is not None and s.rate_per_s != scene.shear.rate_per_s for s in stages)
    if scene.shear.oscillatory:
        problems.append("stages: not available with shear.mode = 'oscillatory' (use steady stages)")
    if scene.shear.stress_controlled:
        return problems  # refused with the mode (Scene's checks)
    if scene.run.target_sem_percent is not None:
        problems.append("run.target_sem_percent: not available with stages (a run past its last stage has no "
                        "protocol); lengthen the last stage")
    if scene.run.sample_every_steps is not None:
        problems.append("run.sample_every_steps: a staged run samples on a grid that divides every stage; remove it")
    if rate_changes and scene.shear.rate_per_s <= 0:
        problems.append("stages set a shear rate, and shear.rate_per_s = 0 gives the run no deformation: set "
                        "shear.rate_per_s to the largest rate of the stages")
    if field_changes:
        why = {
            "kinetics.normal_force_cap": scene.kinetics.normal_force_cap is not None,
            "field.mutual_induction": scene.field.mutual_induction,
            "material.size_distribution": scene.material.size_distribution is not None,
        }
        for name, present in why.items():
            if present:
                problems.append(f"stages with another field than field.H_kA_per_m: not implemented with {name} "
                                "(the cap's force scale, the induction's external field and unequal spheres' "
                                "moments are fixed when the deck is built); keep H at field.H_kA_per_m")
        if scene.field.H_kA_per_m <= 0:
            problems.append("stages set a field, and field.H_kA_per_m = 0: set field.H_kA_per_m to the strongest "
                            "field of the stages")
    if not problems:
        grid = sample_grid_s(scene, total / 400.0)
        if grid is None or total / grid > MAX_SAMPLES:
            problems.append("stages: the durations have no common interval a sample grid could use (each stage must "
                            "start on a sample" + ("" if grid is None else f"; their largest common interval "
                                                   f"{grid:.3g} s makes {total / grid:.0f} samples, above {MAX_SAMPLES}")
                            + "): give durations that are whole multiples of a common interval, e.g. whole milliseconds")
        elif min(s.duration_s for s in stages) / grid < 16:
            shortest = min(range(len(stages)), key=lambda i: stages[i].duration_s)
            problems.append(f"stages.{shortest}.duration_s = {stages[shortest].duration_s:g} s holds "
                            f"{stages[shortest].duration_s / grid:.0f} samples, fewer than the 16 whose second half "
                            "gives the stage's mean an error bar: lengthen it")
    return problems


def sample_grid_s(scene: Scene, target_s: float) -> float | None:
    """The longest sample interval at most ``target_s`` that divides every stage's duration
    (every stage then starts and ends on a sample), or None if the durations have none."""
    durations = [s.duration_s for s in scene.stages]
    shortest = min(durations)
    for m in range(1, MAX_GRID_DIVISOR + 1):
        interval = shortest / m
        if all(abs(d / interval - round(d / interval)) < GRID_TOLERANCE for d in durations):
            return interval / max(1, math.ceil(interval / target_s - 1e-9))
    return None


class Protocol:
    """The rate and the field a scene applies at each time: its stages, or its steady shear
    and field throughout. Times in s from the run's start."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.stages = scene.stages or []
        self.starts = []
        t = 0.0
        for s in self.stages:
            self.starts.append(t)
            t += s.duration_s

    @property
    def staged(self) -> bool:
        return bool(self.stages)

    def index_at(self, time_s: float) -> int:
        """The stage (0-based) running at ``time_s``: the stage of the interval (start, end];
        a time on a boundary belongs to the stage that ends there (time 0: the first)."""
        if not self.stages:
            return 0
        k = 0
        for i, start in enumerate(self.starts):
            if time_s > start * (1 + 1e-12) + 1e-300:
                k = i
        return k

    def rate_of(self, index: int) -> float:
        s = self.stages[index] if self.stages else None
        return self.scene.shear.rate_per_s if s is None or s.rate_per_s is None else s.rate_per_s

    def field_of(self, index: int) -> float:
        s = self.stages[index] if self.stages else None
        return self.scene.field.H_kA_per_m if s is None or s.H_kA_per_m is None else s.H_kA_per_m

    def strain_at(self, time_s: float) -> float:
        """The strain imposed up to ``time_s``: the sum of each stage's rate x its time."""
        if not self.stages:
            return self.scene.shear.strain_at(time_s)
        strain = 0.0
        for i, s in enumerate(self.stages):
            start = self.starts[i]
            if time_s <= start:
                break
            strain += self.rate_of(i) * (min(time_s, start + s.duration_s) - start)
        return strain

    def strain_increment(self, time_s: float, dt_s: float) -> float:
        """The strain the box gained in the step of length dt_s that ended at time_s."""
        if not self.stages:
            return self.scene.shear.strain_increment(time_s, dt_s)
        return self.rate_of(self.index_at(time_s)) * dt_s

    def boundaries_s(self) -> list[float]:
        """The times at which a stage ends (the last one: the run's end)."""
        return [start + s.duration_s for start, s in zip(self.starts, self.stages)]
