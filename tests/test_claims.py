"""examples/paper/claims.py on constructed tables: each verdict against data built to
satisfy or violate its claim (seeds as replicates)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

spec = importlib.util.spec_from_file_location("claims", Path(__file__).parent.parent / "examples/paper/claims.py")
claims = importlib.util.module_from_spec(spec)
spec.loader.exec_module(claims)

MUS = [0.27, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.75]


def table(curve, noise=3.0, seeds=3, fields=(34.0,), rng=np.random.default_rng(1), tangential=0.02):
    rows = []
    for h in fields:
        for mu in MUS:
            for s in range(1, seeds + 1):
                tau = curve(mu) + rng.normal(0, noise)
                rows.append({"friction.mu": mu, "field.H_kA_per_m": h, "system.seed": s, "status": "completed",
                             "system.n_particles": 2000, "tau_plate_total_Pa": tau,
                             "tau_plate_magnetic_Pa": 1.3 * tau, "tau_plate_normal_Pa": -0.33 * tau,
                             "tau_plate_tangential_Pa": tangential * tau, "tau_plate_vdw_Pa": 0.01 * tau})
    return pd.DataFrame(rows)


def paper_curve(mu):  # flat to 1.5, optimum at 2.5, falls beyond
    return 300.0 + (0 if mu <= 1.5 else 200 * np.exp(-((mu - 2.5) / 0.6) ** 2))


def test_the_papers_curve_reproduces_claims_1_to_3():
    t = table(paper_curve)
    assert claims.claim_flat(t)[0] == "reproduced"
    verdict, evidence = claims.claim_optimum(t)
    assert verdict == "reproduced" and "mu 2.5" in evidence
    assert claims.claim_share(t)[0] == "reproduced"


def test_a_rising_low_friction_stress_refutes_claim_1_and_a_flat_one_refutes_claim_2():
    rising = table(lambda mu: 300 + 40 * mu)
    assert claims.claim_flat(rising)[0] == "refuted"
    flat = table(lambda mu: 300.0)
    assert claims.claim_optimum(flat)[0] == "refuted"  # no rise above mu = 1.5
    assert claims.claim_share(table(paper_curve, tangential=0.3))[0] == "refuted"


def test_an_optimum_outside_the_papers_range_is_not_reproduced():
    late = table(lambda mu: 300.0 + (0 if mu <= 1.5 else 150 * (mu - 1.5)))  # still rising at 3.75
    assert claims.claim_optimum(late)[0] != "reproduced"


def test_missing_studies_are_inconclusive_with_a_reason():
    verdict, evidence = claims.claim_linear(None)
    assert verdict == "inconclusive" and "not been run" in evidence
    assert claims.claim_plates(table(paper_curve), None)[0] == "inconclusive"


def test_variants_get_their_own_verdicts_beside_the_default_models():
    default = table(lambda mu: 300.0)  # flat: claim 2 refuted for the default model
    rising = table(paper_curve)
    rising["kinetics.rotation"], rising["friction.rolling_mu"] = "none", 0.0
    rolled = table(lambda mu: 300.0)
    rolled["kinetics.rotation"], rolled["friction.rolling_mu"] = "overdamped", rolled["friction.mu"]
    variants = claims.by_variant(pd.concat([rising, rolled], ignore_index=True))
    assert set(variants) == {"rotation none", "rotation overdamped + rolling resistance (rolling_mu = mu)"}
    verdict, evidence = claims.with_variants(claims.claim_optimum(default), claims.claim_optimum, variants)
    assert verdict == "refuted"
    assert "[variant rotation none, 2000 spheres, 3 seeds: reproduced;" in evidence
    assert "[variant rotation overdamped + rolling resistance (rolling_mu = mu), 2000 spheres, 3 seeds: refuted;" in evidence


def test_two_mu_values_are_compared_by_welch_and_fields_are_never_pooled():
    two = table(lambda mu: 300.0)
    two = two[two["friction.mu"].isin([0.5, 1.5])]
    verdict, evidence = claims.claim_flat(two)
    assert verdict == "reproduced" and "Welch t over mu" in evidence
    # plates at one field, chains at the other: the claim is decided per field, not on the pooled mean
    t = table(lambda mu: 300.0, fields=(34.0, 171.0))
    plate = np.where(t["field.H_kA_per_m"] == 34.0, 0.9, 0.1)
    t = t.assign(structure_frac_plate=plate, structure_frac_chain=1 - plate)
    verdict, evidence = claims.claim_plates(t, None)
    assert verdict == "refuted"
    assert "H = 34 kA/m: reproduced" in evidence and "H = 171 kA/m: refuted" in evidence


def _conditions(curves: dict, column: str, noise: float = 3.0):
    parts = []
    for value, curve in curves.items():
        t = table(curve, noise=noise)
        t[column] = value
        parts.append(t)
    return pd.concat(parts, ignore_index=True)


def peak(at):
    return lambda mu: 300.0 + 200 * np.exp(-((mu - at) / 0.6) ** 2)


def test_claims_7_and_8_need_an_optimum_and_compare_its_place():
    rate = "shear.rate_per_s"
    assert claims.claim_optimum_shift(_conditions({60.0: peak(2.5), 100.0: peak(2.5)}, rate), rate, True)[0] == "reproduced"
    assert claims.claim_optimum_shift(_conditions({60.0: peak(1.5), 100.0: peak(3.0)}, rate), rate, True)[0] == "refuted"
    phi = "system.volume_fraction"
    assert claims.claim_optimum_shift(_conditions({0.1: peak(2.5), 0.2: peak(1.5)}, phi), phi, False)[0] == "reproduced"
    assert claims.claim_optimum_shift(_conditions({0.1: peak(1.5), 0.2: peak(2.5)}, phi), phi, False)[0] == "refuted"


def test_a_flat_or_monotonic_curve_has_no_optimum_to_move():
    # the largest mean of a flat noisy curve falls somewhere: an argmax is not an optimum
    rate = "shear.rate_per_s"
    flat = _conditions({60.0: lambda mu: 300.0, 100.0: lambda mu: 300.0}, rate)
    verdict, evidence = claims.claim_optimum_shift(flat, rate, True)
    assert verdict == "inconclusive" and "no optimum" in evidence
    rising = _conditions({60.0: lambda mu: 300 + 100 * mu, 100.0: peak(2.5)}, rate)
    verdict, evidence = claims.claim_optimum_shift(rising, rate, True)
    assert verdict == "refuted" and "grid's end" in evidence


def test_the_shared_condition_of_the_rate_phi_sweep_serves_both_claims():
    t = pd.concat([table(peak(2.5)).assign(**{"shear.rate_per_s": r, "system.volume_fraction": f})
                   for r, f in ((100.0, 0.10), (60.0, 0.10), (100.0, 0.20))], ignore_index=True)
    by_rate, by_phi = claims.split_rate_phi(t)
    assert sorted(by_rate["shear.rate_per_s"].unique()) == [60.0, 100.0]
    assert set(by_rate["system.volume_fraction"]) == {0.10}
    assert sorted(by_phi["system.volume_fraction"].unique()) == [0.10, 0.20]
    assert set(by_phi["shear.rate_per_s"]) == {100.0}


def test_the_longer_runs_are_reported_beside_claim_1():
    t = table(lambda mu: 180.0 * (1.03 if mu >= 1.0 else 1.0), noise=0.5)
    t = t[t["friction.mu"].isin([0.27, 1.0])].assign(**{"field.H_kA_per_m": 171.0, "run.time_s": 0.1,
                                                         "shear.rate_per_s": 100.0})
    note = claims.long_window_note(t)
    import re

    assert "strain 10" in note and "50-100 ms" in note
    assert float(re.search(r"([+-][0-9.]+) %", note).group(1)) == pytest.approx(3.0, abs=0.3)
    assert claims.long_window_note(None) == ""
