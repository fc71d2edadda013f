"""Flow curves, yield stress and the Mason-number master curve (issue #16): the fits recover
known parameters from synthetic noisy data within 3 standard errors for each model, the
exponent of a synthetic tau_y = c H^1.5, rheometer CSVs are read with their units checked and
compared, and the `mrlammps flowcurve` command runs end to end on a sweep directory of real
run files (summaries written from a known Bingham law) and refuses bad input with one line."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mrlammps.model.derived import mason_number
from mrlammps.record.run_record import RunRecord
from mrlammps.scene.load import scene_from_dict
from mrlammps.scene.tomlio import dumps_toml
from mrlammps.studies.flowcurve import (
    FlowCurveError,
    choose_model,
    compare_with_curve,
    fit_flow_curve,
    fit_model,
    fit_power_law,
    flow_curve_study,
    read_rheometer_csv,
)
from mrlammps.studies.manifest import write_manifest
from mrlammps.studies.matrix import Matrix, expand

RATES = np.array([10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0])
TRUE = {
    "bingham": {"tau_y_Pa": 40.0, "eta_p_Pa_s": 0.3},
    "casson": {"tau_y_Pa": 40.0, "eta_c_Pa_s": 0.3},
    "herschel-bulkley": {"tau_y_Pa": 40.0, "K_Pa_s_n": 2.0, "n": 0.6},
}


def exact(model: str, g):
    p = TRUE[model]
    if model == "bingham":
        return p["tau_y_Pa"] + p["eta_p_Pa_s"] * g
    if model == "casson":
        return (math.sqrt(p["tau_y_Pa"]) + np.sqrt(p["eta_c_Pa_s"] * g)) ** 2
    return p["tau_y_Pa"] + p["K_Pa_s_n"] * g ** p["n"]


@pytest.mark.parametrize("model", list(TRUE))
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_weighted_fit_recovers_known_parameters(model, seed):
    rng = np.random.default_rng(seed)
    tau0 = exact(model, RATES)
    sigma = 0.02 * tau0  # 2 % errors, as the between-seed errors of a sweep
    fit = fit_model(model, RATES, tau0 + rng.normal(0, sigma), sigma)
    assert fit.weighted and fit.dof == len(RATES) - len(TRUE[model])
    for name, value in TRUE[model].items():
        assert abs(fit.params[name] - value) < 3 * fit.se[name], (name, fit.params[name], fit.se[name])
        assert fit.se[name] < 0.5 * value  # an error bar that says something
    assert 0.05 < fit.chi2_dof < 4  # errors right: chi2/dof near 1


@pytest.mark.parametrize("model", list(TRUE))
def test_unweighted_fit_and_model_choice(model):
    rng = np.random.default_rng(7)
    tau0 = exact(model, RATES)
    noisy = tau0 + rng.normal(0, 0.01 * tau0)
    fits = fit_flow_curve(RATES, noisy)  # no errors: residual-scaled standard errors
    assert set(fits) == set(TRUE)
    f = fits[model]
    assert not f.weighted and math.isnan(f.chi2_dof)
    for name, value in TRUE[model].items():
        assert abs(f.params[name] - value) < 3 * f.se[name] + 1e-9 * value


def test_model_choice_prefers_the_true_model():
    """Over 40 noisy realisations the true two-parameter model is chosen most of the time
    (Herschel-Bulkley nests Bingham: AICc must not take its extra parameter without reason)."""
    for model in ("bingham", "casson"):
        tau0 = exact(model, RATES)
        picks = []
        for seed in range(40):
            rng = np.random.default_rng(seed)
            picks.append(choose_model(fit_flow_curve(RATES, tau0 + rng.normal(0, 0.02 * tau0), 0.02 * tau0)))
        assert picks.count(model) >= 30, (model, picks)


def test_shear_thinning_is_not_bingham():
    tau = exact("herschel-bulkley", RATES)
    fits = fit_flow_curve(RATES, tau, 0.01 * tau)
    assert choose_model(fits) == "herschel-bulkley"
    assert fits["bingham"].chi2_dof > 50  # a straight line does not fit a power 0.6


def test_exponent_of_the_yield_stress():
    rng = np.random.default_rng(11)
    H = np.array([20.0, 34.0, 68.0, 103.0, 171.0])
    ty = 0.8 * H**1.5
    se = 0.03 * ty
    pl = fit_power_law(H, ty + rng.normal(0, se), se)
    assert abs(pl.alpha - 1.5) < 3 * pl.alpha_se and pl.alpha_se < 0.05
    assert abs(pl.c_Pa - 0.8) < 3 * pl.c_se_Pa
    exact_fit = fit_power_law(H, ty)
    assert exact_fit.alpha == pytest.approx(1.5, rel=1e-10) and exact_fit.c_Pa == pytest.approx(0.8, rel=1e-9)
    with pytest.raises(FlowCurveError, match="at least 2"):
        fit_power_law([34.0, 171.0], [5.0, -1.0])


def test_bad_flow_curves_are_refused():
    with pytest.raises(FlowCurveError, match="at least 3"):
        fit_flow_curve([10.0, 20.0], [1.0, 2.0])
    with pytest.raises(FlowCurveError, match="at least 3"):
        fit_flow_curve([10.0, 10.0, 20.0], [1.0, 1.1, 2.0])
    with pytest.raises(FlowCurveError, match=r"shear rate -5 1/s: .* > 0"):
        fit_flow_curve([-5.0, 10.0, 20.0], [1.0, 2.0, 3.0])
    assert set(fit_flow_curve([10.0, 20.0, 40.0], [1.0, 2.0, 3.5])) == {"bingham", "casson"}  # HB needs 4


# ------------------------------------------------------------------ rheometer data


def test_rheometer_csv_units_and_comparison(tmp_path):
    path = tmp_path / "rheo.csv"
    path.write_text("shear_rate_1_per_s,stress_kPa,stress_err_Pa\n20,0.05,2\n100,0.075,3\n5000,1,1\n")
    data = read_rheometer_csv(path)
    assert data.kind == "rate" and list(data.stress_Pa) == [50.0, 75.0, 1000.0] and list(data.err_Pa) == [2.0, 3.0, 1.0]
    # simulated curve tau = 40 + 0.3 gdot at 10, 50, 200: log-log interpolation at 20 and 100
    res = compare_with_curve(data, [10.0, 50.0, 200.0], [43.0, 55.0, 100.0], [1.0, 1.0, 2.0])
    assert res["n_points"] == 2 and res["n_outside"] == 1  # 5000 1/s is outside the simulated range
    sim20 = math.exp(np.interp(math.log(20), [math.log(10), math.log(50)], [math.log(43), math.log(55)]))
    sim100 = math.exp(np.interp(math.log(100), [math.log(50), math.log(200)], [math.log(55), math.log(100)]))
    rel = np.array([(50 - sim20) / 50, (75 - sim100) / 75])
    assert res["rms_relative_deviation"] == pytest.approx(math.sqrt(np.mean(rel**2)), rel=1e-12)
    err_sim100 = np.interp(100, [50, 200], [1.0, 2.0])
    z2 = [(50 - sim20) ** 2 / (4 + 1), (75 - sim100) ** 2 / (9 + err_sim100**2)]
    assert res["chi2_reduced"] == pytest.approx(np.mean(z2), rel=1e-12)


@pytest.mark.parametrize("text, message", [
    ("shear_rate_1_per_s,stress_MPa\n10,1\n", "unknown column 'stress_MPa'"),
    ("rate,stress_Pa\n10,1\n", "unknown column 'rate'"),
    ("H_kA_per_m,H_A_per_m,stress_Pa\n34,34000,1\n", "at most one field column"),
    ("stress_Pa\n1\n", "exactly one of"),
    ("shear_rate_1_per_s,volume_fraction,stress_Pa\n10,1.5,1\n", "must be in"),
    ("shear_rate_1_per_s\n10\n", "exactly one stress column"),
    ("shear_rate_1_per_s,stress_Pa\n-10,1\n", "rates must be > 0"),
    ("H_kA_per_m,stress_Pa\n34,x\n", "finite number"),
])
def test_bad_rheometer_csvs(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(FlowCurveError, match=message):
        read_rheometer_csv(path)


# ------------------------------------------------------------------ a sweep directory

FIELDS = [34.0, 68.0, 171.0]
SEEDS = [1, 2]
ETA_P = 0.2


def tau_y_of(H: float) -> float:
    return 0.5 * H**1.5


def make_sweep(root: Path, rates=(25.0, 50.0, 100.0, 200.0, 400.0), fields=FIELDS, noise: float = 0.01) -> Path:
    """A sweep directory of real run files: sweep.json, each run's resolved scene.toml, and a
    summary whose steady-state stress follows tau = tau_y(H) + eta_p gdot with noise between
    seeds (and the run's Mason number)."""
    base = scene_from_dict({"field": {"magnetization": "frohlich-kennelly", "initial_susceptibility": 10.5},
                            "system": {"n_particles": 300}}).resolved()
    axes = {"shear.rate_per_s": list(rates), "system.seed": SEEDS}
    if fields:
        axes["field.H_kA_per_m"] = list(fields)
    matrix = Matrix(name="fc", base=base, axes=axes)
    specs = expand(matrix)
    root.mkdir(parents=True, exist_ok=True)
    write_manifest(root, matrix, specs)
    rng = np.random.default_rng(3)
    for spec in specs:
        run = root / "runs" / spec.key
        run.mkdir(parents=True)
        scene = scene_from_dict(spec.scene_data)
        (run / "scene.toml").write_text(dumps_toml(spec.scene_data))
        tau = tau_y_of(scene.field.H_kA_per_m) + ETA_P * scene.shear.rate_per_s
        value = tau * (1 + rng.normal(0, noise))
        stat = {"mean": value, "sem": 0.002 * tau, "n_eff": 50.0, "stationary": True}
        RunRecord(run, {"status": "completed", "error": None, "mason_number": mason_number(scene),
                        "steady_state": {"tau_plate_total_Pa": stat}}).save()
    return root


def test_study_on_a_sweep(tmp_path):
    sweep = make_sweep(tmp_path / "s")
    data = tmp_path / "rheo.csv"  # "measured": the true law at 34 kA/m with the solvent's 0.1 gdot, 10 % above
    data.write_text("shear_rate_1_per_s,H_kA_per_m,stress_Pa\n" + "".join(
        f"{g},34,{1.1 * (tau_y_of(34.0) + (ETA_P + 0.1) * g)}\n" for g in (30.0, 80.0, 300.0)))
    result = flow_curve_study(sweep, data=data)
    fits = pd.read_csv(sweep / "flowcurve_fits.csv")
    bingham = fits[fits["model"] == "bingham"]
    assert len(bingham) == 3 and bingham["weighted"].all()
    for _, row in bingham.iterrows():  # between-seed errors: within 3 SE of the truth
        assert abs(row["tau_y_Pa"] - tau_y_of(row["field.H_kA_per_m"])) < 3 * row["tau_y_Pa_se"]
        assert abs(row["eta_p_Pa_s"] - ETA_P) < 3 * row["eta_p_Pa_s_se"]
    ys = pd.read_csv(sweep / "yield_stress.csv")
    assert set(ys["model"]) == {"bingham", "casson", "herschel-bulkley"}
    power = pd.read_csv(sweep / "yield_stress_power_law.csv")
    chosen = power[power["model"] == result.model].iloc[0]
    assert result.model in ("bingham", "herschel-bulkley")  # the data are Bingham
    b = power[power["model"] == "bingham"].iloc[0]
    assert abs(b["alpha"] - 1.5) < 3 * b["alpha_se"] and b["n_fields"] == 3
    assert np.isfinite(chosen["alpha_se"])
    visc = pd.read_csv(sweep / "viscosity_mason.csv")
    assert len(visc) == 15 and np.allclose(visc["eta_0_Pa_s"], 0.1, rtol=1e-12)  # no zero-field runs: eta_f
    row = visc.iloc[0]
    tau = tau_y_of(row["field.H_kA_per_m"]) + ETA_P * row["shear.rate_per_s"]
    assert row["eta_relative"] == pytest.approx((tau + 0.1 * row["shear.rate_per_s"]) / row["shear.rate_per_s"] / 0.1,
                                                rel=0.05)
    # Mn: 72 eta_f gdot / (mu0 M^2) with the Froehlich-Kennelly M of the run's field
    H = row["field.H_kA_per_m"] * 1e3
    M = 10.5 * 200e3 * H / (200e3 + 10.5 * H)
    assert row["mason_number"] == pytest.approx(72 * 0.1 * row["shear.rate_per_s"] / (4e-7 * math.pi * M**2), rel=1e-9)
    dev = pd.read_csv(sweep / "data_deviation.csv")
    assert list(dev["field.H_kA_per_m"]) == [34.0]  # compared at its own field only
    at34 = dev[dev["field.H_kA_per_m"] == 34.0].iloc[0]
    assert at34["n_points"] == 3 and at34["n_outside"] == 0
    assert at34["rms_relative_deviation"] == pytest.approx(0.1 / 1.1, abs=0.02)  # data 10 % above the truth
    assert (sweep / "flowcurve.png").stat().st_size > 10_000


def run_cli(capsys, *args: str) -> tuple[int, str, str]:
    from mrlammps.cli.main import main

    code = main(["flowcurve", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_end_to_end_and_bad_input(tmp_path, capsys):
    sweep = make_sweep(tmp_path / "s", fields=None)
    code, out, err = run_cli(capsys, str(sweep), "-o", str(tmp_path / "out"))
    assert code == 0, err
    assert "flow-curve fits" in out and "no yield-stress exponent" in out
    assert (tmp_path / "out" / "flowcurve_fits.csv").exists() and (tmp_path / "out" / "flowcurve.png").exists()
    few = make_sweep(tmp_path / "few", rates=(50.0, 100.0), fields=None)
    bad = tmp_path / "bad.csv"
    bad.write_text("shear_rate_1_per_s,stress_Pa\n-3,1\n")
    for args, message in [((str(tmp_path),), "not a sweep directory"),
                          ((str(sweep), "--data", str(tmp_path / "none.csv")), "no such file"),
                          ((str(sweep), "--data", str(bad)), "rates must be > 0")]:
        code, out, err = run_cli(capsys, *args)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and message in lines[0], err
    # the process: one line on stderr, exit code 2, no traceback
    proc = subprocess.run([sys.executable, "-m", "mrlammps.cli", "flowcurve", str(few)], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "needs at least 3" in proc.stderr


def test_the_example_matrix_is_a_flow_curve():
    from mrlammps.studies.matrix import load_matrix

    path = Path(__file__).resolve().parents[1] / "examples" / "flow_curve.toml"
    matrix = load_matrix(path)
    specs = expand(matrix)
    assert len(specs) == 20 and "shear.rate_per_s" in matrix.axis_fields and "field.H_kA_per_m" in matrix.axis_fields
    strains = {round(s.scene_data["shear"]["rate_per_s"] * s.scene_data["run"]["time_s"], 9) for s in specs}
    assert strains == {2.0}  # the same strain at every rate


def test_fits_that_say_little_are_flagged_in_the_table_and_the_figure(tmp_path, monkeypatch):
    """#25 item 6: Bingham eta_p = 7.6e-23 ± 0.12 (at its bound), Herschel-Bulkley with 4 rates
    for 3 parameters (AICc = inf), a model "chosen" on an AICc difference of 0.04, and an
    exponent fitted through 2 fields, all without a word. Each is flagged."""
    rates = np.array([25.0, 50.0, 100.0, 200.0])
    flat = np.array([80.0, 79.0, 80.5, 79.5])  # no rate dependence: eta_p runs into its bound 0
    fits = fit_flow_curve(rates, flat, np.full(4, 1.0))
    assert any("eta_p_Pa_s at its lower bound 0" in f for f in fits["bingham"].flags), fits["bingham"].flags
    assert any("AICc undefined" in f for f in fits["herschel-bulkley"].flags)
    pl = fit_power_law([34.0, 171.0], [20.0, 200.0], [1.0, 5.0])
    assert any("2 fields" in f for f in pl.flags)
    # Bingham data with 10 % errors: Casson fits within 0.9 of its AICc (chi2 0.90 against 0):
    # no choice between them, and the test says so
    from mrlammps.studies.flowcurve import indistinguishable

    g = np.array([25.0, 50.0, 100.0, 200.0, 400.0])
    tied = fit_flow_curve(g, 40 + 0.3 * g, 0.1 * (40 + 0.3 * g))
    best = choose_model(tied)
    assert best == "bingham" and set(indistinguishable(tied, best)) == {"casson"}
    assert indistinguishable(tied, best)["casson"] == pytest.approx(tied["casson"].chi2, rel=1e-6)
    # the study: 4 rates x 2 fields of a law that Bingham and Casson fit equally well
    sweep = make_sweep(tmp_path / "s", rates=tuple(rates), fields=(34.0, 171.0), noise=0.03)
    import mrlammps.studies.flowcurve as fc

    figures = []
    monkeypatch.setattr(fc, "save_figure", lambda fig, path, **kw: figures.append(fig) or Path(path))
    result = flow_curve_study(sweep)
    table = pd.read_csv(sweep / "flowcurve_fits.csv")
    hb = table[table["model"] == "herschel-bulkley"]
    assert hb["flags"].str.contains("AICc undefined").all()
    assert "indistinguishable" in table.columns
    power = pd.read_csv(sweep / "yield_stress_power_law.csv")
    assert power["flags"].str.contains("2 fields").all()
    text = result.text()
    assert "AICc undefined" in text and "2 fields" in text
    caption = figures[0].texts[0].get_text().replace("\n", " ")
    assert "2 fields" in caption and "flag" in caption
    # one curve of Bingham data with 10 % errors: Bingham and Casson are not told apart, and the
    # study says so in its notes and its figure instead of "choosing"
    from fake_sweep import make_sweep as fake_sweep

    tie = fake_sweep(tmp_path / "tie", {"shear.rate_per_s": list(g)}, stress=lambda sc: 40 + 0.3 * sc.shear.rate_per_s,
                     sem=lambda sc: 0.1 * (40 + 0.3 * sc.shear.rate_per_s),
                     extra=lambda sc: {"mason_number": mason_number(sc)})
    result = flow_curve_study(tie)
    assert result.model == "bingham" and result.tied == ["casson"]
    assert "indistinguishable" in result.text() and "do not choose" in result.text()
    caption = figures[-1].texts[0].get_text().replace("\n", " ")
    assert "indistinguishable from casson" in caption
    fits = pd.read_csv(tie / "flowcurve_fits.csv")
    assert fits.set_index("model").loc["casson", "indistinguishable"].startswith("bingham")


def test_measured_curves_are_compared_at_their_own_field_with_the_total_stress(tmp_path, monkeypatch):
    """#25 item 2: a rheometer CSV could not carry a field column, so one measured curve was
    compared with every field; and the simulated stress left out the solvent's eta_f gdot
    (about 20 % at 200 1/s) that a rheometer measures. Each measured curve is compared with
    the simulation at its own field (and volume fraction), as total stress."""
    import mrlammps.studies.flowcurve as fc

    sweep = make_sweep(tmp_path / "s", fields=(34.0, 171.0), noise=0.0)
    eta_f = 0.1
    data = tmp_path / "rheo.csv"
    rows = [(g, h, (1.0 if h == 34.0 else 1.2) * (tau_y_of(h) + ETA_P * g + eta_f * g))
            for h in (34.0, 171.0) for g in (50.0, 100.0, 200.0)]  # at simulated rates: no interpolation
    data.write_text("shear_rate_1_per_s,H_kA_per_m,volume_fraction,stress_Pa\n"
                    + "".join(f"{g},{h},0.1,{s}\n" for g, h, s in rows))
    figures = []
    monkeypatch.setattr(fc, "save_figure", lambda fig, path, **kw: figures.append(fig) or Path(path))
    flow_curve_study(sweep, data=data)
    dev = pd.read_csv(sweep / "data_deviation.csv").set_index("field.H_kA_per_m")
    assert dev.loc[34.0, "n_points"] == 3 and dev.loc[171.0, "n_points"] == 3  # each with its own field
    # the data are the total stress: exact at 34 kA/m, 20 % above at 171 (the law is exact, noise 0)
    assert dev.loc[34.0, "rms_relative_deviation"] == pytest.approx(0.0, abs=1e-3)
    assert dev.loc[171.0, "rms_relative_deviation"] == pytest.approx(0.2 / 1.2, rel=1e-3)
    assert "eta_f" in dev.loc[34.0, "compared_with"]
    points = pd.read_csv(sweep / "data_points.csv")
    at = points[(points["field.H_kA_per_m"] == 34.0) & (points["shear_rate_1_per_s"] == 200.0)].iloc[0]
    assert at["sim_stress_Pa"] == pytest.approx(tau_y_of(34.0) + (ETA_P + eta_f) * 200.0, rel=1e-9)
    caption = figures[0].texts[0].get_text().replace("\n", " ")
    assert "total stress" in caption and "matched" in caption
    (a1,) = [ax for ax in figures[0].axes if "flow curves" in ax.get_title()]
    assert "total" in a1.get_ylabel()
    # without a field column the data cannot be matched to one of the two fields: refused
    bare = tmp_path / "bare.csv"
    bare.write_text("shear_rate_1_per_s,stress_Pa\n30,100\n80,120\n")
    with pytest.raises(FlowCurveError, match="H_kA_per_m"):
        flow_curve_study(sweep, data=bare)
    # a measured curve at conditions not simulated is compared with nothing
    other = tmp_path / "other.csv"
    other.write_text("shear_rate_1_per_s,H_kA_per_m,volume_fraction,stress_Pa\n30,34,0.2,100\n80,34,0.2,120\n")
    with pytest.raises(FlowCurveError, match="no measured point at the simulated conditions"):
        flow_curve_study(sweep, data=other)


def test_models_the_data_do_not_tell_apart_are_chosen_by_the_stated_convention(tmp_path):
    """Casson data with 10 % errors: Casson's AICc is the lowest, Bingham's 0.94 above it, so
    the data do not choose. The study said Casson was used "by convention (fewest parameters,
    then the order bingham, casson, herschel-bulkley)", which names Bingham: it used the lowest
    score. The convention is now what decides."""
    from fake_sweep import make_sweep as fake_sweep

    g = [25.0, 50.0, 100.0, 200.0, 400.0]
    law = lambda sc: (math.sqrt(40) + math.sqrt(0.3 * sc.shear.rate_per_s)) ** 2  # noqa: E731
    tie = fake_sweep(tmp_path / "tie", {"shear.rate_per_s": g}, stress=law, sem=lambda sc: 0.1 * law(sc),
                     extra=lambda sc: {"mason_number": mason_number(sc)})
    result = flow_curve_study(tie)
    assert result.model == "bingham" and result.tied == ["casson"], (result.model, result.tied)
    assert "bingham (fewest parameters, then the order" in result.text()
    # a clear winner is no tie: Casson data with 1 % errors choose Casson
    clear = fake_sweep(tmp_path / "clear", {"shear.rate_per_s": g}, stress=law, sem=lambda sc: 0.01 * law(sc),
                       extra=lambda sc: {"mason_number": mason_number(sc)})
    assert flow_curve_study(clear).model == "casson"
