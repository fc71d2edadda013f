"""A run's checkpoint: the state from which ``mrlammps continue`` extends it.

A checkpoint is two files in the run directory: a LAMMPS restart file (the box with its tilt,
the spheres' positions, moments, spins and sizes, the step and the clock, and the contact
springs of pair mr/contact or granular's history) and ``checkpoint.json``, the engine's own
state at the same sample (the adaptive time step, the sample clock, the number of samples on
disk, the cadence of samples and dump frames). The engine writes one at the end of every run
that did not fail and a few times along the way, so a run killed without warning (a node
lost, SIGKILL) continues from its last one. The restart files alternate between two names and
the JSON names the one it goes with, written after it: a crash while a checkpoint is being
written leaves the previous pair whole.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from mrlammps.record.files import (
    CHECKPOINT_FILE,
    RESTART_FILES,
    SUMMARY_FILE,
    TIMESERIES_CSV,
    atomic_write_json,
)
from mrlammps.scene.schema import CONTINUATION_NEUTRAL_DEFAULTS

CHECKPOINT_FORMAT = 1


class CheckpointError(ValueError):
    """A run directory that cannot be continued, and why (one line)."""


@dataclass
class Checkpoint:
    """The engine's state at one sample of a run (``step``, ``time_s``), beside its restart file."""

    restart_file: str  # one of RESTART_FILES, in the run directory
    step: int
    time_s: float
    samples: int  # rows of timeseries.csv up to and including this sample
    sample_every: int
    dump_every_samples: int
    stepper: dict[str, Any]  # mrlammps.engine.stepping.TimeStepper.state()
    scene_hash: str  # of the scene that ran (its run.time_s and averaging window aside)
    lammps_version: int | None
    mrlammps: str
    physics_version: int | str | None = None
    plugin_sources_sha256: str | None = None  # the plugin whose styles wrote their state in the restart file
    format: int = CHECKPOINT_FORMAT
    engine_fingerprint: str | None = None  # engine.environment.engine_fingerprint of the engine that ran
    segments: list[dict[str, Any]] = field(default_factory=list)  # earlier parts of a continued run

    def save(self, run_dir: str | Path) -> Path:
        return atomic_write_json(Path(run_dir) / CHECKPOINT_FILE, asdict(self))

    @classmethod
    def load(cls, run_dir: str | Path) -> Checkpoint:
        path = Path(run_dir) / CHECKPOINT_FILE
        if not path.is_file():
            summary = Path(run_dir) / SUMMARY_FILE
            failed = False
            try:
                failed = json.loads(summary.read_text()).get("status") == "failed"
            except (OSError, ValueError, AttributeError):
                pass
            if failed:  # it failed before its first checkpoint: there is nothing to go on from
                raise CheckpointError(f"{run_dir}: the run failed before its first checkpoint; change the scene "
                                      "(see its summary.json error) and run it anew")
            raise CheckpointError(f"{run_dir} holds no checkpoint ({CHECKPOINT_FILE}): a run writes one as it goes "
                                  "from this version on; run it again to continue it later")
        try:
            data = json.loads(path.read_text())
            point = cls(**data)
        except (ValueError, TypeError, UnicodeDecodeError) as exc:
            raise CheckpointError(f"{path} is not a checkpoint this version reads ({exc})") from None
        if point.format != CHECKPOINT_FORMAT or point.restart_file not in RESTART_FILES:
            raise CheckpointError(f"{path} is of another format (format {point.format})")
        if not (Path(run_dir) / point.restart_file).is_file():
            raise CheckpointError(f"{run_dir}: the restart file {point.restart_file} of the checkpoint is missing")
        return point


# The fields a continuation may change: how long the run goes and what it averages (and the
# sample cadence, which the continued scene states as the one that ran).
CONTINUATION_FIELDS = ("time_s", "average_from_s", "sample_every_steps", "dump_frames", "dump_every_samples",
                       "target_sem_percent", "max_time_s")


def continuation_identity(scene, *, with_periods: bool = False) -> str:
    """A hash of ``scene`` without CONTINUATION_FIELDS and without shear.periods (an
    oscillatory run's length, which a continuation rewrites as it does run.time_s): a run
    continues only the scene it ran. ``with_periods``: the identity checkpoints were written
    with before periods were left out."""
    data = scene.identity_data(CONTINUATION_NEUTRAL_DEFAULTS)  # newer fields at their default, files by content
    data["run"] = {k: v for k, v in data["run"].items() if k not in CONTINUATION_FIELDS}
    if not with_periods:
        data["shear"].pop("periods", None)
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def is_scene_of(scene, scene_hash: str) -> bool:
    """Whether a checkpoint of identity ``scene_hash`` is of ``scene`` (also one written before
    shear.periods was left out of the identity)."""
    return scene_hash in (continuation_identity(scene), continuation_identity(scene, with_periods=True))


def other_restart(name: str) -> str:
    """The restart file the next checkpoint writes: the other of RESTART_FILES than ``name``,
    which the current checkpoint needs."""
    return RESTART_FILES[1] if name == RESTART_FILES[0] else RESTART_FILES[0]


def rows_up_to(run_dir: str | Path, samples: int) -> list[dict[str, float]]:
    """The first ``samples`` rows of the run's timeseries.csv (what the checkpoint had taken),
    numbers read back exactly as written (repr of a float round-trips)."""
    path = Path(run_dir) / TIMESERIES_CSV
    try:
        with open(path, newline="") as fh:
            reader = csv.DictReader(fh)
            rows = []
            for row in reader:
                if len(rows) == samples:
                    break
                rows.append({k: (int(v) if k == "step" else float(v)) for k, v in row.items()})
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"cannot read the samples of {path}: {exc}") from None
    if len(rows) < samples:
        raise CheckpointError(f"{path} holds {len(rows)} samples, fewer than the {samples} of the checkpoint")
    last = rows[-1] if rows else None
    if last is not None and not math.isfinite(last.get("time_s", math.nan)):
        raise CheckpointError(f"{path}: the sample of the checkpoint has no time")
    return rows
