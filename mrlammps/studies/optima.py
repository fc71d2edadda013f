"""The friction coefficient of largest stress per group of a sweep, with its significance
(optima.csv)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats as st

from mrlammps.analyses.plots import split_runs
from mrlammps.record.files import atomic_write_with
from mrlammps.studies.manifest import zipped_groups
from mrlammps.studies.table import MU_AXIS, SEED_AXIS, replicate_means


def friction_optima(
    table: pd.DataFrame, y: str = "tau_plate_total_Pa", n_boot: int = 2000, seed: int = 0, zipped=()
) -> pd.DataFrame:
    """Per group of the fields that vary besides mu, the fields zipped with it (``zipped``:
    the matrix's zip groups) and the seed (``mrlammps.analyses.plots.split_runs``): the friction coefficient of largest mean stress (seeds
    averaged), and whether that optimum is significant: the best against the runner-up
    (Welch's t-test on the seeds' values with two or more seeds at both, else a z-test on
    the within-run errors) and all mu values against the flat hypothesis (one-way ANOVA
    F-test over the seeds' values with seeds, else a chi-square on the within-run errors).
    The 16-84 % range of the optimum is a parametric bootstrap over the means' errors."""

    if y not in table.columns or MU_AXIS not in table.columns:
        return pd.DataFrame()
    done = table[table["status"] == "completed"] if "status" in table else table
    rule = split_runs(done, MU_AXIS, zipped=zipped, average=(SEED_AXIS,))
    axis_cols = rule.split
    reps = replicate_means(table, axis_cols + [MU_AXIS], y)
    if reps.empty:
        return pd.DataFrame()
    rng = np.random.default_rng(seed)
    rows = []
    for key, g in (reps.groupby(axis_cols, dropna=False) if axis_cols else [((), reps)]):
        g = g.sort_values(MU_AXIS)
        if len(g) < 2:
            continue
        mus, means, sems = g[MU_AXIS].to_numpy(), g["mean"].to_numpy(), g["sem"].fillna(0).to_numpy()
        order = np.argsort(means)[::-1]
        b, r = order[0], order[1]
        with_seeds = bool((g["n_seeds"] >= 2).all())
        if with_seeds:
            p_runner = float(st.ttest_ind(g["values"].iloc[b], g["values"].iloc[r], equal_var=False).pvalue)
            p_flat = float(st.f_oneway(*g["values"].tolist()).pvalue)
            method = "seeds: Welch t (best vs runner-up), one-way ANOVA F (flat)"
        else:
            diff_err = float(np.hypot(sems[b], sems[r]))
            p_runner = float(2 * st.norm.sf(abs(means[b] - means[r]) / diff_err)) if diff_err > 0 else float("nan")
            w = 1 / np.where(sems > 0, sems, np.nan) ** 2
            with_error = int(np.isfinite(w).sum())  # a run without an error is no term, and no dof
            chi2 = float(np.nansum(w * (means - np.nansum(w * means) / np.nansum(w)) ** 2)) if with_error else math.nan
            p_flat = float(st.chi2.sf(chi2, with_error - 1)) if with_error >= 2 else float("nan")
            method = "within-run errors: z (best vs runner-up), chi-square (flat)"
        draws = rng.normal(means, sems, size=(n_boot, len(mus)))
        picks = mus[np.argmax(draws, axis=1)]
        at_edge = bool(b in (0, len(g) - 1))
        significant = bool(p_runner < 0.05 and p_flat < 0.05)
        if len(g) < 3:
            verdict = f"only {len(g)} mu values: an optimum cannot be located (the larger of two is always at an edge)"
        elif not p_flat < 0.05:
            # a large p shows no effect only through an equivalence test with a margin (studies.verdicts)
            verdict = (f"not significant: no difference between the mu values is shown (p = {p_flat:.2g}); "
                       "this is not a test of an absent effect (no equivalence margin)")
        elif not p_runner < 0.05:
            verdict = (f"not significant: mu = {mus[b]:g} is not shown above mu = {mus[r]:g} "
                       f"({means[b] - means[r]:+.3g} ± {float(np.hypot(sems[b], sems[r])):.2g}, p = {p_runner:.2g}); "
                       "this is not a test of their equality")
        else:
            verdict = "significant" + (" (at the edge of the mu range: the optimum may lie outside)" if at_edge else "")
        row = {k: v for k, v in rule.fixed.items() if k not in (MU_AXIS, SEED_AXIS)}  # the conditions
        row.update(zip(axis_cols, key if isinstance(key, tuple) else (key,)))
        row.update({
            "mu_opt": float(mus[b]),
            f"{y}_at_opt": float(means[b]),
            f"{y}_sem_at_opt": float(sems[b]),
            "mu_runner_up": float(mus[r]),
            "diff_to_runner_up": float(means[b] - means[r]),
            "diff_sem": float(np.hypot(sems[b], sems[r])),
            "p_best_vs_runner_up": p_runner,
            "p_flat": p_flat,
            "significant": significant and len(g) >= 3,
            "verdict": verdict,
            "test": method,
            "mu_opt_p16": float(np.percentile(picks, 16)),
            "mu_opt_p84": float(np.percentile(picks, 84)),
            "p_at_edge": float(np.mean((picks == mus.min()) | (picks == mus.max()))),
            "n_mu": len(mus),
            "n_seeds": int(g["n_seeds"].min()),
        })
        rows.append(row)
    return pd.DataFrame(rows)


def write_optima(sweep_dir: Path, table: pd.DataFrame) -> None:
    optima = friction_optima(table, zipped=zipped_groups(sweep_dir))
    atomic_write_with(sweep_dir / "optima.csv", lambda p: optima.to_csv(p, index=False))
