"""Scenes from files: TOML reading, ``--set`` overrides, path fields made absolute, and
the one-line-per-problem errors (SceneError) of every bad input."""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path
from typing import Any

import tomllib
from pydantic import ValidationError

from mrlammps.scene.schema import Scene

DEFAULT_SCENE = Path(__file__).parent / "default.toml"


# Scene fields holding a file path: relative paths are relative to the file that gives them
# (the scene, the matrix), made absolute when it is read (resolve_scene_paths).
PATH_FIELDS = (("field", "magnetization_table"), ("material", "size_distribution", "diameters_csv"))


def resolve_path_value(value: Any, base_dir: str | Path) -> Any:
    """An absolute path for a relative path string ``value`` given in a file in ``base_dir``."""
    if isinstance(value, str) and value and not Path(value).expanduser().is_absolute():
        return str((Path(base_dir) / Path(value).expanduser()).resolve())
    return str(Path(value).expanduser()) if isinstance(value, str) and value.startswith("~") else value


def resolve_scene_paths(data: dict[str, Any], base_dir: str | Path) -> dict[str, Any]:
    """``data`` with every path field (PATH_FIELDS) made absolute against ``base_dir``."""
    data = copy.deepcopy(data)
    for *sections, key in PATH_FIELDS:
        node = data
        for section in sections:
            node = node.get(section) if isinstance(node, dict) else None
        if isinstance(node, dict) and key in node:
            node[key] = resolve_path_value(node[key], base_dir)
    return data


class SceneError(ValueError):
    """A scene file or override with problems; ``problems`` lists each as one line."""

    def __init__(self, problems: list[str], source: str = "scene"):
        self.problems = problems
        if len(problems) == 1:  # one line: the field, what is wrong, the allowed range
            only = problems[0]
            super().__init__(only if only.startswith(f"{source}:") else f"{source}: {only}")
        else:
            super().__init__(f"{source}: {len(problems)} problems\n" + "\n".join(f"  - {p}" for p in problems))


_TYPE_ERRORS = {"float_type", "int_type", "bool_type", "string_type", "int_from_float", "literal_error"}


def _merge_union_errors(errors: list[dict]) -> list[dict]:
    """One error per field for a union (``float | "auto"``): pydantic reports each member under
    a tag such as ``run.timestep_s.float``; join them into one line for ``run.timestep_s``."""
    merged: dict[tuple, dict] = {}
    out = []
    for err in errors:
        loc = tuple(err["loc"])
        if len(loc) > 1 and isinstance(loc[-1], str) and not loc[-1].isidentifier() or (
            len(loc) > 2 and loc[-1] in ("float", "int", "bool", "str", "none")
        ):
            base = loc[:-1]
            if base in merged:
                merged[base]["msg"] += " or " + err["msg"].removeprefix("Input should be ")
                continue
            err = {**err, "loc": base}
            merged[base] = err
        out.append(err)
    return out


_RANGE_ERRORS = {"greater_than", "greater_than_equal", "less_than", "less_than_equal", "finite_number"}


def _field_info(loc: tuple):
    """The pydantic FieldInfo of the scene field at ``loc`` (None if it is not a plain field)."""
    model, info = Scene, None
    for part in loc:
        fields = getattr(model, "model_fields", None)
        if not isinstance(part, str) or fields is None or part not in fields:
            return None
        info = fields[part]
        model = next((a for a in (info.annotation, *getattr(info.annotation, "__args__", ()))
                      if isinstance(a, type) and hasattr(a, "model_fields")), None)
    return info


def allowed_range(loc: tuple) -> str | None:
    """The allowed range of a numeric scene field in interval notation, e.g. "(0, 0.3]"."""
    info = _field_info(loc)
    if info is None:
        return None
    low = high = None
    for item in info.metadata:
        for name, bracket in (("gt", "("), ("ge", "[")):
            if getattr(item, name, None) is not None:
                low = f"{bracket}{getattr(item, name):g}"
        for name, bracket in (("lt", ")"), ("le", "]")):
            if getattr(item, name, None) is not None:
                high = f"{getattr(item, name):g}{bracket}"
    if low is None and high is None:
        return None
    return f"{low or '(-inf'}, {high or 'inf)'}"


def _format_errors(exc: ValidationError) -> list[str]:
    lines = []
    for err in _merge_union_errors(exc.errors()):
        loc = ".".join(str(p) for p in err["loc"])
        msg = err["msg"].removeprefix("Value error, ")
        value = err.get("input")
        if err["type"] in _RANGE_ERRORS and (span := allowed_range(tuple(err["loc"]))):
            if isinstance(value, float) and math.isnan(value):
                msg = "not a number (NaN is not allowed)"
            elif isinstance(value, float) and math.isinf(value):
                msg = "not a finite number"
            lines.append(f"{loc} = {value!r}: {msg}; allowed range {span}")
            continue
        if err["type"] in _TYPE_ERRORS and isinstance(err.get("input"), (str, bool)) and err["type"] != "string_type":
            msg += " (TOML types: numbers and true/false are written without quotes)"
        if err["type"] in ("int_from_float", "int_type", "int_parsing", "float_type", "float_parsing"):
            span = allowed_range(tuple(err["loc"]))
            kind = "a whole number" if err["type"].startswith("int") else "a number"
            msg = msg.replace("Input should be a valid integer", f"must be {kind}").replace(
                "Input should be a valid number", f"must be {kind}")
            if span:
                msg += f"; allowed range {span}"
        if err["type"] == "string_pattern_mismatch" and tuple(err["loc"]) == ("name",):
            msg = "must be 1-64 letters, digits or _ . + - (not starting with a dot): it names files"
        if err["type"] in ("model_type", "dict_type") and len(err["loc"]) == 1:
            msg = (f"{loc} is a section ([{loc}] with its keys, or {loc}.KEY = value with --set), "
                   "not a single value")
        if err["type"] == "extra_forbidden":
            lines.append(f"{loc}: unknown key (check the spelling; docs/user-guide.md lists every field)")
            continue
        value = err.get("input")
        shown = "" if isinstance(value, dict) else f" = {value!r}"
        ctx = err.get("ctx") or {}
        bounds = ", ".join(f"{k} {v}" for k, v in ctx.items() if k in ("gt", "ge", "lt", "le"))
        where = f"{loc}{shown}: " if loc else ""
        lines.append(f"{where}{msg}" + (f" (allowed: {bounds})" if bounds and bounds not in msg else ""))
    return lines


def scene_from_dict(data: dict[str, Any], source: str = "scene") -> Scene:
    """The validated Scene of ``data``; SceneError listing every problem at once: the fields'
    own, and the checks across fields (which pydantic runs only on valid fields: they are run
    again with the faulty fields at their defaults, keeping what does not involve those)."""
    try:
        return Scene.model_validate(data)
    except ValidationError as exc:
        problems = _problems(exc)
        faulty = _faulty_fields(exc, data)
        if faulty:  # a check across fields counts when it does not hang on the values put in their place
            at_default = _cross_problems(_replaced(data, faulty, alternative=False))
            at_other = _cross_problems(_replaced(data, faulty, alternative=True))
            names = re.compile("|".join(rf"(?<![\w.]){re.escape(loc[-1])}\b|{re.escape('.'.join(loc))}"
                                        for loc in faulty))
            problems += [p for p in at_default if p in at_other and p not in problems and not names.search(p)]
        raise SceneError(problems, source) from None


def _problems(exc: ValidationError) -> list[str]:
    return [part for line in _format_errors(exc) for part in line.split("\n")]


def _faulty_fields(exc: ValidationError, data: dict[str, Any]) -> list[tuple[str, ...]]:
    """The locations of the given fields that failed their own checks (not the checks across
    fields, reported at a section or the scene)."""
    out = []
    for err in _merge_union_errors(exc.errors()):
        loc = tuple(p for p in err["loc"] if isinstance(p, str))
        node = data
        for part in loc[:-1]:
            node = node.get(part) if isinstance(node, dict) else None
        if len(loc) >= 2 and isinstance(node, dict) and loc[-1] in node and _field_info(loc) is not None:
            out.append(loc)
    return out


def _replaced(data: dict[str, Any], locs: list[tuple[str, ...]], alternative: bool) -> dict[str, Any]:
    """``data`` with the fields at ``locs`` removed (their defaults apply) or, ``alternative``,
    set to another allowed number where the field is a number with a range."""
    data = copy.deepcopy(data)
    for loc in locs:
        node = data
        for part in loc[:-1]:
            node = node[part]
        del node[loc[-1]]
        other = _another_value(loc) if alternative else None
        if other is not None:
            node[loc[-1]] = other
    return data


def _another_value(loc: tuple[str, ...]) -> float | None:
    """An allowed value of a numeric field other than its default (the middle of its range)."""
    info = _field_info(loc)
    if info is None or not isinstance(info.default, (int, float)) or isinstance(info.default, bool):
        return None
    bounds = {name: getattr(item, name) for item in info.metadata for name in ("gt", "ge", "lt", "le")
              if getattr(item, name, None) is not None}
    low, high = bounds.get("gt", bounds.get("ge")), bounds.get("lt", bounds.get("le"))
    if low is None or high is None:
        return None
    middle = (low + high) / 2
    return int(middle) if isinstance(info.default, int) and int(middle) > low else float(middle)


def _cross_problems(data: dict[str, Any]) -> list[str]:
    try:
        Scene.model_validate(data)
    except ValidationError as exc:
        return _problems(exc)
    return []


def read_scene_dict(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise SceneError([f"no such file: {path}"], str(path)) from None
    except IsADirectoryError:
        raise SceneError([f"{path} is a directory, not a scene file"], str(path)) from None
    except UnicodeDecodeError as exc:
        raise SceneError([f"not UTF-8 text (TOML files are UTF-8): {exc.reason} at byte {exc.start}"], str(path)) from None
    except OSError as exc:
        raise SceneError([f"cannot read: {exc.strerror or exc}"], str(path)) from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError([f"not valid TOML: {exc}"], str(path)) from None


def parse_override(text: str) -> tuple[list[str], Any]:
    """``section.key=value`` -> (["section", "key"], value); the value is read as TOML."""
    if "=" not in text:
        raise SceneError([f"{text!r}: expected section.key=value"], "--set")
    key, raw = text.split("=", 1)
    path = key.strip().split(".")
    if not all(p.isidentifier() for p in path):
        raise SceneError([f"--set {text!r}: {key!r} is not a dotted field name"], "--set")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # bare words such as none or overdamped
    return path, value


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    data = copy.deepcopy(data)
    for text in overrides:
        path, value = parse_override(text)
        node = data
        for part in path[:-1]:
            if not isinstance(node.setdefault(part, {}), dict):
                raise SceneError([f"--set {text!r}: {part!r} is not a section"], "--set")
            node = node[part]
        node[path[-1]] = value
    return data


def load_scene(path: str | Path | None = None, overrides: list[str] | None = None) -> Scene:
    """Read a TOML scene (or the bundled default) and apply ``--set`` overrides."""
    source = str(path) if path else "default scene"
    data = read_scene_dict(path or DEFAULT_SCENE)
    data = resolve_scene_paths(data, Path(path).parent if path else Path.cwd())
    data = apply_overrides(data, overrides or [])
    data = resolve_scene_paths(data, Path.cwd())  # a path given with --set: relative to here
    try:
        return scene_from_dict(data, source)
    except SceneError as exc:  # a problem of a field given with --set names the override, not only the file
        given = {".".join(parse_override(o)[0]) for o in overrides or []}
        ours = [p.split(" ", 1)[0].rstrip(":") in given for p in exc.problems]
        if not any(ours):
            raise
        where = f"--set on {source}" if all(ours) else f"{source} and its --set"
        raise SceneError(exc.problems, where) from None
