"""The paper's qualitative claims against the campaign's tables (issues 10 and 22): claims.csv.

    python examples/paper/claims.py --tables examples/paper/results -o examples/paper/results
    python examples/paper/claims.py --large SWEEP [SWEEP ...] [--medium SWEEP ...] [--fe3o4 SWEEP]
        [--variants SWEEP ...] [--rate-phi SWEEP ... | --rate SWEEP --phi SWEEP] [--long SWEEP ...]
        -o examples/paper/results/

A SWEEP is a sweep directory (results.csv, with structure_* columns after `mrlammps analyze`)
or a committed results table (`*_results.csv`); a condition the table has no column for is
read from the sweep's run directories, or for a table from its matrix (`campaign/<name>.toml`
or `confirm/<name>.toml` for `<name>_results.csv`). `--tables DIR` takes the committed tables
of DIR by their names. Any SWEEP may be written NAME=SWEEP to name the model its runs belong
to (e.g. `--large pei2020-literal=sweeps/literal-large`); otherwise the model is named by
what differs from the default model (`default`, `rotation-none`, `rolling`, `cap-10`,
`induction`, joined by `+`). `--large`, `--medium`, `--variants` and `--long` form one pool
(the friction studies); `--rate-phi` feeds claims 7-8 (its 10 % runs claim 7, its 100 1/s runs
claim 8; or `--rate` and `--phi`, one sweep each), `--fe3o4` claim 6.

One row per claim x model x stress component x field (x strain), each decided by the test
that fits its kind (mrlammps/studies/verdicts.py), with the seeds as replicates:
- claim 1 ("no dependence"): equivalence (TOST) of every mu against the lowest, margin +-5 %;
- claim 2 (a strong rise to an optimum): the 95 % intervals of the rise from mu 1.5 against the
  paper's "strong", taken as half its +102 % (STRONG, 51 %), and of the fall to the largest mu against 5 %; the optimum
  located by a parabola with a bootstrap over seeds, and the chance that a single run per mu
  shows such an optimum;
- claim 3: the tangential share within +-10 % at every mu (TOST), the magnetic part the largest
  at every mu (95 % bound above 0);
- claims 4-5 (structure): intervals of the plate fraction's lead, and of the thickness's and
  the dip's change against zero (shown) and 10 % (excluded);
- claim 6: the bow of a quadratic fit (Birge-scaled errors) within +-5 % of the mean;
- claims 7-8: the move of the optimum (bootstrap) where both curves have one.
A row resting on fewer than 3 seeds says "insufficient seeds", with what the test would say.
Stress components: plate = -W_zx (tau_plate), xz = -W_xz (tau_xz), paper = eq. 13 as the
package reads it (tau_paper), symmetric = (plate + xz) / 2 = -(W_xz + W_zx) / 2.
"""

from __future__ import annotations

import argparse
import csv
import math
from typing import NamedTuple
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from mrlammps import load_run
from mrlammps.record.results import window_drifts
from mrlammps.scene.load import read_scene_dict, resolve_scene_paths, scene_from_dict
from mrlammps.studies.matrix import load_matrix
from mrlammps.studies.verdicts import (
    EFFECT_LEVEL,
    EQUIVALENCE_LEVEL,
    MIN_SEEDS,
    bound_everywhere,
    effect_against_size,
    equivalence_of_interval,
    equivalence_to_reference,
    inside_everywhere,
    locate_optimum,
    mean_and_sem,
    mean_interval,
    optimum_against_margin,
    optimum_shift,
    pooled_relative_sd,
    quadratic_bow,
    relative_change,
    seed_correlation,
    single_run_chance,
)

HERE = Path(__file__).resolve().parent
MU, H, SEED = "friction.mu", "field.H_kA_per_m", "system.seed"
MS, PHI, RATE, TIME = ("material.saturation_magnetization_A_per_m", "system.volume_fraction", "shear.rate_per_s",
                       "run.time_s")
ROTATION, ROLLING, CAP, INDUCTION = ("kinetics.rotation", "friction.rolling_mu", "kinetics.normal_force_cap",
                                     "field.mutual_induction")
N_PARTICLES, AVERAGE_FROM = "system.n_particles", "run.average_from_s"
CONDITION_COLUMNS = (N_PARTICLES, H, MU, ROTATION, ROLLING, CAP, INDUCTION, RATE, TIME, AVERAGE_FROM, PHI, MS)

CLAIMS = [
    "1. the stress does not depend on mu for 0.2 <= mu <= 1.5",
    "2. above mu ~ 1.5 the stress rises to an optimum in 2 <= mu <= 2.75 and falls beyond",
    "3. friction's direct share of the stress is small; magnetic forces dominate",
    "4. plates at mu ~ 0.2-0.5",
    "5. thicker, more inclined chains (larger mean dip angle) at mu > 1.5",
    "6. the Fe3O4@SiO2 stress is linear in H",
    "7. the optimal mu does not change with the shear rate (60 vs 100 1/s)",
    "8. the optimal mu is lower at 20 % than at 10 % volume fraction",
]

# The stress components (docs/model.md, "Stress"): column stem of each.
COMPONENTS = {"plate": "tau_plate", "xz": "tau_xz", "paper": "tau_paper", "symmetric": "tau_symmetric"}
PARTS = ("magnetic", "vdw", "normal", "tangential")

# The sizes the claims are judged against, stated in every row's `margin`. The paper gives one
# number, in its abstract: "If mu > 1.5, friction forces could enhance the shear stress by
# 102 %" (PAPER_ENHANCEMENT); a strong rise is judged against half of it, a reproduction within
# a factor of two. For "no dependence", "small" and "thicker" it gives none: these are our reading.
FLAT_RANGE = (0.2, 1.5)
FLAT_MARGIN = 0.05  # "no dependence": every mu within +-5 % of the lowest mu's stress
PAPER_WINDOW = (2.0, 2.75)  # where the paper's optimum is
PAPER_ENHANCEMENT = 1.02  # the paper's abstract: +102 % above mu = 1.5
STRONG = PAPER_ENHANCEMENT / 2  # "rises strongly to an optimum": the optimum at least +51 % above mu = 1.5
FALL = 0.05  # "and falls beyond": at least 5 % above the largest mu (less is flat by claim 1's own margin)
LARGE_FRICTION_GRID = (0.27, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.75)  # the campaign's mu values for the single-run odds
SMALL_SHARE = 0.10  # "friction's direct share is small": under 10 % of the stress
STRUCTURE_CHANGE = 0.10  # "thicker, more inclined": a change under 10 % would not be seen in a picture
LINEAR_MARGIN = 0.05  # "linear in H": the curve bends from its chord by under 5 % of its mean
SHIFT_MARGIN = 0.5  # claim 7, "the optimal mu does not change": within +-0.5 (the grid's spacing near 2.5)
EPS = 1e-9

VERDICT = {"equivalent": "reproduced", "different": "refuted", "shown": "reproduced", "excluded": "refuted",
           "undecided": "inconclusive", "holds": "reproduced", "fails": "refuted"}

DEFAULT_CONDITIONS = ("averaged over the run's second half (25-50 ms at strain 5, 50-100 ms at strain 10), "
                      "between-seed errors")
LAW = "field.magnetization"
CHI0 = "field.initial_susceptibility"
# A named model's base scene, for the conditions its table leaves empty (confirm_results.csv:
# the literal preset's law is its base's, not a matrix's)
MODEL_BASES = {"pei2020-literal": HERE / "pei2020_literal.toml"}


# ---------------------------------------------------------------------------------------------
# Loading


def _conditions_of_matrix(matrix: Path | None) -> dict:
    """The conditions a sweep holds fixed: its matrix's resolved base scene (defaults included),
    or the paper's base scene when no matrix is known."""
    if matrix is not None and matrix.exists():
        data = load_matrix(matrix).base
    else:
        data = load_matrix_free_base()
    scene = scene_from_dict(data, "base")
    out = {}
    for column in CONDITION_COLUMNS:
        section, name = column.split(".")
        out[column] = getattr(getattr(scene, section), name)
    out["material.preset"] = scene.material.preset
    return out


def load_matrix_free_base() -> dict:
    """The paper's base scene (examples/paper/base.toml) as plain data."""
    path = HERE / "base.toml"
    return resolve_scene_paths(read_scene_dict(path), path.parent)


def model_label(row: pd.Series) -> str:
    """A model named by what differs from the default model (rotation overdamped, no rolling
    resistance, no normal-force cap, moments along the applied field)."""
    parts = []
    if str(row.get(ROTATION, "overdamped")) == "none":
        parts.append("rotation-none")
    rolling = float(row.get(ROLLING, 0.0) or 0.0)
    if rolling > 0:
        parts.append("rolling" if math.isclose(rolling, float(row[MU])) else f"rolling-{rolling:g}")
    cap = row.get(CAP)
    if cap is not None and not (isinstance(cap, float) and math.isnan(cap)):
        parts.append(f"cap-{float(cap):g}")
    if str(row.get(INDUCTION, False)).lower() in ("true", "1"):
        parts.append("induction")
    return "+".join(parts) or "default"


def load(source: str | None) -> pd.DataFrame | None:
    """The completed runs of a sweep (a directory with results.csv, or a results table), with
    every condition as a column, `model`, `strain` and the symmetric stress component.
    ``source`` may be NAME=PATH to name the model."""
    if not source:
        return None
    name, _, path_text = source.rpartition("=") if "=" in source and not Path(source).exists() else ("", "", source)
    path = Path(path_text)
    csv_path = path / "results.csv" if path.is_dir() else path
    if not csv_path.exists():
        return None
    table = pd.read_csv(csv_path)
    table = table[table["status"] == "completed"].copy()
    if name in MODEL_BASES:  # its base scene's law where the table leaves it empty
        base = scene_from_dict(resolve_scene_paths(read_scene_dict(MODEL_BASES[name]), HERE), "base")
        for column in (LAW, CHI0):
            value = getattr(base.field, column.split(".")[1])
            table[column] = table[column].replace("", None).fillna(value) if column in table.columns else value
    missing = [c for c in CONDITION_COLUMNS + ("material.preset",) if c not in table.columns]
    if missing and path.is_dir() and "key" in table.columns and len(table) and (path / "runs").is_dir():
        scenes = [load_run(path / "runs" / k).scene for k in table["key"]]
        for column in missing:
            section, field = column.split(".")
            table[column] = [getattr(getattr(sc, section), field) for sc in scenes]
    elif missing:
        stem = csv_path.stem.removesuffix("_results")  # its matrix: a campaign's or a confirmation's
        matrices = [HERE / folder / f"{stem}.toml" for folder in ("campaign", "confirm")]
        fixed = _conditions_of_matrix(next((m for m in matrices if m.exists()), None))
        for column in missing:
            table[column] = fixed[column]
    table["model"] = name or (table.apply(model_label, axis=1) if len(table) else [])
    table["strain"] = (table[RATE] * table[TIME]).round(2)  # 60 1/s x 83.3 ms is strain 5
    for part in (*PARTS, "total"):
        plate, xz = f"tau_plate_{part}_Pa", f"tau_xz_{part}_Pa"
        if plate in table.columns and xz in table.columns:
            table[f"tau_symmetric_{part}_Pa"] = (table[plate] + table[xz]) / 2
    return table


def load_all(sources: list[str] | None) -> pd.DataFrame | None:
    tables = [t for t in (load(s) for s in sources or []) if t is not None and len(t)]
    return pd.concat(tables, ignore_index=True) if tables else None


def committed_tables(folder: Path) -> dict[str, list[str]]:
    """The committed tables of examples/paper/results by name, as the CLI's arguments."""
    names = {"large": ["large_friction"], "medium": ["medium_friction", "medium_friction_171"],
             "variants": ["model_variants", "model_variants_171"], "long": ["strain10"],
             "fe3o4": ["fe3o4_field_sweep"], "rate_phi": ["rate_phi", "rate_phi_seed3"]}
    out = {arg: [str(folder / f"{n}_results.csv") for n in stems if (folder / f"{n}_results.csv").exists()]
           for arg, stems in names.items()}
    # the literal preset's confirmation (confirm/confirm.py): friction curves of the model named so
    if (folder / "confirm_results.csv").exists():
        out["large"].append(f"pei2020-literal={folder / 'confirm_results.csv'}")
    # ... and its claims 7-8 (confirm/literal_rate_phi.toml)
    if (folder / "literal_rate_phi_results.csv").exists():
        out["rate_phi"].append(f"pei2020-literal={folder / 'literal_rate_phi_results.csv'}")
    return out


# ---------------------------------------------------------------------------------------------
# Helpers


class Decision(NamedTuple):
    """One claim decided on one model, component and field: the verdict (reproduced / refuted /
    inconclusive, with a reason in brackets), the test and margin used, the decisive effect
    with its interval, all the numbers, and the fewest seeds of any condition it rests on.
    (A NamedTuple, not a dataclass: campaign/figures.py loads this file without registering it
    as a module, which a dataclass needs.)"""

    verdict: str
    test: str
    margin: str
    effect: str
    evidence: str
    seeds: int


def column(component: str, part: str = "total") -> str:
    return f"{COMPONENTS[component]}_{part}_Pa"


def by_value(table: pd.DataFrame, y: str, by: str = MU) -> dict[float, np.ndarray]:
    """Seed values per value of ``by`` (sorted), non-finite values dropped."""
    out = {}
    for key, g in table.groupby(by, sort=True):
        v = g[y].to_numpy(dtype=float)
        out[float(key)] = v[np.isfinite(v)]
    return out


def fmt(values: np.ndarray, unit: str = "Pa") -> str:
    m, s, _ = mean_and_sem(values)
    return f"{m:.4g} ± {s:.2g} {unit}" if math.isfinite(s) else f"{m:.4g} {unit}"


def curve_text(groups: dict[float, np.ndarray], label: str = "mu") -> str:
    return ", ".join(f"{label} {k:g}: {fmt(v)}" for k, v in groups.items())


def chance(p: float) -> str:
    """A Monte Carlo probability; none in 40 000 draws is not zero."""
    return "< 3e-5" if p == 0 else f"{p:.2g}"


def seeds_of(groups: dict[float, np.ndarray]) -> int:
    return int(min(len(v) for v in groups.values())) if groups else 0


def finalize(d: Decision) -> Decision:
    """A decision on fewer than MIN_SEEDS seeds is not one: say so, keep what the test says."""
    if d.seeds >= MIN_SEEDS:
        return d
    return d._replace(verdict="insufficient seeds",
                      evidence=f"{d.seeds} seeds (fewer than {MIN_SEEDS}): the test alone would say {d.verdict}; "
                               + d.evidence)


def drift_note(table: pd.DataFrame, y: str) -> str:
    col = f"{y}_stationary"
    if col not in table.columns or not len(table):
        return ""
    drifting = window_drifts(table[col])  # only a window measured and found drifting (NaN: not measured)
    return f" [{int(drifting.sum())} of {len(table)} averaging windows drift]" if drifting.any() else ""


def anova_p(groups: dict[float, np.ndarray]) -> float:
    vals = [v for v in groups.values() if len(v) > 1]
    if len(vals) < 2:
        return math.nan
    return float(stats.f_oneway(*vals).pvalue if len(vals) > 2 else stats.ttest_ind(*vals, equal_var=False).pvalue)


# ---------------------------------------------------------------------------------------------
# For the campaign's figures (campaign/figures.py)


Y = column("plate")  # the headline stress


def seed_means(table: pd.DataFrame, by: list[str], y: str = Y) -> pd.DataFrame:
    """Per condition: mean over seeds, between-seed standard error, seeds, and the values."""
    rows = []
    for key, g in table.groupby(by, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        mean, sem, n = mean_and_sem(g[y].to_numpy(dtype=float))
        rows.append({**dict(zip(by, key)), "mean": mean, "sem": sem, "n": n,
                     "values": g[y].to_numpy(dtype=float)})
    return pd.DataFrame(rows)


def by_variant(variants: pd.DataFrame | None) -> dict[str, pd.DataFrame]:
    """The runs of a variants table per model."""
    if variants is None or not len(variants):
        return {}
    return {name: g for name, g in variants.groupby("model", sort=True)}


# ---------------------------------------------------------------------------------------------
# The claims


def claim_flat(g: pd.DataFrame, component: str, margin: float = FLAT_MARGIN) -> Decision | None:
    """Claim 1 by equivalence: every mu in 0.2-1.5 within +-margin of the lowest mu's stress."""
    low = g[(g[MU] >= FLAT_RANGE[0] - EPS) & (g[MU] <= FLAT_RANGE[1] + EPS)]
    groups = by_value(low, column(component))
    if len(groups) < 2:
        return None
    ref = min(groups)
    test = equivalence_to_reference(groups, ref, margin)
    worst = test.changes[test.largest]
    effect = f"largest change, mu {ref:g} -> {test.largest:g}: {worst.text()}"
    evidence = (f"{curve_text(groups)}; each mu vs mu {ref:g} (90 %): "
                + ", ".join(f"{k:g}: {c.text()}" for k, c in test.changes.items())
                + f"; a test of zero effect (ANOVA / Welch) gives p = {anova_p(groups):.2g}, which says whether "
                  "there is any effect, not whether it is small" + drift_note(low, column(component)))
    k = len(groups) - 1
    return Decision(VERDICT[test.verdict],
                    f"TOST, every mu vs the lowest: equivalent if all 90 % intervals of the ratio (Fieller, Welch dof) "
                    f"lie inside the margin; different if one interval at {100 * (1 - 0.1 / k):.4g} % "
                    f"(Bonferroni over {k}) lies outside",
                    f"±{100 * margin:g} % of the stress at mu {ref:g}", effect, evidence, seeds_of(groups))


def single_run_odds(groups: dict[float, np.ndarray], margin: float, left: float, right: float,
                    window: tuple[float, float] | None, fall_margin: float | None = None,
                    seed: int = 0, correlation: float = 0.0) -> tuple[float, float, list[float]]:
    """The chance that one run per mu of the campaign's large-friction grid shows an optimum
    above the value at ``left`` by ``margin`` and at ``right`` by ``fall_margin`` (its largest
    value inside ``window``): when the true curve is flat (every mu at the mean of the means)
    and when it is the measured one. The run-to-run scatter is the between-seed SD relative to
    the mean, pooled over mu, with its own uncertainty (chi2 on the pooled dof). ``correlation``:
    between the runs of one curve (0: a fresh starting layout per mu; a seed's own correlation
    across mu, ``layout_correlation``: one layout for the whole curve). Also the mu values used."""
    groups = {k: v for k, v in groups.items() if any(math.isclose(k, m) for m in LARGE_FRICTION_GRID)}
    cv, dof = pooled_relative_sd(list(groups.values()))
    if not math.isfinite(cv):
        return math.nan, math.nan, list(groups)
    mus = np.array(list(groups))
    means = np.array([v.mean() for v in groups.values()])
    flat = np.full(len(mus), means.mean())
    kwargs = dict(margin=margin, fall_margin=fall_margin, dof=float(dof), window=window, left=left, right=right,
                  n_draws=40_000, seed=seed, correlation=correlation)
    return (single_run_chance(mus, flat, cv * flat, **kwargs), single_run_chance(mus, means, cv * means, **kwargs),
            list(groups))


def layout_correlation(g: pd.DataFrame, y: str, mus: list[float] | None = None) -> float:
    """The correlation between the runs of one seed (one starting layout) at different mu, from
    the seeds x mu block of ``y`` (the mu of ``mus``; seeds missing a mu left out): the
    intraclass correlation of their relative deviations (verdicts.seed_correlation). nan
    without a seed column or with fewer than 2 complete seeds."""
    if SEED not in g.columns:
        return math.nan
    block = g.pivot_table(index=SEED, columns=MU, values=y, aggfunc="mean")
    if mus is not None:
        block = block[[c for c in block.columns if any(math.isclose(c, m) for m in mus)]]
    return seed_correlation(block.to_numpy(dtype=float))


def claim_optimum(g: pd.DataFrame, component: str, margin: float = STRONG, fall: float = FALL) -> Decision | None:
    """Claim 2: a maximum in 2-2.75 that stands ``margin`` above mu = 1.5 (the largest mu <= 1.5
    the grid has) and ``fall`` above the largest mu, by its 95 % intervals."""
    groups = by_value(g, column(component))
    below = [m for m in groups if m <= FLAT_RANGE[1] + EPS]
    if not below or not any(PAPER_WINDOW[0] - EPS <= m <= PAPER_WINDOW[1] + EPS for m in groups):
        return None
    left, right = max(below), max(groups)
    test = optimum_against_margin(groups, left, right, PAPER_WINDOW, margin, fall)
    c = test.best
    drop = test.falls[c]
    effect = (f"mu {left:g} -> {c:g}: {test.rises[c].text()}; mu {c:g} above mu {right:g}: "
              + (drop.text() if drop is not None else f"no fall to test (no mu beyond {c:g})"))
    parts = [curve_text(groups)]
    parts.append("candidates: " + ", ".join(
        f"mu {k:g}: rise {test.rises[k].text()}, "
        f"fall {test.falls[k].text() if test.falls[k] is not None else 'none (no mu beyond)'}" for k in test.rises))
    above = {k: v for k, v in groups.items() if k >= left - EPS}  # where the paper's optimum would be
    if len(above) >= 3:
        loc, _ = locate_optimum(list(above), list(above.values()))
        resampled = (f"interior in {100 * loc.p_interior:.0f} % of resamples" if math.isfinite(loc.p_interior)
                     else "no interval: one seed per mu")
        parts.append(f"over mu >= {left:g} the largest mean is at mu {max(above, key=lambda k: above[k].mean()):g}; " + (
            (f"parabola vertex mu {loc.x:.3g}, 95 % over seed resamples {loc.lower:.3g}-{loc.upper:.3g}, {resampled}"
             if math.isfinite(loc.lower) else f"parabola vertex mu {loc.x:.3g}, {resampled}") if loc.interior else
            f"at the grid's end ({resampled})"))
    if len(groups) >= 3 and left < PAPER_WINDOW[0] and right > PAPER_WINDOW[1]:
        flat, measured, grid = single_run_odds(groups, margin, left, right, PAPER_WINDOW, fall)
        rho = layout_correlation(g, column(component), grid)
        text = (f"one run per mu (mu {'/'.join(f'{m:g}' for m in grid)}), each from its own starting layout, "
                f"shows such an optimum by chance with probability {chance(flat)} if the curve is flat, "
                f"{chance(measured)} if it is as measured")
        if math.isfinite(rho):
            flat1, measured1, _ = single_run_odds(groups, margin, left, right, PAPER_WINDOW, fall, correlation=rho)
            text += (f"; all from one layout (one seed's runs correlate by {rho:.2g} across mu): "
                     f"{chance(flat1)} and {chance(measured1)}")
        parts.append(text)
    reason = f" ({test.reason})" if test.reason else ""
    return Decision(VERDICT[test.verdict] + reason,
                    f"rise (mu {left:g} -> candidate) and fall (candidate -> mu {right:g}) as ratios, 95 % Fieller "
                    f"intervals (Welch dof), candidates mu in {PAPER_WINDOW[0]:g}-{PAPER_WINDOW[1]:g}: reproduced if "
                    "both lower bounds reach the margin at one candidate (Bonferroni over candidates), refuted if at "
                    "every candidate an upper bound stays below it",
                    f"rise >= {100 * margin:g} % (the paper's 'strong'), fall >= {100 * fall:g} %", effect,
                    "; ".join(parts) + drift_note(g, column(component)), seeds_of(groups))


def claim_share(g: pd.DataFrame, component: str, small: float = SMALL_SHARE) -> Decision | None:
    """Claim 3: the tangential share within +-``small`` at every mu (TOST), the magnetic part the
    largest (95 % bound above 0)."""
    total, tangential = column(component), column(component, "tangential")
    parts = [column(component, p) for p in PARTS if column(component, p) in g.columns]
    if tangential not in g.columns or column(component, "magnetic") not in g.columns:
        return None
    t = g.assign(share=g[tangential] / g[total],
                 lead=g[column(component, "magnetic")] - g[[p for p in parts if "magnetic" not in p]].max(axis=1))
    shares, leads = by_value(t, "share"), by_value(t, "lead")
    small_test = inside_everywhere(shares, small)
    lead_test = bound_everywhere(leads, 0.0, "above")
    verdicts = (small_test.verdict, lead_test.verdict)
    verdict = "reproduced" if verdicts == ("holds", "holds") else "refuted" if "fails" in verdicts else "inconclusive"
    worst = max(small_test.intervals, key=lambda k: max(abs(small_test.intervals[k].lower),
                                                        abs(small_test.intervals[k].upper)))
    effect = f"largest share at mu {worst:g}: {small_test.intervals[worst].text()}"
    evidence = ("tangential share per mu (90 %): " + ", ".join(
        f"{k:g}: {100 * v.estimate:.3g} % [{100 * v.lower:.3g}, {100 * v.upper:.3g}]"
        for k, v in small_test.intervals.items())
        + f"; share within ±{100 * small:g} %: {small_test.verdict}; magnetic part minus the largest other part per mu: "
        + ", ".join(f"{k:g}: {v.estimate:.3g} Pa [{v.lower:.3g}, {v.upper:.3g}]" for k, v in lead_test.intervals.items())
        + f"; magnetic the largest: {lead_test.verdict}")
    return Decision(verdict, "per mu: TOST of the share (tangential / total; 90 % t intervals inside the margin at "
                    "every mu) and the magnetic part's lead over the other parts (95 % t intervals above 0 at every "
                    "mu); fails if one mu's interval (Bonferroni over mu) lies on the other side",
                    f"share within ±{100 * small:g} %; magnetic lead > 0", effect, evidence, seeds_of(shares))


STRUCTURE_CLASSES = ("single", "chain", "thick_chain", "plate", "compact", "network")


def claim_plates(g: pd.DataFrame) -> Decision | None:
    """Claim 4: at mu 0.2-0.5 more spheres in plates than in any other class (runs over mu 0.2-0.5
    pooled as replicates of the claim's range)."""
    cols = [f"structure_frac_{c}" for c in STRUCTURE_CLASSES if f"structure_frac_{c}" in g.columns]
    if "structure_frac_plate" not in cols:
        return None
    low = g[(g[MU] >= 0.2 - EPS) & (g[MU] <= 0.5 + EPS)].dropna(subset=cols)
    if not len(low):
        return None
    others = [c for c in cols if c != "structure_frac_plate"]
    # the seed is the unit: its runs at different mu share its starting layout
    lead_per_run = low["structure_frac_plate"] - low[others].max(axis=1)
    lead = lead_per_run.groupby(low[SEED]).mean().to_numpy(float)
    interval = mean_interval(lead)
    verdict = VERDICT[effect_against_size(interval, 0.0, 0.0)] if len(lead) > 1 else "inconclusive"
    fractions = low[cols].mean().sort_values(ascending=False)
    evidence = (f"mu 0.2-0.5, {len(low)} runs of {len(lead)} seeds: particle fraction by class "
                + ", ".join(f"{c.removeprefix('structure_frac_')} {v:.2f}" for c, v in fractions.items())
                + f"; plate fraction minus the largest other class, per seed over the range: "
                + interval.text(100, ' points'))
    return Decision(verdict, f"95 % t interval over the seeds ({max(len(lead) - 1, 0)} dof; each seed's runs at mu "
                    "0.2-0.5 averaged) of the plate fraction minus the largest other class: reproduced if above 0, "
                    "refuted if below", "lead > 0",
                    f"plate lead {interval.text(100, ' points')}", evidence,
                    seeds_of(by_value(low, "structure_frac_plate")))


def claim_thicker(g: pd.DataFrame, change: float = STRUCTURE_CHANGE) -> Decision | None:
    """Claim 5: thickness and mean |dip| larger at mu > 1.5 than at mu <= 0.5 (runs pooled per
    range): each change's 95 % interval above 0 (shown), or below ``change`` (excluded)."""
    need = ("structure_thickness_d", "structure_mean_abs_dip_deg")
    if not all(c in g.columns for c in need):
        return None
    g = g.dropna(subset=list(need))
    lo, hi = g[g[MU] <= 0.5 + EPS], g[g[MU] > FLAT_RANGE[1] + EPS]
    if not len(lo) or not len(hi):
        return None
    results, texts, effects = [], [], []
    dof = 0
    for c in need:
        # the seed is the unit, the two ranges paired by it: each seed's relative change of its
        # mean over mu > 1.5 against its mean over mu <= 0.5
        lo_s, hi_s = lo.groupby(SEED)[c].mean(), hi.groupby(SEED)[c].mean()
        both = lo_s.index.intersection(hi_s.index)
        ratios = (hi_s[both] / lo_s[both] - 1).to_numpy(float)
        r = mean_interval(ratios, EFFECT_LEVEL)
        dof = max(len(ratios) - 1, 0)
        results.append(effect_against_size(r, 0.0, change))
        effects.append(f"{c.removeprefix('structure_')} {r.text()}")
        texts.append(f"{c.removeprefix('structure_')}: mu <= 0.5 {fmt(lo[c].to_numpy(float), '')} vs mu > 1.5 "
                     f"{fmt(hi[c].to_numpy(float), '')}; per seed {', '.join(f'{100 * x:+.3g} %' for x in ratios)}: "
                     f"{r.text()} ({results[-1]})")
    verdict = ("reproduced" if all(v == "shown" for v in results) else "refuted" if "excluded" in results
               else "inconclusive")
    seeds = min(seeds_of(by_value(lo, need[0])), seeds_of(by_value(hi, need[0])))
    return Decision(verdict, f"relative change by seed (each seed's mean over mu > 1.5 against its mean over mu <= "
                    f"0.5), 95 % t interval over the seeds ({dof} dof): reproduced if both lower bounds > 0, refuted if "
                    "either upper bound < the margin",
                    f"shown > 0; excluded below +{100 * change:g} %", "; ".join(effects), "; ".join(texts), seeds)


def claim_linear(fe: pd.DataFrame, component: str, margin: float = LINEAR_MARGIN) -> Decision | None:
    """Claim 6 by equivalence: the bow of a weighted quadratic (errors scaled by sqrt(chi2/dof))
    from its chord over the field range, relative to the mean stress, within +-margin."""
    groups = by_value(fe, column(component), by=H)
    if len(groups) < 4:
        return None
    x = np.array(list(groups))
    y = np.array([v.mean() for v in groups.values()])
    sem = np.array([mean_and_sem(v)[1] for v in groups.values()])
    bow, fit = quadratic_bow(x, y, sem, EQUIVALENCE_LEVEL)
    verdict = VERDICT[equivalence_of_interval(bow, margin)]
    lin = np.polyfit(x, y, 1, w=1 / sem)
    evidence = (f"{curve_text(groups, 'H')}; linear slope {lin[0]:.3g} Pa per kA/m; quadratic term "
                f"{fit.coefficients[0]:.3g} ± {fit.error(2):.2g} Pa/(kA/m)^2 with the errors scaled by "
                f"sqrt(chi2/dof) = {fit.scale:.2g} (the quadratic's chi2 = {fit.chi2:.3g} on {fit.dof} dof; unscaled "
                f"± {fit.error(2) / fit.scale:.2g}); bow at mid-range {bow.text()} of the mean")
    return Decision(verdict, "TOST on the bow of a weighted quadratic from its chord, -c (H_max - H_min)^2 / 4 over "
                    "the mean stress, 90 % t interval on n - 3 dof with Birge-scaled errors",
                    f"±{100 * margin:g} % of the mean stress", f"bow {bow.text()}", evidence, seeds_of(groups))


def _optimum_exists(groups: dict[float, np.ndarray]) -> bool:
    """An interior maximum above both ends of the grid (any size: claims 7-8 are about where)."""
    mus = sorted(groups)
    if len(mus) < 3:
        return False
    return optimum_against_margin(groups, mus[0], mus[-1], (mus[1], mus[-2]), 0.0).verdict == "shown"


def _rises_to_an_end(groups: dict[float, np.ndarray]) -> bool:
    """Whether the curve's larger end stands above every interior mu (95 % Fieller, each)."""
    mus = sorted(groups)
    if len(mus) < 3:
        return False
    end = max((mus[0], mus[-1]), key=lambda m: float(np.mean(groups[m])))
    return all(relative_change(groups[m], groups[end], level=0.95).lower > 0 for m in mus[1:-1])


def claim_optimum_shift(table: pd.DataFrame, by: str, component: str, same: bool) -> Decision | None:
    """Claim 7 (same=True: the optimum stays within +-SHIFT_MARGIN) or 8 (same=False: it is at a
    lower mu for the larger value of ``by``). Decided only where both curves have an optimum."""
    if by not in table.columns or table[by].nunique() < 2:
        return None
    curves = {float(v): by_value(t, column(component)) for v, t in table.groupby(by)}
    values = sorted(curves)
    a, b = values[0], values[-1]
    seeds = min(seeds_of(c) for c in curves.values())
    texts = [f"{by} {v:g}: {curve_text(c)}" for v, c in curves.items()]
    exists = {v: _optimum_exists(c) for v, c in curves.items()}
    texts.append("interior maximum above both ends (95 %): " + ", ".join(f"{v:g}: {'yes' if e else 'no'}"
                                                                        for v, e in exists.items()))
    test = (f"optimum exists if an interior mu stands above both ends (95 % Fieller); then the move of the parabola "
            f"vertex, {by} {a:g} -> {b:g}, by a bootstrap over seeds: "
            + ("equivalent within the margin (90 %)" if same else "reproduced if its 95 % upper bound < 0"))
    margin = f"±{SHIFT_MARGIN:g} in mu" if same else "move < 0"
    drift = drift_note(table, column(component))  # a mean over a drifting window depends on the window
    if not any(exists.values()):
        return Decision("inconclusive (no optimum at either value: none to move)", test, margin, "no optimum",
                        "; ".join(texts) + drift, seeds)
    if not all(exists.values()):
        # an optimum not shown is no move; one curve shown to rise to an end of the grid beside an
        # optimum of the other is one (the optimum left the grid)
        left_grid = [v for v, e in exists.items() if not e and _rises_to_an_end(curves[v])]
        if same and left_grid:
            return Decision("refuted (an optimum at one value, a rise to the end of the grid at the other)", test,
                            margin, "optimum left the grid", "; ".join(texts) + drift, seeds)
        return Decision("inconclusive (an optimum shown at one value only)", test, margin,
                        "optimum at one value only", "; ".join(texts) + drift, seeds)
    (ca, cb) = curves[a], curves[b]
    shift, share = optimum_shift(list(ca), list(ca.values()), list(cb), list(cb.values()),
                                 level=EQUIVALENCE_LEVEL if same else EFFECT_LEVEL)
    texts.append(f"move of the optimum {shift.estimate:+.3g} [{shift.lower:+.3g}, {shift.upper:+.3g}] in mu "
                 + (f"({100 * shift.level:.4g} %, {100 * share:.0f} % of resamples with an optimum in both; the others "
                    "count as beyond either bound)"
                    if math.isfinite(share) else "(no interval: one seed per mu)"))
    if same:
        verdict = VERDICT[equivalence_of_interval(shift, SHIFT_MARGIN)]
    else:
        verdict = "reproduced" if shift.upper < 0 else "refuted" if shift.lower >= 0 else "inconclusive"
    return Decision(verdict, test, margin, f"move {shift.estimate:+.3g} [{shift.lower:+.3g}, {shift.upper:+.3g}]",
                    "; ".join(texts) + drift, seeds)


# ---------------------------------------------------------------------------------------------
# Rows


FIELDS = ["claim", "model", "component", "H_kA_per_m", "verdict", "test", "margin", "effect", "n_particles", "seeds",
          "strain", "conditions", "evidence"]


def group_conditions(g: pd.DataFrame, common: str) -> str:
    """The conditions a row's runs share, besides model, field, N and strain (their own columns)."""
    bits = []
    presets = g["material.preset"].unique() if "material.preset" in g.columns else []
    if len(presets) == 1 and isinstance(presets[0], str):
        bits.append(presets[0])
    laws = g[LAW].dropna().unique() if LAW in g.columns else []
    if len(laws) == 1:  # the magnetization law the runs used
        law = str(laws[0])
        chi0 = g[CHI0].dropna().unique() if CHI0 in g.columns else []
        bits.append({"frohlich-kennelly": "Froehlich-Kennelly" + (f" chi0 = {float(chi0[0]):g}" if len(chi0) == 1 else ""),
                     "langevin": "Langevin", "saturated": "saturated moments"}.get(law, f"law {law}"))
    elif len(laws) > 1:
        bits.append("magnetization laws " + "/".join(map(str, laws)))
    for col, label, scale, unit in ((MU, "mu", 1.0, ""), ("material.youngs_modulus_Pa", "E", 1e-9, " GPa"),
                                    (MS, "Ms", 1e-3, " kA/m"), (PHI, "phi", 1.0, ""), (RATE, "", 1.0, " 1/s")):
        if col in g.columns and g[col].nunique() == 1:
            bits.append(f"{label} {float(g[col].iloc[0]) * scale:g}{unit}".strip())
    return ", ".join(bits) + (f"; {common}" if common else "")


def _row(claim: int, model: str, component: str, h: str, d: Decision, g: pd.DataFrame, common: str) -> dict:
    d = finalize(d)
    n = "/".join(sorted({str(int(v)) for v in g[N_PARTICLES].dropna()})) if N_PARTICLES in g.columns else ""
    strain = "/".join(f"{v:g}" for v in sorted(g["strain"].unique())) if "strain" in g.columns else ""
    return {"claim": CLAIMS[claim - 1], "model": model, "component": component, "H_kA_per_m": h,
            "verdict": d.verdict, "test": d.test, "margin": d.margin, "effect": d.effect, "n_particles": n,
            "seeds": d.seeds, "strain": strain, "conditions": group_conditions(g, common), "evidence": d.evidence}


def friction_rows(pool: pd.DataFrame, common: str) -> list[dict]:
    """Claims 1-5 per model, field, strain (and any other condition that differs), per component."""
    keys = [c for c in ("model", H, "strain", MS, PHI, RATE) if c in pool.columns]
    rows: list[tuple] = []
    for key, g in pool.groupby(keys, sort=True):
        info = dict(zip(keys, key))
        h = f"{info[H]:g}"
        for claim, test in ((1, claim_flat), (2, claim_optimum), (3, claim_share)):
            for component in COMPONENTS:
                if column(component) in g.columns:
                    d = test(g, component)
                    if d is not None:
                        rows.append((claim, info["model"], component, h, d, g))
        for claim, test in ((4, claim_plates), (5, claim_thicker)):
            d = test(g)
            if d is not None:
                rows.append((claim, info["model"], "structure", h, d, g))
    rows.sort(key=lambda r: (r[0], r[1] != "default", r[1], float(r[3]), float(r[5]["strain"].iloc[0]),
                             list(COMPONENTS).index(r[2]) if r[2] in COMPONENTS else 9))
    return [_row(c, m, comp, h, d, g, common) for c, m, comp, h, d, g in rows]


def linear_rows(fe: pd.DataFrame | None, common: str) -> list[dict]:
    if fe is None:
        return []
    out = []
    for model, g in fe.groupby("model"):
        h = f"{g[H].min():g}-{g[H].max():g}"
        for component in COMPONENTS:
            d = claim_linear(g, component) if column(component) in g.columns else None
            if d is not None:
                out.append(_row(6, model, component, h, d, g, common))
    return out


def split_rate_phi(table: pd.DataFrame | None) -> tuple[pd.DataFrame | None, pd.DataFrame | None]:
    """The claims-7-8 sweep (campaign/rate_phi.toml) shares its 100 1/s, 10 % condition:
    claim 7 takes the 10 % runs (60 vs 100 1/s), claim 8 the 100 1/s runs (10 vs 20 %)."""
    if table is None:
        return None, None
    return (table[np.isclose(table[PHI], 0.10)].copy(), table[np.isclose(table[RATE], 100.0)].copy())


def shift_rows(rate: pd.DataFrame | None, phi: pd.DataFrame | None, common: str) -> list[dict]:
    out = []
    for claim, table, by, same in ((7, rate, RATE, True), (8, phi, PHI, False)):
        if table is None or not len(table):
            continue
        for (model, h), g in table.groupby(["model", H]):
            for component in COMPONENTS:
                d = claim_optimum_shift(g, by, component, same) if column(component) in g.columns else None
                if d is not None:
                    out.append(_row(claim, model, component, f"{h:g}", d, g, common))
    return out


def single_run_table(pool: pd.DataFrame, margins: tuple[float, ...] = (0.0, 0.05, STRONG)) -> pd.DataFrame:
    """Per model, field and component of the friction curves with mu 1.5, 2-2.75 and beyond, on
    the campaign's large-friction grid: the chance that one run per mu shows (a) an interior
    maximum above both ends of the grid by each margin, (b) the paper's shape (the largest value
    in 2-2.75, STRONG above mu 1.5 and FALL above the largest mu), for a flat true curve and for
    the measured one."""
    rows = []
    keys = ["model", H, "strain"]
    for key, g in pool.groupby(keys, sort=True):
        for component in COMPONENTS:
            if column(component) not in g.columns:
                continue
            groups = by_value(g, column(component))
            groups = {k: v for k, v in groups.items() if any(math.isclose(k, m) for m in LARGE_FRICTION_GRID)}
            mus = sorted(groups)
            if len(mus) < 4 or 1.5 not in groups or mus[-1] <= PAPER_WINDOW[1]:
                continue
            rho = layout_correlation(g, column(component), mus)
            row = dict(zip(keys, key)) | {"component": component, "mu": "/".join(f"{m:g}" for m in mus),
                                          "seeds": seeds_of(groups),
                                          "pooled_cv_percent": 100 * pooled_relative_sd(list(groups.values()))[0],
                                          "layout_correlation": rho}
            # each mu from its own starting layout (correlation 0), then every mu from one layout
            # (a seed's runs, correlated by rho across mu); the paper does not say which it ran
            for suffix, r in (("", 0.0), ("_one_layout", rho)):
                if not math.isfinite(r):
                    continue
                for m in margins:
                    flat, measured, _ = single_run_odds(groups, m, mus[0], mus[-1], None, correlation=r)
                    row[f"interior_{100 * m:g}%_flat{suffix}"] = flat
                    row[f"interior_{100 * m:g}%_measured{suffix}"] = measured
                flat, measured, _ = single_run_odds(groups, STRONG, 1.5, mus[-1], PAPER_WINDOW, FALL, correlation=r)
                row[f"paper_shape_flat{suffix}"], row[f"paper_shape_measured{suffix}"] = flat, measured
            rows.append(row)
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name in ("large", "medium", "fe3o4", "variants", "rate-phi", "rate", "phi", "long"):
        ap.add_argument(f"--{name}", nargs="+", action="extend", default=[])
    ap.add_argument("--tables", help="the committed results tables of this folder (examples/paper/results)")
    ap.add_argument("-o", "--output", default="examples/paper/results")
    ap.add_argument("--conditions", default=DEFAULT_CONDITIONS, help="the conditions every row shares")
    args = ap.parse_args()
    if args.tables:
        for arg, paths in committed_tables(Path(args.tables)).items():
            getattr(args, arg).extend(paths)
    pool = load_all(args.large + args.medium + args.variants + args.long)
    if pool is None:
        raise SystemExit("error: --large SWEEP (or --tables DIR) is required")
    rate, phi = split_rate_phi(load_all(args.rate_phi))
    rate = load_all(args.rate) if args.rate else rate  # claim 7 or 8 from a sweep of its own
    phi = load_all(args.phi) if args.phi else phi
    rows = (friction_rows(pool, args.conditions) + linear_rows(load_all(args.fe3o4), args.conditions)
            + shift_rows(rate, phi, args.conditions))
    rows.sort(key=lambda r: int(r["claim"].split(".")[0]))  # stable: each claim's own order kept
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "claims.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    for r in rows:
        print(f"{r['claim'][:2]} {r['model']:>14} {r['component']:>9} H {r['H_kA_per_m']:>6} strain {r['strain']:>3} "
              f"seeds {r['seeds']}: {r['verdict']:<20} {r['effect']}")
    chance = single_run_table(pool)
    chance.to_csv(out / "single_run_odds.csv", index=False)
    if len(chance):
        print("\nA single run per mu (the paper shows single runs): the chance of an optimum, flat vs measured curve")
        print(chance.to_string(index=False, float_format=lambda v: f"{v:.3g}"))


if __name__ == "__main__":
    main()
