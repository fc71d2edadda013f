"""Sweep figures on constructed results tables: no silent merging, captions, labels."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mrlammps.analyses.plots import label, sweep_figure


def results_table(seeds=(1,), h_values=(34, 171)) -> pd.DataFrame:
    rows = []
    for h in h_values:
        for mu in (0.2, 0.5, 1.0):
            for seed in seeds:
                tau = 10.0 * h * (1 + mu) + seed  # seeds differ by 1 Pa
                rows.append({"friction.mu": mu, "field.H_kA_per_m": h, "system.seed": seed,
                             "system.n_particles": 400, "status": "completed", "key": f"k{h}{mu}{seed}",
                             "tau_plate_total_Pa": tau, "tau_plate_total_Pa_sem": 0.25})
    return pd.DataFrame(rows)


def drawn_curves(fig):
    """(x data, y data, y error half-widths) of every errorbar container of the figure."""
    out = []
    for ax in fig.axes:
        for cont in ax.containers:
            line, _, (bars,) = cont.lines[0], cont.lines[1], cont.lines[2]
            segs = bars.get_segments()
            out.append((np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float),
                        np.array([(s[1, 1] - s[0, 1]) / 2 for s in segs])))
    return out


def test_two_field_values_without_group_give_two_curves():
    sf = sweep_figure(results_table(), "friction.mu")
    curves = drawn_curves(sf.figure)
    assert len(curves) == 2  # never one curve averaging H = 34 and H = 171
    assert [lab for _, lab in sf.curves] == ["H = 34 kA/m", "H = 171 kA/m"]
    x, ymean, err = curves[0]
    assert np.allclose(x, [0.2, 0.5, 1.0]) and np.allclose(ymean, 340 * (1 + x) + 1)
    assert np.allclose(err, 0.25)  # one run per point: its own blocked error
    assert "nothing averaged" in sf.caption and "within each run" in sf.caption
    assert "N = 400" in sf.caption  # a constant column is a fixed condition


def test_seeds_are_averaged_and_the_caption_says_so():
    fixed = {"system.volume_fraction": 0.1, "shear.rate_per_s": 100.0, "field.magnetization": "saturated",
             "kinetics.rotation": "overdamped", "friction.spring": "accumulated", "friction.mu": 9.9}
    sf = sweep_figure(results_table(seeds=(1, 2, 3)), "friction.mu", fixed=fixed)
    curves = drawn_curves(sf.figure)
    assert len(curves) == 2
    x, ymean, err = curves[1]
    assert np.allclose(ymean, 1710 * (1 + x) + 2)  # mean over seeds 1, 2, 3
    assert np.allclose(err, 1.0 / np.sqrt(3))  # std of (1, 2, 3) / sqrt(3): between seeds
    assert sf.averaged == {"system.seed": 3}
    first = sf.caption.splitlines()[0]
    for text in ("N = 400", "phi = 0.1", "rate = 100 1/s", "law = saturated", "rotation = overdamped",
                 "spring = accumulated"):
        assert text in first
    assert "mu =" not in first  # x is not a fixed condition, whatever the base scene said
    assert "H =" not in first  # H varies
    assert "averaged over seeds (3 values)" in sf.caption and "between the 3 runs" in sf.caption


def test_group_makes_curves_and_the_rest_panels():
    table = results_table()
    table = pd.concat([table, table.assign(**{"friction.spring": "per-step", "tau_plate_total_Pa": 0.0})])
    table["friction.spring"] = table["friction.spring"].fillna("accumulated")
    sf = sweep_figure(table, "friction.mu", group="friction.spring")
    titles = sorted({t for t, _ in sf.curves})
    assert titles == ["H = 171 kA/m", "H = 34 kA/m"]
    assert len(drawn_curves(sf.figure)) == 4
    averaged_h = sweep_figure(table, "friction.mu", group="friction.spring", average=["field.H_kA_per_m"])
    assert len(drawn_curves(averaged_h.figure)) == 2 and "field.H_kA_per_m (2 values)" in averaged_h.caption


def test_labels_are_words_with_units():
    assert label("friction.mu") == "friction coefficient mu"
    assert label("tau_plate_total_Pa") == "plate shear stress tau_plate (Pa)"
    assert label("tau_paper_tangential_Pa") == "shear stress by the paper's eq. 13, tau_paper, tangential part (Pa)"
    assert label("field.H_kA_per_m") == "magnetic field strength H (kA/m)"
    assert label("structure_mean_dip_deg") == "mean dip angle of the clusters (deg)"
    assert label("magnetic_energy_per_particle_J") == "magnetic energy per particle (J)"


def test_bad_fields_are_refused(tmp_path):
    with pytest.raises(ValueError, match="no column 'no.such'"):
        sweep_figure(results_table(), "no.such")
    with pytest.raises(ValueError, match="no column 'system.phi'"):
        sweep_figure(results_table(), "friction.mu", average=["system.phi"])


def test_every_command_has_a_help_text_and_an_example_that_parses():
    import argparse
    import shlex

    from mrlammps.cli.main import build_parser

    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert len(sub.choices) >= 13
    for name, p in sub.choices.items():
        assert p.epilog and p.epilog.startswith("example:"), name
        first = p.epilog.splitlines()[1].split("&&")[0].split("(")[0]
        tokens = shlex.split(first)
        assert tokens[:2] == ["mrlammps", name], (name, tokens)
        args = parser.parse_args(tokens[1:])  # the example is a valid command line
        assert args.command == name
    assert "microstructure" in parser.description and "Pei et al. 2020" in parser.description


def test_an_unknown_field_suggests_the_nearest_names(tmp_path, capsys):
    """#25 item 18: a typo gets the nearest names, not every column of the table on one line."""
    table = results_table()  # a real results table has ~200 columns
    table = pd.concat([table, pd.DataFrame({f"tau_plate_part{k}_Pa": 0.0 for k in range(150)}, index=table.index)],
                      axis=1)
    with pytest.raises(ValueError) as exc:
        sweep_figure(table, "friction.muu")
    message = str(exc.value)
    assert "friction.mu" in message and "did you mean" in message
    assert "part7" not in message and len(message) < 200

    from fake_sweep import make_sweep
    from mrlammps.cli.main import main

    sweep = make_sweep(tmp_path / "s", {"friction.mu": [0.2, 0.5]})
    code = main(["plot", str(sweep), "--x", "friction.muu"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "did you mean friction.mu" in err[0] and len(err[0]) < 200, err
    assert main(["plot", str(sweep), "--x", "friction.mu", "--y", "tau_plate_totl_Pa"]) == 2
    assert "tau_plate_total_Pa" in capsys.readouterr().err


def test_a_zipped_group_is_one_axis(tmp_path, monkeypatch):
    """#25 item 3: a matrix zipping the rate with the run time (a fixed strain) gave one panel
    per run time with one point each; the zipped group is one axis, as in flowcurve."""
    import mrlammps.analyses.plots as plots
    from fake_sweep import make_sweep
    from mrlammps.cli.main import main

    sweep = make_sweep(tmp_path / "s", {"field.H_kA_per_m": [34.0, 171.0]},
                       zips=[{"shear.rate_per_s": [50.0, 100.0, 200.0], "run.time_s": [0.04, 0.02, 0.01]}],
                       stress=lambda sc: sc.field.H_kA_per_m + 0.1 * sc.shear.rate_per_s)
    figures = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path, **kw: figures.append(fig) or Path(path))
    assert main(["plot", str(sweep), "--x", "shear.rate_per_s"]) == 0
    curves = drawn_curves(figures[0])
    assert len(curves) == 2 and all(len(x) == 3 for x, _, _ in curves)
    for x, y, _ in curves:
        assert np.allclose(y - 0.1 * x, y[0] - 0.1 * x[0])  # each curve at one field
    (ax,) = [a for a in figures[0].axes if a.get_visible()]
    assert sorted(t.get_text() for t in ax.get_legend().get_texts()) == ["H = 171 kA/m", "H = 34 kA/m"]
    caption = figures[0].texts[0].get_text()
    assert "run.time_s zipped with shear.rate_per_s" in caption.replace("\n", " ")


def test_runs_are_named_by_what_differs_between_them(tmp_path, monkeypatch, capsys):
    """#25 item 12: warnings, compare legends (run_0, run_1) and plot --timeseries legends
    named runs by hash; they name them by the fields that differ between them."""
    import mrlammps.analyses.plots as plots
    from fake_sweep import make_sweep
    from mrlammps.cli.main import main
    from mrlammps.studies.table import collect

    sweep = make_sweep(tmp_path / "s", {"friction.mu": [0.2, 2.5], "field.H_kA_per_m": [34.0]}, timeseries=True,
                       stress=lambda sc: 100 * (1 + sc.friction.mu))
    keys = list(collect(sweep)["key"])
    figures = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path, **kw: figures.append(fig) or Path(path))

    def legend(fig):
        return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]

    assert main(["plot", str(sweep), "--timeseries", *keys, "-o", str(tmp_path / "t.png")]) == 0
    names = legend(figures[-1])
    assert "mu = 0.2" in names and "mu = 2.5" in names and not any(k in " ".join(names) for k in keys)
    runs = [str(sweep / "runs" / k) for k in keys]
    assert main(["compare", *runs, "-o", str(tmp_path / "c.png")]) == 0
    out = capsys.readouterr().out
    names = legend(figures[-1])
    assert "mu = 0.2" in names and "mu = 2.5" in names and "run_0" not in " ".join(names)
    assert "mu = 2.5" in out
    # a results warning names the runs' conditions, not their keys
    summary_path = sweep / "runs" / keys[1] / "summary.json"
    import json

    summary = json.loads(summary_path.read_text())
    summary["steady_state"]["tau_plate_total_Pa"]["n_eff"] = 4.0
    summary_path.write_text(json.dumps(summary))
    assert main(["results", str(sweep)]) == 0
    (warning,) = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("WARNING")]
    assert "mu = 2.5" in warning and keys[1] not in warning


def test_plot_options_that_conflict_are_refused(tmp_path, capsys):
    """`--average` of the x axis was dropped without a word, `--x` with `--timeseries` ignored,
    and `--y status` ended in "could not convert string to float": each is one line, exit 2."""
    from fake_sweep import make_sweep
    from mrlammps.cli.main import main
    from mrlammps.studies.table import collect

    sweep = make_sweep(tmp_path / "s", {"friction.mu": [0.2, 2.5]}, timeseries=True,
                       stress=lambda sc: 100 * (1 + sc.friction.mu))
    key = list(collect(sweep)["key"])[0]
    for argv, says in ((["--x", "friction.mu", "--average", "friction.mu"], "the x axis"),
                       (["--x", "friction.mu", "--timeseries", key], "--timeseries"),
                       (["--x", "friction.mu", "--y", "status"], "not a number")):
        assert main(["plot", str(sweep), *argv, "-o", str(tmp_path / "p.png")]) == 2
        err = capsys.readouterr().err
        assert says in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, (argv, err)
    assert not (tmp_path / "p.png").exists()


def test_a_label_never_shows_pythons_none():
    """Run labels and captions read 'run.average_from_s = None': a field left to its rule is 'unset'."""
    from mrlammps.analyses.plots import condition

    assert condition("run.average_from_s", None) == "run.average_from_s unset"
    assert "None" not in condition("kinetics.normal_force_cap", None)
    assert condition("friction.mu", 2.5).endswith("2.5")


def test_a_caption_states_magnetization_in_ka_per_m():
    """A caption of the literal preset's runs read 'Ms = 366000 A/m' beside 'H = 171 kA/m': a
    magnetization is stated in the unit of the field's strength."""
    from mrlammps.analyses.plots import condition

    assert condition("material.saturation_magnetization_A_per_m", 366000.0) == "Ms = 366 kA/m"
    assert condition("material.saturation_magnetization_A_per_m", 1.6e6) == "Ms = 1600 kA/m"


def test_a_caption_states_every_field_that_is_not_the_default_scene_s():
    """review9: a sweep run with a 3 d dipole cut-off, the normal-force cap and mutual
    induction had a caption that listed none of them (only a fixed list of fields)."""
    fixed = {"dipole.cutoff_d": 3.0, "kinetics.normal_force_cap": 10.0, "field.mutual_induction": True,
             "run.vdw_cutoff_d": 1.5, "material.youngs_modulus_Pa": 1e9,  # the default's values: not stated
             "run.dump_frames": 20, "name": "x", "run.sample_every_steps": 50}  # bookkeeping: not conditions
    first = sweep_figure(results_table(), "friction.mu", fixed=fixed).caption.splitlines()[0]
    for text in ("dipole cut-off = 3 d", "c_cap = 10", "induction = yes"):
        assert text in first, first
    for text in ("vdw_cutoff", "youngs", "dump_frames", "name", "sample_every"):
        assert text not in first, first
    # a preset's own material values are the preset's, not a departure from the default scene
    from mrlammps.scene.schema import PRESETS

    fe = {"material.preset": "Fe3O4@SiO2", **{f"material.{k}": v for k, v in PRESETS["Fe3O4@SiO2"].items()}}
    first = sweep_figure(results_table(), "friction.mu", fixed=fe).caption.splitlines()[0]
    assert "Fe3O4@SiO2" in first and "youngs" not in first and "poisson" not in first and "diameter" not in first
    fe["material.youngs_modulus_Pa"] = 0.2e9  # the preset's E changed: stated
    first = sweep_figure(results_table(), "friction.mu", fixed=fe).caption.splitlines()[0]
    assert "youngs_modulus" in first or "E =" in first, first


def test_a_results_warning_names_the_run_by_its_conditions_while_the_others_are_pending(tmp_path, capsys):
    """With one run completed and the rest pending (a sweep in progress), no field differs
    between the completed runs, and the drift warning named the run by its key."""
    import json

    from fake_sweep import make_sweep
    from mrlammps.cli.main import main
    from mrlammps.studies.table import collect

    sweep = make_sweep(tmp_path / "s", {"friction.mu": [0.5, 2.5]})
    table = collect(sweep)
    key_low, key_high = (table.loc[table["friction.mu"] == mu, "key"].iloc[0] for mu in (0.5, 2.5))
    (sweep / "runs" / key_low / "summary.json").unlink()  # pending
    path = sweep / "runs" / key_high / "summary.json"
    summary = json.loads(path.read_text())
    summary["steady_state"]["tau_plate_total_Pa"]["stationary"] = False
    path.write_text(json.dumps(summary))
    assert main(["results", str(sweep)]) == 0
    (warning,) = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("WARNING")]
    assert "mu = 2.5" in warning and key_high not in warning, warning


def test_a_point_whose_run_drifts_is_drawn_open_and_the_caption_says_why():
    """A mean over a window that drifts is not a steady state (the literal preset at
    Ms = 366 kA/m, mu 2.5 rose 4x over 25-50 ms) and looked like any other point."""
    table = results_table(seeds=(1, 2))
    table["tau_plate_total_Pa_stationary"] = True
    table.loc[(table["friction.mu"] == 1.0) & (table["field.H_kA_per_m"] == 171) & (table["system.seed"] == 2),
              "tau_plate_total_Pa_stationary"] = False
    sf = sweep_figure(table, "friction.mu")
    assert sf.drifting == [("", "H = 171 kA/m", 1.0)]
    assert "open markers (1)" in sf.caption and "drifts" in sf.caption
    steady = sweep_figure(results_table(seeds=(1, 2)).assign(tau_plate_total_Pa_stationary=True), "friction.mu")
    assert steady.drifting == [] and "open markers" not in steady.caption


def test_a_time_series_figure_states_its_conditions_and_names_a_single_run_by_them(tmp_path, monkeypatch):
    """plot --timeseries of one run of a sweep labelled it by its key and stated no condition."""
    import mrlammps.analyses.plots as plots
    from fake_sweep import make_sweep
    from mrlammps.cli.main import main
    from mrlammps.studies.table import collect

    sweep = make_sweep(tmp_path / "s", {"friction.mu": [0.5, 2.5]}, timeseries=True,
                       base={"system": {"n_particles": 300}, "kinetics": {"normal_force_cap": 10.0}})
    key = collect(sweep).set_index("friction.mu").loc[2.5, "key"]
    figures = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path, **kw: figures.append(fig) or Path(path))
    assert main(["plot", str(sweep), "--timeseries", key, "-o", str(tmp_path / "t.png")]) == 0
    (fig,) = figures
    legend = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
    assert "mu = 2.5" in legend and key not in " ".join(legend), legend
    caption = " ".join(t.get_text() for t in fig.texts)
    assert "N = 300" in caption and "c_cap = 10" in caption, caption
    assert main(["plot", str(sweep), "--timeseries", key + "/", "-o", str(tmp_path / "t.png")]) == 0  # as completed
    assert main(["plot", str(sweep), "--timeseries", ".", "-o", str(tmp_path / "t.png")]) == 2


def test_caption_conditions_state_numpy_values_and_skip_nan():
    """Values from the results table are numpy scalars (np.bool_, np.int64): the caption left
    out field.mutual_induction = true and dipole.every_steps = 5, and a NaN read from a CSV
    (a field left unset) was stated as a departure."""
    from mrlammps.analyses.plots import caption_conditions

    shown = caption_conditions({"field.mutual_induction": np.True_, "dipole.every_steps": np.int64(5),
                                "field.initial_susceptibility": float("nan"), "system.n_particles": np.int64(400)})
    assert shown.get("field.mutual_induction") is True and shown.get("dipole.every_steps") == 5, shown
    assert "field.initial_susceptibility" not in shown and shown["system.n_particles"] == 400
    staged = caption_conditions({"stages": [{"duration_s": 0.01}, {"duration_s": 0.02, "H_kA_per_m": 0.0}],
                                 "system.box_aspect": [1.0, 1.0, 2.0]})
    assert "stages" in staged and "system.box_aspect" in staged, staged
    from mrlammps.analyses.plots import condition

    assert condition("stages", staged["stages"]).startswith("2 stages"), condition("stages", staged["stages"])
    assert condition("system.box_aspect", staged["system.box_aspect"]) == "box aspect = 1:1:2"
