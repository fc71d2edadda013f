"""The uncertainty of a correlated mean, checked against AR(1) series whose true mean,
integrated autocorrelation time and standard error are known in closed form."""

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from mrlammps.record.statistics import (
    detect_steady_start,
    drift_test,
    paired_difference,
    steady_mean,
)


def ar1(rng, phi: float, n: int, reps: int) -> np.ndarray:
    """Stationary AR(1) with unit variance and zero mean: x_t = phi x_{t-1} + sqrt(1-phi^2) e_t."""
    e = rng.standard_normal((reps, n))
    e[:, 0] /= math.sqrt(1 - phi**2)  # start in the stationary distribution
    return lfilter([math.sqrt(1 - phi**2)], [1, -phi], e, axis=1)


def true_sem(phi: float, n: int) -> float:
    return math.sqrt((1 + phi) / (1 - phi) / n)


@pytest.mark.parametrize("phi,n", [(0.9, 200), (0.9, 400), (0.95, 200), (0.95, 400), (0.98, 300), (0.98, 400)])
def test_interval_covers_the_true_mean_on_short_correlated_series(phi, n):
    # 3-20 independent samples per series: the regime of real runs, where the old
    # blocked error covered 62-80 %.
    rng = np.random.default_rng(12)
    series = ar1(rng, phi, n, 400)
    results = [steady_mean(x) for x in series]
    covered = np.mean([abs(r.mean) <= r.ci95_halfwidth for r in results])
    assert covered >= 0.90, f"95 % interval covered the true mean in {covered:.1%} of series"
    # and n_eff is in the right range on average (true n (1-phi)/(1+phi))
    assert np.median([r.n_eff for r in results]) < 2.5 * n * (1 - phi) / (1 + phi)


def test_interval_not_needlessly_wide_on_long_weakly_correlated_series():
    phi, n = 0.5, 2000
    rng = np.random.default_rng(5)
    results = [steady_mean(x) for x in ar1(rng, phi, n, 300)]
    ratio = np.mean([r.sem for r in results]) / true_sem(phi, n)
    assert 0.92 < ratio < 1.08
    width = np.mean([r.ci95_halfwidth for r in results]) / (1.96 * true_sem(phi, n))
    assert width < 1.08
    assert all(r.trustworthy for r in results)
    # tau_int = (1 + phi)/(1 - phi) = 3 samples
    assert np.median([r.tau_int for r in results]) == pytest.approx(3.0, rel=0.1)


def test_long_series_recovers_the_analytic_autocorrelation_time():
    rng = np.random.default_rng(7)
    r = steady_mean(ar1(rng, 0.9, 100_000, 1)[0])
    assert r.tau_int == pytest.approx(19.0, rel=0.1)
    assert r.sem == pytest.approx(true_sem(0.9, 100_000), rel=0.1)
    assert r.n == 100_000 and r.n_eff == pytest.approx(100_000 / r.tau_int)


def test_white_noise_has_every_sample_independent():
    rng = np.random.default_rng(3)
    x = 3.0 + 0.5 * rng.standard_normal(4000)
    r = steady_mean(x)
    assert r.tau_int == pytest.approx(1.0, abs=0.2)
    assert r.sem == pytest.approx(0.5 / math.sqrt(4000), rel=0.15)
    assert r.mean == pytest.approx(3.0, abs=4 * r.sem)
    assert r.trustworthy and r.reason is None


def test_few_independent_samples_are_flagged():
    rng = np.random.default_rng(4)
    r = steady_mean(ar1(rng, 0.98, 200, 1)[0])
    assert not r.trustworthy
    assert "independent samples" in r.reason or "decorrelate" in r.reason
    assert r.ci95_halfwidth > 2 * r.sem  # Student t on few degrees of freedom


def test_degenerate_series():
    const = steady_mean(np.full(50, 2.5))
    assert const.mean == 2.5 and const.sem == 0.0 and const.ci95_halfwidth == 0.0
    short = steady_mean([1.0, 2.0])
    assert math.isnan(short.sem) and not short.trustworthy and "2 samples" in short.reason
    with_nan = steady_mean([1.0, np.nan, 1.0, 1.0, 1.0])
    assert with_nan.n == 4 and with_nan.mean == 1.0


def test_paired_difference_cancels_the_shared_fluctuation():
    # Two runs from the same initial configuration: a large shared slow fluctuation plus
    # a small independent part; the true difference of the means is 0.3.
    rng = np.random.default_rng(9)
    reps, n = 300, 400
    shared = 5.0 * ar1(rng, 0.98, n, reps)
    a = shared + 0.3 + 0.2 * ar1(rng, 0.8, n, reps)
    b = shared + 0.2 * ar1(rng, 0.8, n, reps)
    paired = [paired_difference(x, y) for x, y in zip(a, b)]
    covered = np.mean([abs(p.mean - 0.3) <= p.ci95_halfwidth for p in paired])
    assert covered >= 0.90
    # the combined independent errors are many times larger (they count the shared part twice)
    unpaired = np.median([math.hypot(steady_mean(x).sem, steady_mean(y).sem) for x, y in zip(a, b)])
    assert np.median([p.sem for p in paired]) < unpaired / 5
    with pytest.raises(ValueError, match="different lengths"):
        paired_difference(np.zeros(10), np.zeros(11))


def test_detect_steady_start_skips_a_transient():
    rng = np.random.default_rng(11)
    n = 400
    transient = 6.0 * np.exp(-np.arange(n) / 30.0)  # decays to 0.03 sigma by sample 200
    starts = [detect_steady_start(x + transient) for x in ar1(rng, 0.9, n, 40)]
    assert 30 <= np.median(starts) <= 200
    flat = [detect_steady_start(x) for x in ar1(rng, 0.9, n, 40)]
    assert np.median(flat) < np.median(starts)


def test_drift_test_flags_a_rising_window_and_passes_a_stationary_one():
    rng = np.random.default_rng(13)
    n = 300
    x = ar1(rng, 0.9, n, 1)[0]
    times = np.linspace(0.01, 0.02, n)  # seconds: the rise is per window, not per unit time
    rising = drift_test(x + np.linspace(0.0, 6.0, n), times)
    assert not rising.stationary
    assert rising.trend_per_window == pytest.approx(6.0, abs=3 * rising.trend_sem)
    false_alarms = np.mean([not drift_test(y).stationary for y in ar1(rng, 0.5, 1000, 200)])
    assert false_alarms < 0.10
    assert drift_test(np.full(20, 1.0)).stationary


def _table(mus, seeds, means_by_mu, spread, sem):
    """A results table as collect() returns it, with known per-seed values."""
    import pandas as pd

    rows = []
    for mu in mus:
        for s_idx, seed in enumerate(seeds):
            rows.append({"friction.mu": mu, "system.seed": seed, "status": "completed", "key": f"{mu}-{seed}",
                         "tau_plate_total_Pa": means_by_mu[mu] + spread[s_idx], "tau_plate_total_Pa_sem": sem})
    return pd.DataFrame(rows)


def test_optimum_is_significant_only_when_the_seeds_say_so():
    from mrlammps.studies.optima import friction_optima
    from mrlammps.studies.table import replicate_means

    mus = [0.1, 0.2, 0.3, 0.4]
    spread = [-3.0, 0.0, 3.0]  # seed-to-seed: std 3, between-seed sem sqrt(3) = 1.73
    peaked = friction_optima(_table(mus, [1, 2, 3], {0.1: 100, 0.2: 120, 0.3: 140, 0.4: 115}, spread, 0.5))
    row = peaked.iloc[0]
    assert row["mu_opt"] == 0.3 and row["mu_runner_up"] == 0.2 and row["n_seeds"] == 3
    assert row["significant"] and row["verdict"] == "significant"
    assert row["p_flat"] < 1e-4 and row["p_best_vs_runner_up"] < 0.01
    # The bench case: 1 Pa between best and runner-up, seeds spread by ~20 Pa, within-run errors 3-5 Pa.
    close = _table(mus, [1, 2, 3], {0.1: 280, 0.2: 300, 0.3: 301, 0.4: 290}, [-20.0, 2.0, 18.0], 4.0)
    row = friction_optima(close).iloc[0]
    assert row["mu_opt"] == 0.3 and not row["significant"] and row["verdict"].startswith("not significant")
    reps = replicate_means(close, ["friction.mu"], "tau_plate_total_Pa")
    r = reps[reps["friction.mu"] == 0.3].iloc[0]
    assert r["between_seed_sem"] == pytest.approx(np.std([-20, 2, 18], ddof=1) / np.sqrt(3))
    assert r["within_run_sem"] == pytest.approx(4.0 / np.sqrt(3))
    assert r["sem"] == r["between_seed_sem"]  # the larger of the two


def test_optimum_without_seeds_uses_the_within_run_errors_and_two_mu_values_say_so():
    from mrlammps.studies.optima import friction_optima

    flat = friction_optima(_table([0.1, 0.2, 0.3], [1], {0.1: 100, 0.2: 101, 0.3: 100.5}, [0.0], 2.0)).iloc[0]
    # chi-square on the within-run errors: (0.5^2 + 0.5^2 + 0)/4 = 0.125 on 2 dof -> p = 0.94
    assert flat["p_flat"] == pytest.approx(0.9394, abs=1e-3) and "no difference between the mu values is shown" in flat["verdict"]
    assert "flat" not in flat["verdict"] and "not a test of" in flat["verdict"]  # a large p shows no flatness
    assert not flat["significant"] and "chi-square" in flat["test"]
    two = friction_optima(_table([0.1, 0.5], [1, 2, 3], {0.1: 100, 0.5: 200}, [-1.0, 0.0, 1.0], 0.5)).iloc[0]
    assert "only 2 mu values" in two["verdict"] and not two["significant"]


def test_the_chi_square_of_single_runs_counts_only_the_conditions_with_an_error():
    """A run without a within-run error (sem 0: too few samples) is left out of the chi-square
    of flatness, and so is its degree of freedom: 3 mu, one without an error, is a chi-square of
    the other two on 1 dof (it kept len - 1 = 2 dof, a p-value too large)."""
    from scipy import stats as st

    from mrlammps.studies.optima import friction_optima

    t = _table([0.1, 0.2, 0.3], [1], {0.1: 100, 0.2: 104, 0.3: 100.5}, [0.0], 2.0)
    t.loc[t["friction.mu"] == 0.3, "tau_plate_total_Pa_sem"] = 0.0
    row = friction_optima(t).iloc[0]
    chi2 = (100 - 102) ** 2 / 4 + (104 - 102) ** 2 / 4  # the weighted mean of 100 and 104, errors 2: 102
    assert row["p_flat"] == pytest.approx(st.chi2.sf(chi2, 1), rel=1e-6)
    one = _table([0.1, 0.2, 0.3], [1], {0.1: 100, 0.2: 104, 0.3: 100.5}, [0.0], 0.0)
    assert np.isnan(friction_optima(one).iloc[0]["p_flat"])  # no errors at all: nothing to test


def test_optimum_of_a_mu_axis_zipped_with_the_run_time():
    """#25 item 1: a field zipped with mu (the run time of a fixed strain) moves with it; the
    optimum is found over the mu values, not refused group by group with one mu each."""
    from mrlammps.studies.optima import friction_optima

    table = _table([0.1, 0.2, 0.3], [1, 2, 3], {0.1: 100, 0.2: 140, 0.3: 110}, [-1.0, 0.0, 1.0], 0.5)
    table["run.time_s"] = table["friction.mu"].map({0.1: 0.03, 0.2: 0.02, 0.3: 0.01})
    table["field.H_kA_per_m"] = 34.0
    optima = friction_optima(table, zipped=[["friction.mu", "run.time_s"]])
    assert len(optima) == 1
    row = optima.iloc[0]
    assert row["mu_opt"] == 0.2 and row["n_mu"] == 3 and row["field.H_kA_per_m"] == 34.0


def test_compare_of_runs_that_agree_to_round_off(tmp_path):
    """#25 item 5: a run on 1 and on 2 MPI ranks agree to 1e-12; compare called a 6e-12 Pa
    difference "significant, z = 9.2" and the dumps "different, max deviation 8.6" because the
    atoms were numbered differently (ids assigned per rank) and an atom sat on the periodic
    boundary. A difference far below round-off (or 1 % of the runs' own error) is not
    significant whatever z says, and atoms are matched (by id where the ids agree, else by
    their initial positions), positions compared modulo the periodic box."""
    import json

    import pandas as pd

    from mrlammps.analyses.structure import write_lammps_dump
    from mrlammps.record.results import steady_state
    from mrlammps.studies.compare import compare_dumps, compare_means

    rng = np.random.default_rng(5)
    n = 400
    t = np.linspace(0, 0.004, n)
    y = 100.0 + 20.0 * ar1(rng, 0.9, n, 1)[0]
    edge = 6.0
    pos = rng.uniform(0, edge, (50, 3))
    pos[7, 0] = 1e-13  # on the boundary
    moved = pos + 0.01
    dirs = []
    for k, offset in enumerate([0.0, 6e-12]):
        frame = pd.DataFrame({"step": np.arange(n), "time_s": t,
                              "tau_plate_total_Pa": y + offset + 1e-13 * rng.standard_normal(n)})
        d = tmp_path / f"np{k + 1}"
        d.mkdir()
        frame.to_csv(d / "timeseries.csv", index=False)
        summary = {"steady_state": steady_state(frame, 0.002), "averaging_window_s": [0.002, 0.004],
                   "provenance": {"seed": 1, "mpi_ranks": k + 1}}
        (d / "summary.json").write_text(json.dumps(summary, default=float))
        order = np.arange(50) if k == 0 else rng.permutation(50)  # the second run numbers its atoms otherwise
        first = pos[order].copy()
        if k == 1:
            first[np.nonzero(order == 7)[0][0], 0] = edge - 1e-13  # the same point, wrapped
        box = (edge, edge, edge, 0.0, 0.0, 0.0)
        write_lammps_dump(d / "dump.lammpstrj", [{"step": 0, "box": box, "positions": first},
                                                 {"step": 100, "box": box, "positions": moved[order]}])
        dirs.append(d)
    row = compare_means(dirs).set_index("observable").loc["tau_plate_total_Pa"]
    assert row["paired_1"] and abs(row["z_1"]) > 2  # z alone would call it significant
    assert not row["significant_1"] and "round-off" in row["verdict_1"]
    verdict = compare_dumps(dirs[0], dirs[1])
    assert verdict["verdict"] in ("identical", "equal within tolerance"), verdict
    assert verdict["max_deviation"] < 1e-9 and "initial positions" in verdict["matched"]
    # a real difference is still one
    other = tmp_path / "other"
    other.mkdir()
    write_lammps_dump(other / "dump.lammpstrj", [{"step": 0, "box": box, "positions": pos},
                                                 {"step": 100, "box": box, "positions": moved + 0.2}])
    assert compare_dumps(dirs[0], other)["verdict"] == "different"


def test_compare_pairs_same_seed_runs_through_the_difference_series(tmp_path):
    import json

    import pandas as pd

    from mrlammps.record.results import steady_state
    from mrlammps.studies.compare import compare_means

    rng = np.random.default_rng(21)
    n = 400
    t = np.linspace(0, 0.004, n)
    shared = 20.0 * ar1(rng, 0.98, n, 1)[0]  # the same initial configuration: a shared slow wander
    dirs = []
    for k, (offset, seed) in enumerate([(0.0, 1), (1.0, 1), (1.0, 2)]):
        y = 100.0 + offset + shared + 0.3 * ar1(rng, 0.5, n, 1)[0]
        frame = pd.DataFrame({"step": np.arange(n), "time_s": t, "tau_plate_total_Pa": y})
        d = tmp_path / f"run{k}"
        d.mkdir()
        frame.to_csv(d / "timeseries.csv", index=False)
        summary = {"steady_state": steady_state(frame, 0.002), "averaging_window_s": [0.002, 0.004],
                   "provenance": {"seed": seed}}
        (d / "summary.json").write_text(json.dumps(summary, default=float))
        dirs.append(d)
    row = compare_means(dirs).set_index("observable").loc["tau_plate_total_Pa"]
    assert row["paired_1"] and not row["paired_2"]
    assert row["diff_1"] == pytest.approx(1.0, abs=0.2)
    assert row["diff_sem_1"] < math.hypot(row["sem_0"], row["sem_1"]) / 5
    assert row["significant_1"]  # 1 Pa is resolved once the shared wander cancels
    assert row["diff_sem_2"] == pytest.approx(math.hypot(row["sem_0"], row["sem_2"]))


def test_compare_with_a_truncated_time_series_or_dump_is_one_line(tmp_path, capsys):
    """#24 item 9: `compare` with a truncated parquet or dump gave a traceback; it is one line
    naming the file and exit code 2."""
    from fake_sweep import make_sweep

    from mrlammps.analyses.structure import write_lammps_dump
    from mrlammps.cli.main import main
    from mrlammps.studies.table import collect

    sweep = make_sweep(tmp_path / "s", {"friction.mu": [0.2, 2.5]}, timeseries=True)
    a, b = (sweep / "runs" / k for k in collect(sweep)["key"])
    rng = np.random.default_rng(2)
    for d in (a, b):
        frames = [{"step": s, "box": (6.0, 6.0, 6.0, 0.0, 0.0, 0.0), "positions": rng.uniform(0, 6, (40, 3))}
                  for s in (0, 10, 20)]
        write_lammps_dump(d / "dump.lammpstrj", frames)
    text = (b / "dump.lammpstrj").read_text()
    (b / "dump.lammpstrj").write_text(text[: int(len(text) * 0.8)])  # cut inside the last frame
    code = main(["compare", str(a), str(b), "-o", str(tmp_path / "c.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "dump.lammpstrj" in err[0] and "truncated" in err[0], err
    parquet = b / "timeseries.parquet"
    parquet.write_bytes(parquet.read_bytes()[:200])
    code = main(["compare", str(a), str(b), "-o", str(tmp_path / "c.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and str(b) in err[0] and "time series" in err[0], err


def test_a_large_p_value_never_reads_as_equal_or_flat():
    """A "no effect" is shown by an equivalence test with a margin, never by p > 0.05. With two
    seeds that scatter widely a 4x step is not significant, but its verdict must not call the two
    mu values equal or the curve flat (it said 'mu = 3.75 and mu = 2.5 are equal within errors' of
    5067 and 1237 Pa)."""
    from mrlammps.studies.optima import friction_optima

    step = friction_optima(_table([0.5, 2.5, 3.75], [1, 2], {0.5: 1000, 2.5: 1237, 3.75: 5067},
                                  [-2500.0, 2500.0], 50.0)).iloc[0]
    assert not step["significant"]
    assert "equal" not in step["verdict"] and "flat" not in step["verdict"], step["verdict"]
    assert "not shown above" in step["verdict"] or "no difference" in step["verdict"]
