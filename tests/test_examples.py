"""Every shipped scene and matrix is valid (all its runs pass validation)."""

import re
import tomllib
from pathlib import Path

import pytest

from mrlammps.model.magnetization import magnetization
from mrlammps.scene.load import load_scene, scene_from_dict
from mrlammps.studies.matrix import expand, load_matrix

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "paper"
EXPECTED_RUNS = {
    "base_evolution": 3, "youngs_modulus": 4, "cap_sensitivity": 4, "medium_friction": 4,
    "large_friction": 24, "ms366_fields": 24, "shear_rate": 16, "volume_fraction": 16,
    "fe3o4_field_sweep": 5, "quick_large_friction": 8, "model_choices": 30,
}


@pytest.mark.parametrize("name", sorted(EXPECTED_RUNS))
def test_example_matrix_expands(name):
    specs = expand(load_matrix(EXAMPLES / f"{name}.toml"))
    assert len(specs) == EXPECTED_RUNS[name]


def test_base_scene_is_the_paper_condition():
    s = load_scene(EXAMPLES / "base.toml")
    assert (s.system.n_particles, s.system.volume_fraction, s.run.time_s) == (2000, 0.10, 0.05)
    assert (s.field.H_kA_per_m, s.material.saturation_magnetization_A_per_m, s.shear.rate_per_s) == (34, 200e3, 100)


def test_fe3o4_runs_use_that_material():
    spec = expand(load_matrix(EXAMPLES / "fe3o4_field_sweep.toml"))[0]
    m = spec.scene_data["material"]
    assert m["youngs_modulus_Pa"] == 70e9 and m["diameter_m"] == 280e-9 and spec.scene_data["friction"]["mu"] == 0.227


# ------------------------------------------------ the field-dependent law of the field studies

DOCS_MODEL = EXAMPLES.parents[1] / "docs" / "model.md"
FIELD = "field.H_kA_per_m"


def field_matrices() -> list[str]:
    """Every example matrix with a field axis (a scene beside them, base.toml or a preset such
    as pei2020_literal.toml, has no axes)."""
    return [p.stem for p in sorted(EXAMPLES.glob("*.toml"))
            if is_matrix(p) and FIELD in load_matrix(p).axis_fields]


def is_matrix(path) -> bool:
    """A matrix file names its axes, zip or base; a scene file holds none of them."""
    with open(path, "rb") as fh:
        return bool({"axes", "zip", "base"} & set(tomllib.load(fh)))


def scenes_of(name: str):
    return [(spec.values, scene_from_dict(spec.scene_data)) for spec in expand(load_matrix(EXAMPLES / f"{name}.toml"))]


def test_the_field_studies_are_found():
    assert {"large_friction", "ms366_fields", "fe3o4_field_sweep", "quick_large_friction"} <= set(field_matrices())


@pytest.mark.parametrize("name", field_matrices())
def test_every_field_axis_has_a_field_dependent_law(name):
    runs = scenes_of(name)
    assert all(s.field.magnetization != "saturated" for _, s in runs)
    by_field = {}
    for values, s in runs:
        ms = s.material.saturation_magnetization_A_per_m
        by_field[values[FIELD]] = magnetization(s, values[FIELD] * 1e3) / ms
    fields = sorted(by_field)
    assert by_field[fields[-1]] > 1.05 * by_field[fields[0]]  # the axis is not flat
    # one law for all field studies (the documented choice)
    laws = {(s.field.magnetization, s.field.initial_susceptibility) for _, s in runs}
    assert laws == {("frohlich-kennelly", 10.5)}


def _docs_table() -> dict[float, dict[float, float]]:
    """The M/Ms table of docs/model.md: {Ms kA/m: {H kA/m: M/Ms}}."""
    text = DOCS_MODEL.read_text()
    section = text.split("## Magnetization law for the paper's field studies", 1)[1]
    lines = [ln for ln in section.splitlines() if ln.startswith("|")]
    fields = [float(c) for c in lines[0].strip("|").split("|")[1:]]
    table = {}
    for ln in lines[2:]:
        cells = ln.strip("|").split("|")
        ms = float(re.search(r"Ms = (\d+)", cells[0]).group(1))
        table[ms] = dict(zip(fields, (float(c) for c in cells[1:])))
    return table


def test_the_law_gives_the_documented_values_and_meets_the_papers_statements():
    table = _docs_table()
    assert set(table) == {200.0, 366.0}
    law = {200.0: scenes_of("large_friction")[0][1], 366.0: scenes_of("ms366_fields")[0][1]}
    for ms, row in table.items():
        s = law[ms]
        assert s.material.saturation_magnetization_A_per_m == ms * 1e3
        for h, stated in row.items():
            assert magnetization(s, h * 1e3) / (ms * 1e3) == pytest.approx(stated, abs=6e-4), (ms, h)
    # criterion: the saturation region is M >= 0.9 Ms
    very_close = magnetization(law[200.0], 171e3) / 200e3  # on its boundary
    ensures = magnetization(law[366.0], 400e3) / 366e3  # inside it
    assert very_close == pytest.approx(0.90, abs=0.005)
    assert ensures >= 0.9 and ensures > very_close
    assert magnetization(law[200.0], 34e3) / 200e3 < 0.7  # far from it at the base field


ALL_EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("path", sorted(p.relative_to(ALL_EXAMPLES).as_posix() for p in ALL_EXAMPLES.rglob("*.toml")
                                        if "results" not in p.parts))
def test_every_example_toml_under_examples_is_valid(path):
    """Every scene and matrix under examples/ (the campaigns, screens, confirmations, prepared
    studies such as examples/finite_size): each of its runs passes validation."""
    full = ALL_EXAMPLES / path
    if is_matrix(full):
        specs = expand(load_matrix(full))
        assert specs and all(scene_from_dict(s.scene_data) for s in specs)
    else:
        assert load_scene(full)


def test_the_literal_preset_is_what_docs_model_md_s_table_says():
    """docs/model.md's table "The paper's model as written" names each setting of
    examples/paper/pei2020_literal.toml; nothing tied the two (an audit found the preset only
    checked as a valid scene): each documented setting is the scene's, and the table says so."""
    scene = load_scene(EXAMPLES / "pei2020_literal.toml")
    documented = {"kinetics.rotation": "none", "kinetics.normal_force_cap": 10, "kinetics.mindlin_stiffness": "capped",
                  "field.mutual_induction": True, "field.magnetization": "langevin",
                  "field.multibody_correction": True, "friction.spring": "accumulated"}
    section = (EXAMPLES.parents[1] / "docs/model.md").read_text().split("## The paper's model as written", 1)[1].split("\n## ", 1)[0]
    for name, value in documented.items():
        group, field = name.split(".")
        assert getattr(getattr(scene, group), field) == value, name
        text = f'"{value}"' if isinstance(value, str) else str(value).lower()
        assert f"`{name} = {text}`" in section, (name, text)
