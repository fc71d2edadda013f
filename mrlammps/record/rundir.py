"""The run directory as a place: one run per directory, one writer at a time (the lock),
what an overwrite may delete, and the run's own copy of its resolved scene and user files."""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
from pathlib import Path

from mrlammps import __version__
from mrlammps.record.files import (
    CHECKPOINT_FILE,
    DECK_FILE,
    DUMP_FILE,
    FILE_LIST,
    LISSAJOUS_FILE,
    LOG_FILE,
    OSCILLATORY_FILE,
    PLUGIN_COPY,
    RESTART_FILES,
    SCENE_FILE,
    SNAPSHOT_PREFIX,
    STRUCTURE_PLOT_FILE,
    STRUCTURE_SUMMARY_FILE,
    STRUCTURE_TABLE_FILE,
    SUMMARY_FILE,
    SWEEP_MANIFEST,
    TIMESERIES_CSV,
    TIMESERIES_PARQUET,
    VDW_TABLE_FILE,
    atomic_write_json,
    atomic_write_text,
)
from mrlammps.scene.schema import Scene
from mrlammps.scene.tomlio import dumps_toml

RUN_LOCK = ".run.lock"  # held (flock) by the process writing into a run directory


# What a run leaves (besides its deck): any of these means the directory holds a run.
RUN_MARKERS = (SUMMARY_FILE, TIMESERIES_CSV, TIMESERIES_PARQUET, LOG_FILE, DUMP_FILE)


# The user's files a scene reads (a measured magnetization curve, a list of diameters) are
# copied into the run directory and its resolved scene names the copies: the run directory
# alone reproduces the run, even after the user's CSV is moved or edited (its sha256, not
# its path, keys the scene: Scene.content_hash).
USER_FILE_COPIES = {("field", "magnetization_table"): "magnetization_table.csv",
                    ("material", "size_distribution", "diameters_csv"): "diameters.csv"}


MAGNETIZATION_TABLE_COPY = USER_FILE_COPIES[("field", "magnetization_table")]


DECK_FILES = (DECK_FILE, VDW_TABLE_FILE, SCENE_FILE, PLUGIN_COPY, *USER_FILE_COPIES.values())


# Every name the package writes into a run directory: the deck and scene, the run's files,
# the analyses' (snapshot_<step>.png too). A directory's file list (FILE_LIST) records which
# of them the package did write there; only those are ever deleted.
RUN_FILES = (*DECK_FILES, *RUN_MARKERS, STRUCTURE_SUMMARY_FILE, STRUCTURE_TABLE_FILE, STRUCTURE_PLOT_FILE,
             OSCILLATORY_FILE, LISSAJOUS_FILE, CHECKPOINT_FILE, *RESTART_FILES)


# Before the file lists (a run directory without FILE_LIST): --overwrite empties a directory
# only if it holds nothing but these kinds of file (the earlier rule, kept for those runs).
OWN_SUFFIXES = {".restart", ".lammps", ".lammpstrj", ".table", ".toml", ".csv", ".parquet", ".json", ".png", ".tmp", ".lock"}


class RunDirectoryError(ValueError):
    """The run directory cannot take this run: it holds another run (and overwriting was not
    asked for), another process is writing into it, or it holds files mrlammps did not write."""


def _is_run_file(name: str) -> bool:
    return name in RUN_FILES or (name.startswith(SNAPSHOT_PREFIX) and name.endswith(".png"))


def written_files(run_dir: str | Path) -> set[str] | None:
    """The names the package wrote into ``run_dir`` (its FILE_LIST), or None when it has no
    list: nothing written yet, or a run directory from before the lists. A damaged list is
    refused (RunDirectoryError): nothing there can be told apart any more."""
    path = Path(run_dir) / FILE_LIST
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError, UnicodeDecodeError):
        data = None
    if not isinstance(data, dict) or not isinstance(data.get("files"), list):
        raise RunDirectoryError(f"{path} (the list of the files mrlammps wrote there) is damaged; "
                                "move the files you want to keep away and delete the directory, or use another one")
    return {str(n) for n in data["files"]}


def _known_files(run_dir: Path) -> set[str]:
    """What the package wrote into ``run_dir``: its list, or for a run from before the lists
    the RUN_FILES names present (nothing for a directory that holds no run)."""
    listed = written_files(run_dir)
    if listed is not None:
        return listed
    if not holds_run(run_dir):
        return set()
    return {p.name for p in run_dir.iterdir() if p.is_file() and _is_run_file(p.name)}


def claim_files(run_dir: str | Path, names) -> None:
    """Record in ``run_dir``'s file list that the package writes ``names`` there (before it
    writes them, so a crash half-way leaves them listed). A name that exists and was not
    written by the package (the user's own scene.toml, a table of theirs) is refused
    (RunDirectoryError) and nothing is recorded: a run never replaces a user's file."""
    run_dir = Path(run_dir)
    names = [str(n) for n in names]
    known = _known_files(run_dir) if run_dir.is_dir() else set()
    foreign = sorted({n for n in names if n not in known and (run_dir / n).exists()})
    if foreign:
        raise RunDirectoryError(
            f"{run_dir} holds {', '.join(foreign)}, which mrlammps did not write and would replace; "
            "move it away or use another output directory")
    if set(names) <= known and (run_dir / FILE_LIST).exists():
        return
    run_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_json(run_dir / FILE_LIST, {"note": "files written here by mrlammps; --overwrite deletes only these",
                                            "files": sorted(known | set(names))})


def _holds_run_markers(run_dir: Path, listed: set[str] | None = None) -> bool:
    return any((run_dir / name).exists() for name in RUN_MARKERS if listed is None or name in listed)


def _written_by_mrlammps_before_file_lists(run_dir: Path) -> bool:
    """Whether a directory without a file list is a run mrlammps wrote before the lists: its
    deck carries the package's header, or its summary names the package in its provenance. A
    log.lammps, summary or time series of the user's own (an LAMMPS run of theirs) is not one."""
    try:
        with open(run_dir / DECK_FILE, encoding="utf-8", errors="replace") as fh:
            if fh.readline().startswith("# mrlammps "):
                return True
    except OSError:
        pass
    try:
        summary = json.loads((run_dir / SUMMARY_FILE).read_text())
    except (OSError, ValueError):
        return False
    provenance = summary.get("provenance") if isinstance(summary, dict) else None
    return isinstance(provenance, dict) and "mrlammps" in provenance


def holds_run(run_dir: str | Path) -> bool:
    """True if ``run_dir`` holds (part of) a run: a summary, a time series, a log or a dump
    written by the package (in a directory from before the file lists: any such file beside
    the package's deck or summary)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        return False
    listed = written_files(run_dir)
    if listed is None:
        return _holds_run_markers(run_dir) and _written_by_mrlammps_before_file_lists(run_dir)
    return _holds_run_markers(run_dir, listed)


def foreign_entries(run_dir: Path) -> list[str]:
    """Entries of ``run_dir`` that mrlammps does not write (folders, other kinds of file)."""
    return sorted(p.name for p in run_dir.iterdir()
                  if p.is_dir() or p.suffix not in OWN_SUFFIXES and p.name != RUN_LOCK)


_TEMPORARY = re.compile(r"^\.(?P<stem>.+)\.\d+(?P<suffix>\.[^.]+)$")  # files.atomic_write_*'s, left by a crash


def _temporary_of(name: str, listed: set[str]) -> bool:
    match = _TEMPORARY.match(name)
    if not match:
        return False
    stem, suffix = match["stem"], match["suffix"]
    return (suffix == ".tmp" and stem in listed) or f"{stem}{suffix}" in listed


def clear_run_dir(run_dir: str | Path, overwrite: bool) -> None:
    """Make ``run_dir`` ready for a new run or deck, so that nothing of an earlier one stays,
    deleting only what the package wrote there (its file list): a directory that holds a run
    is refused unless ``overwrite``; a bare deck (render) is replaced; every other file stays.
    A file a run would write that the package did not (the user's own scene.toml, log.lammps,
    ...) is refused (RunDirectoryError) before anything is written. A run directory from
    before the file lists, with ``overwrite``: emptied, only if everything in it is of the
    kinds mrlammps writes (OWN_SUFFIXES)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        return
    if (run_dir / SWEEP_MANIFEST).exists():  # a sweep's directory holds its runs under runs/, never one beside
        raise RunDirectoryError(f"{run_dir} holds a sweep ({SWEEP_MANIFEST}): a run goes in a directory of its own; "
                                "use another output directory")
    listed = written_files(run_dir)
    if holds_run(run_dir) and not overwrite:
        raise RunDirectoryError(f"{run_dir} already holds a run; use --overwrite (overwrite=True) "
                                "to replace it, or another output directory")
    if listed is None and holds_run(run_dir):  # a run from before the file lists: the earlier rule
        foreign = foreign_entries(run_dir)
        if foreign:
            raise RunDirectoryError(
                f"{run_dir} holds a run and files mrlammps did not write ({', '.join(foreign[:5])}); "
                "--overwrite empties a run directory, so move those away or use another output directory"
            )
        for child in run_dir.iterdir():
            if child.name != RUN_LOCK:
                child.unlink()
        return
    for child in run_dir.iterdir():
        if child.is_file() and (child.name in (listed or ()) or _temporary_of(child.name, listed or set())):
            child.unlink()
    (run_dir / FILE_LIST).unlink(missing_ok=True)
    # the names a run writes, except the user-file copies (a scene may name the user's own
    # table right there; prepare claims the copies it makes)
    copies = set(USER_FILE_COPIES.values())
    left = sorted(n for n in RUN_FILES if n not in copies and (run_dir / n).exists())
    if left:
        raise RunDirectoryError(
            f"{run_dir} holds {', '.join(left)}, which mrlammps did not write and a run would replace; "
            "move it away or use another output directory")


# A launcher that holds a run directory's lock and starts the run in child processes (mpirun)
# names the directory here; the children write into it under the launcher's lock.
LOCK_HELD_BY_PARENT = "MRLAMMPS_RUN_DIR_LOCKED"
_HELD: dict[Path, int] = {}  # run directories this process holds the lock of -> nesting depth


def _open_locked(run_dir: Path, wait: bool):
    """The run directory's lock file, open and flocked by this process. The file at the path
    must still be the one locked (a releasing holder unlinks it): else open it again."""
    path = run_dir / RUN_LOCK
    while True:
        fh = open(path, "a+")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "?"
            fh.close()
            raise RunDirectoryError(f"another mrlammps process (pid {holder}) is writing into {run_dir}; "
                                    "wait for it to finish or use another output directory") from None
        try:
            same = os.fstat(fh.fileno()).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fh
        fh.close()


def lock_is_held(run_dir: str | Path) -> bool | None:
    """Whether some process holds ``run_dir``'s lock (a run or a sweep's worker is writing into
    it), read from the kernel's table of locks (/proc/locks) without taking it: True or
    False; None where that table cannot be read (not Linux)."""
    try:
        info = (Path(run_dir) / RUN_LOCK).stat()
    except OSError:
        return False
    try:
        table = Path("/proc/locks").read_text()
    except OSError:
        return None
    for line in table.splitlines():
        fields = line.split()
        # "1: FLOCK  ADVISORY  WRITE 2426 fe:00:5457700 0 EOF"; a waiter's line has "->" after the number
        if len(fields) < 6 or fields[1] != "FLOCK":
            continue
        try:
            major, minor, inode = fields[5].split(":")
            if int(inode) == info.st_ino and os.makedev(int(major, 16), int(minor, 16)) == info.st_dev:
                return True
        except ValueError:
            continue
    return False


@contextlib.contextmanager
def run_dir_lock(run_dir: str | Path, *, wait: bool = False):
    """The one lock of a run directory (created if needed), held while a run, a render or a
    sweep's worker writes into it: a second process is refused at once (``wait``: waits for
    it instead). Re-entrant within a process; released by the OS if the process dies; the
    lock file is removed when released, so a finished run leaves none behind."""
    run_dir = Path(run_dir)
    key = run_dir.resolve() if run_dir.exists() else run_dir.absolute()
    if key in _HELD or os.environ.get(LOCK_HELD_BY_PARENT) == str(key):
        _HELD[key] = _HELD.get(key, 0) + 1
        try:
            yield run_dir
        finally:
            _HELD[key] -= 1
            if not _HELD[key]:
                del _HELD[key]
        return
    created = not run_dir.exists()
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        fh = _open_locked(run_dir, wait)
    except OSError as exc:
        raise RunDirectoryError(f"cannot write into {run_dir}: {exc.strerror or exc}") from None
    key = run_dir.resolve()
    _HELD[key] = 1
    try:
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        try:
            yield run_dir
        except BaseException:
            if created and [p.name for p in run_dir.iterdir()] == [RUN_LOCK]:  # refused before writing
                (run_dir / RUN_LOCK).unlink()
                fh.close()
                run_dir.rmdir()
            raise
    finally:
        del _HELD[key]
        if not fh.closed:
            with contextlib.suppress(FileNotFoundError):
                (run_dir / RUN_LOCK).unlink()  # still holding it: a waiter re-opens the new file
            fh.close()
            if created:
                with contextlib.suppress(OSError):
                    run_dir.rmdir()  # made here and nothing written (a run refused by a child rank)


def _user_files(scene: Scene):
    """(resolved scene data, [(node, key, source, copy name)]) of the user files a scene reads."""
    resolved, found = scene.resolved(), []
    for (*sections, key), name in USER_FILE_COPIES.items():
        node = resolved
        for section in sections:
            node = node.get(section) if isinstance(node, dict) else None
        source = node.get(key) if isinstance(node, dict) else None
        if source is not None:
            found.append((node, key, ".".join((*sections, key)), source, name))
    return resolved, found


def resolved_scene_files(scene: Scene, run_dir: Path) -> list[str]:
    """The names write_resolved_scene writes into ``run_dir``: scene.toml and the copies of
    the user's files (none for a file that already lies there under the copy's name: the
    user's own, kept and named by the resolved scene)."""
    _, found = _user_files(scene)
    return [SCENE_FILE] + [name for _, _, _, source, name in found
                           if Path(source).resolve() != (Path(run_dir) / name).resolve()]


def write_resolved_scene(scene: Scene, run_dir: Path) -> None:
    """The run's provenance: scene.toml with every field's value, and a copy of each user
    file it reads (USER_FILE_COPIES; the resolved scene names the copy, relative to itself).
    Each name is claimed first (claim_files): a user's file is never replaced."""
    claim_files(run_dir, resolved_scene_files(scene, run_dir))
    resolved, found = _user_files(scene)
    header = f"resolved scene (mrlammps {__version__})"
    for node, key, field, source, name in found:
        copy = run_dir / name
        node[key] = name
        if Path(source).resolve() == copy.resolve():  # the user's own file, lying here: kept, never listed
            header += f"; {field}: the user's {name} in this directory"
            continue
        atomic_write_text(copy, Path(source).read_text())
        header += f"; {field} copied from {str(source)!r}"  # repr: one line, whatever the path
    atomic_write_text(run_dir / SCENE_FILE, dumps_toml(resolved, header=header))
