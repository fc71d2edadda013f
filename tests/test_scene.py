"""Scene validation: every bad input gets a clear error naming the field, before LAMMPS starts."""

import subprocess
import sys

import pytest

from mrlammps.cli.main import main
from mrlammps.scene.load import SceneError, apply_overrides, load_scene, scene_from_dict
from mrlammps.scene.schema import Scene


def problems_of(data):
    with pytest.raises(SceneError) as info:
        scene_from_dict(data)
    return info.value.problems


def test_default_scene_is_valid_and_real_physics():
    scene = load_scene()
    assert scene.has_dipoles and scene.friction.mu > 0 and scene.material.hamaker_J > 0
    assert scene.kinetics.rotation == "overdamped" and scene.field.multibody_correction


def test_every_problem_is_listed_at_once_with_field_value_and_range():
    probs = problems_of(
        {
            "material": {"diameter_m": -3, "youngs_modulus": 5},
            "friction": {"mu": 20},
            "dipole": {"style": "fancy"},
        }
    )
    text = "\n".join(probs)
    assert len(probs) == 4, text
    assert "material.diameter_m = -3" in text and "1e-09" in text
    assert "material.youngs_modulus: unknown key" in text
    assert "friction.mu = 20" in text and "10" in text
    assert "dipole.style = 'fancy'" in text and "'point'" in text


def test_cross_field_checks():
    text = "\n".join(problems_of({"system": {"volume_fraction": 0.45}}))
    assert "system.volume_fraction = 0.45" in text and "(0, 0.3]" in text
    text = "\n".join(problems_of({"system": {"n_particles": 10}}))
    assert "box of" in text and "interaction range" in text
    text = "\n".join(problems_of({"run": {"time_s": 0.01, "average_from_s": 0.02}}))
    assert "run.average_from_s" in text


def test_unimplemented_choices_are_refused_not_ignored():
    for override, phrase in [
    ]:
        text = "\n".join(problems_of(override))
        assert phrase in text and "not implemented" in text, text


def test_native_dipole_styles_refuse_what_they_cannot_do():
    text = "\n".join(problems_of({"dipole": {"style": "sf"}}))
    assert "multibody correction" in text and "torques" in text
    ok = scene_from_dict(
        {"dipole": {"style": "sf"}, "field": {"multibody_correction": False}, "kinetics": {"rotation": "none"}}
    )
    assert ok.dipole.style == "sf"
    cut = scene_from_dict({"dipole": {"style": "cut"}, "field": {"multibody_correction": False},
                           "kinetics": {"rotation": "none"}})
    assert cut.dipole.style == "cut"


def test_presets_fill_material_and_friction_unless_given():
    s = scene_from_dict({"material": {"preset": "Fe3O4@SiO2"}})
    assert s.material.diameter_m == 280e-9 and s.material.youngs_modulus_Pa == 70e9
    assert s.friction.mu == 0.227
    s = scene_from_dict({"material": {"preset": "Fe3O4@SiO2", "youngs_modulus_Pa": 5e9}, "friction": {"mu": 1.0}})
    assert s.material.youngs_modulus_Pa == 5e9 and s.friction.mu == 1.0


def test_overrides_are_typed_and_checked():
    data = apply_overrides({}, ["friction.mu=2.5", "field.H_kA_per_m=171", "kinetics.rotation=none"])
    s = scene_from_dict(data)
    assert s.friction.mu == 2.5 and s.field.H_kA_per_m == 171 and s.kinetics.rotation == "none"
    with pytest.raises(SceneError):
        apply_overrides({}, ["friction.mu"])


def test_names_cannot_smuggle_lammps_commands():
    text = "\n".join(problems_of({"name": "x\nshell rm -rf /"}))
    assert "name" in text


def test_resolved_scene_round_trips_through_toml(tmp_path):
    from mrlammps.scene.tomlio import dumps_toml

    s = load_scene(overrides=["friction.mu=1.5"])
    path = tmp_path / "s.toml"
    path.write_text(dumps_toml(s.resolved()))
    again = load_scene(path)
    assert again == s and again.content_hash() == s.content_hash()


def test_validate_command_exits_2_and_no_run_starts(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[friction]\nmu = -1\n[material]\nE = 3\n")
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "friction.mu = -1" in err and "material.E: unknown key" in err
    out = tmp_path / "run"
    assert main(["run", str(bad), "-o", str(out), "--quiet"]) == 2
    assert not out.exists()


@pytest.mark.parametrize("setting, says", [
    ("run.time_s=1e-12", "shorter than one time step"),
    ("run.average_from_s=0.0004999", "fewer than the 8"),
    ("run.sample_every_steps=100000", "fewer than the 8"),
])
def test_validate_refuses_what_run_refuses_for_its_sampling(tmp_path, capsys, setting, says):
    """validate said 'valid' for scenes that run and render refuse before LAMMPS starts: a run
    shorter than a time step, an averaging window of fewer than 8 samples."""
    tiny = ["--set", "system.n_particles=50", "--set", "system.volume_fraction=0.05", "--set", "dipole.cutoff_d=3.0",
            "--set", "run.time_s=0.0005",
            "--set", setting]
    assert main(["run", "-o", str(tmp_path / "r"), "--quiet", *tiny]) == 2
    assert says in capsys.readouterr().err
    assert main(["validate", *tiny]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err, err


@pytest.mark.parametrize("setting, says", [
    ("system.n_particles=60.0", "allowed range"),
    ("system.n_particles=1e20", "allowed range"),
    ('name="a b"', "letters, digits"),
    ("friction=1", "a section"),
])
def test_type_errors_name_what_is_allowed(capsys, setting, says):
    """A wrong type said only pydantic's words ("Input should be a valid integer"), a bad name
    the raw regex, a section given a value "a valid dictionary or instance of Friction": each
    line now says what the field accepts."""
    assert main(["validate", "--set", setting]) == 2
    err = capsys.readouterr().err
    assert says in err and "^[" not in err and "instance of" not in err, err
    assert len(err.strip().splitlines()) == 1, err


def test_set_errors_name_the_override(tmp_path, capsys):
    """A bad --set value was blamed on the scene file ("base.toml: friction.mu = -1"), and a
    malformed one said "--set: --set ..."."""
    scene = tmp_path / "base.toml"
    scene.write_text('name = "b"\n')
    assert main(["validate", str(scene), "--set", "friction.mu=-1"]) == 2
    err = capsys.readouterr().err
    assert "--set on" in err and "friction.mu = -1" in err and "allowed range" in err, err
    assert main(["validate", "--set", "friction.mu"]) == 2
    err = capsys.readouterr().err
    assert err.count("--set") == 1 and "section.key=value" in err, err


def test_console_script_reports_toml_syntax_errors(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text("[friction\nmu = 1\n")
    proc = subprocess.run([sys.executable, "-m", "mrlammps.cli", "validate", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 2 and "not valid TOML" in proc.stderr


def test_scene_defaults_match_model_md():
    s = Scene()
    assert s.material.asperity_height_d == 0.01 and s.fluid.viscosity_Pa_s == 0.1
    assert s.run.vdw_min_separation_d == 1.01 and s.friction.spring == "accumulated"


def test_validate_checks_a_matrix_run_by_run(tmp_path, capsys):
    """validate of a matrix said 'base/set/axes/zip: unknown key' (it read it as a scene); it
    checks every run as sweep does, and names the run at fault."""
    base = tmp_path / "base.toml"
    base.write_text('[system]\nn_particles = 300\n')
    good = tmp_path / "m.toml"
    good.write_text('name = "m"\nbase = "base.toml"\n[set]\n"field.H_kA_per_m" = 171.0\n'
                    '[axes]\n"friction.mu" = [0.5, 2.5]\n"system.seed" = [1, 2]\n')
    assert main(["validate", str(good)]) == 0
    out = capsys.readouterr().out
    assert "valid matrix of 4 runs" in out
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "b"\nbase = "base.toml"\n[axes]\n"friction.mu" = [0.5, -1.0]\n')
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "unknown key" not in err and "friction.mu" in err, err
    short = tmp_path / "short.toml"  # what no deck can run, in every run: one line naming the first and the count
    short.write_text('name = "s"\nbase = "base.toml"\n[set]\n"run.time_s" = 1e-9\n[axes]\n"friction.mu" = [0.5, 1.0]\n')
    assert main(["validate", str(short)]) == 2
    err = capsys.readouterr().err
    assert "shorter than one time step" in err and "(and 1 more run(s))" in err and len(err.strip().splitlines()) == 1
