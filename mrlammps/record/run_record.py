"""The record of one run directory: the only reader and writer of its summary and time series.

A run directory holds the resolved scene (``scene.toml``), the summary (``summary.json``: status,
units, time step, steady-state statistics, provenance, and after ``mrlammps analyze`` the
structure), the time series (``timeseries.parquet``, or ``timeseries.csv`` while a run is going
or when parquet is absent) and, from the analysis, ``structure_summary.json``. ``RunRecord``
gives them typed access; ``load_run(dir)`` is the entry point for users::

    from mrlammps import load_run
    rec = load_run("runs/base")
    rec.status, rec.units.stress_Pa, rec.timeseries["tau_plate_total_Pa"], rec.scene.friction.mu

Files are replaced atomically (``mrlammps.record.files``), so a reader never sees half a summary;
the time series is appended sample by sample while the run goes (``TimeseriesWriter``).
"""

from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
import tomllib

from mrlammps.model.units import Units
from mrlammps.record.files import (
    DUMP_FILE,
    SCENE_FILE,
    STRUCTURE_SUMMARY_FILE,
    STRUCTURE_TABLE_FILE,
    SUMMARY_FILE,
    TIMESERIES_CSV,
    TIMESERIES_PARQUET,
    atomic_write_json,
    atomic_write_text,
    atomic_write_with,
)
from mrlammps.record.rundir import claim_files
from mrlammps.scene.load import load_scene


class RunRecordError(ValueError):
    """A run directory without a readable summary. ``reason``: "missing" (no summary file),
    "unreadable" (``detail``: why: truncated, not UTF-8, ...) or "not-a-summary"."""

    def __init__(self, message: str, reason: str, detail: str = ""):
        self.reason, self.detail = reason, detail
        super().__init__(message)


@dataclass
class RunRecord:
    """One run directory. ``summary`` is the summary as stored (plain JSON data); the
    properties read its parts, ``save()`` writes it back atomically."""

    run_dir: Path
    summary: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ reading
    @classmethod
    def load(cls, run_dir: str | Path) -> "RunRecord":
        """The record of ``run_dir``; RunRecordError if it has no summary or a damaged one."""
        run_dir = Path(run_dir)
        path = run_dir / SUMMARY_FILE
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise RunRecordError(f"{run_dir} is not a run directory (no {SUMMARY_FILE})", "missing") from None
        except (ValueError, UnicodeDecodeError, OSError) as exc:
            raise RunRecordError(f"{path} is damaged ({exc})", "unreadable", str(exc)) from None
        if not isinstance(data, dict):
            raise RunRecordError(f"{path} is not a run summary", "not-a-summary")
        return cls(run_dir, data)

    @staticmethod
    def summary_path(run_dir: str | Path) -> Path:
        return Path(run_dir) / SUMMARY_FILE

    @staticmethod
    def exists(run_dir: str | Path) -> bool:
        """``run_dir`` holds a summary (readable or not)."""
        return (Path(run_dir) / SUMMARY_FILE).exists()

    @property
    def status(self) -> str | None:
        return self.summary.get("status")

    @property
    def error(self) -> str | None:
        return self.summary.get("error")

    @property
    def units(self) -> Units:
        u = self.summary["units"]
        return Units(**{k: float(u[k]) for k in ("length_m", "force_N", "time_s", "stress_Pa")})

    @property
    def dt_s(self) -> float:
        """The run's (first) MD time step, s."""
        return float(self.summary["timestep"]["dt_s"])

    @property
    def averaging_window_s(self) -> list[float] | None:
        return self.summary.get("averaging_window_s")

    @property
    def contributions(self) -> list[str]:
        return list(self.summary.get("contributions", []))

    @property
    def derived(self) -> dict[str, Any]:
        return self.summary.get("derived", {})

    @property
    def structure(self) -> dict[str, Any] | None:
        """The microstructure summary (after ``mrlammps analyze``), or None."""
        if "structure" in self.summary:
            return self.summary["structure"]
        return read_structure_summary(self.run_dir)

    @property
    def scene(self):
        """The resolved scene the run used (``mrlammps.scene.Scene``)."""

        return load_scene(self.run_dir / SCENE_FILE)

    @property
    def scene_data(self) -> dict[str, Any]:
        """The resolved scene.toml as plain data ({} when absent or unreadable): for captions
        and tables that only read values, without validating the scene again."""
        try:
            return tomllib.loads((self.run_dir / SCENE_FILE).read_text())
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            return {}

    @property
    def timeseries(self) -> pd.DataFrame:
        return read_timeseries(self.run_dir)

    @property
    def dump_path(self) -> Path:
        """The run's per-atom dump (which may not exist: run.dump_frames = 0)."""
        return self.run_dir / DUMP_FILE

    @property
    def has_dump(self) -> bool:
        return self.dump_path.exists()

    def structure_is_current(self) -> bool:
        """The structure was analysed from the present dump: structure_summary.json is no
        older than the dump and the summary holds it (``attach_structure``)."""
        kept = self.run_dir / STRUCTURE_SUMMARY_FILE
        if not self.has_dump or not kept.exists() or kept.stat().st_mtime < self.dump_path.stat().st_mtime:
            return False
        return "structure" in self.summary

    # ------------------------------------------------------------------ writing
    def claim(self, *names: str) -> None:
        """Record in the run directory's file list that the package writes ``names`` there
        (record.rundir.claim_files): what --overwrite may delete later, and never a user's
        file of the same name (RunDirectoryError)."""
        claim_files(self.run_dir, names)

    def save(self) -> Path:
        """Write the summary back (atomically)."""
        self.claim(SUMMARY_FILE)
        return atomic_write_json(self.run_dir / SUMMARY_FILE, self.summary, default=float)

    def write_timeseries_table(self, frame: pd.DataFrame) -> Path:
        """The finished time series as timeseries.parquet (atomically), beside the CSV the
        engine appended to while the run went."""
        self.claim(TIMESERIES_PARQUET)
        return atomic_write_with(self.run_dir / TIMESERIES_PARQUET, lambda p: frame.to_parquet(p, index=False))

    def write_structure(self, frame: pd.DataFrame, summary: dict[str, Any]) -> None:
        """The structure analysis's per-frame table (structure.parquet) and summary
        (structure_summary.json), atomically."""
        self.claim(STRUCTURE_TABLE_FILE, STRUCTURE_SUMMARY_FILE)
        atomic_write_with(self.run_dir / STRUCTURE_TABLE_FILE, lambda p: frame.to_parquet(p, index=False))
        atomic_write_json(self.run_dir / STRUCTURE_SUMMARY_FILE, summary, default=float)

    def attach_structure(self, structure: dict[str, Any]) -> Path:
        """Store the analysis's structure summary under summary["structure"] and save."""
        self.summary["structure"] = structure
        return self.save()

    @staticmethod
    def write_status(run_dir: str | Path, status: str, error: str | None) -> Path:
        """A minimal summary for a run that never wrote its own (failed to start, interrupted
        before its first sample): what a sweep reads to count it."""
        claim_files(run_dir, [SUMMARY_FILE])
        return atomic_write_text(Path(run_dir) / SUMMARY_FILE, json.dumps({"status": status, "error": error}) + "\n")


class TimeseriesWriter:
    """timeseries.csv of a running run: the header, then each sample appended and flushed at
    once, so a run that dies keeps every sample taken. ``enabled`` False (the other MPI ranks):
    writes nothing. A write that fails (a full disk) never raises: ``error`` says what failed,
    ``written`` how many samples are on disk, and nothing more is written."""

    def __init__(self, run_dir: str | Path, columns: list[str], enabled: bool = True,
                 earlier_rows: list[dict[str, float]] | None = None):
        """``earlier_rows``: a continued run's samples up to its checkpoint, written after the
        header (the file is rebuilt beside the old one and renamed over it, so the old samples
        are never lost half-way)."""
        self.path = Path(run_dir) / TIMESERIES_CSV
        self.error: str | None = None
        self.written = 0
        self._fh = None
        self._whole = 0  # bytes of whole rows on disk
        self._enabled = enabled
        try:
            if earlier_rows and enabled:
                def rebuild(tmp: Path) -> None:
                    with open(tmp, "w", newline="") as fh:
                        writer = csv.DictWriter(fh, fieldnames=columns, extrasaction="raise")
                        writer.writeheader()
                        writer.writerows(earlier_rows)

                atomic_write_with(self.path, rebuild)
                self._fh = open(self.path, "a", newline="")
                self._writer = csv.DictWriter(self._fh, fieldnames=columns, extrasaction="raise")
                self.written = len(earlier_rows)
            else:
                self._fh = open(self.path if enabled else os.devnull, "w", newline="")
                self._writer = csv.DictWriter(self._fh, fieldnames=columns, extrasaction="raise")
                self._writer.writeheader()
                self._fh.flush()
            self._whole = self._fh.tell()
        except OSError as exc:
            self._failed(exc)

    def _failed(self, exc: OSError) -> None:
        """Stop writing: the file cut back to its whole rows (a reader never sees half a row)."""
        self.error = f"cannot write {self.path.name}: {exc.strerror or exc}"
        if self._fh is not None:
            try:
                self._fh.close()  # may flush part of a row once more
            except OSError:
                pass
            self._fh = None
        if self._enabled:
            try:
                os.truncate(self.path, self._whole)
            except OSError:
                pass

    def append(self, row: dict[str, float]) -> None:
        if self.error is not None:
            return
        try:
            self._writer.writerow(row)
            self._fh.flush()
            self._whole = self._fh.tell()
            self.written += 1
        except OSError as exc:
            self._failed(exc)

    def close(self) -> None:
        if self._fh is not None:
            try:
                self._fh.close()
            except OSError as exc:  # the last flush
                self._fh = None
                self._failed(exc)
            self._fh = None

    def __enter__(self) -> "TimeseriesWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_timeseries(run_dir: str | Path) -> pd.DataFrame:
    """A run's time series: the parquet file if present, else the CSV the engine appends to."""
    run_dir = Path(run_dir)
    parquet = run_dir / TIMESERIES_PARQUET
    if parquet.exists():
        return pd.read_parquet(parquet)
    return pd.read_csv(run_dir / TIMESERIES_CSV)


def read_structure_summary(run_dir: str | Path) -> dict[str, Any] | None:
    """The analysis's structure_summary.json of a run (``analyses.structure.StructureAnalysis``), or None."""
    path = Path(run_dir) / STRUCTURE_SUMMARY_FILE
    return json.loads(path.read_text()) if path.exists() else None


def load_run(run_dir: str | Path) -> RunRecord:
    """The record of a finished (or interrupted, or failed) run directory."""
    return RunRecord.load(run_dir)
