"""Condition matrices: a base scene plus axes and zipped groups, expanded into validated runs,
each keyed by its resolved scene and the engine that runs it."""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import tomllib

from mrlammps.engine.environment import engine_fingerprint
from mrlammps.scene.load import (
    DEFAULT_SCENE,
    PATH_FIELDS,
    SceneError,
    apply_overrides,
    read_scene_dict,
    resolve_path_value,
    resolve_scene_paths,
    scene_from_dict,
)
from mrlammps.scene.tomlio import toml_value


class MatrixError(ValueError):
    pass


@dataclass
class Matrix:
    name: str
    base: dict[str, Any]
    axes: dict[str, list[Any]] = field(default_factory=dict)
    zips: list[dict[str, list[Any]]] = field(default_factory=list)
    fixed: list[str] = field(default_factory=list)  # the [set] fields: a column of every results row

    @property
    def axis_fields(self) -> list[str]:
        return list(self.axes) + [f for group in self.zips for f in group]


@dataclass
class RunSpec:
    key: str
    values: dict[str, Any]  # axis field -> value
    scene_data: dict[str, Any]  # resolved scene, plain data

    @property
    def label(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in self.values.items()) or "base"


def load_matrix(path: str | Path) -> Matrix:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise MatrixError(f"no such matrix file: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise MatrixError(f"{path}: not valid TOML: {exc}") from None
    unknown = set(data) - {"name", "base", "set", "axes", "zip"}
    if unknown:
        raise MatrixError(f"{path}: unknown top-level keys {sorted(unknown)} (allowed: name, base, set, axes, zip)")
    _check_shapes(path, data)
    base_path = (path.parent / data["base"]) if "base" in data else DEFAULT_SCENE
    base = resolve_scene_paths(read_scene_dict(base_path), base_path.parent)
    overrides = [f"{k}={toml_value(v)}" for k, v in (data.get("set") or {}).items()]
    base = resolve_scene_paths(apply_overrides(base, overrides), path.parent)
    axes = data.get("axes") or {}
    zips = data.get("zip") or []
    paths = {".".join(f) for f in PATH_FIELDS}  # a path on an axis: relative to the matrix file
    axes = {k: [resolve_path_value(v, path.parent) for v in vs] if k in paths and isinstance(vs, list) else vs
            for k, vs in axes.items()}
    zips = [{k: [resolve_path_value(v, path.parent) for v in vs] if k in paths and isinstance(vs, list) else vs
             for k, vs in g.items()} for g in zips]
    for fname, values in axes.items():
        if not isinstance(values, list) or not values:
            raise MatrixError(f"{path}: axes.{fname!r} must be a non-empty list")
    for k, group in enumerate(zips):
        lengths = {len(v) if isinstance(v, list) else -1 for v in group.values()}
        if len(lengths) != 1 or -1 in lengths or 0 in lengths:
            raise MatrixError(f"{path}: zip group {k + 1}: every field needs a list, all of the same length")
    fields = list(axes) + [f for g in zips for f in g]
    dup = {f for f in fields if fields.count(f) > 1}
    if dup:
        raise MatrixError(f"{path}: fields on more than one axis: {sorted(dup)}")
    for fname, values in axes.items():
        shown = [json.dumps(v, sort_keys=True, default=str) for v in values]
        twice = next((v for v, t in zip(values, shown) if shown.count(t) > 1), None)
        if twice is not None:  # the same run, once: a count of runs or seeds that says otherwise
            raise MatrixError(f"{path}: axes.{fname!r} lists {twice!r} twice: list each value once")
    name = str(data.get("name", path.stem))
    return Matrix(name=name, base=base, axes=axes, zips=zips, fixed=list(data.get("set") or {}))


# The TOML shape of each top-level key of a matrix file, as written in docs/user-guide.md.
_SHAPES = {
    "base": (str, 'a scene file name, e.g. base = "base.toml"'),
    "set": (dict, 'a table of field = value, e.g. [set] then "run.time_s" = 0.05'),
    "axes": (dict, 'a table of field = [values], e.g. [axes] then "friction.mu" = [0.2, 1.0]'),
    "zip": (list, 'an array of tables, e.g. [[zip]] then "shear.rate_per_s" = [60, 100] and more fields'),
}


def _check_shapes(path: Path, data: dict[str, Any]) -> None:
    """One line (MatrixError) for a top-level key of the wrong TOML shape (axes = 5, zip = 5,
    set = [1, 2], ...), naming the key and the shape it takes."""
    for key, (kind, shape) in _SHAPES.items():
        if key in data and not isinstance(data[key], kind):
            raise MatrixError(f"{path}: {key} = {data[key]!r}: {key} is {shape}")
    for k, group in enumerate(data.get("zip") or []):
        if not isinstance(group, dict):
            raise MatrixError(f"{path}: zip group {k + 1} = {group!r}: each [[zip]] group is a table of "
                              "field = [values], all of the same length")


# What a run passes through (docs/architecture.md): every module of these layers can change
# a result, so every one is hashed into the run key, by rule rather than by a hand-kept list.
def run_key(scene_data: dict[str, Any], fingerprint: str) -> str:
    blob = json.dumps(scene_data, sort_keys=True) + fingerprint
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def expand(matrix: Matrix) -> list[RunSpec]:
    """Every run of the matrix, validated (all problems reported before anything runs)."""
    axis_lists = [[(f, v) for v in values] for f, values in matrix.axes.items()]
    zip_lists = [[tuple(zip(group, combo)) for combo in zip(*group.values())] for group in matrix.zips]
    fingerprint = engine_fingerprint()
    specs, problems, seen = [], [], set()
    for combo in itertools.product(*axis_lists, *zip_lists):
        values: dict[str, Any] = {}
        for item in combo:
            if isinstance(item[0], tuple):
                values.update(dict(item))
            else:
                values[item[0]] = item[1]
        data = apply_overrides(matrix.base, [f"{k}={toml_value(v)}" for k, v in values.items()])
        label = ", ".join(f"{k}={v}" for k, v in values.items())
        try:
            scene = scene_from_dict(data, label or "base")
        except SceneError as exc:
            problems.extend(f"[{label or 'base'}] {p}" for p in exc.problems)
            continue
        resolved = scene.resolved()
        # the scene's content keys the run: the user's files (a magnetization table, a list of
        # diameters) by their content, not only by their path (Scene.content_hash)
        key = run_key(resolved, fingerprint + scene.content_hash())
        if key in seen:
            continue
        seen.add(key)
        specs.append(RunSpec(key=key, values=values, scene_data=resolved))
    if problems:
        raise SceneError(problems, f"matrix {matrix.name}")
    return specs


def matrix_definition(matrix: Matrix) -> dict[str, Any]:
    """The matrix as plain data (kept in the manifest: is a new matrix the same one?)."""
    return json.loads(json.dumps(asdict(matrix), sort_keys=True, default=str))
