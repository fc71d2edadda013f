"""How long a sweep has left: the cost model's estimate of each unfinished run (one core,
mrlammps.deck.cost), less the part an interrupted or running run has simulated already, scaled
by how this sweep's finished runs compared with their own estimates (the machine, its load, the
model's dearer corners), spread over the simulations that run at a time. An estimate, said so."""

from __future__ import annotations

import statistics
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from mrlammps.deck.build import build_deck
from mrlammps.deck.cost import estimate_cost, format_duration
from mrlammps.scene.load import scene_from_dict
from mrlammps.studies.manifest import RUNS
from mrlammps.studies.matrix import RunSpec
from mrlammps.studies.table import read_summary, unfinished_state


@dataclass(frozen=True)
class TimeLeft:
    seconds: float
    scale: float  # measured / estimated wall time of the sweep's finished runs (median; 1 without any)
    finished: int  # finished runs the scale comes from

    def text(self) -> str:
        basis = (f"the cost estimate x {self.scale:.2g}, from {self.finished} finished run{'s' * (self.finished != 1)}"
                 if self.finished else "the cost estimate; no run finished yet")
        return f"about {format_duration(self.seconds)} to go ({basis})"

    def short(self) -> str:
        return f"~{format_duration(self.seconds)} to go"


@dataclass(frozen=True)
class RunEstimate:
    wall_s: float  # the cost model's wall time on one core
    time_s: float  # the simulated time the run is to reach


def estimated_walls(specs: Iterable[RunSpec], plugin_path: str | None) -> dict[str, RunEstimate]:
    """The cost model's estimate of each run (by key); a run whose deck cannot be built here
    is left out."""
    out = {}
    for spec in specs:
        try:
            scene = scene_from_dict(spec.scene_data)
            out[spec.key] = RunEstimate(estimate_cost(build_deck(scene, plugin_path)).wall_s, scene.run.time_s)
        except Exception:  # noqa: BLE001, S112  - an estimate only: the run itself reports its problem
            continue
    return out


def time_left(sweep_dir: Path, specs: list[RunSpec], estimates: dict[str, RunEstimate],
              slots: int | None) -> TimeLeft | None:
    """The time the unfinished runs of ``specs`` still need with ``slots`` at a time (None when
    the pool is unknown, a Dask cluster, or a run has no estimate). A run counts as finished
    when its summary says completed or failed."""
    if not slots:
        return None
    ratios, remaining = [], []
    for spec in specs:
        run_dir = Path(sweep_dir) / RUNS / spec.key
        estimate = estimates.get(spec.key)
        summary = read_summary(run_dir)
        status = summary.get("status") if summary else None
        if status in ("completed", "failed"):
            wall = ((summary.get("provenance") or {}).get("wall_s") if status == "completed" else None)
            if wall and estimate:
                ratios.append(float(wall) / estimate.wall_s)
            continue
        if estimate is None:
            return None
        reached = unfinished_state(run_dir).get("simulated_s", 0.0) if run_dir.is_dir() else 0.0
        done = min(max(reached / estimate.time_s, 0.0), 1.0) if estimate.time_s > 0 else 0.0
        remaining.append(estimate.wall_s * (1.0 - done))
    if not remaining:
        return None
    scale = statistics.median(ratios) if ratios else 1.0
    # at least the longest single run, else the work shared out over the slots
    seconds = scale * max(sum(remaining) / slots, max(remaining))
    return TimeLeft(seconds=seconds, scale=scale, finished=len(ratios))
