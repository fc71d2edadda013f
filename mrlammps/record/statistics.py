"""The uncertainty of a time average, stationarity of the averaging window, and paired
differences.

Samples of a sheared suspension are correlated in time: a window of a few hundred samples
often holds only 5-10 independent ones. The standard error of the mean is then
sqrt(sigma^2 tau_int / n), with tau_int = 1 + 2 sum_k rho(k) the integrated
autocorrelation time in samples, and everything hinges on estimating tau_int honestly
from a short series.

Estimator (measured, see below): Geyer's initial monotone sequence (Geyer 1992, the
estimator behind Stan's and ArviZ's effective sample size) applied to the autocovariance
*corrected for the subtraction of the sample mean*. Subtracting the mean biases every
lag of the autocovariance down by about Var(mean) (times 1 - k/n for the usual biased
estimator); on short series this makes every windowed estimator stop early and report
too many independent samples. We add the bias back self-consistently: with
S(M) = sum_{|k|<=M} g_k of the biased autocovariances g and W(M) = sum_{|k|<=M}(1-|k|/n),
Var(mean) = S(M) / (n - W(M)), where the window M itself is chosen (Geyer's rule: sums
of neighbouring pairs positive and non-increasing) on the corrected autocovariance; we
iterate to the fixed point. The interval is Student-t with
dof = min(n_eff - 1, n / (2M + 1)): n_eff - 1 as usual, but never more than the
degrees of freedom of a lag-window estimate of the spectrum at zero frequency over
2M + 1 lags (Priestley 1981) -- with 2-5 independent samples the variance estimate is
itself uncertain and the interval must say so.

Measured on stationary AR(1) series (unit variance, 500 series per row, numpy seed 1),
the share of 95 % intervals that cover the true mean (library columns: their tau_int
with a Student-t interval on n_eff - 1 degrees of freedom, same series):

    phi   n     n_eff(true)  emcee Sokal c=5  pymbar g   this module  sem/true sem
    0.90  200   10.5         0.80             0.87       0.93         0.98
    0.90  400   21.1         0.86             0.91       0.95         1.01
    0.95  200    5.1         0.68             0.83       0.93         0.94
    0.95  400   10.3         0.82             0.89       0.95         1.04
    0.98  200    2.0         0.52             0.73       0.89         0.69
    0.98  300    3.0         0.64             0.79       0.93         0.82
    0.98  400    4.0         0.69             0.82       0.93         0.90
    0.50  2000  667          0.93             0.94       0.94         1.01

(true sem = sigma_x sqrt((1+phi)/(1-phi)/n); at phi = 0.5, n = 2000 the interval is not
needlessly wide.) The library estimators (emcee's ``autocorr.integrated_time`` with
Sokal's window, pymbar's ``timeseries.statistical_inefficiency``) were tried first and
fall short in this regime. With n_eff - 1 degrees of freedom alone the corrected
estimator reaches 0.87-0.88 at phi = 0.98; the spectral cap brings it to 0.89-0.93.
Below n_eff = 10 a result is flagged as not trustworthy; it still has an honest (wide)
interval. Over 8 further seeds (400 series each) the coverage is 0.95 (min 0.93) at
phi = 0.9, n = 200; 0.94 (min 0.91) at phi = 0.95, n = 200; 0.91 (min 0.89) at phi = 0.98,
n = 300 and 0.93 (min 0.91) at n = 400. A window of 2 independent samples (phi = 0.98, n = 200) is at the edge of
what any estimate from the series alone can do.

Stationarity: ``detect_steady_start`` picks the start that maximises the number of
independent samples in the rest of the series (Chodera 2016, the method of pymbar's
``detect_equilibration``, here on the estimator above); ``drift_test`` fits a straight
line over the window and compares its rise over the window with its own standard error
(the residuals' autocorrelation included). On stationary AR(1) series it flags
6-7 % of windows at phi = 0.9-0.95 (nominal 5 %) and 11-14 % at phi = 0.98 with
n = 200-400 (removing the line leaves the residuals looking less correlated); a rise
of 4 sigma_x over a window of 200-300 samples at phi = 0.9-0.95 is caught 75-82 % of
the time.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy import stats as _st

MIN_N_EFF = 10.0  # below this many independent samples a mean is flagged
MIN_SAMPLES = 4


@dataclass(frozen=True)
class SteadyMean:
    """Mean of a correlated series with its uncertainty. ``tau_int`` in samples."""

    mean: float
    sem: float
    ci95_halfwidth: float
    n_eff: float
    tau_int: float
    n: int
    dof: float
    trustworthy: bool
    reason: str | None = None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class DriftTest:
    """A straight line over the window: its rise from the first to the last sample
    (``trend_per_window``), that rise's standard error, and whether it is within
    the 95 % band of zero (``stationary``)."""

    trend_per_window: float
    trend_sem: float
    t_statistic: float
    stationary: bool

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _biased_autocovariance(x: np.ndarray) -> np.ndarray:
    n = len(x)
    d = x - x.mean()
    f = np.fft.rfft(d, 2 * n)
    return np.fft.irfft(f * np.conj(f), 2 * n)[:n] / n


@dataclass(frozen=True)
class _Variance:
    var_mean: float  # Var(sample mean)
    sigma2: float  # variance of the series, corrected for the mean's removal
    window: int  # M: lags |k| <= M summed
    resolved: bool  # False: the series did not decorrelate within itself


def _variance_of_mean(x: np.ndarray) -> _Variance:
    n = len(x)
    g = _biased_autocovariance(x)
    if g[0] <= 0:
        return _Variance(0.0, 0.0, 0, True)
    lag = np.arange(n)
    v = 0.0
    window = 0
    for _ in range(200):
        a = g + (1.0 - lag / n) * v  # expected value of g if the true mean were known
        pairs = a[0 : n - 1 : 2] + a[1:n:2]
        nonpos = np.flatnonzero(pairs <= 0)
        k = int(nonpos[0]) if len(nonpos) else len(pairs)
        if k == 0:  # anti-correlated at lag 1 beyond -1/2: fall back to the naive error
            return _Variance(g[0] / (n - 1), g[0] * n / (n - 1), 0, True)
        monotone = np.minimum.accumulate(pairs[:k])
        window = min(2 * k - 1, n - 1)
        w = (2 * window + 1) - window * (window + 1) / n
        sum_g = 2.0 * monotone.sum() - a[0] - w * v
        denom = n - w
        if denom <= 1.0 or sum_g <= 0:
            return _Variance(math.nan, g[0] * n / (n - 1), n - 1, False)
        v_new = sum_g / denom
        if abs(v_new - v) <= 1e-12 * v_new:
            v = v_new
            break
        v = v_new
    return _Variance(v, g[0] + v, window, True)


def steady_mean(values) -> SteadyMean:
    """Mean, standard error, 95 % half-width (Student t), number of independent samples
    and integrated autocorrelation time (samples) of a stationary correlated series.
    Non-finite values are dropped."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n < MIN_SAMPLES:
        mean = float(x.mean()) if n else math.nan
        return SteadyMean(mean, math.nan, math.nan, float(n), math.nan, n, math.nan, False,
                          f"only {n} samples (need {MIN_SAMPLES})")
    mean = float(x.mean())
    est = _variance_of_mean(x)
    if est.sigma2 == 0:  # a constant series: exact
        return SteadyMean(mean, 0.0, 0.0, float(n), 1.0, n, float(n - 1), bool(n >= MIN_N_EFF),
                          None if n >= MIN_N_EFF else f"only {n} samples")
    if not est.resolved:
        sem = float(np.std(x, ddof=1))
        return SteadyMean(mean, sem, math.inf, 1.0, float(n), n, 0.0, False,
                          "the series does not decorrelate within the window (n_eff ~ 1): "
                          "sem is the series' standard deviation, the interval is unbounded")
    sem = math.sqrt(est.var_mean)
    n_eff = float(est.sigma2 / est.var_mean) if est.var_mean > 0 else float(n)
    n_eff = min(n_eff, float(n)) if n_eff > 0 else 1.0
    dof = min(n_eff - 1.0, n / (2 * est.window + 1))
    half = float(_st.t.ppf(0.975, dof) * sem) if dof > 0 else math.inf
    ok = bool(n_eff >= MIN_N_EFF)
    reason = None if ok else f"only {n_eff:.1f} independent samples in the window (< {MIN_N_EFF:g})"
    return SteadyMean(mean, sem, half, float(n_eff), n / n_eff, n, float(dof), ok, reason)


def paired_difference(a, b) -> SteadyMean:
    """The mean of a - b for two series sampled at the same times (paired runs, e.g. the
    same seed and initial configuration), with the uncertainty of the difference series:
    what the runs share cancels instead of being counted twice."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired_difference: series of different lengths ({len(a)} and {len(b)} samples)")
    return steady_mean(a - b)


def detect_steady_start(values, *, min_tail_fraction: float = 0.25, candidates: int = 60) -> int:
    """Index of the first sample of the steady state: the start t0 that maximises the
    number of independent samples n_eff of values[t0:] (Chodera 2016). Starts are tried
    on a grid of ``candidates`` points leaving at least ``min_tail_fraction`` of the series."""
    x = np.asarray(values, dtype=float)
    n = len(x)
    last = n - max(int(math.ceil(min_tail_fraction * n)), MIN_SAMPLES * 2)
    if last <= 0:
        return 0
    best, best_neff = 0, -1.0
    for t0 in np.unique(np.linspace(0, last, min(candidates, last + 1)).astype(int)):
        tail = x[t0:]
        tail = tail[np.isfinite(tail)]
        if len(tail) < MIN_SAMPLES:
            continue
        est = _variance_of_mean(tail)
        if est.sigma2 == 0:
            neff = float(len(tail))
        elif not est.resolved or not est.var_mean > 0:
            neff = 1.0
        else:
            neff = min(est.sigma2 / est.var_mean, len(tail))
        if neff > best_neff:
            best, best_neff = int(t0), neff
    return best


def drift_test(values, times=None) -> DriftTest:
    """Least-squares line through the window; its rise over the window (last time minus
    first) against its standard error, with the residuals' autocorrelation accounted for
    (Var(slope) = sigma_r^2 tau_r / sum (t - mean t)^2). ``stationary``: |rise| within the
    95 % Student-t band."""
    x = np.asarray(values, dtype=float)
    t = np.arange(len(x), dtype=float) if times is None else np.asarray(times, dtype=float)
    keep = np.isfinite(x) & np.isfinite(t)
    x, t = x[keep], t[keep]
    n = len(x)
    if n < MIN_SAMPLES or np.ptp(t) == 0:
        return DriftTest(math.nan, math.nan, math.nan, True)
    tc = t - t.mean()
    sxx = float(tc @ tc)
    slope = float(tc @ (x - x.mean()) / sxx)
    resid = x - x.mean() - slope * tc
    est = _variance_of_mean(resid)
    span = float(t.max() - t.min())
    rise = slope * span
    if est.sigma2 == 0:
        return DriftTest(rise, 0.0, math.inf if rise else 0.0, bool(rise == 0))
    if not est.resolved:  # residuals never decorrelate: a trend cannot be told from noise
        tau, dof = float(n), 1.0
    else:
        tau = n * est.var_mean / est.sigma2
        dof = max(min(n / tau - 2.0, n / (2 * est.window + 1)), 1.0)
    slope_sem = math.sqrt(est.sigma2 * tau / sxx)
    rise_sem = slope_sem * span
    z = rise / rise_sem if rise_sem > 0 else math.inf
    return DriftTest(rise, rise_sem, z, bool(abs(z) <= _st.t.ppf(0.975, dof)))


def paired_series_difference(times_a, a, times_b, b, start_s: float) -> SteadyMean | None:
    """paired_difference of two runs' series over time >= start_s, b interpolated onto a's
    sample times (runs with different time steps sample at nearly the same times). None
    when the windows do not overlap enough to pair (e.g. different simulated times)."""
    ta, xa = np.asarray(times_a, dtype=float), np.asarray(a, dtype=float)
    tb, xb = np.asarray(times_b, dtype=float), np.asarray(b, dtype=float)
    keep = (ta >= start_s) & (ta <= tb.max()) & (ta >= tb.min())
    if keep.sum() < 0.9 * (ta >= start_s).sum() or keep.sum() < MIN_SAMPLES:
        return None
    return paired_difference(xa[keep], np.interp(ta[keep], tb, xb))
