"""The screen's table (examples/paper/screen/screen.py) on constructed results: an interior
maximum is called only when it stands above both ends by more than twice the between-seed
error of each difference, with its size and position; a flat curve and a monotone one are
not optima; every combination is its own row."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("screen", ROOT / "examples" / "paper" / "screen" / "screen.py")
screen = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(screen)

MUS = (0.5, 1.5, 2.0, 2.5, 3.0, 3.75)


def runs(curve, rotation="none", cap=10.0, kt="capped", induction=True, scatter=(-1.0, 1.0)) -> pd.DataFrame:
    rows = []
    for mu in MUS:
        for seed, dev in zip((1, 2), scatter):
            tau = curve(mu) + dev
            rows.append({"status": "completed", "friction.mu": mu, "system.seed": seed, "kinetics.rotation": rotation,
                         "kinetics.normal_force_cap": cap, "kinetics.mindlin_stiffness": kt,
                         "field.mutual_induction": induction, "tau_plate_total_Pa": tau, "tau_xz_total_Pa": 0.5 * tau,
                         "tau_paper_total_Pa": 0.6 * tau, "tau_plate_tangential_Pa": 0.1 * tau,
                         "contacts_at_cap_fraction": 0.01 * mu, "system.n_particles": 500, "field.H_kA_per_m": 171.0})
    return pd.DataFrame(rows)


def test_a_peak_above_both_ends_is_an_optimum_with_its_size_and_place():
    peak = runs(lambda mu: 1000 - 100 * (mu - 2.4) ** 2)  # 0.5: 639, 2.5: 999, 3.75: 817.75
    row = screen.screen_rows(peak).iloc[0]
    assert row["optimum"] is True or row["optimum"] == True  # noqa: E712
    assert row["best_mu"] == 2.5
    assert row["size"] == pytest.approx(999 / 817.75 - 1, rel=1e-9)  # against the larger end
    assert row["rise_from_lowest"] == pytest.approx(999 / 639 - 1, rel=1e-9)
    assert 2.0 < row["x"] < 2.8
    # the between-seed error of each mean is 1 (values +-1 about it): the gap to the larger end
    # is (999 - 817.75) / sqrt(2) sigma
    assert row["gap_sigma"] == pytest.approx((999 - 817.75) / math.sqrt(2), rel=1e-9)
    assert row["tangential_share_largest_mu"] == pytest.approx(0.1)
    assert row["cap_fraction_largest_mu"] == pytest.approx(0.0375)
    assert row["runs"] == "12 of 12 completed" and row["seeds"] == 2


def test_noise_a_flat_curve_and_a_rising_one_are_not_optima():
    # a bump of 3 against a between-seed error of 5 per mean: 3 / 7.1 sigma, not an optimum
    bumpy = runs(lambda mu: 1000 + (3.0 if mu == 2.5 else 0.0), scatter=(-5.0, 5.0))
    rising = runs(lambda mu: 100 * mu, rotation="overdamped")
    table = pd.concat([bumpy, rising])
    rows = screen.screen_rows(table).set_index("kinetics.rotation")
    assert not rows.loc["none", "optimum"]
    assert rows.loc["none", "gap_sigma"] == pytest.approx(3 / math.hypot(5, 5), rel=1e-9)
    assert not rows.loc["overdamped", "optimum"]  # its largest interior value is below the end
    assert rows.loc["overdamped", "size"] < 0


def test_every_combination_is_its_own_row_and_unfinished_runs_are_counted():
    a = runs(lambda mu: 1000 - 100 * (mu - 2.4) ** 2)
    b = runs(lambda mu: 500.0 + mu, cap=float("nan"), kt="uncapped", induction=False, scatter=(-0.1, 0.1))
    b.loc[b.index[0], "status"] = "failed"
    rows = screen.screen_rows(pd.concat([a, b]))
    assert len(rows) == 2
    labels = set(rows["combination"])
    assert "rotation none, cap 10, k_t capped, induction" in labels
    assert "rotation none, no cap, no induction" in labels
    assert set(rows["runs"]) == {"12 of 12 completed", "11 of 12 completed"}


def test_the_figure_has_one_panel_per_combination(tmp_path):
    table = pd.concat([runs(lambda mu: 1000.0), runs(lambda mu: 900.0, rotation="overdamped")])
    out = screen.figure(table, tmp_path / "screen.png")
    assert out.exists() and out.stat().st_size > 10_000


def test_one_seed_gives_the_curve_and_a_first_look_but_no_verdict():
    one = runs(lambda mu: 1000 - 100 * (mu - 2.4) ** 2)
    one = one[one["system.seed"] == 1].copy()
    one["tau_plate_total_Pa_sem"] = 1.0
    row = screen.screen_rows(one).iloc[0]
    assert row["optimum"] == "undecided: 1 seed(s) per mu"
    assert "size" not in row.index or pd.isna(row["size"])  # no verdict numbers from one seed
    assert row["tau_plate_Pa_by_mu"].startswith("0.5:638 1.5:918")  # 1000 - 100 (mu - 2.4)^2 - 1
    assert row["ratio_largest_to_lowest_mu"] == pytest.approx(816.75 / 638.0, rel=1e-9)
    assert row["single_run_interior_maximum"].startswith("yes (mu 2.5")
    flat = one.assign(tau_plate_total_Pa=500.0)
    assert screen.screen_rows(flat).iloc[0]["single_run_interior_maximum"].startswith("no ")


def test_a_committed_table_of_runs_and_a_new_chunk_make_one_table(tmp_path):
    # a chunk committed as its table (no run directories on a new machine) adds to the next
    # one; the same run (key) in the later source replaces the earlier row
    old = runs(lambda mu: 1000.0)
    old["key"] = [f"k{i}" for i in range(len(old))]
    old.loc[0, "status"] = "failed"
    new = old.iloc[[0]].copy()
    new["status"] = "completed"
    extra = runs(lambda mu: 900.0, rotation="overdamped").iloc[:2].copy()
    extra["key"] = ["x0", "x1"]
    old.to_csv(tmp_path / "screen_results.csv", index=False)
    pd.concat([new, extra]).to_csv(tmp_path / "chunk.csv", index=False)
    table = screen.runs_table([tmp_path / "screen_results.csv", tmp_path / "chunk.csv"])
    assert len(table) == len(old) + 2
    assert table.set_index("key").loc["k0", "status"] == "completed"
    with pytest.raises(SystemExit, match="neither a sweep directory nor a CSV"):
        screen.runs_table([tmp_path / "missing"])


def test_a_factor_a_chunk_leaves_at_its_default_is_read_from_its_runs(tmp_path, monkeypatch):
    # a sweep that does not vary the Mindlin stiffness has no such column: its value comes
    # from each run's scene, so its runs join the combination of the chunk that stated it
    table = pd.DataFrame([{"key": "a", "status": "completed", "kinetics.rotation": "none"}])

    class Record:
        def __init__(self, path):
            self.scene_data = {"kinetics": {"mindlin_stiffness": "uncapped", "rotation": "none"}}

    monkeypatch.setattr(screen, "RunRecord", Record)
    out = screen.with_run_conditions(table, tmp_path)
    assert out.loc[0, "kinetics.mindlin_stiffness"] == "uncapped"
    assert out.loc[0, "kinetics.normal_force_cap"] is None  # no cap: absent from the scene


def test_a_flat_curve_is_called_flat_only_by_the_equivalence_test():
    # 1000 +- 1 at every mu: every change within +-5 % with room: equivalent
    flat = screen.screen_rows(runs(lambda mu: 1000.0)).iloc[0]
    assert flat["flat_within_5pct"] == "equivalent"
    # +-40 scatter on 2 seeds: the 90 % intervals reach past 5 %: undecided, not "flat"
    noisy = screen.screen_rows(runs(lambda mu: 1000.0, scatter=(-40.0, 40.0))).iloc[0]
    assert noisy["flat_within_5pct"] == "undecided"
    # a rise of 10x: different
    rising = screen.screen_rows(runs(lambda mu: 100 * mu)).iloc[0]
    assert rising["flat_within_5pct"] == "different"


def test_the_rotational_drag_is_a_factor_and_older_tables_are_at_its_default(tmp_path):
    old = runs(lambda mu: 200.0, rotation="overdamped")  # a table from before the drag was varied
    old["key"] = [f"o{i}" for i in range(len(old))]
    new = runs(lambda mu: 300.0 + 100 * mu, rotation="overdamped")
    new["kinetics.rotational_drag_factor"] = 100.0
    new["key"] = [f"n{i}" for i in range(len(new))]
    old.to_csv(tmp_path / "old.csv", index=False)
    new.to_csv(tmp_path / "new.csv", index=False)
    rows = screen.screen_rows(screen.runs_table([tmp_path / "old.csv", tmp_path / "new.csv"]))
    assert len(rows) == 2
    assert set(rows["combination"]) == {"rotation overdamped, cap 10, k_t capped, induction",
                                        "rotation overdamped, rotational drag x100, cap 10, k_t capped, induction"}


def test_a_failed_run_of_a_sweep_counts_in_its_combination(tmp_path):
    """A run that failed is one of its combination's runs ("1 of 2 completed"): its conditions
    come from its scene.toml as a finished run's do (they were left empty, so it vanished)."""
    for key, mu in (("a", 0.5), ("b", 2.5)):
        run = tmp_path / "runs" / key
        run.mkdir(parents=True)
        run.joinpath("scene.toml").write_text(
            f'[friction]\nmu = {mu}\n[kinetics]\nrotation = "none"\nnormal_force_cap = 10.0\n'
            'mindlin_stiffness = "capped"\n[field]\nmutual_induction = true\nH_kA_per_m = 171.0\n'
            '[system]\nn_particles = 500\nseed = 1\n')
    table = pd.DataFrame([
        {"key": "a", "status": "completed", "friction.mu": 0.5, "system.seed": 1, "tau_plate_total_Pa": 100.0},
        {"key": "b", "status": "failed", "friction.mu": 2.5, "system.seed": 1, "tau_plate_total_Pa": float("nan")}])
    filled = screen.with_run_conditions(table, tmp_path)
    assert list(filled["kinetics.rotation"]) == ["none", "none"]
    rows = screen.screen_rows(filled)
    assert list(rows["runs"]) == ["1 of 2 completed"]


def test_a_failed_run_run_again_on_another_engine_counts_once(tmp_path):
    """A run that failed and was run again from a later source (a retry matrix on a newer engine:
    another key) is one run, the completed one, which names the key it replaces; a failed run
    without a rerun still counts ("... of ... completed")."""
    old = runs(lambda mu: 1000.0)
    old["key"] = [f"k{i}" for i in range(len(old))]
    old.loc[[0, 3], "status"] = "failed"
    retry = old.iloc[[0]].copy()
    retry["key"] = ["r0"]
    retry["status"] = "completed"
    old.to_csv(tmp_path / "sweep.csv", index=False)
    retry.to_csv(tmp_path / "retry.csv", index=False)
    table = screen.runs_table([tmp_path / "sweep.csv", tmp_path / "retry.csv"])
    assert len(table) == len(old)
    assert "k0" not in set(table["key"]) and table.set_index("key").loc["r0", "reruns_failed_key"] == "k0"
    assert table.set_index("key").loc["k3", "status"] == "failed"
    assert list(screen.screen_rows(table)["runs"]) == [f"{len(old) - 1} of {len(old)} completed"]
