"""Every file of a run directory by name, and how the package writes them: atomically
(written beside the target and renamed over it), so a reader never sees half a file and a
crash leaves either the old file or the new one."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Callable

# The files of a run directory (RunRecord reads and writes them).
SUMMARY_FILE = "summary.json"
SCENE_FILE = "scene.toml"
TIMESERIES_CSV = "timeseries.csv"
TIMESERIES_PARQUET = "timeseries.parquet"
STRUCTURE_SUMMARY_FILE = "structure_summary.json"
STRUCTURE_TABLE_FILE = "structure.parquet"
STRUCTURE_PLOT_FILE = "structure.png"
DECK_FILE = "in.lammps"
DUMP_FILE = "dump.lammpstrj"
LOG_FILE = "log.lammps"
VDW_TABLE_FILE = "vdw.table"  # the van der Waals table the deck reads
PLUGIN_COPY = "mrlammps_plugin.so"  # `render`: the package plugin beside a standalone deck
OSCILLATORY_FILE = "oscillatory.csv"  # G', G'' of an oscillatory run (analyses.oscillatory)
LISSAJOUS_FILE = "lissajous.png"
STAGES_PLOT_FILE = "stages.png"  # a staged run's stress against time, by stage (analyses.plots.plot_stages)
SNAPSHOT_PREFIX = "snapshot_"  # snapshot_<step>.png, a snapshot's default name (analyses.snapshots)
CHECKPOINT_FILE = "checkpoint.json"  # the engine's state at the last checkpoint (record.checkpoint)
RESTART_FILES = ("checkpoint.a.restart", "checkpoint.b.restart")  # LAMMPS restart files, alternating
SWEEP_MANIFEST = "sweep.json"  # a sweep directory's manifest (studies.manifest)
FILE_LIST = ".mrlammps-files.json"  # the names the package wrote into a run directory (record.rundir)



def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a hidden temporary file in the same directory and
    ``os.replace``: readers (and parallel writers, each with its own temporary) see whole files."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def atomic_write_with(path: str | Path, write: Callable[[Path], object]) -> Path:
    """``write(tmp)`` into a hidden temporary beside ``path`` (same suffix, for writers that
    look at it), then ``os.replace``: for pandas' to_csv / to_parquet and the like."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def atomic_write_json(path: str | Path, data: Any, *, indent: int | None = 2, default=None) -> Path:
    """``data`` as JSON (one trailing newline), written atomically."""
    return atomic_write_text(path, json.dumps(data, indent=indent, default=default) + "\n")
