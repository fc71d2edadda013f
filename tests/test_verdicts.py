"""mrlammps/studies/verdicts.py on constructed data whose answer is known: intervals against
hand computations, and verdicts that a wrong sign or a factor of 2 would change."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats

from mrlammps.studies import verdicts as v

T_95_2DOF = 2.919986  # Student t, 95 % one-sided, 2 dof (tables)
T_975_2DOF = 4.302653


# --- intervals --------------------------------------------------------------------------------


def test_an_exact_reference_gives_the_welch_interval_of_the_difference_over_the_reference():
    # reference without scatter: Fieller reduces to (mean_b +- t s_b) / mean_a on n_b - 1 dof
    change = v.relative_change([100.0, 100.0, 100.0], [101.0, 103.0, 105.0], level=0.90)
    sem_b = 2.0 / math.sqrt(3)
    assert change.dof == pytest.approx(2.0)
    assert change.estimate == pytest.approx(0.03)
    assert change.lower == pytest.approx((103 - T_95_2DOF * sem_b) / 100 - 1, abs=1e-6)  # -0.37 %
    assert change.upper == pytest.approx((103 + T_95_2DOF * sem_b) / 100 - 1, abs=1e-6)  # +6.37 %
    assert change.lower == pytest.approx(-0.003717, abs=1e-5) and change.upper == pytest.approx(0.063717, abs=1e-5)


def test_fiellers_interval_by_hand_and_by_its_defining_property():
    a, b = [99.0, 100.0, 101.0], [102.0, 103.0, 104.0]
    change = v.relative_change(a, b, level=0.90)
    ma, mb, sa2, sb2 = 100.0, 103.0, 1 / 3, 1 / 3  # means and squared standard errors
    r0 = mb / ma
    dof = (sb2 + r0**2 * sa2) ** 2 / (sb2**2 / 2 + (r0**2 * sa2) ** 2 / 2)
    assert change.dof == pytest.approx(dof) and dof == pytest.approx(3.9966, abs=1e-3)
    t = stats.t.ppf(0.95, dof)
    # the roots of R^2 (ma^2 - t^2 sa^2) - 2 R ma mb + mb^2 - t^2 sb^2 = 0
    qa, qb, qc = ma**2 - t**2 * sa2, -2 * ma * mb, mb**2 - t**2 * sb2
    roots = sorted(np.roots([qa, qb, qc]).real)
    assert change.lower == pytest.approx(roots[0] - 1, abs=1e-12) and change.upper == pytest.approx(roots[1] - 1, abs=1e-12)
    for r in (1 + change.lower, 1 + change.upper):  # on the bounds the ratio's t statistic is exactly t
        assert abs(mb - r * ma) / math.sqrt(sb2 + r**2 * sa2) == pytest.approx(t)
    # close to the difference's Welch interval over the reference (the reference's 0.6 % error is small)
    half = t * math.sqrt(sa2 + sb2)
    assert (change.lower, change.upper) == pytest.approx(((3 - half) / 100, (3 + half) / 100), abs=5e-4)
    assert change.lower == pytest.approx(0.01248, abs=1e-5) and change.upper == pytest.approx(0.04783, abs=1e-5)


def test_swapping_reference_and_values_inverts_the_ratio():
    a, b = [99.0, 100.5, 101.0], [102.0, 103.5, 105.0]
    up, down = v.relative_change(a, b), v.relative_change(b, a)
    assert up.estimate > 0 > down.estimate
    assert 1 + down.lower == pytest.approx(1 / (1 + up.upper)) and 1 + down.upper == pytest.approx(1 / (1 + up.lower))


def test_a_reference_that_cannot_be_told_from_zero_gives_an_unbounded_interval():
    change = v.relative_change([-1.0, 0.5, 1.0], [5.0, 6.0, 7.0])
    assert change.lower == -math.inf and change.upper == math.inf
    assert v.relative_change([1.0], [2.0, 3.0]).upper == math.inf  # one replicate: no error, no interval


def test_mean_interval_is_student_t_on_n_minus_1():
    i = v.mean_interval([1.0, 2.0, 3.0], level=0.95)
    assert (i.lower, i.upper) == pytest.approx((2 - T_975_2DOF / math.sqrt(3), 2 + T_975_2DOF / math.sqrt(3)), abs=1e-5)


# --- "no dependence": equivalence ----------------------------------------------------------------


FLAT = {0.2: [100.0, 101.0, 99.0], 0.5: [100.5, 99.5, 100.0], 1.0: [99.8, 100.6, 99.6], 1.5: [100.2, 99.4, 100.4]}
RISING = {0.2: [100.0, 101.0, 99.0], 0.5: [105.0, 106.0, 104.0], 1.0: [110.0, 111.0, 109.0], 1.5: [120.0, 121.0, 119.0]}


def test_a_known_flat_set_is_equivalent_and_a_known_rising_set_is_different():
    flat = v.equivalence_to_reference(FLAT, 0.2, 0.05)
    assert flat.verdict == "equivalent"
    assert all(-0.05 < c.lower and c.upper < 0.05 for c in flat.changes.values())
    rising = v.equivalence_to_reference(RISING, 0.2, 0.05)
    assert rising.verdict == "different" and rising.largest == 1.5
    assert rising.changes[1.5].estimate == pytest.approx(0.20)


def test_a_small_significant_rise_is_flat_within_the_margin():
    # the situation of claim 1 at 171 kA/m: +2.7 %, significant at 5 %, but inside +-5 %
    ref, rise = [99.5, 100.0, 100.5], [102.0, 102.7, 103.4]
    assert stats.ttest_ind(ref, rise, equal_var=False).pvalue < 0.05
    test = v.equivalence_to_reference({0.27: ref, 1.0: rise}, 0.27, 0.05)
    assert test.verdict == "equivalent"
    c = test.changes[1.0]
    assert 0.01 < c.lower < 0.027 < c.upper < 0.045
    # the same rise against a 2 % margin is not flat: the margin decides, and it is in the row
    assert v.equivalence_to_reference({0.27: ref, 1.0: rise}, 0.27, 0.02).verdict != "equivalent"


def test_scatter_too_large_for_the_margin_leaves_it_undecided():
    test = v.equivalence_to_reference({0.2: [95.0, 100.0, 105.0], 1.5: [97.0, 103.0, 109.0]}, 0.2, 0.05)
    assert test.verdict == "undecided"


def test_different_needs_the_bonferroni_interval_outside_the_margin():
    # 6 % +- a little: outside +-5 % at 90 %, but with 6 comparisons the 98.3 % interval reaches in
    ref = [99.5, 100.0, 100.5]
    groups = {0.2: ref, **{m: [99.5, 100.0, 100.5] for m in (0.3, 0.4, 0.5, 1.0, 1.2)}, 1.5: [105.5, 106.0, 106.5]}
    test = v.equivalence_to_reference(groups, 0.2, 0.05)
    assert test.changes[1.5].lower > 0.05 and test.corrected[1.5].lower < 0.05
    assert test.verdict == "undecided"
    assert v.equivalence_to_reference({0.2: ref, 1.5: groups[1.5]}, 0.2, 0.05).verdict == "different"


def test_equivalence_of_one_interval():
    assert v.equivalence_of_interval(v.Interval(0.01, -0.02, 0.04, 0.9, 3), 0.05) == "equivalent"
    assert v.equivalence_of_interval(v.Interval(0.1, 0.07, 0.13, 0.9, 3), 0.05) == "different"
    assert v.equivalence_of_interval(v.Interval(-0.1, -0.13, -0.07, 0.9, 3), 0.05) == "different"  # either sign
    assert v.equivalence_of_interval(v.Interval(0.04, 0.01, 0.07, 0.9, 3), 0.05) == "undecided"


# --- "a rise", "an optimum" against a size --------------------------------------------------------


def test_an_effect_is_shown_excluded_or_undecided_by_its_bounds_against_the_size():
    assert v.effect_against_size(v.Interval(0.3, 0.25, 0.35, 0.95, 3), 0.2) == "shown"
    assert v.effect_against_size(v.Interval(0.05, -0.02, 0.12, 0.95, 3), 0.2) == "excluded"
    assert v.effect_against_size(v.Interval(0.1, -0.05, 0.3, 0.95, 3), 0.2) == "undecided"
    # direction only: shown by a positive lower bound, excluded below the smallest change that counts
    # (also when it is significant: a real effect too small to count is not the claim's)
    assert v.effect_against_size(v.Interval(0.05, 0.01, 0.09, 0.95, 3), 0.0, 0.10) == "excluded"
    assert v.effect_against_size(v.Interval(0.2, 0.01, 0.4, 0.95, 3), 0.0, 0.10) == "shown"


def curve(means: dict[float, float], noise=(-1.0, 0.0, 1.0)) -> dict[float, list[float]]:
    return {mu: [m + d for d in noise] for mu, m in means.items()}


MUS = [0.27, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.75]


def test_the_papers_optimum_is_shown_and_a_flat_or_monotonic_curve_excludes_it():
    paper = curve({0.27: 100, 0.5: 100, 1.0: 100, 1.5: 100, 2.0: 130, 2.5: 150, 3.0: 130, 3.75: 110})
    shown = v.optimum_against_margin(paper, 1.5, 3.75, (2.0, 2.75), 0.20, 0.05)
    assert shown.verdict == "shown" and shown.best == 2.5
    assert shown.rises[2.5].estimate == pytest.approx(0.5) and shown.falls[2.5].estimate == pytest.approx(150 / 110 - 1)
    flat = curve(dict.fromkeys(MUS, 100.0))
    assert v.optimum_against_margin(flat, 1.5, 3.75, (2.0, 2.75), 0.20, 0.05).verdict == "excluded"
    rising = curve({0.27: 100, 1.5: 100, 2.0: 120, 2.5: 150, 3.0: 170, 3.75: 200})  # no fall
    assert v.optimum_against_margin(rising, 1.5, 3.75, (2.0, 2.75), 0.20, 0.05).verdict == "excluded"


def test_the_margin_is_applied_to_the_rise_and_the_fall_separately():
    small = curve({1.5: 100, 2.0: 104, 2.5: 110, 3.0: 104, 3.75: 100}, noise=(-0.3, 0.0, 0.3))
    assert v.optimum_against_margin(small, 1.5, 3.75, (2.0, 2.75), 0.20, 0.05).verdict == "excluded"  # 10 % < 20 %
    assert v.optimum_against_margin(small, 1.5, 3.75, (2.0, 2.75), 0.05, 0.05).verdict == "shown"  # 10 % > 5 %
    shallow_fall = curve({1.5: 100, 2.0: 130, 2.5: 150, 3.0: 148, 3.75: 145}, noise=(-0.3, 0.0, 0.3))  # falls 3.4 %
    assert v.optimum_against_margin(shallow_fall, 1.5, 3.75, (2.0, 2.75), 0.20, 0.05).verdict == "excluded"
    assert v.optimum_against_margin(shallow_fall, 1.5, 3.75, (2.0, 2.75), 0.20, 0.02).verdict == "shown"


def test_an_optimum_outside_the_window_is_not_the_papers():
    late = curve({1.5: 100, 2.0: 105, 2.5: 110, 3.0: 150, 3.75: 110})
    assert v.optimum_against_margin(late, 1.5, 3.75, (2.0, 2.75), 0.20, 0.05).verdict == "excluded"


def test_a_candidate_at_the_grids_end_has_no_fall_and_cannot_show_an_optimum():
    two = curve({0.5: 100, 2.5: 150})
    test = v.optimum_against_margin(two, 0.5, 2.5, (2.0, 2.75), 0.20, 0.05)
    assert test.falls[2.5] is None and test.verdict == "undecided"  # a 50 % rise, but where is the fall?


# --- where the optimum is --------------------------------------------------------------------------


def test_the_parabola_vertex_on_any_spacing():
    def parabola(x):
        return 5 - 3 * (np.asarray(x) - 2.3) ** 2

    assert v.parabola_vertex([2.0, 2.5, 3.0], parabola([2.0, 2.5, 3.0])) == pytest.approx(2.3)
    assert v.parabola_vertex([1.5, 2.0, 3.75], parabola([1.5, 2.0, 3.75])) == pytest.approx(2.3)
    assert v.parabola_vertex([0.0, 1.0, 3.0], [3.0, 2.0, 6.0]) == pytest.approx(1.0)  # a minimum: (x - 1)^2 + 2


def known_optimum(rng, scatter=0.015, at=2.3):
    return [(1000 - 100 * (mu - at) ** 2) * (1 + rng.normal(0, scatter, 3)) for mu in MUS]


def test_a_known_optimum_is_located_with_its_bootstrap_range():
    loc, draws = v.locate_optimum(MUS, known_optimum(np.random.default_rng(3), 0.002))
    assert loc.interior and loc.x == pytest.approx(2.3, abs=0.03)
    assert loc.lower <= loc.x <= loc.upper and loc.upper - loc.lower < 0.2
    assert loc.p_interior == 1.0 and len(draws) == loc.n_boot
    # over many curves the 95 % range holds the true optimum about 95 % of the time (0.94 measured)
    rng = np.random.default_rng(5)
    hits = [lo <= 2.3 <= hi for lo, hi in
            ((loc.lower, loc.upper) for loc, _ in (v.locate_optimum(MUS, known_optimum(rng), n_boot=500, seed=k)
                                                    for k in range(100)))]
    assert 0.85 <= np.mean(hits) <= 1.0
    # a symmetric peak that is not a parabola is still found at its centre
    gauss = [300 + 200 * np.exp(-((mu - 2.5) / 0.6) ** 2) + np.array([-0.1, 0.0, 0.1]) for mu in MUS]
    assert v.locate_optimum(MUS, gauss)[0].x == pytest.approx(2.5, abs=0.01)


def test_a_monotonic_curve_has_no_interior_optimum():
    loc, _ = v.locate_optimum(MUS, [100 + 50 * mu + np.array([-1.0, 0.0, 1.0]) for mu in MUS])
    assert not loc.interior and math.isnan(loc.x) and loc.p_interior == 0.0


def test_an_optimum_from_single_runs_has_a_position_but_no_interval():
    # one run per mu (the paper's own data, or a chunk before its second seed): the vertex is
    # known, its scatter is not; the interval is unknown (nan), never a zero-width one
    loc, draws = v.locate_optimum(MUS, [[1000 - 100 * (mu - 2.3) ** 2] for mu in MUS])
    assert loc.interior and loc.x == pytest.approx(2.3, abs=0.05)
    assert math.isnan(loc.lower) and math.isnan(loc.upper) and math.isnan(loc.p_interior)
    assert np.isnan(draws).all()
    # one condition with two seeds is enough to scale the others' scatter
    mixed = [[1000 - 100 * (mu - 2.3) ** 2] for mu in MUS]
    mixed[0] = [mixed[0][0] * 0.99, mixed[0][0] * 1.01]
    loc, _ = v.locate_optimum(MUS, mixed)
    assert loc.lower < loc.x < loc.upper and loc.p_interior > 0.5


def test_the_move_of_an_optimum_between_single_run_curves_has_no_interval_nor_share():
    a = [[1000 - 100 * (mu - 2.0) ** 2] for mu in MUS]
    b = [[1000 - 100 * (mu - 3.0) ** 2] for mu in MUS]
    shift, share = v.optimum_shift(MUS, a, MUS, b)
    assert shift.estimate == pytest.approx(1.0, abs=0.05)
    assert math.isnan(shift.lower) and math.isnan(shift.upper) and math.isnan(share)  # unknown, not "never"


def test_the_move_of_an_optimum_between_two_curves():
    a = [1000 - 100 * (mu - 2.0) ** 2 + np.array([-1.0, 0.0, 1.0]) for mu in MUS]
    b = [1000 - 100 * (mu - 3.0) ** 2 + np.array([-1.0, 0.0, 1.0]) for mu in MUS]
    shift, share = v.optimum_shift(MUS, a, MUS, b)
    assert shift.estimate == pytest.approx(1.0, abs=0.02) and shift.lower > 0.8 and shift.upper < 1.2
    assert share == 1.0
    back, _ = v.optimum_shift(MUS, b, MUS, a)
    assert back.estimate == pytest.approx(-1.0, abs=0.02)


# --- fits -------------------------------------------------------------------------------------------


def test_a_fit_worse_than_its_error_bars_has_its_errors_scaled_by_the_birge_ratio():
    # residuals (+d, -d, -d, +d) are orthogonal to 1 and x: the best line is y = x exactly
    x, d, sem = np.array([0.0, 1.0, 2.0, 3.0]), 0.3, 0.1
    fit = v.weighted_polyfit(x, x + d * np.array([1, -1, -1, 1]), np.full(4, sem), 1)
    assert fit.coefficients == pytest.approx([1.0, 0.0], abs=1e-12)
    assert fit.chi2 == pytest.approx(4 * d**2 / sem**2) and fit.dof == 2
    assert fit.scale == pytest.approx(math.sqrt(18.0))
    assert fit.error(1) == pytest.approx(sem / math.sqrt(5) * math.sqrt(18.0))  # Var(slope) = sem^2 / sum (x - mean)^2
    perfect = v.weighted_polyfit(x, 2 * x + 1, np.full(4, sem), 1)
    assert perfect.scale == 1.0 and perfect.error(1) == pytest.approx(sem / math.sqrt(5))  # never shrunk


def test_the_bow_of_a_quadratic_from_its_chord():
    x = np.array([0.0, 25.0, 50.0, 75.0, 100.0])
    concave = 100 + 2 * x - 0.01 * x**2  # 25 above its chord at x = 50; mean 162.5
    bow, fit = v.quadratic_bow(x, concave, np.ones(5))
    assert bow.estimate == pytest.approx(25 / 162.5)
    assert fit.coefficients[0] == pytest.approx(-0.01)
    assert v.equivalence_of_interval(bow, 0.05) == "different"
    convex, _ = v.quadratic_bow(x, 100 + 2 * x + 0.01 * x**2, np.ones(5))
    assert convex.estimate < 0
    line, _ = v.quadratic_bow(x, 100 + 2 * x + np.array([0.5, -0.5, 0.0, 0.5, -0.5]), np.ones(5))
    assert v.equivalence_of_interval(line, 0.05) == "equivalent"


# --- bounds at every condition ---------------------------------------------------------------------


def test_a_share_is_small_only_if_it_is_small_at_every_mu_and_of_either_sign():
    small = {0.5: [0.02, 0.03, 0.025], 2.5: [0.05, 0.06, 0.055]}
    assert v.inside_everywhere(small, 0.10).verdict == "holds"
    assert v.inside_everywhere({**small, 3.75: [0.30, 0.31, 0.29]}, 0.10).verdict == "fails"
    assert v.inside_everywhere({**small, 3.75: [-0.30, -0.31, -0.29]}, 0.10).verdict == "fails"
    assert v.bound_everywhere({0.5: [5.0, 6.0, 7.0], 2.5: [1.0, 1.5, 2.0]}, 0.0, "above").verdict == "holds"
    assert v.bound_everywhere({0.5: [5.0, 6.0, 7.0], 2.5: [-2.1, -2.0, -1.9]}, 0.0, "above").verdict == "fails"
    assert v.bound_everywhere({0.5: [5.0, 6.0, 7.0], 2.5: [-2.0, -1.5, -1.0]}, 0.0, "above").verdict == "undecided"


def test_pooled_relative_sd():
    cv, dof = v.pooled_relative_sd([[99.0, 100.0, 101.0], [198.0, 200.0, 202.0]])
    assert cv == pytest.approx(0.01) and dof == 4


# --- a single run by chance -----------------------------------------------------------------------


def test_a_single_run_of_a_flat_curve_peaks_inside_as_often_as_counting_says():
    # iid values: the largest is the middle one of three with probability 1/3, inside 6 of 8 with 6/8
    assert v.single_run_chance([1, 2, 3], [100.0] * 3, [5.0] * 3, 0.0) == pytest.approx(1 / 3, abs=0.005)
    assert v.single_run_chance(MUS, [100.0] * 8, [5.0] * 8, 0.0) == pytest.approx(6 / 8, abs=0.005)
    # an uncertain sd does not change a probability that does not depend on it
    assert v.single_run_chance([1, 2, 3], [100.0] * 3, [5.0] * 3, 0.0, dof=4) == pytest.approx(1 / 3, abs=0.005)
    # the paper's window holds 2 of the 8 values (2.0, 2.5)
    assert v.single_run_chance(MUS, [100.0] * 8, [5.0] * 8, 0.0, window=(2.0, 2.75), left=1.5,
                               right=3.75) == pytest.approx(2 / 8, abs=0.005)


def test_a_single_run_by_margin_against_the_integral():
    mean, sd, margin = 100.0, 5.0, 0.10

    def integrand(z):  # the middle one at mean + sd z exceeds both others by the factor 1 + margin
        return stats.norm.pdf(z) * stats.norm.cdf(((mean + sd * z) / (1 + margin) - mean) / sd) ** 2

    exact = integrate.quad(integrand, -10, 10)[0]
    assert exact == pytest.approx(0.0235, abs=0.002)
    assert v.single_run_chance([1, 2, 3], [mean] * 3, [sd] * 3, margin) == pytest.approx(exact, abs=0.002)
    # half the margin is far likelier; a fall margin of 100 % never happens
    assert v.single_run_chance([1, 2, 3], [mean] * 3, [sd] * 3, margin / 2) > 3 * exact
    assert v.single_run_chance([1, 2, 3], [mean] * 3, [sd] * 3, 0.0, fall_margin=1.0) == 0.0


def test_a_single_run_of_one_layout_at_every_condition_against_the_integral():
    """Runs of one seed share its starting layout at every mu: with a correlation rho between
    them, y_i = mean + sd (sqrt(rho) z0 + sqrt(1 - rho) z_i). Given z0 the three are independent
    around mean + sd sqrt(rho) z0 with sd sqrt(1 - rho): the chance is that of independent runs
    averaged over z0. Independent draws (rho 0) overstate it; at rho 1 no run stands above the
    others."""
    mean, sd, margin, rho = 100.0, 5.0, 0.10, 0.66

    def given(shift, spread):  # the middle one exceeds both others by the factor 1 + margin
        def integrand(z):
            return stats.norm.pdf(z) * stats.norm.cdf(((shift + spread * z) / (1 + margin) - shift) / spread) ** 2
        return integrate.quad(integrand, -10, 10)[0]

    exact = integrate.quad(lambda z0: stats.norm.pdf(z0) * given(mean + sd * math.sqrt(rho) * z0,
                                                                 sd * math.sqrt(1 - rho)), -8, 8)[0]
    independent = given(mean, sd)
    assert exact < independent / 10  # 2.7e-4 against 0.0235
    got = v.single_run_chance([1, 2, 3], [mean] * 3, [sd] * 3, margin, correlation=rho, n_draws=2_000_000)
    assert got == pytest.approx(exact, rel=0.25, abs=5e-5), (got, exact)
    assert v.single_run_chance([1, 2, 3], [mean] * 3, [sd] * 3, margin, correlation=0.0) == pytest.approx(
        independent, abs=0.002)
    assert v.single_run_chance([1, 2, 3], [mean] * 3, [sd] * 3, margin, correlation=1.0) == 0.0
    # without a margin the largest is the middle one with probability 1/3 whatever the correlation
    assert v.single_run_chance([1, 2, 3], [mean] * 3, [sd] * 3, 0.0, correlation=0.9) == pytest.approx(1 / 3, abs=0.005)


def test_the_correlation_of_one_seed_across_conditions_from_a_seeds_by_conditions_block():
    """The intraclass correlation of the relative deviations (a two-way layout, seeds x
    conditions, one run each): 1 for a pure seed effect, 0 (clamped) when the seeds have the
    same mean deviation; on a large simulated block it recovers the correlation it was made with."""
    conditions = np.array([100.0, 150.0, 220.0, 300.0])
    seed_effect = np.array([[-0.02], [0.0], [0.03]])
    assert v.seed_correlation(conditions * (1 + seed_effect)) == pytest.approx(1.0)
    noise = np.array([[0.01, -0.01, 0.02, -0.02], [-0.01, 0.01, -0.02, 0.02], [0.0, 0.0, 0.0, 0.0]])
    assert v.seed_correlation(conditions * (1 + noise)) == 0.0
    rng = np.random.default_rng(3)
    rho, n_seeds = 0.6, 4000
    dev = 0.05 * (math.sqrt(rho) * rng.standard_normal((n_seeds, 1))
                  + math.sqrt(1 - rho) * rng.standard_normal((n_seeds, 4)))
    assert v.seed_correlation(conditions * (1 + dev)) == pytest.approx(rho, abs=0.05)
    assert math.isnan(v.seed_correlation(conditions[None, :]))  # one seed: unknown


def test_an_optimum_at_its_margins_is_excluded_at_most_at_the_stated_rate():
    """'Excluded' if the rise's or the fall's upper bound is below its margin: two one-sided
    tests, either of which excludes, so each must be at half the stated error (2.5 % in all).
    On a true optimum exactly at the margins (+51 % rise, +5 % fall), 3 seeds, 2 % scatter,
    it said 'excluded' in 3.6 % of 20 000 curves (8000 here: 3 sigma is 0.5 %)."""
    rng = np.random.default_rng(7)
    n, excluded = 8000, 0
    for _ in range(n):
        groups = {1.5: 100 * (1 + 0.02 * rng.standard_normal(3)), 2.5: 151 * (1 + 0.02 * rng.standard_normal(3)),
                  3.75: 151 / 1.05 * (1 + 0.02 * rng.standard_normal(3))}
        excluded += v.optimum_against_margin(groups, 1.5, 3.75, (2.0, 2.75), 0.51, 0.05).verdict == "excluded"
    assert excluded / n <= 0.025 + 3 * math.sqrt(0.025 * 0.975 / n), excluded / n
