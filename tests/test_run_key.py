"""The run key of a sweep (engine.environment.engine_fingerprint) follows every module a run
passes through, by rule: an edit of any of them in a copy of the package changes the key, so
a resumed sweep never reuses a run made by other code (issue #24 item 2: editing stress.py
to double the plate stress used to reuse every finished run). Edits of the analyses, the
studies or the command line, which cannot change a run's result, keep the key."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import mrlammps
from mrlammps.deck.rendering import template_dir
from mrlammps.engine.environment import RESULT_LAYERS, engine_fingerprint
from mrlammps.studies.matrix import expand, load_matrix

PACKAGE = Path(mrlammps.__file__).resolve().parent


@pytest.fixture(scope="module")
def copy(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("checkout")
    shutil.copytree(PACKAGE, root / "mrlammps", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(template_dir(), root / "templates")
    (root / "pyproject.toml").write_text("")  # a source checkout: templates/ beside the package
    return root / "mrlammps"


def modules(package: Path, folders) -> list[Path]:
    out = []
    for folder in folders:
        target = package / folder
        out += [target] if target.is_file() else sorted(p for p in target.rglob("*.py") if "__pycache__" not in p.parts)
    return out


def edited_fingerprint(package: Path, path: Path) -> str:
    original = path.read_bytes()
    try:
        path.write_bytes(original + b"\n# an edit\n")
        return engine_fingerprint(package)
    finally:
        path.write_bytes(original)


def test_the_copy_has_the_key_of_the_original(copy):
    assert engine_fingerprint(copy) == engine_fingerprint()


def test_every_module_a_run_passes_through_changes_the_key(copy):
    base = engine_fingerprint(copy)
    deciding = modules(copy, [*RESULT_LAYERS, "simulate.py", "__init__.py"])
    # the modules named in issue #24 are among them
    names = {p.relative_to(copy).as_posix() for p in deciding}
    assert {"engine/run.py", "model/stress.py", "model/kernels.py", "scene/sizes.py", "model/induction.py",
            "engine/induction.py", "simulate.py", "scene/schema.py", "record/results.py", "engine/plugin/build.py",
            "engine/lammps_loader.py"} <= names
    keys = {}
    for path in deciding:
        keys[path.relative_to(copy).as_posix()] = edited_fingerprint(copy, path)
    unchanged = [name for name, key in keys.items() if key == base]
    assert not unchanged, f"edits that keep the run key: {unchanged}"
    assert len(set(keys.values())) == len(keys)  # each edit its own key
    assert engine_fingerprint(copy) == base  # the edits were undone


def test_plugin_sources_templates_and_the_default_scene_change_the_key(copy):
    base = engine_fingerprint(copy)
    for path in [*sorted((copy / "engine" / "plugin").glob("*.cpp")), copy / "scene" / "default.toml",
                 *sorted((copy.parent / "templates").glob("*.j2"))]:
        assert edited_fingerprint(copy, path) != base, path


def test_analyses_studies_and_cli_do_not_change_the_key(copy):
    base = engine_fingerprint(copy)
    for path in modules(copy, ["analyses", "studies", "cli"]):
        assert edited_fingerprint(copy, path) == base, path


def test_the_content_of_the_users_files_keys_the_run(tmp_path):
    """A diameter list or a magnetization table edited in place (same path) is another scene:
    its runs get another key (it used to be keyed by the path alone)."""
    sizes = tmp_path / "sizes.csv"
    sizes.write_text("diameter_m\n" + "".join(f"{d}\n" for d in [280e-9, 320e-9] * 30))
    table = tmp_path / "vsm.csv"
    table.write_text("H_A_per_m,M_A_per_m\n0,0\n100e3,150e3\n400e3,200e3\n")
    matrix = tmp_path / "m.toml"
    matrix.write_text('name = "files"\n[set]\n"system.n_particles" = 60\n"system.volume_fraction" = 0.05\n'
                      '"dipole.cutoff_d" = 3.0\n"material.size_distribution.kind" = "list"\n'
                      '"material.size_distribution.diameters_csv" = "sizes.csv"\n'
                      '"field.magnetization" = "table"\n"field.magnetization_table" = "vsm.csv"\n'
                      '[axes]\n"friction.mu" = [0.5]\n')
    first = expand(load_matrix(matrix))[0].key
    assert expand(load_matrix(matrix))[0].key == first
    sizes.write_text("diameter_m\n" + "".join(f"{d}\n" for d in [270e-9, 330e-9] * 30))
    second = expand(load_matrix(matrix))[0].key
    table.write_text("H_A_per_m,M_A_per_m\n0,0\n100e3,140e3\n400e3,200e3\n")
    third = expand(load_matrix(matrix))[0].key
    assert len({first, second, third}) == 3
