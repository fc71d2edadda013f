"""Runs side by side: mean stresses with their difference and its significance, overlaid
time series and structure, and a frame-by-frame dump comparison for regression checks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from mrlammps.analyses.dumps import iter_frames
from mrlammps.record.files import TIMESERIES_CSV
from mrlammps.record.run_record import (
    RunRecord,
    read_structure_summary,
    read_timeseries,
)
from mrlammps.record.statistics import paired_series_difference

SIGNIFICANT_Z = 2.0  # |difference| > 2 standard errors of the difference
# ... and not negligible: a difference at or below round-off (ROUNDOFF_RTOL of the larger mean),
# or at or below NEGLIGIBLE_OF_OWN_ERROR of the larger of the two runs' own standard errors, is
# not significant whatever z says (runs of one seed on 1 and 2 MPI ranks agree to 1e-12, and
# their paired error is of that size too, so z is anything).
ROUNDOFF_RTOL = 1e-9
NEGLIGIBLE_OF_OWN_ERROR = 0.01


def significance(diff: float, z: float, means: tuple[float, float], sems: tuple[float, float]) -> tuple[bool, str]:
    """(significant, verdict in words) of a difference ``diff`` with z = diff / its error; see
    ROUNDOFF_RTOL and NEGLIGIBLE_OF_OWN_ERROR."""
    scale = max(abs(means[0]), abs(means[1]))
    own = max(sems)
    if abs(diff) <= ROUNDOFF_RTOL * scale:
        return False, f"negligible: at round-off (|diff| <= {ROUNDOFF_RTOL:g} x |mean|)"
    if math.isfinite(own) and abs(diff) <= NEGLIGIBLE_OF_OWN_ERROR * own:
        return False, f"negligible: below {NEGLIGIBLE_OF_OWN_ERROR:.0%} of the runs' own standard error"
    if abs(z) > SIGNIFICANT_Z:
        return True, f"significant (|z| > {SIGNIFICANT_Z:g})"
    return False, f"not significant (|z| <= {SIGNIFICANT_Z:g})"


def _summary(run_dir: Path) -> dict:
    return RunRecord.load(run_dir).summary


def _paired(run_a: Path, run_b: Path, name: str, sa: dict, sb: dict):
    """The difference's uncertainty from the difference series, for runs of the same seed
    (same initial configuration) with the same averaging window; None otherwise."""

    seed_a, seed_b = sa.get("provenance", {}).get("seed"), sb.get("provenance", {}).get("seed")
    if seed_a is None or seed_a != seed_b or sa.get("averaging_window_s") != sb.get("averaging_window_s"):
        return None
    try:
        ta, tb = read_timeseries(run_a), read_timeseries(run_b)
    except (FileNotFoundError, OSError):
        return None
    if name not in ta or name not in tb:
        return None
    return paired_series_difference(tb["time_s"], tb[name], ta["time_s"], ta[name], sa["averaging_window_s"][0])


def compare_means(run_dirs: list[str | Path]) -> pd.DataFrame:
    """One row per observable; for every run its mean and sem; for runs after the first,
    the difference from the first, its standard error and z = diff / error, and whether it is
    significant: |z| > 2 and more than round-off or 1 % of the runs' own error
    (``significance``), with the verdict in words. Runs of the same seed (same initial configuration) are paired: the error is
    that of the difference series (``paired_k`` True); otherwise the two errors are
    combined as independent."""
    summaries = [_summary(Path(d)) for d in run_dirs]
    # every run's observables, the reference's first: a reference that failed before its
    # window has none, and its rows must not vanish with it (NaN where a run has no value)
    names = list(dict.fromkeys(n for s in summaries for n in s.get("steady_state", {})))
    rows = []
    for name in names:
        row: dict[str, object] = {"observable": name}
        ref = summaries[0].get("steady_state", {}).get(name)
        for k, s in enumerate(summaries):
            stat = s.get("steady_state", {}).get(name)
            row[f"mean_{k}"] = stat["mean"] if stat else math.nan
            row[f"sem_{k}"] = stat["sem"] if stat else math.nan
            if k > 0 and stat and ref:
                paired = _paired(Path(run_dirs[0]), Path(run_dirs[k]), name, summaries[0], s)
                diff = stat["mean"] - ref["mean"]
                err = paired.sem if paired is not None else math.hypot(stat["sem"], ref["sem"])
                z = diff / err if err > 0 else (0.0 if diff == 0 else math.inf)
                row[f"diff_{k}"] = diff
                row[f"diff_sem_{k}"] = err
                row[f"paired_{k}"] = paired is not None
                row[f"z_{k}"] = z
                row[f"significant_{k}"], row[f"verdict_{k}"] = significance(
                    diff, z, (ref["mean"], stat["mean"]), (ref["sem"], stat["sem"]))
        rows.append(row)
    return pd.DataFrame(rows)


def compare_structure(run_dirs: list[str | Path]) -> pd.DataFrame | None:
    """Steady-state structure descriptors side by side (runs analysed with `mrlammps analyze`)."""
    tables = []
    for k, d in enumerate(run_dirs):
        structure = read_structure_summary(d)
        if structure is None:
            return None
        steady = structure["steady_state"]
        tables.append(pd.Series({n: v for n, v in steady.items() if isinstance(v, (int, float))}, name=f"run_{k}"))
    return pd.concat(tables, axis=1)


POSITIONS = ("x", "y", "z", "xu", "yu", "zu")
CHECKED = POSITIONS + ("fx", "fy", "fz")


def _cell(box: list[str]) -> np.ndarray:
    """The box's edge vectors as rows (a, b, c) from a dump's BOX BOUNDS lines (triclinic
    ``xy xz yz`` bounds, or an orthogonal box)."""
    rows = [[float(v) for v in line.split()] for line in box[1:4]]
    if "xy" not in box[0]:
        return np.diag([r[1] - r[0] for r in rows])
    (xlo_b, xhi_b, xy), (ylo_b, yhi_b, xz), (zlo, zhi, yz) = rows
    xlo, xhi = xlo_b - min(0.0, xy, xz, xy + xz), xhi_b - max(0.0, xy, xz, xy + xz)
    ylo, yhi = ylo_b - min(0.0, yz), yhi_b - max(0.0, yz)
    return np.array([[xhi - xlo, 0.0, 0.0], [xy, yhi - ylo, 0.0], [xz, yz, zhi - zlo]])


def _minimum_image(delta: np.ndarray, cell: np.ndarray) -> np.ndarray:
    """Position differences (N x 3) folded into the periodic cell: an atom on the boundary,
    wrapped to the other side in one run, is where it is in the other."""
    frac = delta @ np.linalg.inv(cell)
    return (frac - np.round(frac)) @ cell


def _match_by_position(pa: np.ndarray, pb: np.ndarray, cell: np.ndarray) -> np.ndarray | None:
    """order such that pb[order] is pa atom for atom (nearest periodic image, each atom of b
    used once), or None when the configurations are not the same (a match farther than 1e-6)."""

    inv = np.linalg.inv(cell)
    fa, fb = (pa @ inv) % 1.0, (pb @ inv) % 1.0
    dist, idx = cKDTree(fb % 1.0, boxsize=1.0 + 1e-12).query(fa % 1.0)
    if len(set(idx.tolist())) != len(idx) or not (dist < 1e-6).all():
        return None
    return idx


def compare_dumps(a: str | Path, b: str | Path, *, rtol: float = 1e-6, atol: float = 1e-9) -> dict:
    """'identical' (every number of every frame equal), 'equal within tolerance'
    (|x_a - x_b| <= atol + rtol |x_b| for positions and forces), or 'different', with the
    first frame and column that differ and the largest deviation.

    Atoms are matched by id when the first frames agree atom for atom; when the runs numbered
    their atoms otherwise (a run on 1 and one on 2 MPI ranks: ids are assigned per rank) they
    are matched by their initial positions (``matched`` says which). Positions are compared
    modulo the periodic box (minimum image), so an atom on the boundary, wrapped to the other
    side in one run, is not a difference of a box length. CompareError when a dump cannot be
    read (truncated or damaged)."""
    a, b = Path(a), Path(b)
    a = RunRecord(a).dump_path if a.is_dir() else a
    b = RunRecord(b).dump_path if b.is_dir() else b
    n_a = sum(1 for _ in _frames(a))  # both read to the end first: a truncated dump is an error, not a verdict
    n_b = sum(1 for _ in _frames(b))
    verdict, worst, first, frames = "identical", 0.0, None, 0
    order, matched = None, "by atom id"
    for fa, fb in zip(_frames(a), _frames(b), strict=False):
        frames += 1
        (step_a, box_a, cols_a, da), (step_b, box_b, cols_b, db) = fa, fb
        if step_a != step_b or cols_a != cols_b or da.shape != db.shape:
            return {"verdict": "different", "frames": frames,
                    "reason": f"frame {frames}: steps {step_a}/{step_b} or columns or atom counts differ"}
        checked = [c for c in CHECKED if c in cols_a]
        pos = [cols_a.index(c) for c in checked if c in POSITIONS]
        cell = _cell(box_a)
        if order is None:
            same = np.abs(_minimum_image(da[:, pos] - db[:, pos], cell)).max() <= atol + rtol * np.abs(db[:, pos]).max()
            order = np.arange(len(db))
            if not same and len(pos) == 3:
                found = _match_by_position(da[:, pos], db[:, pos], cell)
                if found is not None:
                    order, matched = found, "by their initial positions (the runs numbered their atoms otherwise)"
        db = db[order]
        if box_a != box_b or not np.array_equal(da[:, [cols_a.index(c) for c in checked]],
                                                db[:, [cols_a.index(c) for c in checked]]):
            idx = [cols_a.index(c) for c in checked]
            dev = np.abs(da[:, idx] - db[:, idx])
            if len(pos) == 3:
                dev[:, [idx.index(i) for i in pos]] = np.abs(_minimum_image(da[:, pos] - db[:, pos], cell))
            tol = atol + rtol * np.abs(db[:, idx])
            worst = max(worst, float(dev.max()))
            if (dev > tol).any():
                col = checked[int(np.argmax((dev - tol).max(axis=0)))]
                return {"verdict": "different", "frames": frames, "first_frame_step": step_a,
                        "column": col, "max_deviation": float(dev.max()), "matched": matched}
            if verdict == "identical":
                verdict, first = "equal within tolerance", step_a
    if n_a != n_b:
        return {"verdict": "different", "frames": frames, "reason": f"{n_a} frames vs {n_b}"}
    out = {"verdict": verdict, "frames": frames, "max_deviation": worst, "matched": matched}
    if first is not None:
        out["first_inexact_step"] = first
    return out


class CompareError(ValueError):
    """A run's files cannot be compared (a damaged time series or dump); one line."""


def _frames(path: Path):
    """``iter_frames`` of a dump, every frame holding as many atoms as the first (the
    package's runs never lose atoms): a truncated or damaged dump is a CompareError naming
    the file and the frame."""
    count, k = None, 0
    try:
        for frame in iter_frames(path):
            k += 1
            n = len(frame[3])
            if count is not None and n != count:
                raise CompareError(f"{path}: frame {k} holds {n} of {count} atoms: the dump is truncated "
                                   "(a run that died while writing it?)")
            count = n
            yield frame
    except (ValueError, IndexError) as exc:
        if isinstance(exc, CompareError):
            raise
        raise CompareError(f"{path}: frame {k + 1} cannot be read ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__}): "
                           "the dump is truncated or damaged") from None


def readable_timeseries(run_dirs: list[str | Path]) -> None:
    """CompareError (one line, naming the file) unless every run's time series can be read."""
    for d in run_dirs:
        try:
            ts = read_timeseries(d)
            # a row cut short (the file truncated): empty where every row before it has a value
            if len(ts) > 1 and (ts.iloc[-1].isna() & ts.iloc[:-1].notna().all()).any():
                raise ValueError(f"{Path(d) / TIMESERIES_CSV}: its last row is cut short (the file was truncated)")
        except (OSError, ValueError) as exc:
            text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise CompareError(f"{d}: its time series cannot be read ({text}): the run's files are damaged; "
                               "rerun it (--overwrite)") from None
