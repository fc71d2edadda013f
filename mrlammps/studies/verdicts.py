"""Verdicts on a paper's claims from replicate runs (seeds), by the test that fits each kind
of claim (issue 22).

The replicates are the runs of one condition with different seeds; each run contributes one
number (its time average), and the between-seed scatter is the error. Every comparison of two
conditions is a ratio of their means, mean(b) / mean(a), with Fieller's interval (Fieller
1954) and Welch-Satterthwaite degrees of freedom: the reference's own error is kept (it
matters for small components such as tau_xz, whose seeds scatter by 4-25 %), and the
interval is unbounded when the reference mean cannot be told from zero. With an exact
reference it is the Welch interval of the difference divided by the reference.

Three kinds of claim, three tests:

- **"No dependence"** (a flat curve, a straight line): equivalence by two one-sided tests
  (TOST, Schuirmann 1987) with a margin stated beside the verdict: equivalent when the 90 %
  interval of every effect lies inside +-margin (each one-sided test at 5 %; requiring all of
  several comparisons is an intersection-union test and needs no multiplicity correction);
  different when some effect's interval, Bonferroni-corrected over the comparisons, lies
  entirely outside the margin; otherwise undecided. A p-value above 5 % is *not* evidence
  of no effect, and a small significant effect is not evidence against "no practical
  effect": that is why the margin is in the row.
- **"A rise", "an optimum"** of a size the paper describes: the 95 % interval of the effect
  against that size. Shown when its lower bound reaches the size, excluded when its upper
  bound stays below it, undecided otherwise (the convention of margin tests in ICH E9: one
  side at 2.5 %). A claim of direction only is shown by a lower bound above zero and
  excluded by an upper bound below the smallest effect that would count.
- **Where an optimum is**: the vertex of the parabola through the largest mean and its two
  neighbours, with a bootstrap over seeds (their deviations pooled over the conditions, see
  ``locate_optimum`` for the measured coverage) for its uncertainty and the share of
  resamples that have an interior maximum at all.

Also: a weighted polynomial fit whose errors are scaled by sqrt(chi2 / dof) when the fit is
worse than its error bars say (Birge ratio), the bow of a quadratic fit as a test of
linearity, and a Monte Carlo of what a single run per condition shows by chance.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy import stats

MIN_SEEDS = 3  # fewer replicates than this: the between-seed error is itself too uncertain to decide on
EQUIVALENCE_LEVEL = 0.90  # TOST at 5 %
EFFECT_LEVEL = 0.95

EquivalenceVerdict = Literal["equivalent", "different", "undecided"]
EffectVerdict = Literal["shown", "excluded", "undecided"]


def _values(values: Sequence[float] | np.ndarray) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    return v[np.isfinite(v)]


def _t(level: float, dof: float) -> float:
    """The two-sided ``level`` quantile of Student's t (normal for infinite dof)."""
    q = 0.5 + level / 2
    return float(stats.norm.ppf(q) if not math.isfinite(dof) else stats.t.ppf(q, dof))


@dataclass(frozen=True)
class Interval:
    """An estimate with its two-sided ``level`` interval."""

    estimate: float
    lower: float
    upper: float
    level: float
    dof: float

    def text(self, scale: float = 100.0, unit: str = " %") -> str:
        """'+2.8 % [+0.9, +4.6] (90 %)': the estimate and interval, times ``scale``."""
        lo = f"{scale * self.lower:+.3g}" if math.isfinite(self.lower) else "-inf"
        hi = f"{scale * self.upper:+.3g}" if math.isfinite(self.upper) else "+inf"
        return f"{scale * self.estimate:+.3g}{unit} [{lo}, {hi}] ({100 * self.level:.4g} %)"


@dataclass(frozen=True)
class RatioInterval(Interval):
    """mean(values) / mean(reference) - 1 (``estimate``, ``lower``, ``upper``: relative changes)
    and the two means with their between-seed standard errors and replicate counts."""

    reference_mean: float
    reference_sem: float
    reference_n: int
    mean: float
    sem: float
    n: int


def mean_and_sem(values: Sequence[float] | np.ndarray) -> tuple[float, float, int]:
    """Mean, between-seed standard error (std with ddof 1 over sqrt n; nan for one value), n."""
    v = _values(values)
    n = len(v)
    mean = float(v.mean()) if n else math.nan
    sem = float(v.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan
    return mean, sem, n


def mean_interval(values: Sequence[float] | np.ndarray, level: float = EFFECT_LEVEL) -> Interval:
    """The mean of replicates with its Student-t interval on n - 1 degrees of freedom."""
    mean, sem, n = mean_and_sem(values)
    if n < 2:
        return Interval(mean, -math.inf, math.inf, level, 0.0)
    half = _t(level, n - 1) * sem
    return Interval(mean, mean - half, mean + half, level, float(n - 1))


def relative_change(reference: Sequence[float] | np.ndarray, values: Sequence[float] | np.ndarray,
                    level: float = EQUIVALENCE_LEVEL) -> RatioInterval:
    """mean(values) / mean(reference) - 1 with Fieller's two-sided ``level`` interval.

    With means m_a (reference), m_b and standard errors s_a, s_b, the interval is the set of R
    with (m_b - R m_a)^2 <= t^2 (s_b^2 + R^2 s_a^2): the roots of
    R^2 (m_a^2 - t^2 s_a^2) - 2 R m_a m_b + m_b^2 - t^2 s_b^2 = 0. t is Student's on the
    Welch-Satterthwaite degrees of freedom of s_b^2 + R^2 s_a^2 at R = m_b / m_a. When
    m_a^2 <= t^2 s_a^2 (the reference is not distinguishable from zero) the interval is
    unbounded. Fewer than 2 replicates on either side: unbounded."""
    ma, sa, na = mean_and_sem(reference)
    mb, sb, nb = mean_and_sem(values)
    estimate = mb / ma - 1 if ma else math.nan

    def result(lower: float, upper: float, dof: float) -> RatioInterval:
        return RatioInterval(estimate, lower, upper, level, dof, ma, sa, na, mb, sb, nb)

    if na < 2 or nb < 2 or not ma:
        return result(-math.inf, math.inf, 0.0)
    r0 = mb / ma
    var_b, var_a = sb**2, (r0 * sa) ** 2
    if var_a + var_b == 0:  # identical replicates: exact
        return result(estimate, estimate, math.inf)
    dof = (var_a + var_b) ** 2 / (var_b**2 / (nb - 1) + var_a**2 / (na - 1))
    t = _t(level, dof)
    a = ma**2 - (t * sa) ** 2
    if a <= 0:
        return result(-math.inf, math.inf, dof)
    root = t * math.sqrt(ma**2 * sb**2 + mb**2 * sa**2 - (t * sa * sb) ** 2)
    lo, hi = sorted(((ma * mb - root) / a, (ma * mb + root) / a))
    return result(lo - 1, hi - 1, dof)


@dataclass(frozen=True)
class EquivalenceTest:
    """TOST of every condition against a reference: ``changes`` holds each one's relative
    change with its 90 % interval (for 'equivalent'), ``corrected`` the Bonferroni-corrected
    intervals (for 'different'); ``largest`` the key of the largest |change|."""

    verdict: EquivalenceVerdict
    margin: float
    reference: Any
    changes: dict[Any, RatioInterval]
    corrected: dict[Any, RatioInterval]
    largest: Any


def equivalence_to_reference(groups: Mapping[Any, Sequence[float]], reference: Any, margin: float,
                             alpha: float = 0.05) -> EquivalenceTest:
    """Is every condition within +-``margin`` (relative) of ``reference``? Two one-sided tests
    at ``alpha`` each, i.e. the (1 - 2 alpha) interval of each relative change inside the
    margin. 'different' when one condition's interval at 1 - 2 alpha / k (k comparisons,
    Bonferroni) lies wholly outside +-margin; 'undecided' otherwise."""
    others = [k for k in groups if k != reference]
    if not others:
        raise ValueError("equivalence_to_reference needs at least one condition besides the reference")
    ref = groups[reference]
    changes = {k: relative_change(ref, groups[k], 1 - 2 * alpha) for k in others}
    corrected = {k: relative_change(ref, groups[k], 1 - 2 * alpha / len(others)) for k in others}
    largest = max(others, key=lambda k: abs(changes[k].estimate) if math.isfinite(changes[k].estimate) else -1)
    if all(-margin < c.lower and c.upper < margin for c in changes.values()):
        verdict: EquivalenceVerdict = "equivalent"
    elif any(c.lower > margin or c.upper < -margin for c in corrected.values()):
        verdict = "different"
    else:
        verdict = "undecided"
    return EquivalenceTest(verdict, margin, reference, changes, corrected, largest)


def equivalence_of_interval(interval: Interval, margin: float) -> EquivalenceVerdict:
    """One effect's TOST from its (1 - 2 alpha) interval: inside +-margin is equivalent,
    wholly outside is different."""
    if -margin < interval.lower and interval.upper < margin:
        return "equivalent"
    if interval.lower > margin or interval.upper < -margin:
        return "different"
    return "undecided"


def effect_against_size(interval: Interval, size: float, refute_below: float | None = None) -> EffectVerdict:
    """An effect the paper describes as at least ``size``: shown when the interval's lower
    bound reaches it, excluded when the upper bound stays below ``refute_below`` (default
    ``size``: an effect as large as the paper's is ruled out), undecided otherwise. For a
    claim of direction only, size = 0 (shown by a significant effect) with refute_below the
    smallest effect that would count."""
    below = size if refute_below is None else refute_below
    if interval.upper < below:  # first: an effect shown to exist but shown to be too small to count is excluded
        return "excluded"
    if interval.lower >= size:
        return "shown"
    return "undecided"


@dataclass(frozen=True)
class OptimumLocation:
    """Where the largest mean is: ``x`` the vertex of the parabola through the largest mean and
    its two neighbours (nan when the largest mean is at the grid's end), its bootstrap interval
    over seeds (``lower``, ``upper``, from the resamples with an interior maximum) and
    ``p_interior``, the share of resamples whose largest mean is interior."""

    x: float
    interior: bool
    lower: float
    upper: float
    level: float
    p_interior: float
    n_boot: int


def parabola_vertex(x: Sequence[float], y: Sequence[float]) -> float:
    """The abscissa of the extremum of the parabola through three points (any spacing)."""
    (x0, x1, x2), (y0, y1, y2) = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    num = (x1 - x0) ** 2 * (y1 - y2) - (x1 - x2) ** 2 * (y1 - y0)
    den = (x1 - x0) * (y1 - y2) - (x1 - x2) * (y1 - y0)
    return float(x1 - 0.5 * num / den) if den else float(x1)


def _vertices(x: np.ndarray, means: np.ndarray) -> np.ndarray:
    """Per row of ``means`` (draws x conditions): the parabola vertex around its largest
    entry, nan where that entry is the first or the last."""
    i = np.argmax(means, axis=1)
    out = np.full(len(means), np.nan)
    inner = (i > 0) & (i < means.shape[1] - 1)
    rows, j = np.flatnonzero(inner), i[inner]
    x0, x1, x2 = x[j - 1], x[j], x[j + 1]
    y0, y1, y2 = means[rows, j - 1], means[rows, j], means[rows, j + 1]
    num = (x1 - x0) ** 2 * (y1 - y2) - (x1 - x2) ** 2 * (y1 - y0)
    den = (x1 - x0) * (y1 - y2) - (x1 - x2) * (y1 - y0)
    with np.errstate(divide="ignore", invalid="ignore"):
        out[rows] = np.where(den != 0, x1 - 0.5 * num / den, x1)
    return out


def _resampled_means(groups: Sequence[np.ndarray], n_boot: int, rng: np.random.Generator,
                     method: Literal["pooled", "seeds"] = "pooled") -> np.ndarray:
    """n_boot x len(groups): each condition's mean over resampled replicates.

    "seeds": each condition's own seeds drawn with replacement. "pooled": each condition's
    mean times (1 + the mean of n draws from the pooled relative deviations of all
    conditions' seeds), the deviations (value / mean - 1) scaled by sqrt(n / (n - 1)) to undo
    their shrinkage about a sample mean: a residual bootstrap that assumes the relative
    scatter is the same at every condition, and has far more than 10 distinct resamples."""
    if not any(len(v) > 1 for v in groups):  # no condition has two seeds: the scatter is unknown, not zero
        return np.full((n_boot, len(groups)), np.nan)
    if method == "seeds":
        cols = [v[rng.integers(0, len(v), size=(n_boot, len(v)))].mean(axis=1) for v in groups]
        return np.column_stack(cols)
    replicated = [(v / v.mean() - 1) * math.sqrt(len(v) / (len(v) - 1)) for v in groups if len(v) > 1]
    deviations = np.concatenate(replicated)
    cols = [v.mean() * (1 + deviations[rng.integers(0, len(deviations), size=(n_boot, len(v)))].mean(axis=1))
            for v in groups]
    return np.column_stack(cols)


def locate_optimum(x: Sequence[float], groups: Sequence[Sequence[float]], n_boot: int = 4000,
                   level: float = EFFECT_LEVEL, seed: int = 0,
                   method: Literal["pooled", "seeds"] = "pooled") -> tuple[OptimumLocation, np.ndarray]:
    """The optimum of a curve sampled at ``x`` with replicates ``groups`` (one array per x),
    and the resampled vertices (nan: no interior maximum in that resample).

    Measured coverage of the true optimum by the 95 % interval (the parabola
    1000 - 100 (x - 2.3)^2 on the campaign's 8 mu values, 3 seeds with a normal relative
    scatter of 0.5 / 1.5 / 3 %, 300 curves, 1000 resamples each): resampling each condition's
    own seeds ("seeds") covers 0.75 / 0.82 / 0.79, because 3 seeds allow only 10 distinct
    resamples and their spread is (n - 1)/n of the between-seed one; the pooled residual
    bootstrap ("pooled", the default) covers 0.93 / 0.94 / 0.93."""
    order = np.argsort(np.asarray(x, dtype=float))
    xs = np.asarray(x, dtype=float)[order]
    vals = [_values(groups[k]) for k in order]
    if len(xs) < 3 or any(len(v) == 0 for v in vals):
        raise ValueError("locate_optimum needs at least 3 conditions, each with a replicate")
    means = np.array([[v.mean() for v in vals]])
    x_opt = float(_vertices(xs, means)[0])
    draws = _vertices(xs, _resampled_means(vals, n_boot, np.random.default_rng(seed), method))
    inner = draws[np.isfinite(draws)]
    q = (1 - level) / 2
    lo, hi = (np.quantile(inner, [q, 1 - q]) if len(inner) else (math.nan, math.nan))
    # with one run per condition nothing was resampled: the share of interior resamples is unknown
    p_interior = float(len(inner) / n_boot) if any(len(v) > 1 for v in vals) else math.nan
    return OptimumLocation(x_opt, bool(math.isfinite(x_opt)), float(lo), float(hi), level, p_interior, n_boot), draws


def optimum_shift(x_a: Sequence[float], groups_a: Sequence[Sequence[float]], x_b: Sequence[float],
                  groups_b: Sequence[Sequence[float]], n_boot: int = 4000, level: float = EFFECT_LEVEL,
                  seed: int = 0) -> tuple[Interval, float]:
    """The move of the optimum from curve a to curve b (x_opt(b) - x_opt(a)) with its
    bootstrap interval over both curves' seeds, and the share of paired resamples in which
    both curves have an interior maximum. In the others the move is unknown: they count as
    lying beyond either bound (below the lower, above the upper), so the interval is unbounded
    on a side when more than (1 - level) / 2 of the resamples have no optimum in one curve."""
    loc_a, draws_a = locate_optimum(x_a, groups_a, n_boot, level, seed)
    loc_b, draws_b = locate_optimum(x_b, groups_b, n_boot, level, seed + 1)
    diff = draws_b - draws_a
    known = np.isfinite(diff)
    q = (1 - level) / 2
    if known.all():
        lo, hi = (float(v) for v in np.quantile(diff, [q, 1 - q]))
    elif known.any():  # order statistics: infinities cannot be interpolated
        lo = float(np.quantile(np.where(known, diff, -np.inf), q, method="inverted_cdf"))
        hi = float(np.quantile(np.where(known, diff, np.inf), 1 - q, method="inverted_cdf"))
    else:
        lo, hi = math.nan, math.nan
    diff = diff[known]
    # a curve of single runs was not resampled: the share of resamples with both maxima is unknown
    share = float(len(diff) / n_boot) if math.isfinite(loc_a.p_interior) and math.isfinite(loc_b.p_interior) else math.nan
    return Interval(loc_b.x - loc_a.x, float(lo), float(hi), level, math.nan), share


@dataclass(frozen=True)
class OptimumTest:
    """An optimum of a stated size: per candidate (a condition inside the window) the rise from
    ``left`` and the fall to ``right`` (relative changes with intervals), the verdict and the
    candidate that shows it (or the closest one)."""

    verdict: EffectVerdict
    margin: float
    fall_margin: float
    left: Any
    right: Any
    rises: dict[Any, RatioInterval]
    falls: dict[Any, RatioInterval | None]
    best: Any
    reason: str = ""


def optimum_against_margin(groups: Mapping[float, Sequence[float]], left: float, right: float,
                           window: tuple[float, float], margin: float, fall_margin: float | None = None,
                           level: float = EFFECT_LEVEL) -> OptimumTest:
    """Does the curve have a maximum inside ``window`` that stands at least ``margin``
    (relative) above the value at ``left``, and ``fall_margin`` (default: ``margin``) above
    the value at ``right``?

    Shown when some candidate's rise and fall both have lower bounds reaching their margins
    (intervals at 1 - (1 - level)/k, Bonferroni over the k candidates: any one of them may
    show it). Excluded when at every candidate the rise's or the fall's upper bound is below its
    margin, each bound at 1 - (1 - level)/2 (either one excludes the candidate, so each takes half
    the error; to rule out every candidate needs no further correction). A
    candidate at ``right`` itself has no fall beyond it and cannot show an optimum."""
    fall_margin = margin if fall_margin is None else fall_margin
    lo, hi = window
    candidates = [k for k in sorted(groups) if lo <= k <= hi and k != left]
    if not candidates:
        return OptimumTest("undecided", margin, fall_margin, left, right, {}, {}, None, f"no condition in {lo:g}-{hi:g}")
    k = len(candidates)
    rises = {c: relative_change(groups[left], groups[c], level) for c in candidates}
    falls = {c: relative_change(groups[right], groups[c], level) if c != right else None for c in candidates}
    rises_k = {c: relative_change(groups[left], groups[c], 1 - (1 - level) / k) for c in candidates}
    falls_k = {c: relative_change(groups[right], groups[c], 1 - (1 - level) / k) if c != right else None
               for c in candidates}

    def shows(c: float) -> bool:
        return falls_k[c] is not None and rises_k[c].lower >= margin and falls_k[c].lower >= fall_margin

    # excluded by the rise or by the fall: either one-sided test suffices, so each is at half the
    # error, (1 - level) / 4 one-sided, for the candidate's exclusion to err at most (1 - level) / 2
    rises_x = {c: relative_change(groups[left], groups[c], 1 - (1 - level) / 2) for c in candidates}
    falls_x = {c: relative_change(groups[right], groups[c], 1 - (1 - level) / 2) if c != right else None
               for c in candidates}

    def excluded(c: float) -> bool:
        return rises_x[c].upper < margin or (falls_x[c] is not None and falls_x[c].upper < fall_margin)

    def closeness(c: float) -> float:  # the smaller of the rise and the fall, for naming the best candidate
        fall = falls[c].estimate if falls[c] is not None else -math.inf
        return min(rises[c].estimate, fall)

    best = max(candidates, key=closeness)
    if any(shows(c) for c in candidates):
        verdict: EffectVerdict = "shown"
        best = max((c for c in candidates if shows(c)), key=closeness)
    elif all(excluded(c) for c in candidates):
        verdict = "excluded"
    else:
        verdict = "undecided"
    return OptimumTest(verdict, margin, fall_margin, left, right, rises, falls, best)


@dataclass(frozen=True)
class PolynomialFit:
    """A weighted least-squares polynomial (``coefficients`` highest power first, as
    numpy.polyfit) with its covariance, scaled by ``scale``^2 = max(chi2 / dof, 1): when the
    points scatter about the fit more than their errors say, the errors are understated (or
    the model is wrong) and the coefficients' errors grow accordingly (Birge ratio)."""

    coefficients: np.ndarray
    covariance: np.ndarray
    chi2: float
    dof: int
    scale: float

    def error(self, power: int) -> float:
        """Standard error of the coefficient of x^power (scaled)."""
        i = len(self.coefficients) - 1 - power
        return float(math.sqrt(self.covariance[i, i]))


def weighted_polyfit(x: Sequence[float], y: Sequence[float], sem: Sequence[float], degree: int) -> PolynomialFit:
    """Fit y(x) with weights 1/sem^2; chi2 on n - degree - 1 degrees of freedom."""
    x, y, sem = (np.asarray(a, dtype=float) for a in (x, y, sem))
    dof = len(x) - degree - 1
    if dof < 1:
        raise ValueError(f"weighted_polyfit: {len(x)} points leave no degree of freedom for degree {degree}")
    coef, cov = np.polyfit(x, y, degree, w=1 / sem, cov="unscaled")
    chi2 = float((((y - np.polyval(coef, x)) / sem) ** 2).sum())
    scale = math.sqrt(max(chi2 / dof, 1.0))
    return PolynomialFit(coef, cov * scale**2, chi2, dof, scale)


def quadratic_bow(x: Sequence[float], y: Sequence[float], sem: Sequence[float],
                  level: float = EQUIVALENCE_LEVEL) -> tuple[Interval, PolynomialFit]:
    """How far a curve bends away from a straight line over its range, relative to its mean:
    a weighted quadratic a + b x + c x^2 lies above the chord between the range's ends by
    -c (x_max - x_min)^2 / 4 at the midpoint (positive: concave). The interval uses the
    Birge-scaled error of c and Student's t on the fit's n - 3 degrees of freedom."""
    fit = weighted_polyfit(x, y, sem, 2)
    span = float(np.ptp(np.asarray(x, dtype=float)))
    mean = float(np.mean(y))
    factor = -(span**2) / 4 / mean
    bow = fit.coefficients[0] * factor
    half = _t(level, fit.dof) * fit.error(2) * abs(factor)
    return Interval(bow, bow - half, bow + half, level, float(fit.dof)), fit


@dataclass(frozen=True)
class BoundEverywhere:
    """Per condition the interval of a mean, and whether all lie below (or above) a threshold."""

    verdict: Literal["holds", "fails", "undecided"]
    intervals: dict[Any, Interval]
    threshold: float
    side: Literal["below", "above", "inside"]


def bound_everywhere(groups: Mapping[Any, Sequence[float]], threshold: float, side: Literal["below", "above"],
                     level: float = EFFECT_LEVEL) -> BoundEverywhere:
    """'holds' when every condition's mean is below (above) ``threshold`` at ``level`` (its
    interval's upper (lower) bound beyond it; all of them: no correction); 'fails' when some
    condition's mean is on the wrong side with the interval at 1 - (1 - level)/k
    (Bonferroni over the k conditions); 'undecided' otherwise."""
    k = len(groups)
    plain = {key: mean_interval(v, level) for key, v in groups.items()}
    corrected = {key: mean_interval(v, 1 - (1 - level) / k) for key, v in groups.items()}
    if side == "below":
        holds = all(i.upper < threshold for i in plain.values())
        fails = any(i.lower > threshold for i in corrected.values())
    else:
        holds = all(i.lower > threshold for i in plain.values())
        fails = any(i.upper < threshold for i in corrected.values())
    verdict = "holds" if holds else "fails" if fails else "undecided"
    return BoundEverywhere(verdict, plain, threshold, side)


def inside_everywhere(groups: Mapping[Any, Sequence[float]], margin: float,
                      level: float = EQUIVALENCE_LEVEL) -> BoundEverywhere:
    """Is every condition's mean within +-``margin`` of zero (a share that is small, of either
    sign)? TOST per condition: 'holds' when all (level) intervals lie inside; 'fails' when one
    interval at 1 - (1 - level)/k (Bonferroni) lies wholly outside; 'undecided' otherwise."""
    k = len(groups)
    plain = {key: mean_interval(v, level) for key, v in groups.items()}
    corrected = {key: mean_interval(v, 1 - (1 - level) / k) for key, v in groups.items()}
    if all(equivalence_of_interval(i, margin) == "equivalent" for i in plain.values()):
        verdict = "holds"
    elif any(equivalence_of_interval(i, margin) == "different" for i in corrected.values()):
        verdict = "fails"
    else:
        verdict = "undecided"
    return BoundEverywhere(verdict, plain, margin, "inside")


def pooled_relative_sd(groups: Sequence[Sequence[float]]) -> tuple[float, int]:
    """The between-seed standard deviation relative to each condition's mean, pooled over the
    conditions (root of the dof-weighted mean of (s_i / m_i)^2), and its degrees of freedom."""
    num, dof = 0.0, 0
    for g in groups:
        v = _values(g)
        if len(v) > 1 and v.mean():
            num += (len(v) - 1) * (v.std(ddof=1) / v.mean()) ** 2
            dof += len(v) - 1
    return (math.sqrt(num / dof) if dof else math.nan), dof


def single_run_chance(x: Sequence[float], means: Sequence[float], sds: Sequence[float], margin: float,
                      dof: float = math.inf, window: tuple[float, float] | None = None,
                      left: float | None = None, right: float | None = None, fall_margin: float | None = None,
                      n_draws: int = 200_000, seed: int = 0, correlation: float = 0.0) -> float:
    """The probability that one run per condition (value ~ normal(mean, sd)) shows an optimum:
    its largest value lies inside ``window`` (default: anywhere but the grid's ends) and
    exceeds the value at ``left`` (default: the grid's first) by the relative ``margin`` and
    the value at ``right`` (default: the grid's last) by ``fall_margin`` (default: ``margin``).
    With a finite ``dof`` the sd is itself uncertain (estimated from replicates): each draw
    scales it by sqrt(dof / chi2_dof), one factor for all conditions (a pooled sd).

    ``correlation``: between the runs of one draw, as between runs of one seed (one starting
    layout) at every condition: each deviation is sd (sqrt(rho) z0 + sqrt(1 - rho) z_i). 0: a
    fresh layout per condition. A positive correlation moves the runs together, so a flat curve
    shows a spurious maximum less often."""
    fall_margin = margin if fall_margin is None else fall_margin
    if not 0.0 <= correlation <= 1.0:
        raise ValueError(f"correlation must be in [0, 1], got {correlation}")
    xs = np.asarray(x, dtype=float)
    m, s = np.asarray(means, dtype=float), np.asarray(sds, dtype=float)
    rng = np.random.default_rng(seed)
    factor = np.sqrt(dof / rng.chisquare(dof, size=(n_draws, 1))) if math.isfinite(dof) else 1.0
    z = rng.standard_normal((n_draws, len(xs)))
    if correlation > 0:  # (drawn after z: without a correlation the draws are those of before)
        z = math.sqrt(1.0 - correlation) * z + math.sqrt(correlation) * rng.standard_normal((n_draws, 1))
    y = m + factor * s * z
    j = np.argmax(y, axis=1)
    top = y[np.arange(n_draws), j]
    if window is None:
        inside = (j > 0) & (j < len(xs) - 1)
    else:
        inside = (xs[j] >= window[0]) & (xs[j] <= window[1])
    i_left = 0 if left is None else int(np.flatnonzero(np.isclose(xs, left))[0])
    i_right = len(xs) - 1 if right is None else int(np.flatnonzero(np.isclose(xs, right))[0])
    inside &= (j != i_left) & (j != i_right)
    above = (top >= (1 + margin) * y[:, i_left]) & (top >= (1 + fall_margin) * y[:, i_right])
    return float(np.mean(inside & above))


def seed_correlation(values: np.ndarray) -> float:
    """The correlation between runs of one seed at different conditions, from a seeds x
    conditions block of one run each (rows with a missing value dropped): the intraclass
    correlation of the relative deviations from each condition's mean in the two-way layout,
    (MS_seed - MS_residual) / (MS_seed + (conditions - 1) MS_residual), clamped at 0 (a negative
    estimate is noise about no seed effect). nan with fewer than 2 complete seeds or conditions."""
    block = np.asarray(values, dtype=float)
    block = block[np.all(np.isfinite(block), axis=1)] if block.ndim == 2 else np.empty((0, 0))
    n_seeds, n_conditions = block.shape if block.ndim == 2 else (0, 0)
    if n_seeds < 2 or n_conditions < 2:
        return math.nan
    r = block / block.mean(axis=0) - 1.0
    seed_means = r.mean(axis=1)
    ms_seed = n_conditions * float(np.sum((seed_means - seed_means.mean()) ** 2)) / (n_seeds - 1)
    residual = r - seed_means[:, None]
    ms_residual = float(np.sum(residual**2)) / ((n_seeds - 1) * (n_conditions - 1))
    if ms_residual == 0.0:
        return 1.0 if ms_seed > 0 else math.nan
    icc = (ms_seed - ms_residual) / (ms_seed + (n_conditions - 1) * ms_residual)
    return float(min(max(icc, 0.0), 1.0))
