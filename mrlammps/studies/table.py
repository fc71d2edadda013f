"""The results table of a sweep (results.csv / .parquet): one row per run, and the
between-seed means of replicates."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mrlammps.model.derived import mason_number
from mrlammps.record.files import CHECKPOINT_FILE, SCENE_FILE, TIMESERIES_CSV, atomic_write_with
from mrlammps.record.run_record import RunRecord, RunRecordError
from mrlammps.record.rundir import lock_is_held
from mrlammps.scene.load import SceneError
from mrlammps.scene.sizes import label_of
from mrlammps.studies.manifest import read_manifest

# Per observable, beside its mean and `_sem`, the results table holds these (see results.steady_state).
STAT_COLUMNS = ("ci95_halfwidth", "n_eff", "stationary", "drift_per_window", "steady_start_s")


RESULTS = "results"


def read_summary(run_dir: Path) -> dict[str, Any] | None:
    """A run's summary.json, or None if absent or unreadable (a truncated file after a crash
    or a full disk: a warning, and the run counts as pending, so a sweep redoes it)."""
    path = RunRecord.summary_path(run_dir)
    try:
        return RunRecord.load(run_dir).summary
    except RunRecordError as exc:
        if exc.reason == "unreadable":
            print(f"warning: {path} cannot be read ({exc.detail}); the run counts as pending and a sweep reruns it",
                  file=sys.stderr)
        elif exc.reason == "not-a-summary":
            print(f"warning: {path} is not a run summary; the run counts as pending", file=sys.stderr)
        return None


def run_status(run_dir: Path) -> str | None:
    """Status of a finished run ("completed"/"failed"), or None if absent or unfinished."""
    summary = read_summary(run_dir)
    status = summary.get("status") if summary else None
    return status if status in ("completed", "failed") else None


def unfinished_state(run_dir: Path) -> dict[str, Any]:
    """The status of a run without a summary: "running" (a process holds its lock),
    "interrupted" (its process died without a summary, e.g. killed, but left a checkpoint the
    sweep continues from), "unfinished" (a checkpoint, and whether a process still writes
    cannot be told), else "pending" (not started, or a damaged summary: run anew); with the
    simulated time it reached (``simulated_s``, the last sample of its time series)."""
    held = lock_is_held(run_dir)
    if held:
        status = "running"
    elif (run_dir / CHECKPOINT_FILE).exists() and not RunRecord.summary_path(run_dir).exists():
        status = "interrupted" if held is False else "unfinished"
    else:
        return {"status": "pending"}
    out: dict[str, Any] = {"status": status}
    try:
        times = pd.read_csv(run_dir / TIMESERIES_CSV, usecols=["time_s"])["time_s"]
        if len(times):
            out["simulated_s"] = float(times.iloc[-1])
    except (OSError, ValueError, KeyError, pd.errors.EmptyDataError):
        pass  # no sample written yet
    return out


def cell(value: Any) -> Any:
    """A scene value as a table cell: a list of numbers (system.box_aspect) as its label
    "1:1:2", so that tables group and compare it (a list is unhashable); anything else as is."""
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, (int, float)) for v in value):
        return ":".join(f"{float(v):g}" for v in value)
    return value


def collect(sweep_dir: str | Path, manifest: dict[str, Any] | None = None) -> pd.DataFrame:
    """The tidy results table: one row per run of the manifest (sweep.json, or ``manifest``:
    what a dry run would make of it)."""
    sweep_dir = Path(sweep_dir)
    if manifest is None:
        manifest = read_manifest(sweep_dir)
    rows = []
    shared = manifest.get("set") or {}
    definitions = manifest.get("definitions", [])
    for run in manifest["runs"]:
        row: dict[str, Any] = dict(run["values"])
        row.update(_fixed_conditions(run, shared, definitions, sweep_dir / run["dir"]))
        row = {k: cell(v) if "." in k else v for k, v in row.items()}
        row["key"] = run["key"]
        s = read_summary(sweep_dir / run["dir"])
        if s is not None:
            row["status"] = s.get("status")
            row["error"] = s.get("error")
            prov = s.get("provenance", {})
            row["wall_s"] = prov.get("wall_s")
            row["steps_per_s"] = prov.get("steps_per_s")
            row["mason_number"] = _mason_number(s, sweep_dir / run["dir"])
            if s.get("size_distribution"):  # polydisperse: what was run (docs/model.md, "Polydispersity")

                dist = s["size_distribution"]
                row["size_distribution"] = label_of(dist)
                row["d_ref_m"] = dist.get("d_ref_m")
                row["sampled_geometric_std"] = dist.get("sampled_geometric_std")
            for name, stat in (s.get("steady_state") or {}).items():
                row[name] = stat["mean"]
                row[f"{name}_sem"] = stat["sem"]
                for extra in STAT_COLUMNS:  # absent in summaries written before these statistics
                    if extra in stat:
                        row[f"{name}_{extra}"] = stat[extra]
            for name, value in (s.get("startup") or {}).items():  # steady runs' start-up overshoot
                if name.startswith(("startup_", "overshoot")):
                    row[name] = value
            for st in s.get("stages") or []:  # staged runs: each stage's mean stress (second half of the stage)
                for column in ("tau_plate_total_Pa", "tau_xz_total_Pa"):
                    if column in st:
                        row[f"stage{st['index']}_{column}"] = st[column]["mean"]
                        row[f"stage{st['index']}_{column}_sem"] = st[column]["sem"]
            creep = s.get("creep") or {}  # stress-controlled runs: the state and the apparent viscosity
            for name in ("state", "mean_rate_per_s", "rate_sem_per_s", "apparent_viscosity_Pa_s", "window_strain"):
                if name in creep:
                    row[f"creep_{name}"] = creep[name]
            for name, value in ((s.get("structure") or {}).get("steady_state") or {}).items():
                if isinstance(value, (int, float)) and name not in ("step", "time_s"):
                    row[f"structure_{name}"] = value
        else:
            row.update(unfinished_state(sweep_dir / run["dir"]))
        rows.append(row)
    if len(definitions) > 1:  # merged matrices: their base scenes may differ beyond axes and [set]
        _add_differing_scene_fields(rows, [sweep_dir / run["dir"] for run in manifest["runs"]])
    return pd.DataFrame(rows)


def _scene_fields(run_dir: Path) -> dict[str, Any]:
    """The run's resolved scene.toml as dotted fields (section.key; a table within a section as
    its text), or {} for a run that has none yet."""
    if not (run_dir / SCENE_FILE).exists():
        return {}
    try:
        data = RunRecord(run_dir).scene_data
    except (SceneError, OSError, ValueError):
        return {}
    fields = {}
    for section, values in data.items():
        if isinstance(values, dict):
            for key, value in values.items():
                fields[f"{section}.{key}"] = value if not isinstance(value, (dict, list)) else str(value)
    return fields


def _add_differing_scene_fields(rows: list[dict[str, Any]], run_dirs: list[Path]) -> None:
    """A column for every scene field that differs between the runs that have a scene and is
    not a column yet (a merged sweep's matrices may fix it through their base scenes): without
    it their rows look alike and aggregations would average different physics as replicates."""
    scenes = [_scene_fields(d) for d in run_dirs]
    present = set().union(*(r.keys() for r in rows)) if rows else set()
    names = sorted(set().union(*(s.keys() for s in scenes if s)) - present) if any(scenes) else []
    for name in names:
        values = {str(s.get(name)) for s in scenes if s}
        if len(values) > 1:
            for row, s in zip(rows, scenes):
                row[name] = cell(s.get(name)) if s else None


_UNKNOWN = object()


def _of_its_matrix(run: dict[str, Any], definitions: list[dict[str, Any]]) -> dict[str, Any]:
    """A run of a manifest written before runs recorded their fixed conditions: those of the
    matrices (kept definitions) it belongs to (the same varied fields, each value on its axis
    or zip); a field on which such matrices disagree is left out."""
    values: dict[str, Any] = {}
    varied = run["values"]
    for d in definitions:
        lists = {**(d.get("axes") or {}), **{f: v for g in d.get("zips") or [] for f, v in g.items()}}
        if set(lists) != set(varied) or any(varied[f] not in lists[f] for f in varied):
            continue
        for f in d.get("fixed") or []:
            section, _, key = f.partition(".")
            value = ((d.get("base") or {}).get(section) or {}).get(key)
            values[f] = value if values.get(f, value) == value else _UNKNOWN
    return {f: v for f, v in values.items() if v is not _UNKNOWN and f not in varied}


def _fixed_conditions(run: dict[str, Any], shared: dict[str, Any], definitions: list[dict[str, Any]],
                      run_dir: Path) -> dict[str, Any]:
    """The fixed conditions of one run, so that a row describes its run on its own: those the
    run records in the manifest (from a manifest written before runs did: the sweep's shared
    ones when it holds one matrix, else those of the matrices it belongs to), then, for a run
    that has its resolved scene.toml, the values it ran with (a field absent there, such as an
    unset cap, is None)."""
    fields = list(dict.fromkeys([*shared, *run.get("set", {})]))
    if "set" in run:
        values = dict(run["set"])
    elif len(definitions) <= 1:
        values = dict(shared)
    else:
        values = _of_its_matrix(run, definitions)
    scene = RunRecord(run_dir).scene_data if (run_dir / SCENE_FILE).exists() else {}
    if scene:
        for field in fields:
            section, _, key = field.partition(".")
            values[field] = (scene.get(section) or {}).get(key)
    return values


def _mason_number(summary: dict[str, Any], run_dir: Path) -> float | None:
    """The run's Mason number (summary["mason_number"]); for a summary written before it was
    recorded, computed from the run's resolved scene.toml (None if that is unreadable)."""
    if "mason_number" in summary:
        return summary["mason_number"]

    try:
        return mason_number(RunRecord(run_dir).scene)
    except (SceneError, OSError):
        return None


def write_results(sweep_dir: Path) -> pd.DataFrame:
    table = collect(sweep_dir)
    stored = table.copy()
    for col in stored.columns:  # an axis mixing numbers and words ("auto") is stored as text
        if stored[col].dtype == object and len({type(v) for v in stored[col].dropna()}) > 1:
            stored[col] = stored[col].astype(str)
    for suffix, writer in ((".parquet", lambda p: stored.to_parquet(p, index=False)),
                           (".csv", lambda p: stored.to_csv(p, index=False))):
        atomic_write_with(sweep_dir / f"{RESULTS}{suffix}", writer)
    return table


MU_AXIS = "friction.mu"


SEED_AXIS = "system.seed"


def replicate_means(table: pd.DataFrame, by: list[str], y: str) -> pd.DataFrame:
    """Seeds are replicates: per group of ``by``, the mean of y over seeds, its
    between-seed standard error (std / sqrt(k), NaN for one seed), the within-run error
    of that mean (sqrt(sum sem^2) / k) and ``sem``, the one to use: the larger of the two
    (one seed: the within-run error)."""

    done = table[table["status"] == "completed"].dropna(subset=[y]) if "status" in table else table.dropna(subset=[y])
    sem_col = f"{y}_sem"
    rows = []
    for key, g in (done.groupby(by, dropna=False) if by else [((), done)]):
        k = len(g)
        between = float(g[y].std(ddof=1) / np.sqrt(k)) if k >= 2 else float("nan")
        within = float(np.sqrt((g[sem_col] ** 2).sum()) / k) if sem_col in g else float("nan")
        row = dict(zip(by, key if isinstance(key, tuple) else (key,)))
        row.update({"mean": float(g[y].mean()), "between_seed_sem": between, "within_run_sem": within,
                    "sem": float(np.nanmax([between, within])) if np.isfinite([between, within]).any() else float("nan"),
                    "n_seeds": k, "values": g[y].to_numpy()})
        rows.append(row)
    return pd.DataFrame(rows)
