"""The record of one run directory: the only reader and writer of its summary and time series.

A run directory holds the resolved scene (``scene.toml``), the summary (``summary.json``: status,
units, time step, steady-state statistics, provenance, and after ``mrlammps analyze`` the
structure), the time series (``timeseries.parquet``, or ``timeseries.csv`` while a run is going
or when parquet is absent) and, from the analysis, ``structure_summary.json``. ``RunRecord``
gives them typed access; ``load_run(dir)`` is the entry point for users::

    from mrlammps import load_run
    rec = load_run("runs/base")
    rec.status, rec.units.stress_Pa, rec.timeseries["tau_plate_total_Pa"], rec.scene.friction.mu

Files are replaced atomically (``mrlammps.fileio``), so a reader never sees half a summary.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from mrlammps.fileio import atomic_write_json, atomic_write_text

SUMMARY_FILE = "summary.json"
SCENE_FILE = "scene.toml"
TIMESERIES_CSV = "timeseries.csv"
TIMESERIES_PARQUET = "timeseries.parquet"
STRUCTURE_SUMMARY_FILE = "structure_summary.json"


class RunRecordError(ValueError):
    """A run directory without a readable summary. ``reason``: "missing" (no summary file),
    "unreadable" (``detail``: why: truncated, not UTF-8, ...) or "not-a-summary"."""

    def __init__(self, message: str, reason: str, detail: str = ""):
        self.reason, self.detail = reason, detail
        super().__init__(message)


@dataclass(frozen=True)
class Units:
    """SI value of one reduced LAMMPS unit of the run (summary["units"]), and the package's
    one conversion of LAMMPS stresses to Pa: the engine's samples (pressure computes, pair
    virials / V) and the dump analyses (sums of stress/atom) all go through it."""

    length_m: float
    force_N: float
    time_s: float
    stress_Pa: float  # Pa per reduced stress unit F_u / d^2 (mrlammps.model.Derived.stress_unit)

    @classmethod
    def of(cls, derived) -> "Units":
        """The units of a scene's ``mrlammps.model.Derived``."""
        return cls(length_m=derived.length_unit, force_N=derived.force_unit, time_s=derived.time_unit,
                   stress_Pa=derived.stress_unit)

    def as_dict(self) -> dict[str, float]:
        return {"length_m": self.length_m, "force_N": self.force_N, "time_s": self.time_s,
                "stress_Pa": self.stress_Pa}

    @property
    def energy_J(self) -> float:
        return self.force_N * self.length_m

    def stress_to_Pa(self, reduced):
        """A stress in LAMMPS's reduced units (units lj: a pressure, virial / volume), in Pa.
        Works on numbers and numpy arrays alike."""
        return reduced * self.stress_Pa

    def per_atom_stress_to_Pa(self, stress_volume, volume: float):
        """A sum of `compute stress/atom` entries (reduced stress x volume) over a region of
        ``volume`` (reduced, d^3), as a stress in Pa. Sign as given: stress/atom is minus the
        per-atom virial, so -stress_volume / V is the pair virial W."""
        return self.stress_to_Pa(stress_volume / volume)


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
        from mrlammps.scene import load_scene  # noqa: PLC0415

        return load_scene(self.run_dir / SCENE_FILE)

    @property
    def timeseries(self) -> pd.DataFrame:
        return read_timeseries(self.run_dir)

    # ------------------------------------------------------------------ writing
    def save(self) -> Path:
        """Write the summary back (atomically)."""
        return atomic_write_json(self.run_dir / SUMMARY_FILE, self.summary, default=float)

    def attach_structure(self, structure: dict[str, Any]) -> Path:
        """Store the analysis's structure summary under summary["structure"] and save."""
        self.summary["structure"] = structure
        return self.save()

    @staticmethod
    def write_status(run_dir: str | Path, status: str, error: str | None) -> Path:
        """A minimal summary for a run that never wrote its own (failed to start, interrupted
        before its first sample): what a sweep reads to count it."""
        return atomic_write_text(Path(run_dir) / SUMMARY_FILE, json.dumps({"status": status, "error": error}) + "\n")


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
