"""Scene -> LAMMPS deck. Python decides what the deck contains; templates/ holds the syntax.

A deck is the input script plus the files it reads (the van der Waals table). Everything
that reaches the script is a number computed here or a name chosen from a fixed set: no
user text is pasted into LAMMPS input (LAMMPS has a `shell` command).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jinja2

from mrlammps import __version__
from mrlammps.model import (MINDLIN_RATIO, Derived, TimestepChoice, choose_timestep, derive, dipole_every_steps,
                            hertz_kn_Pa, multibody_correction)
from mrlammps.hamaker import table_text
from mrlammps.scene import Scene

DECK_FILE = "in.lammps"
VDW_TABLE_FILE = "vdw.table"
DUMP_FILE = "dump.lammpstrj"
TABLE_POINTS = 4000
NEIGHBOR_SKIN_D = 0.1  # d; fastest of 0.05..0.8 at the base condition (bench/bench_neighbor.py)
TARGET_SAMPLES = 400
# dump `every` while no frame is due (adaptive step: the engine sets the frame's step itself).
DUMP_NEVER = 2**31 - 1
# LAMMPS refuses `run N` (and thermo/dump intervals) above 2^31 - 1 ("Invalid run command N
# value"): a longer standalone run is written as several run commands.
MAX_RUN_STEPS = 2**31 - 1
# Fewest samples in the averaging window that give a blocked standard error (results.MIN_BLOCKS).
MIN_WINDOW_SAMPLES = 8

# LAMMPS sub-style names of each force contribution.
DIPOLE_STYLES = {"point": "mr/dipole", "cut": "lj/cut/dipole/cut", "sf": "lj/sf/dipole/sf"}
VDW_STYLE = "table"
CONTACT_STYLE = "granular"  # LAMMPS hertz + mindlin: the default route
CONTACT_STYLE_PLUGIN = "mr/contact"  # package plugin: normal-force cap and/or per-step spring


class DeckError(ValueError):
    """The scene cannot be turned into a deck on this machine (e.g. no plugin)."""


@dataclass
class Deck:
    """A rendered deck: the script (body + standalone trailer) and its facts."""

    scene: Scene
    derived: Derived
    timestep: TimestepChoice
    body: str  # everything up to the run command (mrlammps runs it in chunks)
    trailer: str  # the `run` for standalone use with the plain lmp binary
    total_steps: int
    sample_every: int
    dump_every: int
    contributions: list[str]  # magnetic / vdw / normal / tangential present in this scene
    integrator: str  # "plugin" or "fix-move"
    plugin_path: str | None
    files: dict[str, str] = field(default_factory=dict)  # name -> content written beside the script
    context: dict[str, Any] = field(default_factory=dict)
    adaptive_timestep: bool = False  # dt adapted between samples (mrlammps.stepping)
    sample_interval_s: float = 0.0  # simulated time between samples
    every_steps: int = 1  # K of pair mr/dipole (multiple time stepping)
    dump_every_samples: int = 0  # a dump frame every this many samples (0: no dump)

    def timestep_command(self, dt_s: float) -> str:
        """The LAMMPS command that sets the time step to ``dt_s`` seconds (between runs)."""
        return _runtime().timestep(_num(dt_s / self.derived.time_unit))

    def stop_agreement_commands(self) -> str:
        """Commands defining compute mr_stop: the largest stop flag over all MPI ranks."""
        return _runtime().stop_agreement()

    def stop_flag_command(self, stop: bool) -> str:
        return _runtime().stop_flag(1 if stop else 0)

    def dump_at_command(self, step: int | None) -> str:
        """The command that makes the next dump frame fall on ``step`` (None: no frame due)."""
        return _runtime().dump_every(DUMP_NEVER if step is None else int(step))

    def body_in(self, directory: str | Path) -> str:
        """``body`` with the files it reads and writes (vdW table, dump) named by their
        absolute paths in ``directory``, for running it from any working directory (the
        engine never changes the process's: unsafe with threads and notebooks)."""
        where = str(Path(directory).resolve())
        if '"' in where or "\n" in where:
            raise DeckError(f"the run directory {where!r} contains a double quote or a line break, "
                            "which LAMMPS cannot take in a file name: choose another directory")
        return _environment().get_template("scene.lmp.j2").render(
            **self.context, file_dir=where, standalone_run_steps=None)

    @property
    def text(self) -> str:
        return self.body + self.trailer

    @property
    def sha256(self) -> str:
        h = hashlib.sha256(self.text.encode())
        for name in sorted(self.files):
            h.update(name.encode() + self.files[name].encode())
        return h.hexdigest()

    def write(self, directory: str | Path) -> Path:
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        for name, content in self.files.items():
            (directory / name).write_text(content)
        path = directory / DECK_FILE
        path.write_text(self.text)
        return path


def template_dir() -> Path:
    """templates/ of a source checkout, else the copy installed as mrlammps/templates."""
    here = Path(__file__).resolve().parent
    source_tree = here.parent / "templates"
    if source_tree.is_dir() and (here.parent / "pyproject.toml").is_file():
        return source_tree
    return here / "templates"


def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(template_dir()),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )


def _runtime():
    """Macros of templates/runtime.lmp.j2: the commands the engine issues between runs."""
    return _environment().get_template("runtime.lmp.j2").module


def _num(x: float) -> str:
    """A float as LAMMPS reads it, with all its digits."""
    return repr(float(x))


# R_eff = R_i R_j / (R_i + R_j) of two equal spheres, in units of d (the reduced length).
R_EFF_D = 0.25


def _resistance_models(scene: Scene, kt: float) -> tuple[str, str]:
    """The `rolling` / `twisting` keywords of the granular pair_coeff (reduced units, d = 1)
    and their comment; ("", "") when the scene has neither (the deck is then unchanged).
    ``kt``: the Mindlin coefficient, F_u / d^2. LAMMPS's sds rolling clips the rolling "force"
    at mu_roll |F_n| and torques by R_eff times it; its sds twisting clips the torque at
    mu_twist |F_n|, so mu_twist is a length: twisting_mu R_eff (see scene.Friction)."""
    f = scene.friction
    args, notes = "", []
    if f.rolling_mu > 0:
        k_roll = f.rolling_stiffness_ratio * kt  # F_u / d: k_t (F_u / d^2) times d = 1
        args += f" rolling sds {_num(k_roll)} 0.0 {_num(f.rolling_mu)}"
        notes.append(
            f"rolling sds k_roll = {f.rolling_stiffness_ratio:g} k_t d, torque <= {f.rolling_mu:g} R_eff |F_n|"
        )
    if f.twisting == "sds":
        k_tw = f.twisting_stiffness_ratio * kt * R_EFF_D**2
        args += f" twisting sds {_num(k_tw)} 0.0 {_num(f.twisting_mu * R_EFF_D)}"
        notes.append(
            f"twisting sds k_tw = {f.twisting_stiffness_ratio:g} k_t d R_eff^2, torque <= {f.twisting_mu:g} R_eff |F_n|"
        )
    elif f.twisting == "marshall":
        args += " twisting marshall"
        notes.append("twisting marshall k_tw = k_t a^2 / 2, torque <= (2/3) mu a |F_n|")
    return args, "".join(f"; {n}" for n in notes) + (", no damping" if notes else "")


def run_commands(total_steps: int) -> list[int]:
    """Step counts of the standalone `run` commands: total_steps in pieces LAMMPS accepts."""
    full, rest = divmod(total_steps, MAX_RUN_STEPS)
    return [MAX_RUN_STEPS] * full + ([rest] if rest else [])


def check_sampling(scene: Scene, dt_s: float, total_steps: int, sample_every: int,
                   min_samples: int = MIN_WINDOW_SAMPLES) -> None:
    """Refuse (DeckError) a run shorter than one time step, or whose averaging window holds
    fewer than ``min_samples`` samples (too few for an error bar), before anything runs."""
    if scene.run.time_s < dt_s * (1 - 1e-9):
        raise DeckError(
            f"run.time_s = {scene.run.time_s:g} s is shorter than one time step ({dt_s:.3g} s): "
            f"give at least {MIN_WINDOW_SAMPLES * dt_s:.3g} s"
        )
    if sample_every > MAX_RUN_STEPS:
        raise DeckError(f"{sample_every} steps between samples exceed LAMMPS's limit {MAX_RUN_STEPS}: "
                        "shorten run.time_s or set run.sample_every_steps")
    # Samples are taken at steps 0, s, 2s, ... and at the last step; the window is t >= average_from.
    first = math.ceil(scene.average_from / (sample_every * dt_s) - 1e-9)
    in_window = max(0, math.ceil(total_steps / sample_every) - first) + 1
    if in_window < min_samples:
        raise DeckError(
            f"the averaging window ({scene.average_from:.3g}-{scene.run.time_s:.3g} s) holds {in_window} samples "
            f"(one every {sample_every} steps of {dt_s:.3g} s), fewer than the {min_samples} an error bar "
            "needs: lower run.sample_every_steps, lengthen run.time_s or move run.average_from_s earlier"
        )


def build_deck(scene: Scene, plugin_path: str | Path | None, positions_d=None) -> Deck:
    """Render the deck for ``scene``. ``plugin_path`` is the compiled package plugin, or None
    where it cannot be built (then only what plain LAMMPS can do correctly is allowed).
    File names in the deck are relative: LAMMPS runs in the directory the deck is written to.
    ``positions_d``: optional (N, 3) initial positions in units of d, inside the box
    [0, L)^3, instead of random insertion (tests, prepared configurations)."""
    dv = derive(scene)
    ts = choose_timestep(scene, dv)
    dt_red = ts.dt_s / dv.time_unit
    total_steps = max(1, math.ceil(scene.run.time_s / ts.dt_s - 1e-9))
    sample_every = scene.run.sample_every_steps or max(1, total_steps // TARGET_SAMPLES)
    dump_every = 0
    if scene.run.dump_frames:
        dump_every = max(sample_every, (total_steps // scene.run.dump_frames) // sample_every * sample_every)
    # The adaptive step resets dt between runs, which LAMMPS's fix move (the no-plugin route) refuses.
    adaptive = scene.run.timestep_s == "auto" and scene.run.adaptive_timestep and plugin_path is not None
    every_steps = dipole_every_steps(scene, dv)

    use_plugin = plugin_path is not None
    if not use_plugin:
        missing = []
        if scene.has_dipoles and scene.dipole.style == "point":
            missing.append("dipole.style = 'point' (use 'sf', with field.multibody_correction = false)")
        if scene.has_dipoles and scene.dipole.style == "cut":
            # without the plugin the contact forces come from compute pair/local, which needs
            # single() of every sub-style; lj/cut/dipole/cut has none
            missing.append("dipole.style = 'cut' with the contact-force readout (use 'sf')")
        if scene.kinetics.rotation == "overdamped":
            missing.append("kinetics.rotation = 'overdamped' (use 'none')")
        if missing:
            raise DeckError(
                "the package's LAMMPS plugin is not available on this machine, and this scene needs it for: "
                + "; ".join(missing)
            )

    gdot_red = scene.shear.rate_per_s * dv.time_unit
    pairs: list[dict[str, str]] = []
    contributions: list[str] = []
    pressure_computes: list[dict[str, str]] = []
    files: dict[str, str] = {}
    moment = dv.moment_red() if scene.has_dipoles else None

    if scene.has_dipoles:
        style = DIPOLE_STYLES[scene.dipole.style]
        rc = scene.dipole.cutoff_d
        if scene.dipole.style == "point":
            coeff = "1" if scene.field.multibody_correction else "0"
            comment = (
                f"Point dipoles (docs/model.md, Forces), hard cut at {rc:g} d"
                + (", multibody correction c_m(r, theta) for r <= 1.5 d" if scene.field.multibody_correction else "")
            )
        else:
            coeff = "0.0 1.0"  # epsilon 0: no Lennard-Jones part, dipole terms only
            comment = f"LAMMPS {style}, epsilon 0 (dipole terms only), cut-off {rc:g} d"
        style_args = f"{style} {_num(rc)}"
        if every_steps > 1:  # multiple time stepping (pair mr/dipole only: Dipole refuses others)
            style_args += f" every {every_steps}"
            comment += f"; evaluated every {every_steps} steps, reused (forces and virial) in between"
        pairs.append({"name": style, "style_args": style_args, "coeff_args": coeff, "comment": comment})
        pressure_computes.append({"id": "pres_magnetic", "substyle": style})
        contributions.append("magnetic")
    if scene.material.hamaker_J > 0:
        energy_scale = scene.material.hamaker_J / dv.energy_unit
        note = f"A = {scene.material.hamaker_J:g} J = {energy_scale:.6g} reduced energy units."
        files[VDW_TABLE_FILE] = table_text(
            energy_scale=energy_scale,
            cutoff_d=scene.run.vdw_cutoff_d,
            s_min=scene.run.vdw_min_separation_d,
            points=TABLE_POINTS,
            note=note,
        )
        pairs.append(
            {
                "name": VDW_STYLE,
                "style_args": f"{VDW_STYLE} linear {TABLE_POINTS}",
                "file": VDW_TABLE_FILE,  # read by LAMMPS from beside the deck
                "coeff_args": f"HAMAKER {_num(scene.run.vdw_cutoff_d)}",
                "comment": (
                    f"van der Waals (Hamaker, A = {scene.material.hamaker_J:g} J) at max(r, "
                    f"{scene.run.vdw_min_separation_d:g} d), cut off at {scene.run.vdw_cutoff_d:g} d"
                ),
            }
        )
        pressure_computes.append({"id": "pres_vdw", "substyle": VDW_STYLE})
        contributions.append("vdw")

    # Hertz through asperities in LAMMPS's hertz form (model.hertz_kn_Pa), Mindlin k_t = 2/7 k_n.
    mat = scene.material
    kn_si = hertz_kn_Pa(mat)
    kn = kn_si * dv.d**2 / dv.force_unit
    kt = MINDLIN_RATIO * kn
    cap = scene.kinetics.normal_force_cap
    per_step = scene.friction.spring == "per-step"
    if cap is not None or per_step:
        # Package pair mr/contact: the same Hertz + Mindlin law as LAMMPS granular (tested
        # against it step for step), plus the normal-force cap and the per-step spring.
        if not use_plugin:
            raise DeckError(
                "the package's LAMMPS plugin is not available on this machine, and this scene needs it for: "
                + "; ".join(
                    ([] if cap is None else ["kinetics.normal_force_cap"])
                    + (["friction.spring = 'per-step'"] if per_step else [])
                )
            )
        fcap = 0.0
        notes = []
        if cap is not None:
            if not scene.has_dipoles:
                raise DeckError(
                    "kinetics.normal_force_cap is a multiple of the largest dipolar pair force "
                    "F^m_max = 2 F0 c_m(d, 0), which is zero without moments (field.H_kA_per_m or "
                    "material.saturation_magnetization_A_per_m is 0): unset the cap"
                )
            c_m = float(multibody_correction(1.0, 0.0)) if scene.field.multibody_correction else 1.0
            fcap = cap * 2.0 * dv.F0 * c_m / dv.force_unit
            notes.append(
                f"|F_n| capped at {cap:g} F^m_max = {cap:g} x 2 F0 x c_m(d, 0) = {fcap * dv.force_unit:.6g} N "
                f"(c_m(d, 0) = {c_m:.6g})"
            )
        spring = "per-step" if per_step else "accumulated"
        if per_step:
            notes.append("tangential spring on each step's increment, F_t = -k_t v_t dt (time-step dependent)")
        contributions += ["normal", "tangential"] if scene.friction.mu > 0 else ["normal"]
        contact_style = CONTACT_STYLE_PLUGIN
        contact_pair = {
            "name": contact_style,
            "style_args": contact_style,
            "coeff_args": f"{_num(kn)} {_num(kt)} {_num(scene.friction.mu)} {_num(fcap)} {spring}",
            "comment": (
                f"Hertz normal k_n = {kn_si:.6g} Pa (E = {mat.youngs_modulus_Pa:g} Pa, nu = {mat.poisson_ratio:g}, "
                f"h = {mat.asperity_height_d:g} d) + Mindlin tangential k_t = 2/7 k_n, Coulomb mu = "
                f"{scene.friction.mu:g}, no damping (package mr/contact: KN KT MU FCAP SPRING); "
                + "; ".join(notes)
            ),
        }
    else:
        if scene.friction.mu > 0:
            tangential = f"tangential mindlin {_num(kt)} 0.0 {_num(scene.friction.mu)}"
            contact_comment = (
                f"Hertz normal k_n = {kn_si:.6g} Pa (E = {mat.youngs_modulus_Pa:g} Pa, nu = {mat.poisson_ratio:g}, "
                f"h = {mat.asperity_height_d:g} d) + Mindlin tangential k_t = 2/7 k_n, Coulomb mu = "
                f"{scene.friction.mu:g}, no damping"
            )
            contributions += ["normal", "tangential"]
        else:
            tangential = "tangential linear_nohistory 0.0 0.0"
            contact_comment = f"Hertz normal k_n = {kn_si:.6g} Pa, frictionless (mu = 0: no tangential history)"
            contributions += ["normal"]
        resistance, resistance_comment = _resistance_models(scene, kt)
        contact_style = CONTACT_STYLE
        contact_pair = {
            "name": contact_style,
            "style_args": contact_style,
            "coeff_args": f"hertz {_num(kn)} 0.0 {tangential}" + resistance,
            "comment": contact_comment + resistance_comment,
        }
    pairs.append(contact_pair)
    pressure_computes.append({"id": "pres_contact", "substyle": contact_style})

    thermo_computes = ["c_pair_virial[5]"] + [f"c_{c['id']}[5]" for c in pressure_computes]
    if scene.has_dipoles:
        thermo_computes.append("c_mag_energy")
        if scene.dipole.style == "point":
            thermo_computes.append("c_mag_virial[7]")

    positions = None
    if positions_d is not None:
        import numpy as np  # noqa: PLC0415

        arr = np.asarray(positions_d, dtype=float)
        if arr.shape != (scene.system.n_particles, 3) or not np.isfinite(arr).all():
            raise DeckError(f"positions_d must be a finite ({scene.system.n_particles}, 3) array, got shape {arr.shape}")
        if (arr < 0).any() or (arr >= dv.box_edge_red).any():
            raise DeckError(f"positions_d must lie in [0, {dv.box_edge_red:.6g}) d (the box)")
        positions = [[_num(c) for c in row] for row in arr]

    context = {
        "positions": positions,
        "shear": scene.shear.rate_per_s > 0,
        "thermo_computes": thermo_computes,
        "version": __version__,
        "name": scene.name,
        "scene_hash": scene.content_hash(),
        "si": {
            "d": dv.d,
            "force_unit": dv.force_unit,
            "time_unit": dv.time_unit,
            "stress_unit": dv.stress_unit,
            "moment": dv.moment,
        },
        "atom_style": "hybrid sphere dipole" if scene.has_dipoles else "sphere",
        "newton": "on",
        "plugin_path": str(Path(plugin_path).resolve()) if use_plugin else None,
        "dipole_style": scene.dipole.style if scene.has_dipoles else None,
        "box_edge": _num(dv.box_edge_red),
        "n_particles": scene.system.n_particles,
        "seed": scene.system.seed,
        "insert_maxtry": 1000,
        "density": _num(6 / math.pi),  # unit mass; inertia plays no role in the overdamped kinetics
        "dipole_moment": _num(moment) if moment is not None else None,
        "magnetization": scene.field.magnetization,
        "pairs": pairs,
        "skin": _num(NEIGHBOR_SKIN_D),
        "shear_rate_si": scene.shear.rate_per_s,
        "shear_rate": _num(gdot_red),
        "dt": _num(dt_red),
        "integrator": "plugin" if use_plugin else "fix-move",
        "drag_rot": _num(1 / 3),
        "rotation": scene.kinetics.rotation,
        "pressure_computes": pressure_computes,
        "magnetic_virial_compute": scene.has_dipoles and scene.dipole.style == "point",
        # Contact diagnostics: the plugin's compute mr/contacts (global sums over all MPI
        # ranks, read by the Sampler); without the plugin, compute pair/local (this rank's
        # contacts only: one rank).
        "contacts_compute": contact_style if use_plugin else None,
        "contact_local": not use_plugin,
        "magnetic_energy_compute": DIPOLE_STYLES[scene.dipole.style] if scene.has_dipoles else None,
        # With the adaptive step the engine ends every run on a sample (thermo prints there)
        # and places dump frames itself; the standalone trailer restores the fixed cadence.
        "thermo_every": 0 if adaptive else sample_every,
        "dump_every": (DUMP_NEVER if adaptive else dump_every) if dump_every else 0,
        "standalone_thermo_every": sample_every if adaptive else None,
        "standalone_dump_every": dump_every if (adaptive and dump_every) else None,
        "dump_file": DUMP_FILE,
        # per-atom tangential contact virial halves in the dump (compute mr/contacts per-atom
        # output): the analysis needs dz Ft_x per atom, which stress/atom cannot hold
        "dump_contact_virial": bool(use_plugin and "tangential" in contributions),
    }
    env = _environment()
    body = env.get_template("scene.lmp.j2").render(**context, file_dir=None, standalone_run_steps=None)
    full = env.get_template("scene.lmp.j2").render(**context, file_dir=None, standalone_run_steps=run_commands(total_steps))
    assert full.startswith(body)
    return Deck(
        scene=scene,
        derived=dv,
        timestep=ts,
        body=body,
        trailer=full[len(body):],
        total_steps=total_steps,
        sample_every=sample_every,
        dump_every=dump_every,
        contributions=contributions,
        integrator=context["integrator"],
        plugin_path=context["plugin_path"],
        files=files,
        context=context,
        adaptive_timestep=adaptive,
        sample_interval_s=sample_every * ts.dt_s,
        every_steps=every_steps,
        dump_every_samples=dump_every // sample_every if dump_every else 0,
    )
