"""examples/paper/claims.py on constructed tables (seeds as replicates): each claim's test on
data built to satisfy or violate it, per model and stress component; and the committed
claims.csv against the committed tables."""

from __future__ import annotations

import csv
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).parent.parent
spec = importlib.util.spec_from_file_location("claims", ROOT / "examples/paper/claims.py")
claims = importlib.util.module_from_spec(spec)
sys.modules["claims"] = claims  # its dataclasses look their module up
spec.loader.exec_module(claims)

MUS = [0.27, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.75]
RESULTS = ROOT / "examples/paper/results"


def table(curve, noise=1.0, seeds=3, fields=(34.0,), seed=1, tangential=0.02, xz=None, mus=MUS):
    """A results table: tau_plate = curve(mu) + noise; tau_xz = xz(mu) (default a quarter of
    tau_plate) + noise; tau_paper = tau_xz; parts split in fixed proportions."""
    rng = np.random.default_rng(seed)
    rows = []
    for h in fields:
        for mu in mus:
            for s in range(1, seeds + 1):
                row = {"friction.mu": mu, "field.H_kA_per_m": h, "system.seed": s, "status": "completed",
                       "system.n_particles": 2000, "shear.rate_per_s": 100.0, "run.time_s": 0.05,
                       "system.volume_fraction": 0.1, "material.saturation_magnetization_A_per_m": 2e5,
                       "kinetics.rotation": "overdamped", "friction.rolling_mu": 0.0}
                plate = curve(mu) + rng.normal(0, noise)
                shear = (xz(mu) if xz else curve(mu) / 4) + rng.normal(0, noise / 4)
                for name, tau in (("plate", plate), ("xz", shear), ("paper", shear)):
                    row |= {f"tau_{name}_total_Pa": tau, f"tau_{name}_magnetic_Pa": 1.3 * tau,
                            f"tau_{name}_normal_Pa": -0.33 * tau, f"tau_{name}_tangential_Pa": tangential * tau,
                            f"tau_{name}_vdw_Pa": 0.01 * tau}
                rows.append(row)
    return prepared(pd.DataFrame(rows))


def prepared(t: pd.DataFrame) -> pd.DataFrame:
    """What claims.load adds: model, strain, the symmetric component."""
    t["model"] = t.apply(claims.model_label, axis=1)
    t["strain"] = t["shear.rate_per_s"] * t["run.time_s"]
    for part in ("magnetic", "vdw", "normal", "tangential", "total"):
        t[f"tau_symmetric_{part}_Pa"] = (t[f"tau_plate_{part}_Pa"] + t[f"tau_xz_{part}_Pa"]) / 2
    return t


def paper_curve(mu):  # flat to 1.5, optimum at 2.5 (+67 %), falls beyond
    return 300.0 + (0 if mu <= 1.5 else 200 * np.exp(-((mu - 2.5) / 0.6) ** 2))


def test_the_papers_curve_reproduces_claims_1_to_3():
    t = table(paper_curve)
    assert claims.claim_flat(t, "plate").verdict == "reproduced"
    d = claims.claim_optimum(t, "plate")
    assert d.verdict == "reproduced" and "-> 2.5" in d.effect
    assert claims.claim_share(t, "plate").verdict == "reproduced"


def test_claim_1_is_decided_by_equivalence_not_by_significance():
    # a 2.7 % rise, significant with 3 seeds at small noise: flat within the stated +-5 %
    t = table(lambda mu: 190.0 * (1.027 if mu >= 1.0 else 1.0), noise=0.5, mus=[0.27, 0.5, 1.0, 1.5])
    d = claims.claim_flat(t, "plate")
    assert d.verdict == "reproduced" and d.margin == "±5 % of the stress at mu 0.27"
    assert "+2." in d.effect and "(90 %)" in d.effect
    p = float(d.evidence.split("gives p = ")[1].split(",")[0])
    assert p < 0.05  # the old rule (refuted at p < 0.05) would have called it refuted
    assert claims.claim_flat(t, "plate", margin=0.01).verdict != "reproduced"  # the margin decides
    # a 40 % rise over 0.27-1.5 is not flat
    assert claims.claim_flat(table(lambda mu: 300 + 80 * mu), "plate").verdict == "refuted"


def test_claim_2_needs_a_strong_rise_and_a_fall_in_the_papers_window():
    assert claims.claim_optimum(table(lambda mu: 300.0), "plate").verdict == "refuted"  # flat
    mild = table(lambda mu: 300.0 + (0 if mu <= 1.5 else 30 * np.exp(-((mu - 2.5) / 0.6) ** 2)), noise=0.5)
    assert claims.claim_optimum(mild, "plate").verdict == "refuted"  # a 10 % optimum is not the paper's strong one
    late = table(lambda mu: 300.0 + (0 if mu <= 1.5 else 150 * (mu - 1.5)))  # still rising at 3.75
    assert claims.claim_optimum(late, "plate").verdict == "refuted"
    d = claims.claim_optimum(table(paper_curve), "plate")
    assert "probability" in d.evidence and "parabola vertex mu 2.5" in d.evidence


def test_a_verdict_names_its_component():
    # plate flat, xz with the paper's optimum: claim 2 refuted for plate, reproduced for xz
    t = table(lambda mu: 300.0, xz=lambda mu: paper_curve(mu) / 4)
    assert claims.claim_optimum(t, "plate").verdict == "refuted"
    assert claims.claim_optimum(t, "xz").verdict == "reproduced"
    rows = claims.friction_rows(t, "")
    by = {(r["claim"][:2], r["component"]): r["verdict"] for r in rows}
    assert by[("2.", "plate")] == "refuted" and by[("2.", "xz")] == "reproduced" and by[("2.", "paper")] == "reproduced"
    assert {r["component"] for r in rows} == {"plate", "xz", "paper", "symmetric"}
    assert all(r["model"] == "default" and r["n_particles"] == "2000" and r["strain"] == "5" for r in rows)


def test_fewer_than_three_seeds_is_insufficient_whatever_the_test_says():
    rows = claims.friction_rows(table(paper_curve, seeds=2), "")
    assert rows and all(r["verdict"] == "insufficient seeds" and r["seeds"] == 2 for r in rows if r["claim"][0] in "123")
    flat_row = next(r for r in rows if r["claim"].startswith("1.") and r["component"] == "plate")
    assert "the test alone would say reproduced" in flat_row["evidence"]


def test_claim_3_share_small_at_every_mu_and_of_either_sign():
    assert claims.claim_share(table(paper_curve, tangential=0.3), "plate").verdict == "refuted"
    assert claims.claim_share(table(paper_curve, tangential=-0.3), "plate").verdict == "refuted"
    assert claims.claim_share(table(paper_curve, tangential=0.02), "plate").verdict == "reproduced"


def test_models_are_named_by_what_differs_from_the_default():
    def label(**changes):
        row = {"friction.mu": 2.5, "kinetics.rotation": "overdamped", "friction.rolling_mu": 0.0}
        return claims.model_label(pd.Series(row | {k.replace("__", "."): v for k, v in changes.items()}))

    assert label() == "default"
    assert label(kinetics__rotation="none") == "rotation-none"
    assert label(friction__rolling_mu=2.5) == "rolling"
    assert label(friction__rolling_mu=0.5) == "rolling-0.5"
    assert label(kinetics__rotation="none", kinetics__normal_force_cap=10.0,
                 field__mutual_induction=True) == "rotation-none+cap-10+induction"


def test_a_sweep_can_be_named_for_its_model(tmp_path):
    t = table(paper_curve)
    t.drop(columns=["model", "strain"]).to_csv(tmp_path / "literal_results.csv", index=False)
    loaded = claims.load(f"pei2020-literal={tmp_path / 'literal_results.csv'}")
    assert set(loaded["model"]) == {"pei2020-literal"}
    assert np.allclose(loaded["tau_symmetric_total_Pa"], (loaded["tau_plate_total_Pa"] + loaded["tau_xz_total_Pa"]) / 2)
    rows = claims.friction_rows(loaded, "")
    assert {r["model"] for r in rows} == {"pei2020-literal"}
    assert next(r for r in rows if r["claim"].startswith("2.") and r["component"] == "plate")["verdict"] == "reproduced"


def fe3o4(curve, noise=0.5, seeds=3):
    rng = np.random.default_rng(2)
    rows = [{"field.H_kA_per_m": h, "system.seed": s, "status": "completed", "tau_plate_total_Pa": curve(h)
             + rng.normal(0, noise), "tau_xz_total_Pa": curve(h) / 4 + rng.normal(0, noise / 4)}
            for h in (34.0, 68.0, 103.0, 137.0, 171.0) for s in range(1, seeds + 1)]
    t = pd.DataFrame(rows)
    t["tau_paper_total_Pa"] = t["tau_xz_total_Pa"]
    t["tau_symmetric_total_Pa"] = (t["tau_plate_total_Pa"] + t["tau_xz_total_Pa"]) / 2
    return t


def test_claim_6_linear_by_equivalence_with_birge_scaled_errors():
    assert claims.claim_linear(fe3o4(lambda h: 50 + 0.8 * h), "plate").verdict == "reproduced"
    d = claims.claim_linear(fe3o4(lambda h: 50 + 1.4 * h - 0.0058 * h**2), "plate")
    assert d.verdict == "refuted" and "sqrt(chi2/dof)" in d.evidence
    # the scale factor is reported and never shrinks the errors
    scale = float(d.evidence.split("sqrt(chi2/dof) = ")[1].split(" ")[0])
    assert scale >= 1.0


def _conditions(curves: dict, column: str, noise: float = 1.0):
    parts = []
    for value, curve in curves.items():
        t = table(curve, noise=noise, fields=(171.0,))
        t[column] = value
        parts.append(t)
    return pd.concat(parts, ignore_index=True)


def peak(at):
    return lambda mu: 300.0 + 200 * np.exp(-((mu - at) / 0.6) ** 2)


def test_claims_7_and_8_need_an_optimum_and_compare_its_place():
    rate, phi = "shear.rate_per_s", "system.volume_fraction"
    same = claims.claim_optimum_shift(_conditions({60.0: peak(2.5), 100.0: peak(2.5)}, rate), rate, "plate", True)
    assert same.verdict == "reproduced" and same.margin == "±0.5 in mu"
    moved = claims.claim_optimum_shift(_conditions({60.0: peak(1.5), 100.0: peak(3.0)}, rate), rate, "plate", True)
    assert moved.verdict == "refuted"
    lower = claims.claim_optimum_shift(_conditions({0.1: peak(2.5), 0.2: peak(1.5)}, phi), phi, "plate", False)
    assert lower.verdict == "reproduced" and lower.effect.startswith("move -1")
    higher = claims.claim_optimum_shift(_conditions({0.1: peak(1.5), 0.2: peak(2.5)}, phi), phi, "plate", False)
    assert higher.verdict == "refuted"


def test_a_flat_or_monotonic_curve_has_no_optimum_to_move():
    rate = "shear.rate_per_s"
    flat = _conditions({60.0: lambda mu: 300.0, 100.0: lambda mu: 300.0}, rate)
    d = claims.claim_optimum_shift(flat, rate, "plate", True)
    assert d.verdict.startswith("inconclusive") and "no optimum" in d.verdict
    rising = _conditions({60.0: lambda mu: 300 + 100 * mu, 100.0: peak(2.5)}, rate)
    assert claims.claim_optimum_shift(rising, rate, "plate", True).verdict.startswith("refuted")


def test_the_shared_condition_of_the_rate_phi_sweep_serves_both_claims():
    t = pd.concat([table(peak(2.5)).assign(**{"shear.rate_per_s": r, "system.volume_fraction": f})
                   for r, f in ((100.0, 0.10), (60.0, 0.10), (100.0, 0.20))], ignore_index=True)
    by_rate, by_phi = claims.split_rate_phi(t)
    assert sorted(by_rate["shear.rate_per_s"].unique()) == [60.0, 100.0]
    assert set(by_rate["system.volume_fraction"]) == {0.10}
    assert sorted(by_phi["system.volume_fraction"].unique()) == [0.10, 0.20]
    assert set(by_phi["shear.rate_per_s"]) == {100.0}


def test_structure_claims_4_and_5():
    t = table(lambda mu: 300.0)
    low = t["friction.mu"] <= 0.5
    t["structure_frac_plate"] = np.where(low, 0.8, 0.2) + 0.01 * t["system.seed"]
    t["structure_frac_chain"] = 1 - t["structure_frac_plate"]
    t["structure_thickness_d"] = np.where(t["friction.mu"] > 1.5, 4.0, 2.5) + 0.05 * t["system.seed"]
    t["structure_mean_abs_dip_deg"] = np.where(t["friction.mu"] > 1.5, 25.0, 10.0) + 0.1 * t["system.seed"]
    assert claims.claim_plates(t).verdict == "reproduced"
    assert claims.claim_thicker(t).verdict == "reproduced"
    t["structure_mean_abs_dip_deg"] = 10.0 + 0.1 * t["system.seed"]  # thicker but not more inclined
    assert claims.claim_thicker(t).verdict == "refuted"
    t["structure_frac_plate"], t["structure_frac_chain"] = t["structure_frac_chain"], t["structure_frac_plate"]
    assert claims.claim_plates(t).verdict == "refuted"  # chains, not plates, at low friction


# --- the committed tables ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def committed():
    args = claims.committed_tables(RESULTS)
    return claims.load_all(args["large"] + args["medium"] + args["variants"] + args["long"])


def test_the_committed_claim_1_interval_is_the_hand_computation(committed):
    # H = 171 kA/m, tau_plate, mu 0.27 -> 1.0: +2.7 %, 90 % interval about +1 % to +4.5 % (issue 22)
    g = committed[(committed["model"] == "default") & (committed["field.H_kA_per_m"] == 171.0)
                  & (committed["strain"] == 5.0)]
    d = claims.claim_flat(g, "plate")
    assert d.verdict == "reproduced"
    est, lo, hi = (float(x) for x in d.effect.split(": ")[1].replace("%", "").replace("[", "").replace("]", "")
                   .replace(",", "").split()[:3])
    assert (est, lo, hi) == pytest.approx((2.77, 0.93, 4.62), abs=0.01)


def test_the_committed_claim_2_depends_on_the_component(committed):
    g = committed[(committed["model"] == "default") & (committed["field.H_kA_per_m"] == 34.0)]
    assert claims.claim_optimum(g, "plate").verdict == "refuted"  # upper bound on the rise +6.7 %
    # read as a +20 % rise, eq. 13 cannot decide it: the rise's upper bound passes 20 %
    paper = claims.claim_optimum(g, "paper", margin=0.20)
    assert paper.verdict == "inconclusive"
    assert "[-13, +29]" in paper.effect
    # against half the paper's own +102 % (claims.STRONG) the same interval refutes it
    assert claims.STRONG == pytest.approx(0.51)
    assert claims.claim_optimum(g, "paper").verdict == "refuted"


def test_the_committed_claims_csv_is_what_claims_py_makes_of_the_committed_tables(tmp_path):
    subprocess.run([sys.executable, str(ROOT / "examples/paper/claims.py"), "--tables", str(RESULTS), "-o", str(tmp_path)],
                   check=True, capture_output=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    fresh = (tmp_path / "claims.csv").read_text()
    assert fresh == (RESULTS / "claims.csv").read_text(), "claims.csv is stale: rerun examples/paper/claims.py --tables"
    rows = list(csv.DictReader((RESULTS / "claims.csv").open()))
    assert list(rows[0]) == claims.FIELDS
    assert {r["component"] for r in rows} == {"plate", "xz", "paper", "symmetric", "structure"}
    assert {r["model"] for r in rows} == {"default", "rotation-none", "rolling", "pei2020-literal"}
    assert all(r["verdict"] == "insufficient seeds" for r in rows if int(r["seeds"]) < 3)


def test_the_campaign_figures_still_load_claims_py():
    # campaign/figures.py loads claims.py without registering it as a module and uses its loaders
    spec = importlib.util.spec_from_file_location("figures", ROOT / "examples/paper/campaign/figures.py")
    figures = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(figures)
    variants = figures.claims.by_variant(figures.claims.load_all(
        [str(RESULTS / "model_variants_results.csv"), str(RESULTS / "model_variants_171_results.csv")]))
    assert set(variants) == {"rotation-none", "rolling"}
    means = figures.claims.seed_means(variants["rolling"], [claims.MU])
    assert list(means["n"]) == [3, 3] and means["mean"].iloc[0] == pytest.approx(116.63, abs=0.01)


def test_each_row_states_the_magnetization_law_its_runs_used():
    """The literal preset ran the paper's Langevin law; the default model's campaign the
    Froehlich-Kennelly law with chi0 = 10.5. A row's conditions name its own law (every row
    said Froehlich-Kennelly, the literal preset's too)."""
    rows = list(csv.DictReader((RESULTS / "claims.csv").open()))
    literal = [r for r in rows if r["model"] == "pei2020-literal"]
    assert literal and all("Froehlich-Kennelly" not in r["conditions"] and "Langevin" in r["conditions"]
                           for r in literal)
    assert all("Froehlich-Kennelly chi0 = 10.5" in r["conditions"] for r in rows if r["model"] == "default")


def test_an_optimum_not_shown_at_a_noisier_condition_is_no_move():
    """Claim 7: the same optimum (at 2.5, 10 % above both ends) at both rates, one rate's seeds
    scattering by 60 Pa: its optimum is not shown, which is not a move of the optimum
    (inconclusive; it said 'refuted'). A curve shown to rise to the end of the grid beside an
    optimum is one: refuted."""
    rate = "shear.rate_per_s"
    bump = lambda mu: 100.0 + 10.0 * (mu == 2.5)  # noqa: E731
    t = pd.concat([table(bump, noise=60.0, fields=(171.0,), seed=4).assign(**{rate: 60.0}),
                   table(bump, noise=1.0, fields=(171.0,)).assign(**{rate: 100.0})], ignore_index=True)
    assert claims._optimum_exists(claims.by_value(t[t[rate] == 100.0], claims.column("plate")))
    assert not claims._optimum_exists(claims.by_value(t[t[rate] == 60.0], claims.column("plate")))
    d = claims.claim_optimum_shift(t, rate, "plate", True)
    assert d.verdict.startswith("inconclusive"), d.verdict
    rising = _conditions({60.0: lambda mu: 300 + 100 * mu, 100.0: peak(2.5)}, rate)
    assert claims.claim_optimum_shift(rising, rate, "plate", True).verdict.startswith("refuted")


def test_structure_claims_take_the_seed_as_their_unit():
    """Runs of one seed at different mu share its starting layout, so they are not independent
    replicates: claims 4-5 average each seed's runs over the mu range first (claim 5 pairs the two
    ranges by seed) and their intervals have seeds - 1 degrees of freedom (5 mu x 3 seeds were
    taken as 15 runs, 14 degrees of freedom, an interval too narrow for a seed effect)."""
    t = table(lambda mu: 300.0, mus=(0.2, 0.3, 0.4, 0.5, 2.0, 2.5, 3.0, 3.75))
    seed_effect = {1: -0.15, 2: 0.0, 3: 0.15}
    s = t["system.seed"].map(seed_effect)
    jitter = 0.002 * (t["friction.mu"] * 10 % 3)
    t["structure_frac_plate"] = 0.5 + s + jitter
    t["structure_frac_chain"] = 0.4 - s
    t["structure_thickness_d"] = np.where(t["friction.mu"] > 1.5, 2.6, 2.5) * (1 + 2 * s) + jitter
    t["structure_mean_abs_dip_deg"] = np.where(t["friction.mu"] > 1.5, 11.0, 10.0) * (1 + s) + jitter
    plates = claims.claim_plates(t)
    assert "2 dof" in plates.test or "seed" in plates.test
    lead = plates.effect
    # three seed values of the lead, 0.1 - 0.3 s_k: mean 0.1, between-seed sd 0.3, t(2) = 4.30
    lo = float(lead.split("[")[1].split(",")[0])
    assert lo == pytest.approx(100 * (0.1 - 4.303 * 0.3 / np.sqrt(3)), abs=1.5)
    thicker = claims.claim_thicker(t)
    assert thicker.verdict != "reproduced" or "2 dof" in thicker.test
    assert "by seed" in thicker.test


def test_single_run_odds_also_for_one_starting_layout_at_every_mu():
    """The paper shows single runs, and does not say whether its runs at different mu started
    from one layout. Runs of one seed share theirs: where they move together (a seed offset of
    8 % against a 1 % scatter), one seed's curve shows a spurious maximum far less often than
    runs from fresh layouts would (the table said only the latter)."""
    t = table(lambda mu: 300.0, noise=3.0)
    offset = {1: -24.0, 2: 0.0, 3: 24.0}
    for name in ("plate", "xz", "paper", "symmetric"):
        t[f"tau_{name}_total_Pa"] += t["system.seed"].map(offset)
    rho = claims.layout_correlation(t, "tau_plate_total_Pa")
    assert rho > 0.9
    odds = claims.single_run_table(t)
    row = odds[odds["component"] == "plate"].iloc[0]
    assert row["layout_correlation"] == pytest.approx(rho)
    assert row["interior_5%_flat"] > 0.02  # a 8 % scatter between fresh layouts
    assert row["interior_5%_flat_one_layout"] < row["interior_5%_flat"] / 10
    d = claims.claim_optimum(t, "plate")
    assert "all from one layout" in d.evidence


def test_a_move_of_the_optimum_counts_resamples_without_one_against_the_claim():
    """Claim 7's interval of the optimum's move came from the resamples in which both curves have
    an interior maximum only. With a noisy interior mu (3.0) beside tight ends, the optimum at
    1.5 is shown, but 7.5 % of the pooled resamples put the largest value at an end: the move is
    unknown there. It said 'reproduced' ([-0.24, +0.26] within +-0.5) from the other 92.5 %; such
    resamples now count as outside on either side, so more than 5 % of them leave the 90 %
    interval unbounded: inconclusive. A sharper optimum (1.5 at 150) keeps its verdict."""
    rate = "shear.rate_per_s"

    def curve_table(top):
        rows = []
        values = {0.5: [100.0, 100.2, 99.8], 1.5: [top, top + 0.2, top - 0.2], 2.0: [104.0, 104.2, 103.8],
                  3.0: [40.0, 60.0, 80.0], 3.75: [100.0, 100.1, 99.9]}
        for r in (60.0, 100.0):
            for mu, vals in values.items():
                for s, x in enumerate(vals, start=1):
                    rows.append({"friction.mu": mu, "system.seed": s, rate: r, "status": "completed",
                                 "tau_plate_total_Pa": x})
        return pd.DataFrame(rows)

    d = claims.claim_optimum_shift(curve_table(130.0), rate, "plate", True)
    assert d.verdict.startswith("inconclusive"), (d.verdict, d.evidence)
    assert "92 % of resamples" in d.evidence or "93 % of resamples" in d.evidence
    assert claims.claim_optimum_shift(curve_table(150.0), rate, "plate", True).verdict == "reproduced"


def test_a_confirmation_table_takes_its_fixed_conditions_from_its_own_matrix(tmp_path):
    """A committed table leaves out what its matrix holds fixed; for a confirmation's table
    (confirm/literal_rate_phi.toml: H 171 kA/m, Ms 366 kA/m, the literal preset's rotation none,
    cap and induction) they were read from the paper's base scene (H 34, Ms 200, overdamped)."""
    rows = [{"system.seed": 1, "friction.mu": mu, "shear.rate_per_s": 100.0, "run.time_s": 0.05,
             "system.volume_fraction": 0.1, "status": "completed", "tau_plate_total_Pa": 100.0 + mu,
             "tau_xz_total_Pa": 50.0} for mu in (0.5, 2.5)]
    path = tmp_path / "literal_rate_phi_results.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    got = claims.load(f"pei2020-literal={path}")
    assert (got[claims.H] == 171.0).all() and (got[claims.MS] == 366e3).all()
    assert (got[claims.ROTATION] == "none").all() and (got[claims.CAP] == 10.0).all()
    assert (got[claims.INDUCTION]).all() and (got["model"] == "pei2020-literal").all()


def test_the_optimum_figure_states_the_model_and_law_of_its_runs(tmp_path):
    """campaign/figures.py optimum had a fixed caption (Froehlich-Kennelly chi0 = 10.5, the
    default model's): under the literal preset's runs it named the wrong law and no cap."""
    spec = importlib.util.spec_from_file_location("figures", ROOT / "examples/paper/campaign/figures.py")
    figures = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(figures)
    rows = [{"system.seed": 1, "friction.mu": mu, "shear.rate_per_s": 100.0, "run.time_s": 0.05,
             "system.volume_fraction": 0.1, "status": "completed", "tau_plate_total_Pa": 100.0 + mu}
            for mu in (0.5, 2.5)]
    path = tmp_path / "literal_rate_phi_results.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    text = figures.conditions_of(figures.claims.load(f"pei2020-literal={path}"))
    for part in ("model pei2020-literal", "Ms = 366 kA/m", "H = 171 kA/m", "langevin law", "rotation none",
                 "normal-force cap 10", "mutual induction"):
        assert part in text, text
    text = figures.conditions_of(figures.claims.load(str(RESULTS / "rate_phi_results.csv")))
    for part in ("model default", "frohlich-kennelly law chi0 = 10.5", "rotation overdamped", "no normal-force cap",
                 "no mutual induction"):
        assert part in text, text
    mixed = figures.claims.load(str(RESULTS / "rate_phi_results.csv"))
    mixed.loc[mixed.index[0], claims.CAP] = 10.0  # one capped run among uncapped ones: neither value is the caption's
    text = figures.conditions_of(mixed)
    assert "the normal-force cap varies" in text and "cap 10" not in text, text


def test_claims_7_8_say_when_their_averaging_windows_drift():
    """Claims 1-2 said how many of their windows drift; 7-8 did not, though the literal preset's
    runs at Ms = 366 kA/m rise 4x over their window (a mean that depends on the window)."""
    rows = [{"friction.mu": mu, "shear.rate_per_s": rate, "system.seed": s, "status": "completed",
             "tau_plate_total_Pa": 100.0 + 10 * mu + s, "tau_plate_total_Pa_stationary": not (mu == 2.5 and s == 1)}
            for rate in (60.0, 100.0) for mu in (0.5, 2.5, 3.75) for s in (1, 2, 3)]
    decision = claims.claim_optimum_shift(pd.DataFrame(rows), claims.RATE, "plate", True)
    assert "2 of 18 averaging windows drift" in decision.evidence, decision.evidence
    unmeasured = pd.DataFrame(rows).assign(tau_plate_total_Pa_stationary=float("nan"))  # not measured: no drift
    assert "drift" not in claims.claim_optimum_shift(unmeasured, claims.RATE, "plate", True).evidence


def test_the_optimum_figure_draws_a_drifting_point_open_and_counts_one_seed_as_one(tmp_path):
    """The literal preset's claims-7-8 figure drew mu = 2.5 at 10 % (a run whose stress rises
    4x over its averaging window) as a steady point, and its legend read '(1 seeds)'."""
    import types

    import matplotlib.pyplot as plt

    spec = importlib.util.spec_from_file_location("figures", ROOT / "examples/paper/campaign/figures.py")
    figures = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(figures)
    rows = [{"system.seed": 1, "friction.mu": mu, "shear.rate_per_s": rate, "run.time_s": 0.05,
             "system.volume_fraction": phi, "status": "completed", "tau_plate_total_Pa": 100.0 + mu,
             "tau_plate_total_Pa_stationary": not (mu == 2.5 and phi == 0.1 and rate == 100.0)}
            for mu in (0.5, 2.5, 3.75) for rate, phi in ((100.0, 0.1), (60.0, 0.1), (100.0, 0.2))]
    path = tmp_path / "t.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    out = tmp_path / "o.png"
    caption, drifting = figures.optimum(types.SimpleNamespace(rate_phi=f"pei2020-literal={path}", out=str(out)))
    assert out.exists()
    # the 100 1/s, 10 % point at mu 2.5 sits in both claims' panels (top and normalised rows)
    assert sorted(drifting) == [("claim 7", "100 1/s, phi 0.10", 2.5), ("claim 8", "phi 0.1, 100 1/s", 2.5)], drifting
    assert "open markers (2)" in caption and "drifts over its averaging window" in caption, caption
    fig = plt.figure(1) if plt.get_fignums() else None
    assert fig is None  # the figure is closed once written
    labels = figures.legend_label("{:g} 1/s", 100.0, 1), figures.legend_label("{:g} 1/s", 100.0, 3)
    assert labels == ("100 1/s (1 seed)", "100 1/s (3 seeds)"), labels
