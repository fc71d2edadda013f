"""The sweep directory's manifest (sweep.json): which matrix, which runs, where."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path
from typing import Any

import tomllib

from mrlammps.record.files import SCENE_FILE, SWEEP_MANIFEST, atomic_write_text
from mrlammps.record.run_record import RunRecord, RunRecordError
from mrlammps.record.rundir import holds_run
from mrlammps.scene.tomlio import dotted_fields
from mrlammps.studies.matrix import Matrix, MatrixError, RunSpec, matrix_definition

MANIFEST = SWEEP_MANIFEST


RUNS = "runs"


def write_manifest(sweep_dir: Path, matrix: Matrix, specs: list[RunSpec], merge: bool = False) -> None:
    """Write sweep.json for ``matrix`` (``manifest_for``)."""
    manifest = manifest_for(sweep_dir, matrix, specs, merge)
    atomic_write_text(sweep_dir / MANIFEST, json.dumps(manifest, indent=2, default=str) + "\n")


def manifest_for(sweep_dir: Path, matrix: Matrix, specs: list[RunSpec], merge: bool = False) -> dict[str, Any]:
    """What sweep.json becomes with ``matrix``, writing nothing (a dry run shows it). A sweep
    directory holds one matrix: another one is refused (MatrixError) unless ``merge``, which
    keeps the earlier runs and adds the new."""
    path = sweep_dir / MANIFEST
    if not path.exists() and holds_run(sweep_dir):  # a run's directory: its files are its record
        raise MatrixError(f"{sweep_dir} holds a run (not a sweep): a sweep goes in a directory of its own; "
                          "use another -o")
    old = read_manifest(sweep_dir) if path.exists() else None
    def value(dotted: str, data: dict[str, Any] = matrix.base) -> Any:
        # from the resolved base (or a run's resolved scene), so a quick study records its own N, time
        section, _, key = dotted.partition(".")
        return (data.get(section) or {}).get(key)

    fixed = {f: value(f) for f in matrix.fixed if f not in matrix.axis_fields}
    # Each run records its own fixed conditions: the fields this matrix sets and those an earlier
    # matrix of the same directory set (with --merge the sweep-wide "set" below is only a summary,
    # and one matrix's value is not another's).
    earlier = list((old or {}).get("set", {})) if merge else []
    run_fields = [f for f in dict.fromkeys([*fixed, *earlier]) if f not in matrix.axis_fields]
    runs = [{"key": s.key, "values": s.values, "dir": f"{RUNS}/{s.key}",
             "set": {f: value(f, s.scene_data) for f in run_fields}} for s in specs]
    manifest = {"name": matrix.name, "axes": matrix.axis_fields, "set": fixed,
                "definitions": [matrix_definition(matrix)], "runs": runs}
    if old is not None:
        keys_before, keys_now = {r["key"] for r in old["runs"]}, {r["key"] for r in runs}
        if "definitions" in old:
            same = matrix_definition(matrix) in old["definitions"]
        elif "rebuilt" in old:  # from the run directories: the same sweep if they are all this matrix's runs
            same = keys_before <= keys_now or old.get("name") == matrix.name
        else:
            same = keys_before == keys_now
        if same and not merge and "rebuilt" in old:
            pass  # this matrix again: its fresh manifest, definition included
        elif same and not merge:
            manifest = {**old, "runs": _union(old["runs"], runs) if len(old.get("definitions", [])) > 1 else runs}
        elif not merge:
            raise MatrixError(
                f"{sweep_dir} holds the sweep {old.get('name')!r} of another matrix ({len(old['runs'])} runs); "
                f"use another -o, or add these runs to it with --merge (merge=True)"
            )
        else:
            definitions = old.get("definitions", [])
            if matrix_definition(matrix) not in definitions:
                definitions = definitions + [matrix_definition(matrix)]
            axes = list(dict.fromkeys(old.get("axes", []) + matrix.axis_fields))
            names = old.get("name") if old.get("name") == matrix.name else f"{old.get('name')}+{matrix.name}"
            manifest = {"name": names, "axes": axes, "set": {**old.get("set", {}), **fixed},
                        "definitions": definitions, "runs": _union(old["runs"], runs)}
    return manifest


def runs_of_another_engine(sweep_dir: Path, specs: list[RunSpec]) -> list[dict[str, Any]]:
    """The finished runs of sweep.json whose conditions are a run of ``specs`` but whose key is
    not: run by another engine (a run key hashes the engine's files, matrix.run_key), so this
    one will not reuse them."""
    if not (Path(sweep_dir) / MANIFEST).exists():
        return []
    try:
        old = json.loads((Path(sweep_dir) / MANIFEST).read_text())
    except (OSError, ValueError):
        return []
    runs = old.get("runs") if isinstance(old, dict) else None
    if not isinstance(runs, list):  # a damaged manifest: read_manifest rebuilds it, nothing to say here
        return []
    keys = {s.key for s in specs}
    conditions = [s.values for s in specs]
    out = []
    for run in runs:
        if not isinstance(run, dict) or run.get("key") in keys or run.get("values") not in conditions:
            continue
        where = run.get("dir") if isinstance(run.get("dir"), str) else f"{RUNS}/{run.get('key')}"
        try:
            if RunRecord.load(Path(sweep_dir) / where).status == "completed":
                out.append({**run, "dir": where})
        except RunRecordError:  # no summary, or a damaged one: not a finished run
            continue
    return out


def zipped_groups(sweep_dir: str | Path) -> list[list[str]]:
    """The [[zip]] groups of every matrix of a sweep (lists of fields that vary together),
    from its sweep.json; [] without one."""
    path = Path(sweep_dir) / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError):
        return []
    return [list(g) for d in manifest.get("definitions", []) for g in d.get("zips", [])]


def _union(old: list[dict], new: list[dict]) -> list[dict]:
    keys = {r["key"] for r in old}
    return old + [r for r in new if r["key"] not in keys]


def keep_matrix_file(sweep_dir: Path, matrix_path: Path) -> None:
    """matrix.toml is the first matrix; a merged one is kept as matrix-2.toml, matrix-3.toml..."""
    text = matrix_path.read_text()
    kept = [sweep_dir / "matrix.toml", *sorted(sweep_dir.glob("matrix-*.toml"))]
    if any(p.exists() and p.read_text() == text for p in kept):
        return
    target = sweep_dir / "matrix.toml"
    k = 2
    while target.exists():
        target, k = sweep_dir / f"matrix-{k}.toml", k + 1
    shutil.copyfile(matrix_path, target)


def _valid(manifest: Any) -> str | None:
    """Why ``manifest`` (parsed sweep.json) is not a usable manifest, or None."""
    if not isinstance(manifest, dict):
        return "not a JSON object"
    runs = manifest.get("runs")
    if not isinstance(runs, list):
        return "no list of runs"
    for run in runs:
        if not (isinstance(run, dict) and isinstance(run.get("key"), str) and isinstance(run.get("values"), dict)
                and isinstance(run.get("dir"), str)):
            return "a run without its key, values or directory"
    if not isinstance(manifest.get("axes", []), list):
        return "axes is not a list"
    return None


def read_manifest(sweep_dir: str | Path) -> dict[str, Any]:
    """The sweep's manifest (sweep.json). A damaged one (truncated, no runs) is rebuilt from
    the run directories, each of which holds its resolved scene.toml under runs/<key>/ (the
    axes from the matrix files kept beside it, else the fields that differ between the runs),
    written back, and said in one warning line; with no run directory to rebuild it from,
    MatrixError says what to do."""
    sweep_dir = Path(sweep_dir)
    path = sweep_dir / MANIFEST
    try:
        manifest = json.loads(path.read_text())
        why = _valid(manifest)
    except UnicodeDecodeError:
        why = "not UTF-8 text"
    except ValueError as exc:
        why = f"not valid JSON: {exc}"
    if why is None:
        return manifest
    manifest = _rebuilt(sweep_dir, why)
    atomic_write_text(path, json.dumps(manifest, indent=2, default=str) + "\n")
    print(f"warning: {path} was damaged ({why}); rebuilt from its {len(manifest['runs'])} run directories "
          f"and written back", file=sys.stderr)
    return manifest



def _rebuilt(sweep_dir: Path, why: str) -> dict[str, Any]:
    """A manifest from the run directories (runs/<key>/scene.toml, or a dry run's
    runs/<key>/deck/scene.toml) and the matrix files kept in ``sweep_dir``."""
    scenes: dict[str, dict[str, Any]] = {}
    runs_dir = sweep_dir / RUNS
    for run_dir in sorted(runs_dir.iterdir()) if runs_dir.is_dir() else []:
        for scene_file in (run_dir / SCENE_FILE, run_dir / "deck" / SCENE_FILE):
            try:
                scenes[run_dir.name] = dotted_fields(tomllib.loads(scene_file.read_text()))
                break
            except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
                continue
    if not scenes:
        raise MatrixError(f"{sweep_dir / MANIFEST} is damaged ({why}) and no run directory under {runs_dir} holds "
                          f"a scene to rebuild it from: run the sweep again (mrlammps sweep MATRIX -o {sweep_dir})")
    name, axes, fixed = sweep_dir.name, [], {}
    for matrix_file in [sweep_dir / "matrix.toml", *sorted(sweep_dir.glob("matrix-*.toml"))]:
        try:
            data = tomllib.loads(matrix_file.read_text())
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            continue
        name = str(data.get("name", name)) if matrix_file.name == "matrix.toml" else name
        fields = list(data.get("axes") or {}) + [f for g in data.get("zip") or [] if isinstance(g, dict) for f in g]
        axes += [f for f in fields if f not in axes]
        fixed.update({k: v for k, v in (data.get("set") or {}).items() if not isinstance(v, (dict, list))})
    if not axes:  # no matrix file: the fields that differ between the runs
        every = sorted({f for flat in scenes.values() for f in flat})
        axes = [f for f in every if f != "name" and len({json.dumps(flat.get(f), default=str)
                                                        for flat in scenes.values()}) > 1]
    runs = [{"key": key, "values": {f: flat.get(f) for f in axes}, "dir": f"{RUNS}/{key}"}
            for key, flat in scenes.items()]
    return {"name": name, "axes": axes, "set": {k: v for k, v in fixed.items() if k not in axes}, "runs": runs,
            "rebuilt": f"from the run directories ({why})"}
