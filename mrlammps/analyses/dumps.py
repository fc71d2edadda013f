"""Reading a run's per-atom dumps with MDAnalysis (positions, forces, dipoles, stress/atom).

The deck dumps unscaled x y z (MDAnalysis 2.11 mishandles scaled coordinates with a
nonzero box origin and image unwrapping in tilted boxes; docs/lammps-notes.md) at %.12g, in
reduced units (length d), with each frame's simulated time as ``ITEM: TIME`` (``dump_modify
time yes``) in the run's reduced time unit t_u (summary.json ``units.time_s``). OVITO reads
that time as its "Time" attribute; MDAnalysis 2.11's own LAMMPSDUMP reader cannot parse the
item, so ``DumpReader`` and ``DumpParser`` here are MDAnalysis's reader and topology parser
that also read it (and the radius column as ``atoms.radii``). Per-atom stress from `compute
stress/atom NULL pair` is minus the per-atom pressure tensor times volume, symmetric, in
LAMMPS's order xx yy zz xy xz yz.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import MDAnalysis as mda
import numpy as np
import pandas as pd
from MDAnalysis.coordinates.LAMMPS import DumpReader as MDADumpReader
from MDAnalysis.core.topologyattrs import Radii
from MDAnalysis.lib import util
from MDAnalysis.lib.mdamath import box_volume
from MDAnalysis.topology.LAMMPSParser import LammpsDumpParser

from mrlammps.record.files import DUMP_FILE, TIMESERIES_CSV, TIMESERIES_PARQUET
from mrlammps.record.run_record import RunRecord, read_timeseries

STRESS_COLUMNS = [f"c_atom_stress[{k}]" for k in range(1, 7)]
COMPONENTS = ("xx", "yy", "zz", "xy", "xz", "yz")
TIME_ITEM = "ITEM: TIME"  # LAMMPS writes it before ITEM: TIMESTEP (dump_modify time yes)


def _time_item_lines(path) -> int:
    """2 if the dump's frames start with ``ITEM: TIME`` and its value, else 0."""
    with util.anyopen(path) as fh:
        return 2 if fh.readline().strip() == TIME_ITEM else 0


class DumpReader(MDADumpReader):
    """MDAnalysis's LAMMPS dump reader, for dumps with or without ``ITEM: TIME``. With it,
    ``ts.time`` is that time times ``time_unit_s`` (seconds per LAMMPS time unit: the run's
    t_u) and ``u.trajectory.units["time"]`` is "s"; without ``time_unit_s``, the dump's own
    time and unit "lj". ``ts.data["lammps_time"]`` keeps the dump's value. Without the item,
    MDAnalysis's behaviour (time = step x dt). Not registered as a format: pass the class,
    ``mda.Universe(path, topology_format=DumpParser, format=DumpReader, time_unit_s=...)``."""

    def __init__(self, filename, time_unit_s: float | None = None, **kwargs):
        self._time_unit_s = time_unit_s
        self._time_lines = _time_item_lines(filename)
        super().__init__(filename, **kwargs)
        if self._time_lines:
            self.units = {**self.units, "time": "s" if time_unit_s else "lj"}

    @property
    @util.cached("n_atoms")
    def n_atoms(self):
        with util.anyopen(self.filename) as fh:
            lines = [fh.readline() for _ in range(4 + _time_item_lines(self.filename))]
        return int(lines[-1])

    @property
    @util.cached("n_frames")
    def n_frames(self):
        lines_per_frame = self.n_atoms + 9 + self._time_lines  # MDAnalysis's count, plus ITEM: TIME
        offsets = []
        with util.anyopen(self.filename) as fh:
            counter = 0
            while True:
                if not counter % lines_per_frame:
                    offsets.append(fh.tell())
                if not fh.readline():
                    break
                counter += 1
        self._offsets = offsets[:-1]  # the last is the end of the file
        return len(self._offsets)

    def _read_next_timestep(self):
        time = None
        if self._time_lines and self.ts.frame + 1 < len(self):
            self._file.readline()  # ITEM: TIME
            time = float(self._file.readline())
        ts = super()._read_next_timestep()
        if time is not None:
            ts.data["lammps_time"] = time
            ts.data["time"] = time * (self._time_unit_s or 1.0)
        return ts


class DumpParser(LammpsDumpParser):
    """MDAnalysis's LAMMPS dump topology parser, for dumps with or without ``ITEM: TIME``,
    adding the radius column (if any) as ``atoms.radii``. Not registered as a format."""

    def parse(self, **kwargs):
        with util.anyopen(self.filename) as fh:
            head = [fh.readline() for _ in range(4 + _time_item_lines(self.filename))]
            n = int(head[-1])
            head = head[-4:] + [fh.readline() for _ in range(5)]  # without the time item
            columns = head[-1].split()[2:]
            rows = [fh.readline() for _ in range(n)]
        first = util.NamedStream(io.StringIO("".join(head + rows)), str(self.filename))
        with LammpsDumpParser(first) as parser:
            top = parser.parse(**kwargs)
        if "radius" in columns:
            data = np.loadtxt(rows, usecols=[columns.index("id"), columns.index("radius")], ndmin=2)
            top.add_TopologyAttr(Radii(data[np.argsort(data[:, 0]), 1]))  # by id, as the atoms
        return top


def open_dump(run_dir: str | Path):
    """MDAnalysis Universe of the run's dump (``DumpReader``, ``DumpParser``), extra per-atom
    columns in ``ts.data``.

    Lengths are in the dump's reduced unit, the particle diameter d (positions, box,
    ``atoms.radii``: 0.5 for the run's spheres). ``ts.time`` is in seconds, the frame's
    simulated time: the dump's ``ITEM: TIME`` times the run's t_u (summary.json), or, for a
    dump written before it carried the time, from the run's time series (the adaptive step
    makes it no multiple of the step); ``dt`` is set to the run's first MD time step in s
    (``u.trajectory.units["time"] == "s"``; note that MDAnalysis's ``totaltime`` assumes dt
    is the frame spacing and is not meaningful here). A dump without a summary.json beside
    it: its own time in t_u (unit "lj"), or without the item dt = 1 and time unit "step"
    (ts.time = the step number). MDAnalysis's warnings about guessed masses and a missing dt
    are caught here, locally."""

    run_dir = Path(run_dir)
    path = run_dir / DUMP_FILE
    if not path.exists():
        raise FileNotFoundError(f"{path}: this run wrote no dump (run.dump_frames = 0?)")
    record = RunRecord.load(run_dir) if RunRecord.exists(run_dir) else None
    dt_s = record.dt_s if record is not None else None
    time_unit_s = record.units.time_s if record is not None else None
    with warnings.catch_warnings():
        # masses are guessed (1.0) and never used; every other warning still shows
        warnings.filterwarnings("ignore", message="Guessed all Masses", category=UserWarning)
        u = mda.Universe(str(path), topology_format=DumpParser, format=DumpReader, additional_columns=True,
                         dt=dt_s if dt_s is not None else 1.0, time_unit_s=time_unit_s)
    if u.trajectory.units["time"] in ("s", "lj"):  # the dump's own time
        return u
    # a dict of this reader's own: MDAnalysis's class-level units must stay as they are
    u.trajectory.units = {**u.trajectory.units, "time": "s" if dt_s is not None else "step"}
    if dt_s is not None and ((run_dir / TIMESERIES_CSV).exists() or (run_dir / TIMESERIES_PARQUET).exists()):
        # A dump without its time: each frame's time from the time series (every frame is a
        # sample), as a transformation of each frame.
        time_of = step_times_s(run_dir)

        def _frame_time(ts):
            ts.time = time_of(int(ts.data["step"]))
            return ts

        u.trajectory.add_transformations(_frame_time)
    return u


def dump_frame_count(path: str | Path) -> tuple[int, int]:
    """(whole frames, frames begun) of a LAMMPS text dump: a frame is whole when its header
    and all its atom lines are there (a run killed or a disk filled while LAMMPS wrote it
    leaves the last one begun, not whole; MDAnalysis then reads the whole ones only)."""
    whole = begun = 0
    with open(path, "rb") as fh:
        line = fh.readline()
        while line:
            if not line.startswith(b"ITEM: TIMESTEP"):
                line = fh.readline()
                continue
            begun += 1
            header = [fh.readline() for _ in range(8)]  # step, NUMBER OF ATOMS, n, BOX x4, ATOMS
            try:
                n = int(header[2])
            except (ValueError, IndexError):
                return whole, begun
            if not header[7].startswith(b"ITEM: ATOMS"):
                return whole, begun
            rows = 0
            while rows < n and (row := fh.readline()) and row.endswith(b"\n") and not row.startswith(b"ITEM:"):
                rows += 1
            if rows < n:
                return whole, begun
            whole += 1
            line = fh.readline()
    return whole, begun


def truncation_note(run_dir: str | Path) -> str | None:
    """One line when the run's dump ends within a frame (how many whole frames are read), or None."""
    path = Path(run_dir) / DUMP_FILE
    whole, begun = dump_frame_count(path)
    if begun <= whole:
        return None
    return (f"{path} was cut short within frame {begun} (a killed run or a full disk?): only its {whole} whole "
            f"frame(s) are read")


def step_times_s(run_dir: str | Path):
    """step -> simulated time (s) of a run. With the adaptive time step (mrlammps.engine.stepping)
    time is not step x dt: every dump frame falls on a sample, whose time the time series
    records, so this interpolates the run's (step, time_s) samples (exact on them)."""
    run_dir = Path(run_dir)

    try:
        ts = read_timeseries(run_dir)
        steps, times = ts["step"].to_numpy(dtype=float), ts["time_s"].to_numpy(dtype=float)
    except (FileNotFoundError, KeyError, ValueError):
        steps = times = np.zeros(0)
    if len(steps) >= 2:
        return lambda step: float(np.interp(float(step), steps, times))
    dt_s = RunRecord.load(run_dir).dt_s
    return lambda step: float(step) * dt_s


def step_dt_s(run_dir: str | Path):
    """step -> the time step (s) of the step that ended there: the sample's `dt_s` column
    (the adaptive step changes dt between samples), else the run's fixed dt."""
    run_dir = Path(run_dir)

    fixed = RunRecord.load(run_dir).dt_s
    try:
        ts = read_timeseries(run_dir)
        table = dict(zip(ts["step"].astype(int), ts["dt_s"].astype(float)))
    except (FileNotFoundError, KeyError, ValueError):
        table = {}
    return lambda step: table.get(int(step), fixed)


def step_strain_increment(run_dir: str | Path, protocol):
    """step -> the strain the box gained in the step that ended there (the one-step tilt lag,
    docs/lammps-notes.md): under stress control the controller's rate of the sample
    (`strain_rate_per_s`) times its dt, since the scene's shear.rate_per_s is only the cap;
    else the imposed protocol's (``protocol``: scene.stages.Protocol) over the step's dt."""
    run_dir = Path(run_dir)
    dt_of, time_of = step_dt_s(run_dir), step_times_s(run_dir)
    rates = None
    if protocol.scene.shear.mode == "stress":  # (an oscillatory series' rate column is the imposed one)
        try:
            ts = read_timeseries(run_dir)
            rates = dict(zip(ts["step"].astype(int), ts["strain_rate_per_s"].astype(float)))
        except (FileNotFoundError, KeyError, ValueError):
            rates = None

    def increment(step: int) -> float:
        if rates is not None:
            # a frame is always on a sample; elsewhere the nearest earlier sample's rate
            rate = rates.get(int(step))
            if rate is None:
                earlier = [s for s in rates if s <= step]
                rate = rates[max(earlier)] if earlier else 0.0
            return rate * dt_of(step)
        return protocol.strain_increment(time_of(step), dt_of(step))

    return increment


def per_atom_stress_totals(run_dir: str | Path) -> pd.DataFrame:
    """Per frame: -(sum over atoms of stress/atom) / V, in Pa, i.e. the symmetric pair
    virial W (xx yy zz xy xz yz; xy/xz/yz as LAMMPS tallies them: sum dx Fy, dx Fz, dy Fz)."""

    run_dir = Path(run_dir)
    units = RunRecord.load(run_dir).units
    time_of = step_times_s(run_dir)
    u = open_dump(run_dir)
    rows = []
    for ts in u.trajectory:
        volume = box_volume(ts.dimensions)
        sums = [float(np.sum(ts.data[col])) for col in STRESS_COLUMNS]
        row = {"step": int(ts.data["step"]), "time_s": time_of(int(ts.data["step"]))}
        row.update({f"W_{c}_Pa": -units.per_atom_stress_to_Pa(s, volume) for c, s in zip(COMPONENTS, sums)})
        rows.append(row)
    return pd.DataFrame(rows)


def iter_frames(path: str | Path):
    """Frames of a LAMMPS text dump at full precision: (step, box_lines, columns, float64
    array sorted by atom id). MDAnalysis keeps positions in float32, too coarse to tell
    identical runs from nearly identical ones."""
    with open(path) as fh:
        while True:
            line = fh.readline()
            if not line:
                return
            if not line.startswith("ITEM: TIMESTEP"):
                continue
            step = int(fh.readline())
            fh.readline()  # ITEM: NUMBER OF ATOMS
            n = int(fh.readline())
            box = [fh.readline() for _ in range(4)]
            columns = fh.readline().split()[2:]
            data = np.loadtxt(fh, max_rows=n, ndmin=2)
            if "id" in columns:
                data = data[np.argsort(data[:, columns.index("id")])]
            yield step, box, columns, data
