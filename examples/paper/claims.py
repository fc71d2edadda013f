"""The paper's qualitative claims against the campaign's tables (issue 10): claims.csv.

    python examples/paper/claims.py --large SWEEP [--medium SWEEP ...] [--fe3o4 SWEEP]
        [--variants SWEEP] [--rate-phi SWEEP | --rate SWEEP --phi SWEEP] [--long SWEEP]
        -o examples/paper/results/

--medium may be given once per field (medium friction at 34 and at 171 kA/m). --rate-phi is
campaign/rate_phi.toml's sweep: its 10 % runs answer claim 7, its 100 1/s runs claim 8.
--long is campaign/strain10.toml's sweep (claim 1's conditions at strain 10): its numbers are
added to claim 1's evidence.

Each SWEEP is a sweep directory (results.csv, with structure_* columns after
`mrlammps analyze SWEEP`). Every verdict rests on the runs' seeds as replicates: per
condition the mean over seeds and its between-seed standard error; a claim of "no effect"
or of a trend is decided by a test on the seeds' values (one-way ANOVA, Welch t), at the
5 % level. A claim whose runs are missing is `inconclusive` with the reason. The columns:
claim, verdict (reproduced / refuted / inconclusive), n_particles, seeds, evidence.

The verdict is the default model's (--large, --medium, --fe3o4). With --variants (a sweep
over kinetics.rotation / friction.rolling_mu, campaign/model_variants.toml) claims 1-3 and
5 are tested again per model variant, and the evidence ends with each variant's verdict
and numbers, so a reader sees which model choice, if any, brings a claim back.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

Y = "tau_plate_total_Pa"
MU, H, SEED = "friction.mu", "field.H_kA_per_m", "system.seed"
ALPHA = 0.05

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


MS = "material.saturation_magnetization_A_per_m"
CONDITION_COLUMNS = ("system.n_particles", "field.H_kA_per_m", "friction.mu", "kinetics.rotation",
                     "friction.rolling_mu", "shear.rate_per_s", "system.volume_fraction", MS)


def load(sweep: str | None) -> pd.DataFrame | None:
    """The completed runs of a sweep; a condition the matrix does not vary (and so has no
    column) is read from each run's resolved scene, defaults included."""
    if not sweep:
        return None
    path = Path(sweep) / "results.csv"
    if not path.exists():
        return None
    table = pd.read_csv(path)
    table = table[table["status"] == "completed"].copy()
    missing = [c for c in CONDITION_COLUMNS if c not in table.columns]
    if missing and "key" in table.columns and len(table):
        from mrlammps import load_run  # noqa: PLC0415

        scenes = [load_run(Path(sweep) / "runs" / k).scene for k in table["key"]]
        for column in missing:
            section, name = column.split(".")
            table[column] = [getattr(getattr(sc, section), name) for sc in scenes]
    return table


def load_all(sweeps: list[str] | None) -> pd.DataFrame | None:
    """Several sweeps of one study (e.g. medium friction at two fields) as one table."""
    tables = [t for t in (load(s) for s in sweeps or []) if t is not None]
    return pd.concat(tables, ignore_index=True) if tables else None


def seed_means(table: pd.DataFrame, by: list[str], y: str = Y) -> pd.DataFrame:
    """Per condition: mean over seeds, between-seed standard error, seeds, and the values."""
    rows = []
    for key, g in table.groupby(by, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        v = g[y].to_numpy(dtype=float)
        v = v[np.isfinite(v)]
        rows.append({**dict(zip(by, key)), "mean": v.mean() if len(v) else math.nan,
                     "sem": v.std(ddof=1) / math.sqrt(len(v)) if len(v) > 1 else math.nan,
                     "n": len(v), "values": v})
    return pd.DataFrame(rows)


def fmt(m: float, s: float, unit: str = "Pa") -> str:
    return f"{m:.4g} ± {s:.2g} {unit}" if math.isfinite(s) else f"{m:.4g} {unit}"


def welch(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided p of Welch's t on two sets of seed values (nan with fewer than 2 each)."""
    if len(a) < 2 or len(b) < 2:
        return math.nan
    return float(stats.ttest_ind(a, b, equal_var=False).pvalue)


def sizes(table: pd.DataFrame) -> tuple[str, str]:
    n = sorted(set(table.get("system.n_particles", pd.Series(["?"])).dropna().astype(int).astype(str)))
    seeds = table.groupby([c for c in (MU, H) if c in table.columns]).size() if SEED in table.columns else None
    return "/".join(n), (f"{int(seeds.min())}" if seeds is not None and len(seeds) else "1")


def drift_note(table: pd.DataFrame) -> str:
    """How many of the runs' averaging windows drift (statistics.drift_test on the headline)."""
    col = f"{Y}_stationary"
    if col not in table.columns or not len(table):
        return ""
    drifting = ~table[col].astype(str).str.lower().isin(["true", "1"])
    per = table.get(f"{Y}_drift_per_window")
    size = f", mean drift {per[drifting].mean():+.3g} Pa over the window" if per is not None and drifting.any() else ""
    return f" [{int(drifting.sum())} of {len(table)} windows drift (not stationary at this strain){size}]"


def claim_flat(large: pd.DataFrame) -> tuple[str, str]:
    parts, verdicts = [], []
    for h, g in large.groupby(H):
        g = g[(g[MU] >= 0.2) & (g[MU] <= 1.5)]
        means = seed_means(g, [MU])
        if len(means) < 2 or (means["n"] < 2).any():
            parts.append(f"H = {h:g} kA/m: fewer than 2 mu values with 2+ seeds")
            verdicts.append("inconclusive")
            continue
        # one-way ANOVA over the mu values (Welch's t when there are only two)
        p = (float(stats.f_oneway(*means["values"]).pvalue) if len(means) > 2
             else welch(*means["values"]))
        spread = (means["mean"].max() - means["mean"].min()) / means["mean"].mean()
        parts.append(f"H = {h:g} kA/m: " + ", ".join(f"mu {r[MU]:g}: {fmt(r['mean'], r['sem'])}"
                                                     for _, r in means.iterrows())
                     + f"; {'ANOVA' if len(means) > 2 else 'Welch t'} over mu p = {p:.2g}, range {100 * spread:.1f} % of the mean")
        verdicts.append("reproduced" if p > ALPHA else "refuted")
    return _combine(verdicts), "; ".join(parts)


def long_window_note(long: pd.DataFrame | None) -> str:
    """Claim 1 at a longer strain (campaign/strain10.toml): the same conditions averaged over
    a later, longer window, so a difference that is start-up relaxation would fade there."""
    if long is None or not len(long) or long[MU].nunique() < 2:
        return ""
    parts = []
    for h, g in long.groupby(H):
        means = seed_means(g, [MU]).sort_values(MU)
        lo, hi = means.iloc[0], means.iloc[-1]
        p = welch(lo["values"], hi["values"])
        window = f"{g['run.time_s'].iloc[0] * 500:g}-{g['run.time_s'].iloc[0] * 1e3:g} ms" if "run.time_s" in g else "a longer window"
        parts.append(f"H = {h:g} kA/m at strain {g['shear.rate_per_s'].iloc[0] * g['run.time_s'].iloc[0]:g} "
                     f"(averaged over {window}, {int(means['n'].min())} seeds): mu {lo[MU]:g}: {fmt(lo['mean'], lo['sem'])}, "
                     f"mu {hi[MU]:g}: {fmt(hi['mean'], hi['sem'])}, {100 * (hi['mean'] / lo['mean'] - 1):+.1f} % "
                     f"(Welch p = {p:.2g}){drift_note(g)}")
    return " [longer runs: " + "; ".join(parts) + "]"


def claim_optimum(large: pd.DataFrame) -> tuple[str, str]:
    parts, verdicts = [], []
    for h, g in large.groupby(H):
        means = seed_means(g, [MU]).sort_values(MU)
        if (means[MU] > 1.5).sum() < 2 or not (means[MU] == 1.5).any():
            parts.append(f"H = {h:g} kA/m: needs mu = 1.5 and 2+ values above")
            verdicts.append("inconclusive")
            continue
        above = means[means[MU] > 1.5]
        best = above.loc[above["mean"].idxmax()]
        ref = means[means[MU] == 1.5].iloc[0]
        last = means.iloc[-1]
        p_rise = welch(best["values"], ref["values"])
        p_fall = welch(best["values"], last["values"]) if last[MU] != best[MU] else math.nan
        rises = best["mean"] > ref["mean"] and p_rise < ALPHA
        falls = last[MU] != best[MU] and best["mean"] > last["mean"] and p_fall < ALPHA
        where = 2.0 <= best[MU] <= 2.75
        fall = (f" and mu {last[MU]:g} {fmt(last['mean'], last['sem'])} (p = {p_fall:.2g})" if last[MU] != best[MU]
                else " (the largest mu: no fall beyond it)")
        parts.append(f"H = {h:g} kA/m: largest above 1.5 at mu {best[MU]:g} ({fmt(best['mean'], best['sem'])}) vs "
                     f"mu 1.5 {fmt(ref['mean'], ref['sem'])} (Welch p = {p_rise:.2g})" + fall)
        if rises and falls and where:
            verdicts.append("reproduced")
        elif not rises and not (np.isfinite(p_rise) and p_rise < ALPHA):
            verdicts.append("refuted")  # no significant rise above mu = 1.5
        else:
            verdicts.append("inconclusive")
    return _combine(verdicts), "; ".join(parts)


def per_field(claim):
    """The claim tested at each field on its own (no silent average over fields): the
    verdicts combined, the evidence prefixed by the field."""
    def test(table: pd.DataFrame) -> tuple[str, str]:
        if H not in table.columns or table[H].nunique() <= 1:
            verdict, evidence = claim(table)
            h = f"H = {table[H].iloc[0]:g} kA/m: " if H in table.columns and len(table) else ""
            return verdict, h + evidence
        results = [(h, claim(g)) for h, g in table.groupby(H)]
        return (_combine([v for _, (v, _) in results]),
                "; ".join(f"H = {h:g} kA/m: {v}: {ev}" for h, (v, ev) in results))
    return test


def claim_share(large: pd.DataFrame) -> tuple[str, str]:
    cols = [c for c in ("magnetic", "vdw", "normal", "tangential") if f"tau_plate_{c}_Pa" in large.columns]
    share = large[f"tau_plate_tangential_Pa"] / large[Y]
    mag = large["tau_plate_magnetic_Pa"] / large[Y]
    by_mu = large.assign(share=share).groupby(MU)["share"].agg(["mean", "max"])
    small = bool((share.abs() < 0.1).all())
    dominant = bool((large["tau_plate_magnetic_Pa"] >= large[[f"tau_plate_{c}_Pa" for c in cols]].max(axis=1)).all())
    ev = (f"tangential share of tau_plate over {len(large)} runs: mean {share.mean():.3f}, largest "
          f"{share.abs().max():.3f} (per mu: " + ", ".join(f"{m:g}: {r['mean']:.3f}" for m, r in by_mu.iterrows())
          + f"); magnetic part / total: {mag.mean():.2f} (min {mag.min():.2f}); magnetic the largest contribution "
          f"in {'every' if dominant else 'not every'} run")
    return ("reproduced" if small and dominant else "refuted"), ev


def claim_plates(large: pd.DataFrame, medium: pd.DataFrame | None) -> tuple[str, str]:
    return per_field(_plates)(pd.concat([t for t in (large, medium) if t is not None], ignore_index=True))


def _plates(table: pd.DataFrame) -> tuple[str, str]:
    col = "structure_frac_plate"
    if col not in table.columns:
        return "inconclusive", "no structure columns (run `mrlammps analyze` on the sweeps)"
    low = table[(table[MU] >= 0.2) & (table[MU] <= 0.5) & table[col].notna()]
    if len(low) < 2:
        return "inconclusive", "fewer than 2 analysed runs at mu 0.2-0.5 (run `mrlammps analyze` on the sweeps)"
    classes = [c for c in table.columns if c.startswith("structure_frac_") and c not in
               ("structure_frac_percolating",)]
    fr = low[classes].mean()
    top = fr.idxmax().removeprefix("structure_frac_")
    ev = (f"mu 0.2-0.5 ({len(low)} runs): particle fraction by class " +
          ", ".join(f"{c.removeprefix('structure_frac_')} {v:.2f}" for c, v in fr.sort_values(ascending=False).items())
          + f"; plates (by cross-section and periodicity, analysis.py) {fmt(low[col].mean(), low[col].std(ddof=1) / math.sqrt(len(low)), '')}")
    return ("reproduced" if top == "plate" else "refuted"), ev


def claim_thicker(large: pd.DataFrame) -> tuple[str, str]:
    need = ("structure_thickness_d", "structure_mean_abs_dip_deg")
    if not all(c in large.columns for c in need):
        return "inconclusive", "no structure columns (run `mrlammps analyze` on the sweeps)"
    large = large.dropna(subset=list(need))
    lo, hi = large[large[MU] <= 0.5], large[large[MU] > 1.5]
    if len(lo) < 2 or len(hi) < 2:
        return "inconclusive", "fewer than 2 analysed runs at mu <= 0.5 or at mu > 1.5"
    out, signs = [], []
    for c in need:
        a, b = lo[c].dropna().to_numpy(), hi[c].dropna().to_numpy()
        p = welch(b, a)
        signs.append((b.mean() > a.mean(), p < ALPHA))
        out.append(f"{c.removeprefix('structure_')}: mu <= 0.5 {fmt(a.mean(), a.std(ddof=1) / math.sqrt(len(a)), '')} "
                   f"vs mu > 1.5 {fmt(b.mean(), b.std(ddof=1) / math.sqrt(len(b)), '')} (Welch p = {p:.2g})")
    if all(up and sig for up, sig in signs):
        verdict = "reproduced"
    elif any(sig and not up for up, sig in signs) or all(not sig for _, sig in signs):
        verdict = "refuted"
    else:
        verdict = "inconclusive"
    return verdict, "; ".join(out)


def claim_linear(fe: pd.DataFrame | None) -> tuple[str, str]:
    if fe is None or fe[H].nunique() < 3:
        return "inconclusive", "the Fe3O4@SiO2 field sweep has not been run at this size yet"
    means = seed_means(fe, [H]).sort_values(H)
    x, y = means[H].to_numpy(float), means["mean"].to_numpy(float)
    w = 1 / np.maximum(means["sem"].fillna(means["sem"].max()).to_numpy(float), 1e-12) ** 2
    lin = np.polyfit(x, y, 1, w=np.sqrt(w))
    quad, cov = np.polyfit(x, y, 2, w=np.sqrt(w), cov="unscaled")
    curv, curv_err = quad[0], math.sqrt(cov[0, 0])
    fixed = []  # the sweep's own conditions (it is not the large-friction material)
    for column, label, scale in (("material.preset", "{}", None), ("friction.mu", "mu = {:g}", 1.0),
                                 ("material.youngs_modulus_Pa", "E = {:g} GPa", 1e-9)):
        if column in fe.columns and fe[column].nunique() == 1:
            value = fe[column].iloc[0]
            fixed.append(label.format(value if scale is None else float(value) * scale))
    ev = ((", ".join(fixed) + ", " + f"{int(means['n'].min())} seeds per field: " if fixed else "")
          + ", ".join(f"H {r[H]:g}: {fmt(r['mean'], r['sem'])}" for _, r in means.iterrows())
          + f"; linear fit slope {lin[0]:.3g} Pa per kA/m; quadratic term {curv:.3g} ± {curv_err:.2g}")
    return ("reproduced" if abs(curv) < 2 * curv_err else "refuted"), ev


def optimum_of(means: pd.DataFrame) -> dict:
    """The friction coefficient of the largest stress on one curve (seed means against mu),
    and whether it is an optimum: inside the mu grid and above both ends of the curve at the
    5 % level (Welch t on the seeds). At the grid's edge, or not significantly above an end,
    the curve has no optimum (flat or monotonic) and there is nothing to move."""
    means = means.sort_values(MU).reset_index(drop=True)
    i = int(means["mean"].idxmax())
    best, first, last = means.iloc[i], means.iloc[0], means.iloc[-1]
    p_first = welch(best["values"], first["values"]) if i > 0 else math.nan
    p_last = welch(best["values"], last["values"]) if i < len(means) - 1 else math.nan
    interior = 0 < i < len(means) - 1
    exists = bool(interior and p_first < ALPHA and p_last < ALPHA)
    return {"mu": float(best[MU]), "mean": best["mean"], "sem": best["sem"], "n": int(best["n"]),
            "exists": exists, "p_first": p_first, "p_last": p_last, "interior": interior, "curve": means}


def _curve_text(opt: dict) -> str:
    curve = ", ".join(f"mu {r[MU]:g}: {fmt(r['mean'], r['sem'])}" for _, r in opt["curve"].iterrows())
    if opt["exists"]:
        shape = f"optimum at mu {opt['mu']:g} (above mu's ends, p = {opt['p_first']:.2g}, {opt['p_last']:.2g})"
    elif not opt["interior"]:
        shape = f"no optimum: the largest stress is at the grid's end, mu {opt['mu']:g}"
    else:
        shape = (f"no optimum: the largest stress (mu {opt['mu']:g}) is not above both ends at 5 % "
                 f"(p = {opt['p_first']:.2g}, {opt['p_last']:.2g})")
    return f"{curve}; {shape}"


def claim_optimum_shift(table: pd.DataFrame | None, by: str, same: bool) -> tuple[str, str]:
    """Claim 7 (same=True: the optimum stays) or 8 (same=False: it is at a lower mu for the
    larger value of `by`). Decided only where an optimum exists; a flat or monotonic curve
    at both values leaves nothing to move: inconclusive, with the curves as evidence."""
    if table is None or by not in table.columns or table[by].nunique() < 2:
        return "inconclusive", f"the {by} study has not been run at this size yet"
    opts = {v: optimum_of(seed_means(g, [MU])) for v, g in table.groupby(by)}
    seeds = sorted({int(n) for o in opts.values() for n in o["curve"]["n"]})
    fixed = [f"{label} {float(table[c].iloc[0]) * scale:g}{unit}" for c, label, scale, unit in
             ((MS, "Ms", 1e-3, " kA/m"), (H, "H", 1.0, " kA/m"), ("system.n_particles", "N", 1.0, ""))
             if c in table.columns and table[c].nunique() == 1]
    ev = (", ".join(fixed) + ": " if fixed else "") + "; ".join(f"{by} {v:g}: {_curve_text(o)}" for v, o in opts.items())
    ev += f" ({'/'.join(map(str, seeds))} seeds per point; the mu grid sets the resolution)"
    found = {v: o for v, o in opts.items() if o["exists"]}
    if not found:
        return "inconclusive", "no optimum in mu at either value, so none to move: " + ev
    if len(found) < len(opts):
        return ("refuted" if same else "inconclusive"), "an optimum at one value only: " + ev
    lo, hi = sorted(found)[0], sorted(found)[-1]
    if same:
        return ("reproduced" if len({o["mu"] for o in found.values()}) == 1 else "refuted"), ev
    return ("reproduced" if found[hi]["mu"] < found[lo]["mu"] else "refuted"), ev


def split_rate_phi(table: pd.DataFrame | None) -> tuple[pd.DataFrame | None, pd.DataFrame | None]:
    """The claims-7-8 sweep (campaign/rate_phi.toml) shares its 100 1/s, 10 % condition:
    claim 7 takes the 10 % runs (60 vs 100 1/s), claim 8 the 100 1/s runs (10 vs 20 %)."""
    if table is None:
        return None, None
    rate, phi = "shear.rate_per_s", "system.volume_fraction"
    return (table[np.isclose(table[phi], 0.10)].copy(), table[np.isclose(table[rate], 100.0)].copy())


ROTATION, ROLLING = "kinetics.rotation", "friction.rolling_mu"


def variant_label(row: pd.Series) -> str:
    """A model variant named by what differs from the default model."""
    rotation = row.get(ROTATION, "overdamped")
    rolling = float(row.get(ROLLING, 0.0) or 0.0)
    if rolling > 0:
        same = math.isclose(rolling, float(row[MU]))
        return f"rotation {rotation} + rolling resistance ({'rolling_mu = mu' if same else f'rolling_mu {rolling:g}'})"
    return f"rotation {rotation}"


def by_variant(variants: pd.DataFrame | None) -> dict[str, pd.DataFrame]:
    if variants is None or not len(variants):
        return {}
    labels = variants.apply(variant_label, axis=1)
    return {name: g for name, g in variants.groupby(labels, sort=True)}


def with_variants(result: tuple[str, str], claim, variants: dict[str, pd.DataFrame]) -> tuple[str, str]:
    """The default model's verdict, its evidence, then each variant's verdict and evidence."""
    verdict, evidence = result
    if not variants:
        return verdict, evidence
    extra = []
    for name, table in variants.items():
        v, ev = claim(table)
        extra.append(f"[variant {name}, {sizes(table)[0]} spheres, {sizes(table)[1]} seeds: {v}; {ev}]")
    return verdict, f"default model: {evidence} " + " ".join(extra)


def _combine(verdicts: list[str]) -> str:
    if verdicts and all(v == "reproduced" for v in verdicts):
        return "reproduced"
    if "refuted" in verdicts:
        return "refuted"
    return "inconclusive"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name in ("large", "medium", "fe3o4", "variants", "rate", "phi", "rate-phi", "long"):
        several = name in ("large", "medium", "variants")  # one study over several sweeps (fields)
        ap.add_argument(f"--{name}", nargs="+" if several else None, action="extend" if several else "store")
    ap.add_argument("-o", "--output", default="examples/paper/results")
    ap.add_argument("--conditions", default="", help="prefixed to the evidence of the claims the sweeps answer")
    args = ap.parse_args()
    large, medium = load_all(args.large), load_all(args.medium)
    rate_from_both, phi_from_both = split_rate_phi(load(args.rate_phi))
    rate_table = load(args.rate) if args.rate else rate_from_both
    phi_table = load(args.phi) if args.phi else phi_from_both
    if large is None:
        raise SystemExit("error: --large SWEEP (with results.csv) is required")
    n, seeds = sizes(large)
    rows = []
    variants = by_variant(load_all(args.variants))
    # claim 1 over 0.2 <= mu <= 1.5 takes the medium-friction runs too (same model, same field)
    low = pd.concat([t for t in (large, medium) if t is not None], ignore_index=True)
    share, thicker = per_field(claim_share), per_field(claim_thicker)
    results = [with_variants(claim_flat(low), claim_flat, variants),
               with_variants(claim_optimum(large), claim_optimum, variants),
               with_variants(share(low), share, variants), claim_plates(large, medium),
               with_variants(thicker(large), thicker, variants), claim_linear(load(args.fe3o4)),
               claim_optimum_shift(rate_table, "shear.rate_per_s", same=True),
               claim_optimum_shift(phi_table, "system.volume_fraction", same=False)]
    note = drift_note(large)
    results[0] = (results[0][0], results[0][1] + long_window_note(load(args.long)))
    for k, (claim, (verdict, evidence)) in enumerate(zip(CLAIMS, results)):
        if k < 2 and note:
            evidence += note
        if args.conditions and not evidence.startswith("the ") and "not been run" not in evidence:
            evidence = f"{args.conditions}: {evidence}"
        own = {6: (rate_table, "shear.rate_per_s"), 7: (phi_table, "system.volume_fraction")}.get(k)
        row_seeds = seeds
        if own and own[0] is not None and len(own[0]):  # claims 7-8 have their own (fewer) seeds
            row_seeds = str(int(own[0].groupby([MU, own[1]]).size().min()))
        rows.append({"claim": claim, "verdict": verdict, "n_particles": n, "seeds": row_seeds, "evidence": evidence})
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "claims.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    for r in rows:
        print(f"{r['verdict']:>12}  {r['claim']}\n              {r['evidence']}")


if __name__ == "__main__":
    main()
