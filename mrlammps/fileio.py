"""The package's file writing: atomic replacement of a file and TOML (tomli-w writes,
tomllib reads). Every module that writes a run's or a sweep's files goes through here, so a
crash or a full disk leaves either the old file or the new one, never half of one."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Callable

import tomli_w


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


def _without_none(data: Any) -> Any:
    # TOML has no null: an absent key means "default".
    if isinstance(data, dict):
        return {k: _without_none(v) for k, v in data.items() if v is not None}
    return data


def dumps_toml(data: dict[str, Any], header: str = "") -> str:
    """TOML text of ``data`` (None values are left out), with an optional comment line on top."""
    return (f"# {header}\n" if header else "") + tomli_w.dumps(_without_none(data))


def toml_value(value: Any) -> str:
    """One value as TOML writes it, on one line (``--set section.key=<this>``)."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return tomli_w.dumps({"v": value}).split("=", 1)[1].strip()


def read_user_csv(path: str | Path, where: str, error: type[Exception]):
    """A user's CSV file (``#`` comments, spaces after commas) as a DataFrame with stripped
    column names; ``error(f"{where}: ...")``, one line, for a missing or unreadable file.
    ``where`` names the field or option that gave the path."""
    import pandas as pd  # noqa: PLC0415

    path = Path(path)
    if not path.is_file():
        raise error(f"{where}: no such file")
    try:
        frame = pd.read_csv(path, comment="#", skipinitialspace=True)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise error(f"{where}: not a readable CSV file ({exc})".replace("\n", " ")) from None
    frame.columns = [str(c).strip() for c in frame.columns]
    return frame
