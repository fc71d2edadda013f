"""Flow curves, the dynamic yield stress and the Mason-number master curve of a sweep (issue #16).

A sweep whose matrix has a shear-rate axis (``shear.rate_per_s``, at least 3 rates), and
optionally a field axis (``field.H_kA_per_m``), gives one flow curve tau(gdot) per value of
the other varying axes (seeds averaged as replicates, ``studies.table.replicate_means``). Each curve
is fitted (``scipy.optimize.curve_fit``) with

- Bingham:          tau = tau_y + eta_p gdot
- Casson:           sqrt(tau) = sqrt(tau_y) + sqrt(eta_c gdot)
- Herschel-Bulkley: tau = tau_y + K gdot^n   (needs 4 rates: 3 parameters and one degree of freedom)

weighted by each point's standard error (the between-seed one with seeds, else the run's
own; ``absolute_sigma``: the errors are taken as known, chi2/dof says whether they are), or
unweighted (errors scaled by the residuals) when a point has none. The model chosen is the
one of lowest Akaike information criterion AICc (chi2 + 2k weighted, n ln(RSS/n) + 2k
unweighted, with the small-sample correction 2k(k+1)/(n-k-1)); for the yield stress against the field one model is used for every curve (the
lowest AIC summed over the curves, or the one asked for), so that like is compared with like,
and tau_y = c H^alpha is fitted on log tau_y against log H (weighted by SE(tau_y)/tau_y).

The apparent viscosity eta_app = (tau + eta_f gdot) / gdot, tau the particle stress (the
liquid's own eta_f gdot is not in the simulated stress, docs/model.md "Stress"), relative to
the zero-field viscosity eta_0, is tabulated against the Mason number (docs/model.md,
"Mason number"). eta_0 is the mean eta_app of the sweep's zero-field runs where it has some;
otherwise eta_f: the model's one-body drag carries no hydrodynamic stresslet, so its
zero-field suspension viscosity is the carrier's (no Einstein 2.5 phi term).

Measured rheometer data (``read_rheometer_csv``) are compared with the simulated curve at
the data points, interpolated on the simulated points (log-log, inside their range only).
"""

from __future__ import annotations

import math
import textwrap
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd
from matplotlib import colormaps
from scipy.optimize import OptimizeWarning, curve_fit

from mrlammps.analyses.plots import (
    caption_conditions,
    condition,
    fixed_conditions,
    label,
    save_figure,
    split_runs,
    subplots,
    unknown_name,
)
from mrlammps.record.files import atomic_write_with
from mrlammps.record.run_record import RunRecord
from mrlammps.scene.csvio import read_user_csv
from mrlammps.studies.manifest import MANIFEST, RUNS, read_manifest, zipped_groups
from mrlammps.studies.table import collect, replicate_means

RATE = "shear.rate_per_s"
FIELD = "field.H_kA_per_m"
SEED = "system.seed"
STRESS = "tau_plate_total_Pa"
MODELS = ("bingham", "casson", "herschel-bulkley")
MIN_RATES = 3


class FlowCurveError(ValueError):
    """Input that cannot give a flow curve; the message is one line."""

# ----------------------------------------------------------------------------- the models
def _bingham(g, tau_y, eta_p):
    return tau_y + eta_p * g


def _casson(g, tau_y, eta_c):
    return (np.sqrt(np.maximum(tau_y, 0.0)) + np.sqrt(np.maximum(eta_c * g, 0.0))) ** 2


def _herschel_bulkley(g, tau_y, K, n):
    return tau_y + K * np.power(g, n)


@dataclass(frozen=True)
class _Model:
    function: Callable
    params: tuple[str, ...]  # names with units, as in the CSV columns
    lower: tuple[float, ...]
    upper: tuple[float, ...]


MODEL_DEFS = {
    "bingham": _Model(_bingham, ("tau_y_Pa", "eta_p_Pa_s"), (0.0, 0.0), (np.inf, np.inf)),
    "casson": _Model(_casson, ("tau_y_Pa", "eta_c_Pa_s"), (0.0, 0.0), (np.inf, np.inf)),
    "herschel-bulkley": _Model(_herschel_bulkley, ("tau_y_Pa", "K_Pa_s_n", "n"), (0.0, 0.0, 0.05), (np.inf, np.inf, 3.0)),
}


@dataclass
class Fit:
    """One model fitted to one flow curve: parameters and their standard errors (by the
    names of MODEL_DEFS), chi2 (weighted) or the residual sum of squares (unweighted)."""

    model: str
    params: dict[str, float]
    se: dict[str, float]
    chi2: float
    dof: int
    n_points: int
    weighted: bool
    aic: float
    aicc: float  # aic + 2k(k+1)/(n-k-1); inf when n <= k + 1
    flags: list[str] = field(default_factory=list)  # what makes the fit say little (fit_flags)

    @property
    def chi2_dof(self) -> float:
        return self.chi2 / self.dof if self.weighted and self.dof > 0 else float("nan")

    @property
    def tau_y(self) -> tuple[float, float]:
        return self.params["tau_y_Pa"], self.se["tau_y_Pa"]

    def predict(self, gdot) -> np.ndarray:
        return MODEL_DEFS[self.model].function(np.asarray(gdot, dtype=float), *self.params.values())


def check_flow_data(gdot, tau, sigma=None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Arrays of a flow curve, or FlowCurveError: rates must be finite and > 0, at least
    MIN_RATES distinct ones, stresses finite, errors (if any) finite and >= 0 (a point without
    an error makes the fit unweighted: None is returned for sigma)."""
    g, t = np.asarray(gdot, dtype=float), np.asarray(tau, dtype=float)
    if g.shape != t.shape or g.ndim != 1:
        raise FlowCurveError("a flow curve needs one stress per shear rate")
    if not np.isfinite(g).all() or (g <= 0).any():
        bad = g[~np.isfinite(g) | (g <= 0)][0]
        raise FlowCurveError(f"shear rate {bad:g} 1/s: flow-curve rates must be finite and > 0")
    if len(np.unique(g)) < MIN_RATES:
        raise FlowCurveError(f"{len(np.unique(g))} shear rate(s): a flow curve needs at least {MIN_RATES} "
                             "(two-parameter fits with one degree of freedom)")
    if not np.isfinite(t).all():
        raise FlowCurveError("a stress of the flow curve is not a finite number")
    if sigma is None:
        return g, t, None
    s = np.asarray(sigma, dtype=float)
    if s.shape != g.shape:
        raise FlowCurveError("a flow curve needs one error per shear rate (or none)")
    if (s < 0).any():
        raise FlowCurveError(f"stress error {s[s < 0][0]:g} Pa < 0")
    return (g, t, s) if np.isfinite(s).all() and (s > 0).all() else (g, t, None)


def _start(model: str, g: np.ndarray, t: np.ndarray) -> list[float]:
    slope, intercept = np.polyfit(g, t, 1)
    tau_y, eta = max(intercept, 0.0), max(slope, 1e-12 * max(abs(t).max(), 1e-30) / g.max())
    if model == "casson":
        b, a = np.polyfit(np.sqrt(g), np.sqrt(np.maximum(t, 0.0)), 1)
        return [max(a, 0.0) ** 2, max(b, 1e-9) ** 2]
    if model == "herschel-bulkley":
        return [tau_y, eta, 1.0]
    return [tau_y, eta]


def fit_model(model: str, gdot, tau, sigma=None) -> Fit:
    """``model`` (a key of MODEL_DEFS) fitted to (gdot, tau[, sigma]); FlowCurveError for bad
    data or too few rates for the model's parameters."""

    g, t, s = check_flow_data(gdot, tau, sigma)
    spec = MODEL_DEFS[model]
    k = len(spec.params)
    if len(g) < k + 1:
        raise FlowCurveError(f"{model}: {len(g)} points for {k} parameters; needs at least {k + 1}")
    p0 = np.clip(_start(model, g, t), spec.lower, spec.upper)
    p0 = np.where(p0 <= np.array(spec.lower), np.array(spec.lower) + 1e-12, p0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OptimizeWarning)
        try:
            popt, pcov = curve_fit(spec.function, g, t, p0=p0, sigma=s, absolute_sigma=s is not None,
                                   bounds=(spec.lower, spec.upper), maxfev=20000)
        except (RuntimeError, ValueError) as exc:
            raise FlowCurveError(f"{model}: the fit did not converge ({exc})".replace("\n", " ")) from None
    resid = t - spec.function(g, *popt)
    n = len(g)
    if s is not None:
        chi2 = float(np.sum((resid / s) ** 2))
        aic = chi2 + 2 * k
    else:
        chi2 = float(np.sum(resid**2))
        aic = n * math.log(max(chi2, 1e-300) / n) + 2 * k
    # small-sample correction (AICc): few rates must not favour the extra parameter
    aicc = aic + 2 * k * (k + 1) / (n - k - 1) if n - k - 1 > 0 else math.inf
    se = np.sqrt(np.clip(np.diag(pcov), 0, np.inf)) if np.isfinite(pcov).all() else np.full(k, np.nan)
    fit = Fit(model, dict(zip(spec.params, map(float, popt))), dict(zip(spec.params, map(float, se))),
              chi2, n - k, n, s is not None, float(aic), float(aicc))
    fit.flags = fit_flags(fit, g, t)
    return fit


def fit_flags(fit: Fit, g: np.ndarray, t: np.ndarray) -> list[str]:
    """What makes a fit say little, in words: too few rates for its parameters (AICc undefined
    with n = k + 1: no model choice rests on it), a parameter at a bound of the fit (the data
    do not determine it: Bingham's eta_p at 0 on a flat curve), a parameter without a standard
    error (a degenerate covariance)."""
    spec = MODEL_DEFS[fit.model]
    k, n = len(spec.params), fit.n_points
    flags = []
    if n - k - 1 <= 0:
        flags.append(f"{n} rates for {k} parameters: AICc undefined (needs {k + 2} rates), no model choice on it")
    stress = float(np.abs(t).max()) or 1.0
    scales = {"tau_y_Pa": stress, "eta_p_Pa_s": stress / g.max(), "eta_c_Pa_s": stress / g.max(),
              "K_Pa_s_n": stress / g.max() ** fit.params.get("n", 1.0), "n": 1.0}
    for (name, value), lo, hi in zip(fit.params.items(), spec.lower, spec.upper):
        err = fit.se[name]
        for bound, which in ((lo, "lower"), (hi, "upper")):
            gap = abs(value - bound) if math.isfinite(bound) else math.inf
            if gap <= 1e-6 * scales.get(name, 1.0) or (math.isfinite(err) and err > 0 and gap < 1e-3 * err):
                flags.append(f"{name} at its {which} bound {bound:g}: not determined by the data")
        if not (math.isfinite(err) and err > 0):
            flags.append(f"{name} has no standard error (degenerate covariance)")
    return flags


def fit_flow_curve(gdot, tau, sigma=None, models=MODELS) -> dict[str, Fit]:
    """Every model of ``models`` that the number of rates allows (Herschel-Bulkley from 4)."""
    g, _, _ = check_flow_data(gdot, tau, sigma)
    return {m: fit_model(m, gdot, tau, sigma) for m in models if len(g) >= len(MODEL_DEFS[m].params) + 1}


def choose_model(fits: dict[str, Fit] | list[dict[str, Fit]]) -> str:
    """The model of lowest AICc (summed over the curves of a list), fewer parameters first on a
    tie. A model with n = k + 1 points (AICc undefined) is not chosen; when that leaves none
    (3 rates: both two-parameter models), the plain AIC decides between all."""
    curves = [fits] if isinstance(fits, dict) else fits
    score = _scores(curves)
    return min(score, key=lambda m: (score[m], len(MODEL_DEFS[m].params)))


AICC_TIE = 2.0  # models within 2 of the lowest AICc are not told apart (Burnham & Anderson 2002)


def conventional_choice(fits: dict[str, Fit] | list[dict[str, Fit]]) -> str:
    """choose_model's model, unless others are within AICC_TIE of it (the data do not tell them
    apart): then, among those, the one of fewest parameters, then the first in MODELS (Bingham,
    Casson, Herschel-Bulkley), whatever their scores' order within the tie."""
    best = choose_model(fits)
    tied = [best, *indistinguishable(fits, best)]
    return min(tied, key=lambda m: (len(MODEL_DEFS[m].params), MODELS.index(m)))


def _scores(curves: list[dict[str, Fit]]) -> dict[str, float]:
    models = [m for m in MODELS if all(m in f for f in curves)]
    score = {m: sum(f[m].aicc for f in curves) for m in models}
    if not any(math.isfinite(v) for v in score.values()):
        score = {m: sum(f[m].aic for f in curves) for m in models}
    return score


def indistinguishable(fits: dict[str, Fit] | list[dict[str, Fit]], best: str) -> dict[str, float]:
    """The other models whose AICc (summed over the curves of a list; the AIC when no AICc is
    defined) is within AICC_TIE of ``best``'s, with their difference: the data do not tell
    them apart, so ``best`` is no choice among them."""
    curves = [fits] if isinstance(fits, dict) else fits
    score = _scores(curves)
    return {m: score[m] - score[best] for m in score if m != best and math.isfinite(score[m])
            and score[m] - score[best] < AICC_TIE}


@dataclass
class PowerLaw:
    """tau_y = c H^alpha (c in Pa at H = 1 kA/m), from a fit of ln tau_y against ln H."""

    alpha: float
    alpha_se: float
    c_Pa: float
    c_se_Pa: float
    chi2: float
    dof: int
    weighted: bool
    n_fields: int
    flags: list[str] = field(default_factory=list)

    @property
    def chi2_dof(self) -> float:
        return self.chi2 / self.dof if self.weighted and self.dof > 0 else float("nan")


def fit_power_law(H_kA_per_m, tau_y_Pa, se_Pa=None) -> PowerLaw:
    """alpha of tau_y ~ H^alpha, weighted by SE(tau_y)/tau_y (the error of ln tau_y) when every
    point has one, else unweighted (then 3 fields are needed for an error). Fields need H > 0
    and tau_y > 0 (a log); FlowCurveError with fewer than two such fields."""

    H, ty = np.asarray(H_kA_per_m, dtype=float), np.asarray(tau_y_Pa, dtype=float)
    se = None if se_Pa is None else np.asarray(se_Pa, dtype=float)
    ok = np.isfinite(H) & np.isfinite(ty) & (H > 0) & (ty > 0)
    if ok.sum() < 2:
        raise FlowCurveError(f"{int(ok.sum())} field(s) with a positive yield stress: the exponent needs at least 2")
    x, y = np.log(H[ok]), np.log(ty[ok])
    sig = None
    if se is not None and np.isfinite(se[ok]).all() and (se[ok] > 0).all():
        sig = se[ok] / ty[ok]
    line = lambda v, a, b: a + b * v  # noqa: E731
    slope0, icpt0 = np.polyfit(x, y, 1)
    if len(x) == 2 and sig is None:
        popt, pcov = np.array([icpt0, slope0]), np.full((2, 2), np.nan)
    else:
        popt, pcov = curve_fit(line, x, y, p0=[icpt0, slope0], sigma=sig, absolute_sigma=sig is not None)
    resid = y - line(x, *popt)
    chi2 = float(np.sum((resid / sig) ** 2)) if sig is not None else float(np.sum(resid**2))
    err = np.sqrt(np.clip(np.diag(pcov), 0, np.inf)) if np.isfinite(pcov).all() else np.full(2, np.nan)
    c = float(np.exp(popt[0]))
    flags = []
    if len(x) == 2:
        flags.append("2 fields: a line through 2 points, no test of the power law (needs 3 fields or more)")
    return PowerLaw(float(popt[1]), float(err[1]), c, c * float(err[0]), chi2, len(x) - 2, sig is not None, len(x),
                    flags)


# ------------------------------------------------------------------------ measured data
# Accepted columns: name -> (quantity, factor to the internal unit: 1/s, kA/m, Pa, fraction).
DATA_COLUMNS = {
    "shear_rate_1_per_s": ("rate", 1.0),
    "H_kA_per_m": ("field", 1.0),
    "H_A_per_m": ("field", 1e-3),
    "volume_fraction": ("phi", 1.0),
    "stress_Pa": ("stress", 1.0),
    "stress_kPa": ("stress", 1e3),
    "stress_err_Pa": ("err", 1.0),
    "stress_err_kPa": ("err", 1e3),
}
# The conditions a measured point can state, as the scene fields they match.
CONDITION_FIELDS = {"field": FIELD, "phi": "system.volume_fraction"}
MATCH_RTOL = 0.01  # a measured condition matches a simulated one within 1 %


@dataclass
class RheometerData:
    kind: str  # "rate" (x = shear rate, 1/s) or "field" (x = H, kA/m)
    x: np.ndarray
    stress_Pa: np.ndarray
    err_Pa: np.ndarray | None
    source: str
    # per point, the conditions it was measured at (scene field -> values): H with rate data,
    # the volume fraction with either
    conditions: dict[str, np.ndarray] = field(default_factory=dict)

    def subset(self, mask: np.ndarray) -> "RheometerData":
        return RheometerData(self.kind, self.x[mask], self.stress_Pa[mask],
                             None if self.err_Pa is None else self.err_Pa[mask], self.source,
                             {k: v[mask] for k, v in self.conditions.items()})


def read_rheometer_csv(path: str | Path) -> RheometerData:
    """A rheometer CSV: the x column (shear_rate_1_per_s for flow curves, else H_kA_per_m /
    H_A_per_m for the yield stress against the field), one stress column (stress_Pa or
    stress_kPa), optionally its error (stress_err_Pa / stress_err_kPa), and the conditions of
    each point: with flow-curve data the field (H_kA_per_m or H_A_per_m), and the volume
    fraction (volume_fraction). The unit is in each name; any other column is refused
    (FlowCurveError, one line naming it and the allowed names)."""
    path = Path(path)
    frame = read_user_csv(path, f"--data {path}", FlowCurveError)
    allowed = ", ".join(DATA_COLUMNS)
    unknown = [c for c in frame.columns if c not in DATA_COLUMNS]
    if unknown:
        raise FlowCurveError(f"--data {path}: unknown column {unknown[0]!r} (allowed, unit in the name: {allowed})")
    by_kind: dict[str, list[str]] = {}
    for c in frame.columns:
        by_kind.setdefault(DATA_COLUMNS[c][0], []).append(c)
    for kind, names in (("rate", "shear_rate_1_per_s"), ("field", "H_kA_per_m or H_A_per_m"),
                        ("phi", "volume_fraction")):
        if len(by_kind.get(kind, [])) > 1:
            raise FlowCurveError(f"--data {path}: at most one {kind} column ({names}), got {by_kind[kind]}")
    if not by_kind.get("rate") and not by_kind.get("field"):
        raise FlowCurveError(f"--data {path}: needs exactly one of shear_rate_1_per_s, H_kA_per_m, H_A_per_m "
                             "as its x (got none)")
    for kind, need in (("stress", True), ("err", False)):
        if len(by_kind.get(kind, [])) > 1 or (need and not by_kind.get(kind)):
            raise FlowCurveError(f"--data {path}: needs {'exactly' if need else 'at most'} one {kind} column "
                                 f"({'stress_Pa or stress_kPa' if kind == 'stress' else 'stress_err_Pa or stress_err_kPa'})")
    if len(frame) == 0:
        raise FlowCurveError(f"--data {path}: no rows")

    def col(name: str) -> np.ndarray:
        v = pd.to_numeric(frame[name], errors="coerce").to_numpy(dtype=float)
        if not np.isfinite(v).all():
            raise FlowCurveError(f"--data {path}: column {name}: every value must be a finite number")
        return v * DATA_COLUMNS[name][1]

    kind = "rate" if by_kind.get("rate") else "field"
    x = col(by_kind[kind][0])
    if kind == "rate" and (x <= 0).any():
        raise FlowCurveError(f"--data {path}: shear_rate_1_per_s = {x[x <= 0][0]:g}: rates must be > 0")
    conditions = {}
    for ckind in ("field", "phi"):
        if by_kind.get(ckind) and ckind != kind:
            conditions[CONDITION_FIELDS[ckind]] = col(by_kind[ckind][0])
    fields = x if kind == "field" else conditions.get(FIELD)
    if fields is not None and (fields < 0).any():
        raise FlowCurveError(f"--data {path}: field {fields[fields < 0][0]:g} kA/m < 0: fields must be >= 0")
    phi = conditions.get("system.volume_fraction")
    if phi is not None and ((phi <= 0) | (phi >= 1)).any():
        raise FlowCurveError(f"--data {path}: volume_fraction {phi[(phi <= 0) | (phi >= 1)][0]:g}: must be in (0, 1)")
    err = col(by_kind["err"][0]) if by_kind.get("err") else None
    if err is not None and (err < 0).any():
        raise FlowCurveError(f"--data {path}: {by_kind['err'][0]} < 0: errors must be >= 0")
    return RheometerData(kind, x, col(by_kind["stress"][0]), err, str(path), conditions)


def compare_with_curve(data: RheometerData, sim_x, sim_y, sim_err=None) -> dict[str, Any]:
    """The data against one simulated curve (x ascending), interpolated at the data's x:
    log-log when every simulated value is positive, else linear; only inside the simulated
    range. Returns the per-point frame and: n_points compared, n_outside, the RMS relative
    deviation sqrt(mean(((data - sim)/data)^2)) and the reduced chi2 mean((data - sim)^2 /
    (err_data^2 + err_sim^2)) (NaN when neither has errors)."""
    sx, sy = np.asarray(sim_x, dtype=float), np.asarray(sim_y, dtype=float)
    se = np.zeros_like(sy) if sim_err is None else np.nan_to_num(np.asarray(sim_err, dtype=float))
    order = np.argsort(sx)
    sx, sy, se = sx[order], sy[order], se[order]
    inside = (data.x >= sx[0]) & (data.x <= sx[-1])
    xd = data.x[inside]
    if (sy > 0).all() and (sx > 0).all() and (xd > 0).all():
        sim = np.exp(np.interp(np.log(xd), np.log(sx), np.log(sy)))
    else:
        sim = np.interp(xd, sx, sy)
    sim_e = np.interp(xd, sx, se)
    yd = data.stress_Pa[inside]
    ed = np.zeros_like(yd) if data.err_Pa is None else data.err_Pa[inside]
    var = ed**2 + sim_e**2
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = (yd - sim) / yd
        z = np.where(var > 0, (yd - sim) / np.sqrt(var), np.nan)
    points = pd.DataFrame({"x": xd, "stress_Pa": yd, "stress_err_Pa": ed, "sim_stress_Pa": sim,
                           "sim_stress_err_Pa": sim_e, "relative_deviation": rel, "z": z})
    n = int(inside.sum())
    chi2_red = float(np.mean(z**2)) if n and (var > 0).all() else float("nan")
    rms = float(np.sqrt(np.mean(rel**2))) if n else float("nan")
    return {"points": points, "n_points": n, "n_outside": int((~inside).sum()),
            "rms_relative_deviation": rms, "chi2_reduced": chi2_red}


# ------------------------------------------------------------------------ the study
@dataclass
class FlowCurveResult:
    fits: pd.DataFrame
    yield_stress: pd.DataFrame
    power_law: pd.DataFrame
    viscosity: pd.DataFrame
    model: str
    files: list[Path] = field(default_factory=list)
    deviation: pd.DataFrame | None = None
    notes: list[str] = field(default_factory=list)
    tied: list[str] = field(default_factory=list)  # models the data do not tell from ``model``
    matches: list = field(default_factory=list)  # (curve, mask of the measured points compared with it)

    def text(self) -> str:
        lines = []
        with pd.option_context("display.width", 220, "display.max_columns", 40, "display.float_format", "{:.4g}".format):
            lines += ["flow-curve fits (parameters ± standard error; *: lowest AICc per curve, "
                      f"'~': within {AICC_TIE:g} of it, indistinguishable; chi2/dof of the weighted fits; "
                      "flags: what makes a fit say little):", _fits_text(self.fits), ""]
            ys = self.yield_stress[self.yield_stress["model"] == self.model]
            how = (f"indistinguishable from {', '.join(self.tied)}: used by convention" if self.tied
                   else "the model of lowest AICc summed over the curves or the one asked for")
            lines += [f"dynamic yield stress ({self.model}, {how}):", ys.to_string(index=False)]
            if len(self.power_law):
                pl = self.power_law[self.power_law["model"] == self.model]
                for _, r in pl.iterrows():
                    flag = f"; FLAGGED: {r['flags']}" if r.get("flags") else ""
                    lines.append(f"tau_y ~ H^alpha: alpha = {r['alpha']:.3g} ± {r['alpha_se']:.2g} "
                                 f"({int(r['n_fields'])} fields{_group_text(r)}{flag})")
            if self.deviation is not None:
                lines += ["", "measured data against the simulation:", self.deviation.to_string(index=False)]
        lines += [f"note: {n}" for n in self.notes]
        lines.append("wrote " + ", ".join(str(f) for f in self.files))
        return "\n".join(lines)


def _fits_text(fits: pd.DataFrame) -> str:
    """One line per fit: the curve, the model, its parameters as value ± error, chi2/dof, AICc."""
    names = [p for m in MODELS for p in MODEL_DEFS[m].params]
    rows = []
    for _, r in fits.iterrows():
        row = {k: r[k] for k in fits.columns if "." in k}
        mark = " *" if r["chosen"] else (" ~" if r.get("indistinguishable") else "")
        row.update({"model": r["model"] + mark, "rates": r["n_rates"]})
        row["parameters"] = ", ".join(f"{p} = {r[p]:.4g} ± {r[f'{p}_se']:.2g}" for p in dict.fromkeys(names)
                                      if p in r and pd.notna(r[p]))
        row.update({"chi2/dof": r["chi2_dof"], "AIC": r["aic"], "AICc": r["aicc"],
                    "flags": r.get("flags") or "-"})
        rows.append(row)
    return pd.DataFrame(rows).to_string(index=False)


def _group_text(row) -> str:
    parts = [f"{k} = {row[k]}" for k in row.index if "." in k]
    return (", " + ", ".join(parts)) if parts else ""


def _scene_value(run_dir: Path, section: str, key: str) -> Any:
    return (RunRecord(run_dir).scene_data.get(section) or {}).get(key)


def _table(sweep_dir: Path, y: str) -> tuple[pd.DataFrame, list[str]]:
    """The completed runs of the sweep and the axes that make separate curves."""

    if not (sweep_dir / MANIFEST).is_file():
        raise FlowCurveError(f"{sweep_dir} is not a sweep directory (no {MANIFEST}); give the -o of a sweep")
    manifest = read_manifest(sweep_dir)
    axes = manifest.get("axes", [])
    if RATE not in axes:
        raise FlowCurveError(f"{sweep_dir}: the matrix has no {RATE} axis (axes: {', '.join(axes) or 'none'}); "
                             "a flow curve needs a sweep over the shear rate")
    table = collect(sweep_dir)
    done = table[table["status"] == "completed"] if "status" in table else table.iloc[0:0]
    if len(done) and y not in done.columns:
        raise FlowCurveError(f"{sweep_dir}: " + unknown_name(y, done.columns))
    if y not in done.columns or done[y].dropna().empty:
        raise FlowCurveError(f"{sweep_dir}: no completed run with {y}; run the sweep first")
    done = done.dropna(subset=[y]).copy()
    if (done[RATE] < 0).any():
        raise FlowCurveError(f"{sweep_dir}: a negative shear rate; flow-curve rates must be > 0")

    modes = {_scene_value(sweep_dir / RUNS / k, "shear", "mode") for k in done["key"]}
    staged = any(RunRecord(sweep_dir / RUNS / k).scene_data.get("stages") for k in done["key"])
    if "stress" in modes or staged:
        raise FlowCurveError(f"{sweep_dir}: {'stress-controlled' if 'stress' in modes else 'staged'} runs: their "
                             f"{RATE} is {'the cap of the controlled rate' if 'stress' in modes else 'the stages reference'}, "
                             "not the rate the stress was measured at (a stress sweep's table has creep_mean_rate_per_s)")
    done["eta_f_Pa_s"] = [_scene_value(sweep_dir / RUNS / k, "fluid", "viscosity_Pa_s") for k in done["key"]]
    # the rule of every aggregation (split_runs): fields zipped with the rate (run.time_s =
    # strain / rate) move along the curve, seeds are averaged, every other varying field is a curve
    groups = split_runs(done, RATE, zipped=zipped_groups(sweep_dir), average=(SEED,)).split
    return done, groups


def _keyed(groups: list[str], key) -> dict[str, Any]:
    return dict(zip(groups, key if isinstance(key, tuple) else (key,)))


def flow_curve_study(sweep_dir: str | Path, out_dir: str | Path | None = None, *, y: str = STRESS,
                     model: str = "auto", data: str | Path | None = None) -> FlowCurveResult:
    """Fit every flow curve of a sweep, the yield stress against H, the viscosity against Mn,
    and (``data``) compare with a rheometer CSV; writes flowcurve_fits.csv, yield_stress.csv,
    yield_stress_power_law.csv, viscosity_mason.csv, flowcurve.png (and data_deviation.csv,
    data_points.csv) into ``out_dir`` (default: the sweep directory)."""

    sweep_dir = Path(sweep_dir)
    out = Path(out_dir) if out_dir is not None else sweep_dir
    if model != "auto" and model not in MODELS:
        raise FlowCurveError(f"--model {model!r}: one of auto, {', '.join(MODELS)}")
    measured = read_rheometer_csv(data) if data is not None else None  # refuse bad data before any work
    done, groups = _table(sweep_dir, y)
    reps = replicate_means(done, groups + [RATE], y)
    extra = done.groupby(groups + [RATE], dropna=False)[["mason_number", "eta_f_Pa_s"]].mean().reset_index()
    reps = reps.merge(extra, on=groups + [RATE], how="left")
    reps["error_source"] = np.where(reps["n_seeds"] >= 2, "between seeds", "within run")
    curves = list(reps.groupby(groups, dropna=False, sort=True)) if groups else [((), reps)]
    fit_rows, fitted, notes = [], [], []
    for key, c in curves:
        c = c.sort_values(RATE)
        where = _keyed(groups, key)
        label = ", ".join(f"{k} = {v}" for k, v in where.items()) or "the sweep"
        try:
            fits = fit_flow_curve(c[RATE], c["mean"], c["sem"])
        except FlowCurveError as exc:
            raise FlowCurveError(f"flow curve at {label}: {exc}") from None
        best = choose_model(fits)
        ties = indistinguishable(fits, best)
        fitted.append((where, c, fits))
        for m, f in fits.items():
            tied = indistinguishable(fits, m) if m == best or m in ties else {}
            row = {**where, "model": m, "chosen": m == best, "n_rates": f.n_points, "weighted": f.weighted,
                   "chi2": f.chi2 if f.weighted else float("nan"), "dof": f.dof, "chi2_dof": f.chi2_dof,
                   "rss_Pa2": float("nan") if f.weighted else f.chi2, "aic": f.aic, "aicc": f.aicc,
                   "indistinguishable": ", ".join(f"{o} (dAICc {d:+.2g})" for o, d in tied.items()),
                   "flags": "; ".join(f.flags)}
            for p in f.params:
                row[p], row[f"{p}_se"] = f.params[p], f.se[p]
            fit_rows.append(row)
    fits_df = pd.DataFrame(fit_rows)
    common = [m for m in MODELS if all(m in f for _, _, f in fitted)]
    chosen = model if model != "auto" else conventional_choice([f for _, _, f in fitted])
    if chosen not in common:
        raise FlowCurveError(f"--model {chosen}: needs at least {len(MODEL_DEFS[chosen].params) + 1} rates per curve")
    tied = indistinguishable([f for _, _, f in fitted], chosen) if model == "auto" else {}
    if tied:
        notes.append(f"{', '.join([chosen, *tied])} are indistinguishable over the curves (AICc summed within "
                     f"{AICC_TIE:g}: {', '.join(f'{m} {d:+.2g}' for m, d in tied.items())}): the data do not choose; "
                     f"{chosen} (fewest parameters, then the order {', '.join(MODELS)}) is used for the yield stress "
                     "against H by convention, and yield_stress.csv has every model's")

    ys_rows = [{**where, "model": m, "chosen": m == chosen, "tau_y_Pa": f[m].tau_y[0], "tau_y_se_Pa": f[m].tau_y[1],
                "mason_number_min": float(c["mason_number"].min()), "mason_number_max": float(c["mason_number"].max()),
                "flags": "; ".join(f[m].flags)}
               for where, c, f in fitted for m in f]
    ys_df = pd.DataFrame(ys_rows)
    power_df = _power_laws(ys_df, groups, notes)
    visc = _viscosity(reps, groups, notes)
    result = FlowCurveResult(fits_df, ys_df, power_df, visc, chosen, notes=notes, tied=list(tied))
    out.mkdir(parents=True, exist_ok=True)
    sweep_fixed = fixed_conditions([sweep_dir / RUNS / k for k in done["key"]]) if measured is not None else {}
    comparison = _compare(measured, fitted, ys_df, groups, chosen, sweep_fixed, notes) if measured is not None else None

    outputs = [("flowcurve_fits.csv", fits_df), ("yield_stress.csv", ys_df), ("yield_stress_power_law.csv", power_df),
               ("viscosity_mason.csv", visc)]
    if comparison is not None:
        result.deviation = comparison[0]
        result.matches = comparison[2]
        outputs += [("data_deviation.csv", comparison[0]), ("data_points.csv", comparison[1])]
    for name, frame in outputs:
        atomic_write_with(out / name, lambda p, fr=frame: fr.to_csv(p, index=False))
        result.files.append(out / name)

    fig, caption_lines = flow_curve_figure([sweep_dir / RUNS / k for k in done["key"]], result, fitted, groups,
                                           measured, y)
    result.files.append(save_figure(fig, out / "flowcurve.png", caption_lines=caption_lines))
    return result


def _power_laws(ys: pd.DataFrame, groups: list[str], notes: list[str]) -> pd.DataFrame:
    if FIELD not in groups:
        notes.append(f"one field only ({FIELD} is not an axis that varies): no yield-stress exponent")
        return pd.DataFrame()
    others = [g for g in groups if g != FIELD]
    rows = []
    for key, g in ys.groupby(others + ["model"], dropna=False, sort=True):
        where = _keyed(others + ["model"], key)
        try:
            pl = fit_power_law(g[FIELD], g["tau_y_Pa"], g["tau_y_se_Pa"])
        except FlowCurveError as exc:
            notes.append(f"yield-stress exponent ({', '.join(f'{k} = {v}' for k, v in where.items())}): {exc}")
            continue
        flags = list(pl.flags)
        if g["flags"].astype(bool).any():
            flags.append("through yield stresses of flagged fits (" + "; ".join(sorted(set(
                f for fl in g["flags"] if fl for f in fl.split("; ") if "tau_y" in f or "AICc" in f))) + ")")
        rows.append({**where, "alpha": pl.alpha, "alpha_se": pl.alpha_se, "c_Pa_at_1_kA_per_m": pl.c_Pa,
                     "c_se_Pa": pl.c_se_Pa, "chi2_dof": pl.chi2_dof, "weighted": pl.weighted, "n_fields": pl.n_fields,
                     "flags": "; ".join(flags)})
    return pd.DataFrame(rows)


def _viscosity(reps: pd.DataFrame, groups: list[str], notes: list[str]) -> pd.DataFrame:
    v = reps[[*groups, RATE, "mason_number", "eta_f_Pa_s", "mean", "sem", "n_seeds"]].copy()
    v["eta_app_Pa_s"] = (v["mean"] + v["eta_f_Pa_s"] * v[RATE]) / v[RATE]
    v["eta_app_sem_Pa_s"] = v["sem"] / v[RATE]
    zero = v[v["mason_number"].isna()]
    if len(zero):
        eta0, source = float(zero["eta_app_Pa_s"].mean()), f"mean of the {len(zero)} zero-field point(s) of the sweep"
    else:
        eta0, source = float(v["eta_f_Pa_s"].mean()), "eta_f (no zero-field runs; the model's zero-field viscosity)"
    notes.append(f"viscosity against Mn: eta_0 = {eta0:.4g} Pa s, {source}")
    v["eta_0_Pa_s"], v["eta_0_source"] = eta0, source
    v["eta_relative"] = v["eta_app_Pa_s"] / eta0
    v["eta_relative_sem"] = v["eta_app_sem_Pa_s"] / eta0
    return v.drop(columns=["mean", "sem"])


def _curve_conditions(where: dict[str, Any], fixed: dict[str, Any], fields) -> dict[str, float]:
    """A simulated curve's value of each condition field: its own (a split field) or the
    sweep's (``fixed``: a field every run's scene shares); NaN otherwise (it cannot be matched)."""
    out = {}
    for f in fields:
        value = where.get(f, fixed.get(f))
        out[f] = float(value) if isinstance(value, (int, float, np.integer, np.floating)) else float("nan")
    return out


def _matching(data: RheometerData, conds: dict[str, float]) -> np.ndarray:
    mask = np.ones(len(data.x), bool)
    for f, values in data.conditions.items():
        mask &= np.isclose(values, conds.get(f, np.nan), rtol=MATCH_RTOL, atol=0.0)
    return mask


def _describe(conds: dict[str, float]) -> str:
    return ", ".join(condition(f, v) for f, v in conds.items())


def _compare(data: RheometerData, fitted, ys: pd.DataFrame, groups: list[str], chosen: str, fixed: dict[str, Any],
             notes: list[str]):
    """(per-curve deviation frame, per-point frame, [(curve, mask of its data points)]) of the
    data against the simulation at matched conditions: each measured point is compared only with the simulated curve at its
    own field and volume fraction (the data's condition columns, within MATCH_RTOL). A
    condition the sweep varies that the data do not state is refused (which curve would it
    be?); one they do not state that the sweep holds fixed is taken as the sweep's, with a
    note. Flow-curve data are total stress: the simulated particle stress plus the solvent's
    eta_f gdot. The yield stress is the zero-rate limit, where eta_f gdot vanishes."""
    stated = set(data.conditions)
    needed = [f for f in CONDITION_FIELDS.values() if f in groups and not (data.kind == "field" and f == FIELD)]
    missing = [f for f in needed if f not in stated]
    if missing:
        column = "H_kA_per_m" if missing[0] == FIELD else "volume_fraction"
        values = sorted({w[missing[0]] for w, _, _ in fitted})
        raise FlowCurveError(f"--data {data.source}: the simulated curves differ in {missing[0]} "
                             f"({', '.join(f'{v:g}' for v in values)}) but the data give no {column} column: "
                             "add it, so that each point is compared at its own conditions")
    assumed = [f for f in CONDITION_FIELDS.values() if f not in stated and f not in groups
               and not (data.kind == "field" and f == FIELD) and f in fixed]
    if assumed:
        notes.append("measured data: no column for " + ", ".join(assumed) + "; taken as the simulated "
                     + _describe(_curve_conditions({}, fixed, assumed)))
    summaries, points, used, matches = [], [], np.zeros(len(data.x), bool), []

    def matched(where: dict[str, Any]) -> tuple[dict[str, Any], np.ndarray]:
        """The conditions of the curve at ``where`` and the measured points taken at them
        (kept in ``used`` and ``matches``)."""
        nonlocal used
        conds = _curve_conditions(where, fixed, stated)
        mask = _matching(data, conds)
        if mask.any():
            used |= mask
            matches.append((where, mask))
        return conds, mask

    if data.kind == "rate":
        for where, c, _ in fitted:
            conds, mask = matched(where)
            if not mask.any():
                continue
            total = c["mean"] + c["eta_f_Pa_s"] * c[RATE]  # what a rheometer measures
            res = compare_with_curve(data.subset(mask), c[RATE], total, c["sem"])
            what = "total stress (simulated particle stress + eta_f gdot) against shear rate"
            summaries.append({**where, "compared_with": what, "matched_on": _describe(conds) or "-", **_metrics(res)})
            points.append(res["points"].rename(columns={"x": "shear_rate_1_per_s"}).assign(**where))
    else:
        if FIELD not in groups:
            raise FlowCurveError(f"--data {data.source}: field data (H) need a sweep with a {FIELD} axis")
        others = [g for g in groups if g != FIELD]
        sel = ys[ys["model"] == chosen]
        for key, g in (sel.groupby(others, dropna=False) if others else [((), sel)]):
            where = _keyed(others, key)
            conds, mask = matched(where)
            if not mask.any():
                continue
            res = compare_with_curve(data.subset(mask), g[FIELD], g["tau_y_Pa"], g["tau_y_se_Pa"])
            what = f"dynamic yield stress ({chosen}; the solvent adds none at zero rate) against H"
            summaries.append({**where, "compared_with": what, "matched_on": _describe(conds) or "-", **_metrics(res)})
            points.append(res["points"].rename(columns={"x": "H_kA_per_m"}).assign(**where))
    if not used.any():
        stated_text = "; ".join(f"{f}: {', '.join(f'{v:g}' for v in np.unique(vals))}" for f, vals in data.conditions.items())
        raise FlowCurveError(f"--data {data.source}: no measured point at the simulated conditions "
                             f"(the data's {stated_text or 'conditions'}; matched within {MATCH_RTOL:.0%})")
    if (~used).any():
        notes.append(f"measured data: {int((~used).sum())} point(s) at conditions not simulated, compared with nothing")
    return pd.DataFrame(summaries), pd.concat(points, ignore_index=True), matches


def _metrics(res: dict[str, Any]) -> dict[str, Any]:
    return {k: res[k] for k in ("n_points", "n_outside", "chi2_reduced", "rms_relative_deviation")}


def flow_curve_figure(run_dirs: list[Path], result: FlowCurveResult, fitted, groups: list[str],
                      measured: RheometerData | None, y: str):
    """Three panels: stress against rate per curve with the fitted model; tau_y against H on
    log axes with the power law; eta/eta_0 against Mn on log axes. A caption names the fixed
    conditions, the error bars and the model."""

    fig, (a1, a2, a3) = subplots(1, 3, figsize=(15.6, 4.6))
    total = measured is not None and measured.kind == "rate"  # compared with a rheometer: total stress
    masks = {tuple(sorted(w.items())): m for w, m in result.matches}
    used = np.zeros(len(measured.x), bool) if measured is not None else None
    for (where, c, fits), color in zip(fitted, _colors(len(fitted))):
        name = ", ".join(condition(k, v) for k, v in where.items()) or None
        solvent = c["eta_f_Pa_s"].to_numpy() * c[RATE].to_numpy() if total else 0.0
        a1.errorbar(c[RATE], c["mean"] + solvent, yerr=c["sem"], fmt="o", color=color, capsize=3, label=name)
        g = np.geomspace(c[RATE].min(), c[RATE].max(), 100)
        flagged = bool(fits[result.model].flags)  # a fit that says little is dashed
        eta_f = float(c["eta_f_Pa_s"].mean()) if total else 0.0
        a1.plot(g, fits[result.model].predict(g) + eta_f * g, color=color, lw=1, ls="--" if flagged else "-")
        mask = masks.get(tuple(sorted(where.items())))
        if total and mask is not None:
            used |= mask
            a1.errorbar(measured.x[mask], measured.stress_Pa[mask],
                        yerr=None if measured.err_Pa is None else measured.err_Pa[mask], fmt="s", color=color,
                        mfc="none", capsize=3, label="measured" + (f", {name}" if name else ""))
    if total and (~used).any():
        a1.plot(measured.x[~used], measured.stress_Pa[~used], "x", color="0.5", label="measured, conditions not simulated")
    a1.set_xlabel(label(RATE))
    a1.set_ylabel(f"total stress: {y.removesuffix('_Pa').removesuffix('_total')} + eta_f gdot (Pa)" if total
                  else label(y))
    a1.set_title(f"flow curves, {result.model} fits", fontsize=9)
    if a1.get_legend_handles_labels()[0]:
        a1.legend(fontsize=7)
    ys = result.yield_stress[result.yield_stress["model"] == result.model]
    if FIELD in groups:
        others = [gname for gname in groups if gname != FIELD]
        for key, g in (ys.groupby(others, dropna=False) if others else [((), ys)]):
            g = g.sort_values(FIELD)
            where = _keyed(others, key)
            lab = ", ".join(condition(k, v) for k, v in where.items()) or "simulated"
            line = a2.errorbar(g[FIELD], g["tau_y_Pa"], yerr=g["tau_y_se_Pa"], fmt="o", capsize=3, label=lab)
            pl = result.power_law
            mask = (pl["model"] == result.model) if len(pl) else pd.Series(dtype=bool)
            for k, val in where.items():
                mask &= pl[k] == val
            if mask.any():
                r = pl[mask].iloc[0]
                h = np.geomspace(g[FIELD].min(), g[FIELD].max(), 50)
                flagged = bool(r.get("flags"))
                a2.plot(h, r["c_Pa_at_1_kA_per_m"] * h ** r["alpha"], color=line[0].get_color(), lw=1,
                        ls="--" if flagged else "-",
                        label=f"fit: tau_y ~ H^({r['alpha']:.3g} ± {r['alpha_se']:.2g})"
                        + (f" [{int(r['n_fields'])} fields: flagged]" if flagged else ""))
        if measured is not None and measured.kind == "field":
            for where, mask in result.matches:
                name = ", ".join(condition(k, v) for k, v in where.items())
                a2.errorbar(measured.x[mask], measured.stress_Pa[mask],
                            yerr=None if measured.err_Pa is None else measured.err_Pa[mask], fmt="s", color="k",
                            mfc="none", capsize=3, label="measured" + (f", {name}" if name else ""))
        a2.set_xscale("log")
        a2.set_yscale("log")
        a2.legend(fontsize=7)
    else:
        a2.text(0.5, 0.5, "one field: no yield stress against H", ha="center", va="center", transform=a2.transAxes)
    a2.set_xlabel(label(FIELD))
    a2.set_ylabel(f"dynamic yield stress tau_y, {result.model} (Pa)")
    v = result.viscosity.dropna(subset=["mason_number"])
    v = v[v["eta_relative"] > 0]
    for key, g in (v.groupby([gn for gn in groups], dropna=False) if groups else [((), v)]):
        where = _keyed(groups, key)
        a3.errorbar(g["mason_number"], g["eta_relative"], yerr=g["eta_relative_sem"], fmt="o-", capsize=3,
                    label=", ".join(condition(k, val) for k, val in where.items()) or None)
    if len(v):
        a3.set_xscale("log")
        a3.set_yscale("log")
    if a3.get_legend_handles_labels()[0]:
        a3.legend(fontsize=7)
    a3.set_xlabel("Mason number Mn = 72 eta_f gdot / (mu0 M^2)")
    a3.set_ylabel("apparent viscosity / zero-field viscosity")
    fixed = fixed_conditions(run_dirs)
    shown = [condition(k, v) for k, v in caption_conditions(fixed, skip=[RATE, *groups]).items()]
    kinds = sorted(set(c["error_source"].iloc[0] for _, c, _ in fitted))
    caption = [
        "fixed: " + (", ".join(shown) or "-"),
        "points: seeds averaged (where a point has several); error bars: standard error " + " / ".join(kinds)
        + f"; curves: {result.model} fits (weighted by those errors); lines on the middle panel: tau_y = c H^alpha",
        f"right: eta_app = (tau + eta_f gdot) / gdot over eta_0 = {result.viscosity['eta_0_Pa_s'].iloc[0]:.4g} Pa s, "
        + result.viscosity["eta_0_source"].iloc[0],
        _flags_caption(result, fitted),
        _data_caption(measured, result),
    ]
    wrapped = [w for line in caption if line for w in textwrap.wrap(line, width=int(15.6 * 72 / 4.6))]
    fig.text(0.01, 0.01, "\n".join(wrapped), fontsize=8, va="bottom", ha="left")
    return fig, len(wrapped)


def _data_caption(measured: RheometerData | None, result: FlowCurveResult) -> str:
    """What the figure compares the measured data with, at which conditions."""
    if measured is None:
        return ""
    on = ", ".join(sorted(measured.conditions)) or "no condition column (the sweep's conditions assumed)"
    if measured.kind == "rate":
        what = ("compared: the measured total stress with the simulated total stress, particle stress + the "
                "solvent's eta_f gdot (left panel, points and fits)")
    else:
        what = (f"compared: the measured yield stress with the simulated dynamic yield stress ({result.model}; "
                "eta_f gdot adds none at zero rate)")
    return f"{what}, at matched conditions ({on}, within {MATCH_RTOL:.0%}); data_deviation.csv has the numbers"


def _flags_caption(result: FlowCurveResult, fitted) -> str:
    """The caption's line on what the figure's fits cannot tell (dashed lines): the flags of
    the drawn model's fits and of the exponent, and the models the data do not tell apart."""
    flags = sorted({f for _, _, fits in fitted for f in fits[result.model].flags})
    pl = result.power_law
    if len(pl) and "flags" in pl:
        flags += sorted({f for f in pl[pl["model"] == result.model]["flags"] if f})
    parts = []
    if result.tied:
        parts.append(f"{result.model} is indistinguishable from {', '.join(result.tied)} (AICc within {AICC_TIE:g}): "
                     "drawn by convention, not chosen")
    if flags:
        parts.append("flagged (dashed): " + "; ".join(flags))
    return "; ".join(parts)


def _colors(n: int) -> list:
    cmap = colormaps["viridis"]
    return [cmap(k / max(n - 1, 1) * 0.9) for k in range(n)]
