"""A deck holds only what its scene uses (docs/model.md options switched off leave no trace),
and each minimal deck still runs."""

import pytest

from mrlammps.deck.build import build_deck
from mrlammps.scene.load import load_scene
from mrlammps.simulate import run_scene

BASE = ["system.n_particles=150", "run.time_s=0.0002", "run.dump_frames=0"]


def commands(deck_text: str) -> list[str]:
    return [line for line in deck_text.splitlines() if line.strip() and not line.lstrip().startswith("#")]


def has(deck_text: str, word: str) -> bool:
    return any(word in line for line in commands(deck_text))


CASES = {
    "no field": (["field.H_kA_per_m=0"], ["dipole", "mr/dipole", "mag_virial", "mag_energy"],
                 ["atom_style      sphere", "mr/contact", "table"], ["vdw", "normal", "tangential"]),
    "no magnetization": (["material.saturation_magnetization_A_per_m=0"], ["dipole", "mag_energy"],
                         ["mr/contact"], ["vdw", "normal", "tangential"]),
    "frictionless": (["friction.mu=0"], ["mindlin"], ["mr/contact", "mr/dipole"],
                     ["magnetic", "vdw", "normal"]),
    "no van der Waals": (["material.hamaker_J=0"], ["table", "pres_vdw"], ["mr/dipole", "mr/contact"],
                         ["magnetic", "normal", "tangential"]),
    "no dumps": ([], ["dump", "stress/atom"], ["mr/dipole"], ["magnetic", "vdw", "normal", "tangential"]),
    "no shear": (["shear.rate_per_s=0"], ["deform"], ["mr/overdamped"], ["magnetic", "vdw", "normal", "tangential"]),
}


@pytest.mark.parametrize("case", CASES)
def test_deck_has_only_what_the_scene_needs_and_runs(case, tmp_path, plugin_path):
    overrides, absent, present, contributions = CASES[case]
    scene = load_scene(overrides=BASE + overrides)
    deck = build_deck(scene, plugin_path)
    for word in absent:
        assert not has(deck.text, word), f"{case}: {word!r} should not be in the deck"
    for word in present:
        assert has(deck.text, word), f"{case}: {word!r} missing"
    assert deck.contributions == contributions
    if "material.hamaker_J=0" in overrides:
        assert "vdw.table" not in deck.files
    result = run_scene(scene, tmp_path / "r", plugin_path=plugin_path)
    assert result.ok, result.summary["error"]
    columns = set(result.timeseries.columns)
    for c in ("magnetic", "vdw", "normal", "tangential"):
        assert (f"tau_plate_{c}_Pa" in columns) == (c in contributions), c  # no fake zeros
    assert ("magnetic_energy_per_particle_J" in columns) == ("magnetic" in contributions)


def test_dumps_when_asked(plugin_path):
    deck = build_deck(load_scene(overrides=BASE[:2] + ["run.dump_frames=3"]), plugin_path)
    assert has(deck.text, "dump            frames") and has(deck.text, "stress/atom")
