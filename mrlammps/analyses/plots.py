"""Figures where people look rather than read (matplotlib, PNG, headless).

A sweep figure never merges runs that differ in a field it was not told to average: every
varying field other than x (and the averaged ones, the seeds by default) makes its own
curve, or its own panel when a ``group`` field is chosen for the curves. Axis labels are
words with units (``label``), and a caption under the axes states the fixed conditions,
what was averaged and what the error bars mean.

That rule is ``split_runs``, and every command that aggregates runs (plot, the amplitude
sweep of oscillatory, flowcurve, the study report, optima, converge) takes its curves,
panels or rows from it: a field that varies between the runs and is not averaged on purpose
is split, never averaged. Fields zipped with x in the matrix (``[[zip]]``, such as the run
time of a fixed strain zipped with the rate) move along x: one axis, not a split.
"""

from __future__ import annotations

import difflib
import functools
import math
import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from mrlammps.record.results import window_drifts
from mrlammps.record.run_record import (
    RunRecord,
    read_structure_summary,
    read_timeseries,
)
from mrlammps.scene.load import load_scene
from mrlammps.scene.schema import PRESETS
from mrlammps.scene.tomlio import dotted_fields

# Scene fields: (short symbol for legends and captions, words for an axis, unit).
FIELDS: dict[str, tuple[str, str, str]] = {
    "friction.mu": ("mu", "friction coefficient mu", ""),
    "friction.spring": ("spring", "tangential spring", ""),
    "field.H_kA_per_m": ("H", "magnetic field strength H", "kA/m"),
    "field.magnetization": ("law", "magnetization law", ""),
    "field.multibody_correction": ("multibody", "multibody correction", ""),
    "shear.rate_per_s": ("rate", "shear rate", "1/s"),
    "system.volume_fraction": ("phi", "volume fraction phi", ""),
    "system.n_particles": ("N", "number of particles N", ""),
    "system.seed": ("seed", "random seed", ""),
    "run.time_s": ("t_run", "simulated time", "s"),
    "kinetics.rotation": ("rotation", "rotation", ""),
    "dipole.style": ("dipole", "dipole interaction", ""),
    "dipole.every_steps": ("dipole every", "dipole force every", "steps"),
    "material.preset": ("material", "material", ""),
    "material.diameter_m": ("d", "particle diameter d", "m"),
    "material.youngs_modulus_Pa": ("E", "Young's modulus E", "Pa"),
    "material.hamaker_J": ("A_H", "Hamaker constant", "J"),
    "fluid.viscosity_Pa_s": ("eta", "carrier viscosity eta", "Pa s"),
    "material.saturation_magnetization_A_per_m": ("Ms", "saturation magnetization Ms", "A/m"),
    "material.poisson_ratio": ("nu", "Poisson ratio nu", ""),
    "material.density_kg_per_m3": ("density", "particle density", "kg/m^3"),
    "field.initial_susceptibility": ("chi0", "initial susceptibility chi0", ""),
    "field.mutual_induction": ("induction", "mutual induction", ""),
    "friction.rolling_mu": ("mu_r", "rolling friction coefficient mu_r", ""),
    "dipole.cutoff_d": ("dipole cut-off", "dipole cut-off", "d"),
    "kinetics.normal_force_cap": ("c_cap", "normal-force cap c_cap", ""),
    "kinetics.mindlin_stiffness": ("k_t", "Mindlin stiffness", ""),
    "kinetics.rotational_drag_factor": ("rotational drag", "rotational drag / Stokes drag", ""),
    "system.box_aspect": ("box aspect", "box aspect ratio", ""),
}
# Fields a caption states in another unit than the scene's (a magnetization beside the field's
# strength in kA/m): (factor, unit). Axis labels keep the scene's unit, as their data do.
CAPTION_UNITS: dict[str, tuple[float, str]] = {"material.saturation_magnetization_A_per_m": (1e-3, "kA/m")}
# The conditions every caption states when they are fixed (in this order).
CAPTION_FIELDS = ("system.n_particles", "system.volume_fraction", "shear.rate_per_s", "field.H_kA_per_m",
                  "field.magnetization", "friction.mu", "friction.spring", "kinetics.rotation", "dipole.style",
                  "field.multibody_correction", "material.preset", "run.time_s")
# Fields that say how a run was recorded or named, not the physics a figure shows.
NOT_CONDITIONS = ("name", "system.seed", "run.dump_frames", "run.sample_every_steps", "run.max_time_s",
                  "run.target_sem_percent")


@functools.lru_cache(maxsize=1)
def _default_scene_fields() -> dict[str, Any]:
    return dotted_fields(load_scene().resolved())


def _reference_value(name: str, conditions: dict[str, Any]) -> Any:
    """What a field is when a scene does not set it: the preset's value for a material field
    of a preset the conditions name, else the default scene's."""
    section, _, key = name.partition(".")
    preset = PRESETS.get(conditions.get("material.preset"), {})
    if section == "material" and key in preset:
        return preset[key]
    return _default_scene_fields().get(name, _MISSING)


_MISSING = object()


def caption_conditions(conditions: dict[str, Any], skip=(), first=CAPTION_FIELDS) -> dict[str, Any]:
    """The fixed conditions a caption states: the ``first`` fields present, then every other
    single-valued field whose value is not the default scene's (a 3 d cut-off, the cap,
    mutual induction change what the figure shows), bookkeeping fields (NOT_CONDITIONS) and
    ``skip`` left out."""
    conditions = {k: _plain(v) for k, v in conditions.items()}

    def departs(name: str, value: Any) -> bool:
        if name in first or name in NOT_CONDITIONS or value is None:  # None: unset, as in the default
            return False
        if isinstance(value, list):  # the stages of a staged run, a box's aspect: stated when given
            return bool(value) and name in LIST_CONDITIONS
        if not isinstance(value, (str, int, float, bool)):
            return False
        ref = _reference_value(name, conditions)
        if isinstance(value, (int, float)) and isinstance(ref, (int, float)) and not isinstance(value, bool):
            return not np.isclose(float(value), float(ref), rtol=1e-12, atol=0.0)
        return ref is _MISSING or value != ref

    names = [k for k in first if k in conditions] + [k for k, v in conditions.items() if departs(k, v)]
    return {k: conditions[k] for k in names if k not in skip}


# List-valued fields a caption states when a scene gives them.
LIST_CONDITIONS = ("stages", "system.box_aspect")


def _plain(value: Any) -> Any:
    """A value as the scene file has it: numpy scalars (a results table's) as Python ones, a
    NaN (a field the table leaves empty) as None."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def _stages_text(stages: list[dict]) -> str:
    """'3 stages (H 171/0/171 kA/m, rate base/base/0 1/s)': each stage's field and rate, 'base'
    where a stage keeps the scene's."""
    def seq(key: str) -> str:
        return "/".join("base" if st.get(key) is None else f"{st[key]:g}" for st in stages)

    return f"{len(stages)} stages (H {seq('H_kA_per_m')} kA/m, rate {seq('rate_per_s')} 1/s)"


# Results columns; tau_<kind>_<part>_Pa and the unit suffixes are handled in ``label``.
COLUMNS: dict[str, str] = {
    "contact_number": "contact number z (contacts per sphere)",
    "wall_s": "wall time (s)",
    "steps_per_s": "speed (steps/s)",
    "structure_contact_number": "contact number z from the dumps (contacts per sphere)",
    "structure_mean_dip_deg": "mean dip angle of the clusters (deg)",
    "structure_thickness_d": "chain thickness (d)",
}
STRESS_KINDS = {"plate": "plate shear stress tau_plate", "paper": "shear stress by the paper's eq. 13, tau_paper",
                "xz": "shear stress tau_xz"}
UNIT_SUFFIXES = (("_kA_per_m", "kA/m"), ("_per_s", "1/s"), ("_Pa_s", "Pa s"), ("_Pa", "Pa"), ("_J", "J"),
                 ("_deg", "deg"), ("_ms", "ms"), ("_s", "s"), ("_m", "m"), ("_d", "d"))


def _with_unit(words: str, unit: str) -> str:
    return f"{words} ({unit})" if unit else words


def label(name: str) -> str:
    """Words with units for a scene field or a results column, e.g. friction.mu ->
    'friction coefficient mu', tau_plate_total_Pa -> 'plate shear stress tau_plate (Pa)'."""
    if name in FIELDS:
        _, words, unit = FIELDS[name]
        return _with_unit(words, unit)
    if name in COLUMNS:
        return COLUMNS[name]
    sem = name.endswith("_sem")
    base = name.removesuffix("_sem")
    parts = base.split("_")
    if len(parts) >= 4 and parts[0] == "tau" and parts[1] in STRESS_KINDS and base.endswith("_Pa"):
        part = "_".join(parts[2:-1])
        words = STRESS_KINDS[parts[1]] + ("" if part == "total" else f", {part.replace('_', ' ')} part")
        out = _with_unit(words, "Pa")
    else:
        out = base
        for suffix, unit in UNIT_SUFFIXES:
            if base.endswith(suffix) and len(base) > len(suffix):
                out = _with_unit(base.removesuffix(suffix).replace("_", " "), unit)
                break
        else:
            out = base.replace("_", " ") if "." not in base else base
    return f"standard error of {out}" if sem else out


def unknown_name(name: str, names, what: str = "column", where: str = "in the results") -> str:
    """One short line for a name that is not there: the nearest names (difflib), not the whole
    list of a table's columns."""
    names = [str(n) for n in names]
    near = difflib.get_close_matches(name, names, n=3, cutoff=0.6)
    if not near:  # a dotted field whose section is right: its neighbours in that section
        section = name.partition(".")[0] + "."
        near = [n for n in names if "." in name and n.startswith(section)][:3]
    hint = f"; did you mean {' or '.join(near)}?" if near else f" ({len(names)} names; `mrlammps results` lists them)"
    return f"no {what} {name!r} {where}{hint}"


def _fmt(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, float, np.integer, np.floating)):
        return f"{v:g}"
    return str(v)


def condition(name: str, value: Any) -> str:
    """'H = 34 kA/m', 'law = saturated': one field and its value, short ('unset' for a field
    the scene leaves to its default rule, never Python's None)."""
    if name == "stages" and isinstance(value, list):
        return _stages_text(value)
    if isinstance(value, list):
        value = ":".join(_fmt(v) for v in value)
    short, _, unit = FIELDS.get(name, (name, name, ""))
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return f"{short} unset"
    if name in CAPTION_UNITS and isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        factor, unit = CAPTION_UNITS[name]
        value = value * factor
    return f"{short} = {_fmt(value)}" + (f" {unit}" if unit else "")



def fixed_conditions(run_dirs: list[str | Path]) -> dict[str, Any]:
    """Scene fields (dotted) with the same value in every run's resolved scene.toml."""
    flat = []
    for d in run_dirs:
        data = RunRecord(Path(d)).scene_data
        if data:
            flat.append(dotted_fields(data))
    if not flat:
        return {}
    return {k: v for k, v in flat[0].items() if all(f.get(k) == v for f in flat[1:])}


# What else can tell runs of the same scene apart (summary["provenance"]): key, words.
PROVENANCE_NAMES = (("mpi_ranks", "MPI ranks"), ("integrator", "route"), ("mrlammps", "mrlammps"),
                    ("lammps_version", "LAMMPS"), ("deck_sha256", "deck"))


def differing_fields(rows: list[dict[str, Any]], skip=("name",)) -> list[str]:
    """The keys (in first-seen order) whose values are not the same in every row."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    return [k for k in keys if k not in skip and len({repr(r.get(k)) for r in rows}) > 1]


def label_rows(rows: list[dict[str, Any]], fields: list[str]) -> list[str]:
    """'mu = 0.2, H = 34 kA/m' per row: the ``fields`` (conditions) of each."""
    return [", ".join(condition(f, r.get(f)) for f in fields) for r in rows]


def run_labels(run_dirs: list[str | Path]) -> list[str]:
    """Names for runs shown together, by what differs between them: the scene fields whose
    values differ (from each run's scene.toml), else what the provenance says differs (MPI
    ranks, route, versions), else the directories' names; never a hash."""
    dirs = [Path(d) for d in run_dirs]
    scenes = [dotted_fields(RunRecord(d).scene_data) for d in dirs]
    fields = differing_fields(scenes)
    if fields:
        return label_rows(scenes, fields)
    provenance = []
    for d in dirs:
        try:
            provenance.append(RunRecord.load(d).summary.get("provenance") or {})
        except ValueError:
            provenance.append({})
    for key, words in PROVENANCE_NAMES:
        values = [p.get(key) for p in provenance]
        if len({repr(v) for v in values}) > 1:
            return [f"{words} = {v if key != 'deck_sha256' or v is None else str(v)[:8]}" for v in values]
    names = [d.name for d in dirs]
    return names if len(set(names)) == len(names) else [str(d) for d in dirs]


def subplots(*args, figsize=None, dpi=None, layout=None, **kwargs):
    """``plt.subplots`` without pyplot: a Figure of its own, outside pyplot's global figure
    registry, and no backend chosen here (that is the caller's; ``savefig`` writes PNG files
    with Agg whatever the backend). Returns (figure, axes) as ``plt.subplots`` does."""

    fig = Figure(figsize=figsize, dpi=dpi, layout=layout)
    return fig, fig.subplots(*args, **kwargs)


def figure_format_problem(out: str | Path) -> str | None:
    """Why matplotlib cannot write a figure to ``out`` (its suffix names no format it writes),
    or None: checked before any work, so that a wrong -o never ends a command in a traceback."""
    formats = Figure().canvas.get_supported_filetypes()
    suffix = Path(out).suffix.lower().lstrip(".")
    if suffix in formats:
        return None
    shown = ", ".join(f".{f}" for f in ("png", "pdf", "svg", "jpg") if f in formats)
    return (f"-o {out}: a figure is written as {shown} (or another format matplotlib writes: "
            f"{', '.join(sorted(formats))}); '{Path(out).suffix or 'no suffix'}' is none of them")


def save_figure(fig, out_png: str | Path, caption_lines: int = 0) -> Path:
    """Lay out ``fig`` (room for ``caption_lines`` of caption under the axes) and write it."""
    # leave room under the axes for a caption of this many lines (fig.text at the bottom)
    bottom = min(0.45, (caption_lines * 11 + 8) / (fig.get_figheight() * 72)) if caption_lines else 0.0
    fig.tight_layout(rect=(0, bottom, 1, 1))
    out_png = Path(out_png)
    fig.savefig(out_png, dpi=120)
    return out_png


@dataclass
class SweepFigure:
    """A sweep figure and what it shows: one entry of ``curves`` per drawn curve (its
    panel title and legend label), the fields averaged, and the caption printed under it."""

    figure: Any
    curves: list[tuple[str, str]] = field(default_factory=list)
    averaged: dict[str, int] = field(default_factory=dict)
    fixed: dict[str, Any] = field(default_factory=dict)
    error_bar: str = ""
    caption: str = ""
    caption_lines: int = 0  # as wrapped on the figure
    drifting: list[tuple[str, str, Any]] = field(default_factory=list)  # (panel, curve, x) of open markers


@dataclass
class Split:
    """How runs are grouped (``split_runs``): ``along``: x and the fields zipped with it (one
    axis); ``averaged``: the averaged fields that vary, with their number of values;
    ``split``: every other field that varies (its own curve, panel or row); ``fixed``: the
    dotted fields with one value."""

    along: list[str]
    averaged: dict[str, int]
    split: list[str]
    fixed: dict[str, Any]

    def caption(self) -> str:
        """What was averaged, and what moves with x, in words for a caption."""
        avg = ("averaged over " + ", ".join(f"{FIELDS.get(a, (a,))[0]}s ({n} values)" if a == "system.seed"
                                            else f"{a} ({n} values)" for a, n in self.averaged.items())
               if self.averaged else "nothing averaged (one run per point)")
        moving = [a for a in self.along[1:]]
        return avg + (f"; {', '.join(moving)} zipped with {self.along[0]} (moves with it)" if moving else "")


def zipped_with(field: str | None, zipped) -> list[str]:
    """The fields of ``zipped`` (groups of fields that vary together) zipped with ``field``."""
    return [f for g in zipped if field in g for f in g if f != field] if field else []


def split_runs(done: pd.DataFrame, x: str | None = None, *, zipped=(), average=("system.seed",)) -> Split:
    """The one rule of every aggregation over runs: among the dotted (scene field) columns of
    ``done`` (the runs aggregated), those with more than one value are averaged only when
    named in ``average``, move along x when they are x or zipped with it (``zipped``: the
    matrix's zip groups, lists of fields), and are split otherwise."""
    fields = [c for c in done.columns if "." in c]
    varying = [c for c in fields if done[c].astype(str).nunique() > 1]
    along = ([x] if x else []) + [f for f in zipped_with(x, zipped) if f in varying]
    averaged = {a: int(done[a].astype(str).nunique()) for a in average if a in varying and a not in along}
    split = [c for c in varying if c not in along and c not in averaged]
    # an averaged field zipped with a split one (a seed per field) is never averaged within a group
    for a in list(averaged):
        if any(f in split for f in zipped_with(a, zipped)):
            del averaged[a]
            split.append(a)
    fixed = {c: done[c].iloc[0] for c in fields if c not in varying and len(done)}
    return Split(along, averaged, split, fixed)


def _combo_label(fields: list[str], values) -> str:
    return ", ".join(condition(f, v) for f, v in zip(fields, values))


def _curve_points(cdata: pd.DataFrame, x: str, y: str, has_sem: bool, kinds: set) -> list[tuple]:
    """(x, mean y, error) per x value of one curve; adds (kind of error, runs) to ``kinds``."""
    rows = []
    for xv, g in cdata.groupby(x, sort=True, dropna=False):
        vals = g[y].to_numpy(dtype=float)
        if len(vals) > 1:  # spread between the averaged runs (seeds)
            err, kind = float(np.std(vals, ddof=1) / np.sqrt(len(vals))), "between"
        elif has_sem:
            err, kind = float(g[f"{y}_sem"].iloc[0]), "within"
        else:
            err, kind = np.nan, "none"
        kinds.add((kind, len(vals)))
        rows.append((xv, float(vals.mean()), err))
    return rows


def _drifts(rows: pd.DataFrame, y: str) -> bool:
    """Whether a run of ``rows`` is flagged not stationary in ``y`` (NaN: not measured)."""
    col = f"{y}_stationary"
    return col in rows.columns and bool(window_drifts(rows[col]).any())


def _error_bar_text(kinds: set) -> str:
    """What the error bars of a sweep figure are, from the kinds ``_curve_points`` saw."""
    if any(k == "between" for k, _ in kinds):
        ns = sorted({n for k, n in kinds if k == "between"})
        text = f"error bars: standard error of the mean between the {'/'.join(map(str, ns))} runs averaged per point"
        if any(k == "within" for k, _ in kinds):
            text += "; single runs: standard error within the run (integrated autocorrelation time)"
        return text
    if any(k == "within" for k, _ in kinds):
        return "error bars: standard error within each run (integrated autocorrelation time; one run per point)"
    return "no error bars (one run per point, no standard error for this column)"


def sweep_figure(
    table: pd.DataFrame, x: str, *, y: str = "tau_plate_total_Pa", group: str | None = None,
    average: tuple[str, ...] | list[str] = ("system.seed",), fixed: dict[str, Any] | None = None,
    zipped=(),
) -> SweepFigure:
    """y against x. Runs are averaged over the ``average`` fields only; every other field that
    varies between the completed runs makes its own curve (or, with ``group``, one curve per
    value of ``group`` and one panel per combination of the rest), except the fields zipped
    with x (``zipped``: the matrix's zip groups), which move along x (``split_runs``).
    ``fixed``: conditions shared by every run (``fixed_conditions``); the table's constant
    dotted columns are used too."""
    average = [a for a in average if a != x]
    for col in [x, y] + ([group] if group else []) + [a for a in average if a != "system.seed"]:
        if col not in table.columns:
            raise ValueError(unknown_name(col, table.columns))
    if group in average or group == x or group in zipped_with(x, zipped):
        raise ValueError(f"--group {group} is also the x axis, zipped with it, or an averaged field")
    done = table[table["status"] == "completed"]
    if done.empty:
        raise ValueError("no completed runs to plot")
    if not pd.api.types.is_numeric_dtype(pd.to_numeric(done[y], errors="coerce")) or \
            pd.to_numeric(done[y], errors="coerce").isna().all():
        raise ValueError(f"--y {y} is not a number column of the results (e.g. tau_plate_total_Pa)")
    rule = split_runs(done, x, zipped=zipped, average=average)
    varying = rule.along + list(rule.averaged) + rule.split
    split, averaged = rule.split, rule.averaged
    curve_fields = [group] if group else split
    panel_fields = [c for c in split if c not in curve_fields]
    conditions = dict(fixed or {})
    conditions.update(rule.fixed)
    shown = caption_conditions(conditions, skip=[x, *varying])

    panels = list(done.groupby(panel_fields, sort=True, dropna=False)) if panel_fields else [((), done)]
    ncols = min(3, len(panels))
    nrows = -(-len(panels) // ncols)
    fig, axs = subplots(nrows, ncols, figsize=(5.2 * ncols, 3.8 * nrows + 0.4), squeeze=False, sharey=True)
    has_sem = f"{y}_sem" in done.columns
    out = SweepFigure(fig, averaged=averaged, fixed=shown)
    kinds = set()
    for ax, (pkey, pdata) in zip(axs.flat, panels):
        pkey = pkey if isinstance(pkey, tuple) else (pkey,)
        title = _combo_label(panel_fields, pkey)
        curves = list(pdata.groupby(curve_fields, sort=True, dropna=False)) if curve_fields else [((), pdata)]
        for ckey, cdata in curves:
            ckey = ckey if isinstance(ckey, tuple) else (ckey,)
            xs, ms, es = zip(*_curve_points(cdata, x, y, has_sem, kinds))
            lab = _combo_label(curve_fields, ckey)
            drawn = ax.errorbar(xs, ms, yerr=es, marker="o", capsize=3, label=lab or None)
            out.curves.append((title, lab))
            # a point holding a run whose window drifts is no steady state: drawn open
            drift = [(xv, m) for xv, m in zip(xs, ms) if _drifts(cdata[cdata[x] == xv], y)]
            if drift:
                ax.plot(*zip(*drift), "o", mfc="white", mec=drawn.lines[0].get_color(), zorder=3)
                out.drifting.extend((title, lab, xv) for xv, _ in drift)
        ax.axhline(0, color="0.8", lw=0.8)
        ax.set_xlabel(label(x))
        if title:
            ax.set_title(title, fontsize=9)
        if curve_fields:
            ax.legend(fontsize=8)
    for ax in axs.flat[len(panels):]:
        ax.set_visible(False)
    for ax in axs[:, 0]:
        ax.set_ylabel(label(y))
    out.error_bar = _error_bar_text(kinds)
    avg_text = rule.caption()
    lines = ["fixed: " + (", ".join(condition(k, v) for k, v in shown.items()) or "-"), avg_text + "; " + out.error_bar]
    if out.drifting:
        lines.append(f"open markers ({len(out.drifting)}): a run in the point drifts over its averaging window "
                     "(not a steady state; its mean depends on the window)")
    # Characters per caption line: the figure's width (5.2 in per panel column) in 8 pt text,
    # about 4.6 pt per character, so no line runs past the right edge.
    wrapped = [w for line in lines for w in textwrap.wrap(line, width=int(5.2 * ncols * 72 / 4.6))]
    out.caption = "\n".join(lines)
    fig.text(0.01, 0.01, "\n".join(wrapped), fontsize=8, va="bottom", ha="left")
    out.caption_lines = len(wrapped)
    return out


def plot_sweep(
    table: pd.DataFrame, x: str, out_png: str | Path, *, group: str | None = None, y: str = "tau_plate_total_Pa",
    average: tuple[str, ...] | list[str] = ("system.seed",), fixed: dict[str, Any] | None = None,
    zipped=(),
) -> Path:
    """``sweep_figure`` saved as a PNG."""
    sf = sweep_figure(table, x, y=y, group=group, average=average, fixed=fixed, zipped=zipped)
    return save_figure(sf.figure, out_png, caption_lines=sf.caption_lines)


def plot_timeseries(
    run_dirs: list[str | Path], out_png: str | Path, *, column: str = "tau_plate_total_Pa", labels: list[str] | None = None
) -> Path:
    """Overlaid stress time series of several runs, each named by what differs between them
    (``run_labels``) unless ``labels`` are given; the averaging window is shaded."""

    fig, ax = subplots(figsize=(7, 4.2))
    labels = labels or run_labels(run_dirs)
    for k, run_dir in enumerate(run_dirs):
        ts = read_timeseries(run_dir)
        name = labels[k]
        ax.plot(ts["time_s"] * 1e3, ts[column], lw=1, label=name)
        window = RunRecord.load(run_dir).averaging_window_s
        if window and k == 0:
            ax.axvspan(window[0] * 1e3, window[1] * 1e3, color="0.93", zorder=0, label="averaging window")
    ax.set_xlabel("time t (ms)")
    ax.set_ylabel(label(column))
    ax.legend(fontsize=8)
    # what the runs share, under the axes (what differs is in the legend)
    shown = caption_conditions(fixed_conditions(run_dirs))
    lines = textwrap.wrap("fixed: " + (", ".join(condition(k, v) for k, v in shown.items()) or "-"),
                          width=int(7 * 72 / 4.6))
    fig.text(0.01, 0.01, "\n".join(lines), fontsize=8, va="bottom", ha="left")
    return save_figure(fig, out_png, caption_lines=len(lines))


def plot_split(run_dir: str | Path, out_png: str | Path, kind: str = "plate") -> Path:
    """One run's stress against time, split by contribution."""

    ts = read_timeseries(run_dir)
    fig, ax = subplots(figsize=(7, 4.2))
    for col in [c for c in ts.columns if c.startswith(f"tau_{kind}_")]:
        name = col.removeprefix(f"tau_{kind}_").removesuffix("_Pa")
        ax.plot(ts["time_s"] * 1e3, ts[col], lw=2 if name == "total" else 1, label=name)
    ax.set_xlabel("t (ms)")
    ax.set_ylabel(label(f"tau_{kind}_total_Pa").replace(" (Pa)", ", split by contribution (Pa)"))
    ax.legend(fontsize=8)
    return save_figure(fig, out_png)


def plot_stages(run_dir: str | Path, out_png: str | Path, kind: str = "plate") -> Path:
    """A staged run's stress against time, split by contribution, each stage marked with its
    rate and field and the window of its mean (summary.json "stages") shaded; the run's
    conditions in the caption."""

    run_dir = Path(run_dir)
    ts = read_timeseries(run_dir)
    record = RunRecord.load(run_dir)
    stages = record.summary.get("stages") or []
    fig, ax = subplots(figsize=(8, 4.6))
    for col in [c for c in ts.columns if c.startswith(f"tau_{kind}_")]:
        name = col.removeprefix(f"tau_{kind}_").removesuffix("_Pa")
        ax.plot(ts["time_s"] * 1e3, ts[col], lw=2 if name == "total" else 1, label=name)
    top = ax.get_ylim()[1]
    for st in stages:
        start, end = st["start_s"] * 1e3, st["end_s"] * 1e3
        if st["index"]:
            ax.axvline(start, color="0.4", lw=0.8, ls="--")
        ax.axvspan(st["window_s"][0] * 1e3, end, color="0.93", zorder=0,
                   label="stage means' windows" if st["index"] == 0 else None)
        ax.text(0.5 * (start + end), top, f"stage {st['index']}\n{st['rate_per_s']:g} 1/s\n{st['H_kA_per_m']:g} kA/m",
                ha="center", va="top", fontsize=7)
    ax.set_xlabel("time t (ms)")
    ax.set_ylabel(label(f"tau_{kind}_total_Pa").replace(" (Pa)", ", split by contribution (Pa)"))
    ax.legend(fontsize=7, loc="lower right")
    scene = record.scene
    caption = (f"N = {scene.system.n_particles}, phi = {scene.system.volume_fraction:g}, mu = {scene.friction.mu:g}, "
               f"d = {scene.material.diameter_m:g} m, Ms = {scene.material.saturation_magnetization_A_per_m / 1e3:g} kA/m "
               f"({scene.field.magnetization}), eta = {scene.fluid.viscosity_Pa_s:g} Pa s, rotation "
               f"{scene.kinetics.rotation}; seed {scene.system.seed}")
    fig.text(0.01, 0.01, caption, fontsize=7, ha="left", va="bottom")
    return save_figure(fig, out_png, caption_lines=1)


def plot_rdfs(run_dirs: list[str | Path], out_png: str | Path,
              labels: list[str] | None = None) -> tuple[Path | None, list[str]]:
    """Overlaid g(r) at the last time stored by `mrlammps analyze` in each run: (the figure,
    or None when no run has a g(r), and a note per run left out, saying why)."""
    labels = labels or run_labels(run_dirs)
    curves, notes = [], []
    for k, run_dir in enumerate(run_dirs):
        summary = read_structure_summary(run_dir) or {}
        g = summary.get("g_r", {})  # {} when no frame was analysed
        times = [key for key in g if key != "r_d"]
        if not times:  # the box was too small for its range (the summary says so)
            notes.append(f"{labels[k]}: {summary.get('g_r_note', 'no g(r) in its structure summary')}")
            continue
        curves.append((g["r_d"], g[times[-1]], f"{labels[k]} ({times[-1]})"))
    if not curves:
        return None, notes
    fig, ax = subplots(figsize=(6, 4.2))
    for r, g, label in curves:
        ax.plot(r, g, lw=1, label=label)
    ax.set_xlabel("r / d")
    ax.set_ylabel("g(r)")
    ax.legend(fontsize=8)
    return save_figure(fig, out_png), notes
