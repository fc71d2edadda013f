"""Every shipped scene and matrix is valid (all its runs pass validation)."""

from pathlib import Path

import pytest

from mrlammps.scene import load_scene
from mrlammps.sweep import expand, load_matrix

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "paper"
EXPECTED_RUNS = {
    "base_evolution": 3, "youngs_modulus": 4, "cap_sensitivity": 4, "medium_friction": 4,
    "large_friction": 24, "ms366_fields": 24, "shear_rate": 16, "volume_fraction": 16,
    "fe3o4_field_sweep": 5, "quick_large_friction": 8, "model_choices": 24,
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
