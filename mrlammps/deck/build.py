"""Scene -> LAMMPS deck. Python decides what the deck contains; templates/ holds the syntax.

A deck is the input script plus the files it reads (the van der Waals table). Everything
that reaches the script is a number computed here or a name chosen from a fixed set: no
user text is pasted into LAMMPS input (LAMMPS has a `shell` command).
"""

from __future__ import annotations

import hashlib
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mrlammps import __version__
from mrlammps.deck.errors import DeckError
from mrlammps.deck.physics.base import PLUGIN_MISSING, Contribution, lammps_number
from mrlammps.deck.physics.catalog import contributions
from mrlammps.deck.rendering import environment, macros
from mrlammps.model.derived import Derived, derive, in_field, moment_magnitude, sphere_moments_red
from mrlammps.model.packing import pack
from mrlammps.model.timestep import (
    TimestepChoice,
    choose_timestep,
    dipole_every_steps,
    timestep_problems,
)
from mrlammps.record.files import DECK_FILE, DUMP_FILE, PLUGIN_COPY
from mrlammps.record.rundir import claim_files
from mrlammps.scene.schema import Scene
from mrlammps.scene.sizes import SizeError
from mrlammps.scene.stages import Protocol, sample_grid_s

NEIGHBOR_SKIN_D = 0.1  # d; fastest of 0.05..0.8 at the base condition (bench/bench_neighbor.py)


TARGET_SAMPLES = 400


# dump `every` while no frame is due (adaptive step: the engine sets the frame's step itself).
DUMP_NEVER = 2**31 - 1


# LAMMPS refuses `run N` (and thermo/dump intervals) above 2^31 - 1 ("Invalid run command N
# value"): a longer standalone run is written as several run commands.
MAX_RUN_STEPS = 2**31 - 1


# Fewest samples in the averaging window that give a blocked standard error (results.MIN_BLOCKS).
MIN_WINDOW_SAMPLES = 8


# Oscillatory shear: stress samples per period (the sample interval divides the period, so the
# samples fall on the same phases in every cycle; 64 resolve the first harmonic and show the
# shape of a nonlinear Lissajous loop).
OSCILLATORY_SAMPLES_PER_PERIOD = 64


@dataclass(frozen=True)
class ResumePoint:
    """Where a continued run starts (mrlammps continue): the LAMMPS restart file beside the
    deck (``restart_file``, written at ``step``) and the sample and dump cadence of the run it
    continues, which the continued deck keeps (a new run.time_s would otherwise choose
    another)."""

    restart_file: str
    step: int
    sample_every: int
    dump_every_samples: int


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
    adaptive_timestep: bool = False  # dt adapted between samples (mrlammps.engine.stepping)
    sample_interval_s: float = 0.0  # simulated time between samples
    every_steps: int = 1  # K of pair mr/dipole (multiple time stepping)
    dump_every_samples: int = 0  # a dump frame every this many samples (0: no dump)
    physics: list[Contribution] = field(default_factory=list)  # the contributions, in deck order (mrlammps.deck.physics)
    resume: ResumePoint | None = None  # a continued run: it starts from this restart file
    # A staged run (scene.stages): each stage's reduced moment (None without moments) and its
    # reduced rate, beside the reference (the scene's [field] and [shear]) the body sets up.
    stage_moments_red: list[float | None] = field(default_factory=list)
    stage_rates_red: list[float] = field(default_factory=list)

    @property
    def protocol(self) -> Protocol:
        return Protocol(self.scene)

    def rate_command(self, rate_per_s: float) -> str:
        """The commands that shear the box at ``rate_per_s`` from here on (stress-controlled
        shear: each interval's rate), from the tilt reached."""
        return str(_runtime().stage_rate(_num(rate_per_s * self.derived.time_unit),
                                         self.context["integrator"] == "fix-move")).strip("\n")

    def stage_commands(self, index: int, previous: int | None) -> str:
        """The commands that switch the run to stage ``index`` from stage ``previous`` (None: from
        the reference the deck's body sets up, as at a run's start or after a restart file):
        the shear rate (fix deform again, from the tilt it has reached) and the moments, each
        only where it changes, so that a stage like the reference leaves the run untouched."""
        return stage_commands(self.context, self.stage_moments_red, self.stage_rates_red, index, previous)

    def log_append_command(self, path: str | Path) -> str:
        """The command that makes LAMMPS append its log to ``path`` (a continued run)."""
        return _runtime().log_append(quotable_path(path, "the log file"))

    def write_restart_command(self, path: str | Path) -> str:
        """The command that writes a LAMMPS restart file at ``path`` (a checkpoint)."""
        return _runtime().write_restart(quotable_path(path, "the checkpoint file"))

    @property
    def oscillatory(self) -> bool:
        return self.scene.shear.oscillatory

    def run_start_command(self) -> str:
        """Issued before every `run` of an oscillatory deck: fix deform's variable style
        restarts from the current tilt at each run, so its tilt increment is counted from the
        time the run starts (empty for steady shear)."""
        return _runtime().oscillation_run_start() if self.oscillatory else ""

    def timestep_command(self, dt_s: float) -> str:
        """The LAMMPS command that sets the time step to ``dt_s`` seconds (between runs)."""
        return _runtime().timestep(_num(dt_s / self.derived.time_unit))

    def stop_agreement_commands(self) -> str:
        """Commands defining compute mr_stop: the largest stop flag over all MPI ranks."""
        return _runtime().stop_agreement()

    def stop_flag_command(self, stop: bool) -> str:
        return _runtime().stop_flag(1 if stop else 0)

    def dump_at_command(self, step: int | None) -> str:
        """The commands that make the next dump frame fall on ``step`` (None: no frame due;
        runtime.lmp.j2 ``dump_every``: no compute is scheduled after a frame)."""
        return _runtime().dump_done(DUMP_NEVER) if step is None else _runtime().dump_every(int(step), DUMP_NEVER)

    def body_in(self, directory: str | Path) -> str:
        """``body`` with the files it reads and writes (vdW table, dump) named by their
        absolute paths in ``directory``, for running it from any working directory (the
        engine never changes the process's: unsafe with threads and notebooks)."""
        where = quotable_path(directory, "the run directory")
        return environment().get_template("scene.lmp.j2").render(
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

    def standalone_text(self) -> str:
        """``text`` for a deck that travels (`render`): the plugin loaded from its copy beside
        the deck (``PLUGIN_COPY``, by a path relative to the deck's directory, from which the
        deck runs as it reads its other files there too), no path of this machine in it."""
        if self.plugin_path is None:
            return self.text
        return environment().get_template("scene.lmp.j2").render(
            **{**self.context, "plugin_path": f"./{PLUGIN_COPY}", "plugin_beside": True}, file_dir=None,
            standalone_run_steps=run_commands(self.total_steps),
            standalone_stages=_standalone_stages(self.scene, self.timestep.dt_s, self.stage_moments_red,
                                                 self.stage_rates_red, self.context))

    def write_names(self, *, plugin_beside: bool = False) -> list[str]:
        """The names ``write`` writes: the script, the files it reads, the plugin's copy."""
        names = [DECK_FILE, *self.files]
        if plugin_beside and self.plugin_path is not None:
            names.append(PLUGIN_COPY)
        return names

    def write(self, directory: str | Path, *, plugin_beside: bool = False) -> Path:
        """The script and its files into ``directory``, each name claimed first in the
        directory's file list (record.rundir.claim_files: a user's file is never replaced);
        ``plugin_beside``: with a copy of the plugin library, loaded from there
        (``standalone_text``), so the directory runs on another machine with the same LAMMPS
        (a cluster node), without the user's cache."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        claim_files(directory, self.write_names(plugin_beside=plugin_beside))
        for name, content in self.files.items():
            (directory / name).write_text(content)
        path = directory / DECK_FILE
        if plugin_beside and self.plugin_path is not None:
            shutil.copyfile(self.plugin_path, directory / PLUGIN_COPY)
            path.write_text(self.standalone_text())
        else:
            path.write_text(self.text)
        return path


def _runtime():
    """Macros of templates/runtime.lmp.j2: the commands the engine issues between runs."""
    return macros("runtime.lmp.j2")


_num = lammps_number  # a float as LAMMPS reads it, with all its digits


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


def oscillatory_timestep(scene: Scene, ts: TimestepChoice) -> TimestepChoice:
    """Oscillatory shear: the time step shrunk so that a whole number of steps makes one
    sample interval (period / OSCILLATORY_SAMPLES_PER_PERIOD), hence a whole number per
    period. The bounds already use the peak rate (scene.Shear: rate_per_s = gamma0 omega)."""
    interval = scene.shear.period_s / OSCILLATORY_SAMPLES_PER_PERIOD
    dt = interval / max(1, math.ceil(interval / ts.dt_s - 1e-9))
    return TimestepChoice(dt_s=dt, bound_s=ts.bound_s, limited_by=ts.limited_by, bounds_s=ts.bounds_s)


def stage_commands(context: dict[str, Any], moments: list[float | None], rates: list[float], index: int,
                   previous: int | None) -> str:
    """Deck.stage_commands from the deck's template context and its stages' reduced moments
    and rates."""
    if not rates:
        return ""
    rate_before = float(context["shear_rate"]) if previous is None else rates[previous]
    moment_before = (None if context["dipole_moment"] is None else float(context["dipole_moment"])) \
        if previous is None else moments[previous]
    lines = []
    if rates[index] != rate_before and context["shear"]:
        lines.append(_runtime().stage_rate(_num(rates[index]), context["integrator"] == "fix-move"))
    moment = moments[index]
    if moment is not None and moment != moment_before:
        lines.append(_runtime().stage_moment(_num(moment)))
    return "\n".join(str(line).strip("\n") for line in lines)


# Stress-controlled shear: the control interval (a sample interval) at most this fraction of
# eta d^2 / F0. The controller's one-interval lag is stable below 2 eta / G; a structure of
# shear modulus G up to 20 F0 / d^2 (tens of kPa at the paper's conditions) is then resolved.
CONTROL_FRACTION = 0.1


def control_interval_s(scene: Scene, dv: Derived) -> float | None:
    """The longest sample interval of a stress-controlled run (engine.control), or None (not
    stress-controlled, or no moments: then the usual ~400 samples)."""
    if not scene.shear.stress_controlled or dv.F0 <= 0:
        return None
    return CONTROL_FRACTION * scene.fluid.viscosity_Pa_s * dv.d**2 / dv.F0


def control_problem(scene: Scene, dv: Derived, dt_s: float) -> str | None:
    """A stress-controlled scene whose run.sample_every_steps is longer than the controller's
    interval (control_interval_s), or None."""
    control = control_interval_s(scene, dv)
    if control is None or scene.run.sample_every_steps is None:
        return None
    longest = max(1, math.floor(control / dt_s))
    if scene.run.sample_every_steps <= longest:
        return None
    return (f"run.sample_every_steps = {scene.run.sample_every_steps}: with shear.mode = 'stress' the controller "
            f"needs a sample every {control:.3g} s at most (0.1 eta d^2 / F0, for its stability), {longest} steps of "
            f"{dt_s:.3g} s: allowed range [1, {longest}], or unset it")


def stage_sample_interval_s(scene: Scene) -> float:
    """A staged run's sample interval: the longest one of at most run.time_s / TARGET_SAMPLES
    that divides every stage's duration, so that every stage starts on a sample."""
    return sample_grid_s(scene, scene.run.time_s / TARGET_SAMPLES)


def staged_timestep(scene: Scene, ts: TimestepChoice) -> TimestepChoice:
    """A staged run: the time step shrunk so that a whole number of steps makes one sample
    interval (hence a whole number per stage)."""
    interval = stage_sample_interval_s(scene)
    dt = interval / max(1, math.ceil(interval / ts.dt_s - 1e-9))
    return TimestepChoice(dt_s=dt, bound_s=ts.bound_s, limited_by=ts.limited_by, bounds_s=ts.bounds_s)


def _stages(scene: Scene, dv: Derived, context: dict[str, Any]) -> tuple[list[float | None], list[float]]:
    """Each stage's reduced moment (in the reference's units: p scales with the moment m(H) of
    the stage's field; None without moments) and reduced shear rate."""
    protocol = Protocol(scene)
    if not protocol.staged:
        return [], []
    moments: list[float | None] = []
    for i in range(len(protocol.stages)):
        if context["dipole_moment"] is None:
            moments.append(None)
            continue
        H = protocol.field_of(i)
        moments.append(dv.moment_red() * moment_magnitude(in_field(scene, H)) / moment_magnitude(scene))
    rates = [protocol.rate_of(i) * dv.time_unit for i in range(len(protocol.stages))]
    return moments, rates


def _schedule(scene: Scene, dt_s: float, resume: ResumePoint | None = None) -> tuple[int, int, int]:
    """(total steps, steps between samples, steps between dump frames (0: none)) of a fixed dt;
    a continued run keeps the cadence of the run it continues (``resume``)."""
    total_steps = max(1, math.ceil(scene.run.time_s / dt_s - 1e-9))
    if resume is not None:
        return total_steps, resume.sample_every, resume.sample_every * resume.dump_every_samples
    sample_every = scene.run.sample_every_steps or max(1, total_steps // TARGET_SAMPLES)
    if scene.stages:  # dt divides the sample grid, which divides every stage (staged_timestep)
        sample_every = max(1, round(stage_sample_interval_s(scene) / dt_s))
    control = control_interval_s(scene, derive(scene))
    if control is not None:
        problem = control_problem(scene, derive(scene), dt_s)
        if problem:
            raise DeckError(problem)
        sample_every = max(1, min(sample_every, math.floor(control / dt_s)))
    if scene.shear.oscillatory:  # dt divides the sample interval (oscillatory_timestep)
        interval = scene.shear.period_s / OSCILLATORY_SAMPLES_PER_PERIOD
        sample_every = max(1, round(interval / dt_s))
    dump_every = 0
    if scene.run.dump_frames and scene.run.dump_every_samples:  # a cadence stated (a continued run's)
        dump_every = sample_every * scene.run.dump_every_samples
    elif scene.run.dump_frames:
        dump_every = max(sample_every, (total_steps // scene.run.dump_frames) // sample_every * sample_every)
    return total_steps, sample_every, dump_every


def _check_plugin(physics: list[Contribution], use_plugin: bool) -> None:
    """Refuse what needs the package plugin where it is absent (one message for the
    kinetics and dipoles), then whatever each contribution cannot do (contacts: the cap
    and the per-step spring need the plugin; the cap needs moments)."""
    missing = [need for c in physics for need in c.plugin_needs()]
    if not use_plugin and missing:
        raise DeckError(PLUGIN_MISSING + "; ".join(missing))
    for c in physics:
        c.check(use_plugin)


def _positions(scene: Scene, dv: Derived, positions_d) -> list[list[str]] | None:
    """Given initial positions (units of d) as LAMMPS numbers, after checking them."""
    if positions_d is None:
        return None

    arr = np.asarray(positions_d, dtype=float)
    if arr.shape != (scene.system.n_particles, 3) or not np.isfinite(arr).all():
        raise DeckError(f"positions_d must be a finite ({scene.system.n_particles}, 3) array, got shape {arr.shape}")
    lengths = np.array(dv.box_lengths_red)
    if (arr < 0).any() or (arr >= lengths).any():
        raise DeckError("positions_d must lie in the box, [0, " + ") x [0, ".join(f"{v:.6g}" for v in lengths) + ") d")
    return [[_num(c) for c in row] for row in arr]


def _spheres(scene: Scene, dv: Derived, positions_d) -> list[dict[str, Any]] | None:
    """A polydisperse scene's spheres for the deck (docs/model.md, "Polydispersity"): id, atom
    type (size class), position (given, or random insertion without overlap at the real
    diameters), diameter and moment in reduced units, all LAMMPS numbers. None for equal spheres."""
    sizes = scene.sizes
    if sizes is None:
        return None


    diam = sizes.diameters_m / dv.d
    if positions_d is None:
        try:
            pos = pack(diam, dv.box_edge_red, scene.system.seed)
        except SizeError as exc:
            raise DeckError(str(exc)) from None
    else:
        pos = np.asarray(positions_d, dtype=float)  # checked by _positions
    moments = sphere_moments_red(scene, dv) if scene.has_dipoles else None
    return [{"id": i + 1, "type": int(sizes.class_index[i]) + 1, "x": _num(pos[i, 0]), "y": _num(pos[i, 1]),
             "z": _num(pos[i, 2]), "diameter": _num(diam[i]),
             "dipole": None if moments is None else _num(moments[i])} for i in range(len(diam))]


# Template variables of a contribution that is absent from the scene.
_ABSENT = {
    "atom_style": "sphere",
    "dipole_style": None,
    "dipole_moment": None,
    "magnetic_virial_compute": False,
    "magnetic_energy_compute": None,
}


def quotable_path(path: str | Path, what: str) -> str:
    """``path`` made absolute, for the deck to paste inside double quotes (templates: the
    ``file`` macro, ``plugin load``): LAMMPS then takes spaces, ``$``, ``&``, ``#`` and ``'``
    literally (no variable substitution, comment or continuation inside quotes). A double
    quote or a line break would end the quoted word early: refused (DeckError)."""
    where = str(Path(path).resolve())
    if any(ch in where for ch in '"\n\r'):
        raise DeckError(f"{what} {where!r} contains a double quote or a line break, "
                        "which LAMMPS cannot take in a file name: choose another location")
    return where


def _context(scene: Scene, dv: Derived, ts: TimestepChoice, physics: list[Contribution], *, plugin_path,
             positions, spheres, adaptive: bool, sample_every: int, dump_every: int) -> dict[str, Any]:
    """Everything the template needs: the scene-wide part here, each contribution's own."""
    pressure_computes = [p for c in physics for p in c.pressure_computes()]
    context = {
        "positions": positions,
        "spheres": spheres,
        "n_types": 1 if scene.sizes is None else scene.sizes.n_classes,
        "shear": scene.shear.rate_per_s > 0,
        "stress_controlled": scene.shear.stress_controlled,
        "thermo_computes": ["c_pair_virial[5]"] + [f"c_{p['id']}[5]" for p in pressure_computes]
        + [t for c in physics for t in c.thermo_computes()],
        "version": __version__,
        "name": scene.name,
        "scene_hash": scene.content_hash(),
        "si": {"d": dv.d, "force_unit": dv.force_unit, "time_unit": dv.time_unit, "stress_unit": dv.stress_unit,
               "moment": dv.moment},
        "newton": "on",
        "plugin_path": quotable_path(plugin_path, "the plugin path") if plugin_path is not None else None,
        "plugin_beside": False,  # Deck.standalone_text: the plugin's copy beside the deck
        "box_edge": _num(dv.box_edge_red),
        "box_lengths": [_num(v) for v in dv.box_lengths_red],
        "box_aspect": list(scene.system.box_aspect) if scene.system.box_aspect is not None else None,
        "n_particles": scene.system.n_particles,
        "seed": scene.system.seed,
        "insert_maxtry": 1000,
        "density": _num(6 / math.pi),  # unit mass; inertia plays no role in the overdamped kinetics
        "magnetization": scene.field.magnetization,
        "pairs": [t.as_context() for c in physics for t in c.pair_terms()],
        "skin": _num(NEIGHBOR_SKIN_D),
        "shear_rate_si": scene.shear.rate_per_s,
        "shear_rate": _num(scene.shear.rate_per_s * dv.time_unit),
        "dt": _num(ts.dt_s / dv.time_unit),
        "pressure_computes": pressure_computes,
        # With the adaptive step the engine ends every run on a sample (thermo prints there)
        # and places dump frames itself; the standalone trailer restores the fixed cadence.
        "thermo_every": 0 if adaptive else sample_every,
        "dump_every": (DUMP_NEVER if adaptive else dump_every) if dump_every else 0,
        "standalone_thermo_every": sample_every if adaptive else None,
        "standalone_dump_every": dump_every if (adaptive and dump_every) else None,
        "dump_file": DUMP_FILE,
        "oscillation": _oscillation_context(scene, dv),
        "restart_file": None,  # a continued run reads its restart file instead of creating the spheres
        "restart_step": None,
        **_ABSENT,
    }
    for c in physics:
        context.update(c.context())
    return context


def _oscillation_context(scene: Scene, dv: Derived) -> dict[str, str] | None:
    """Numbers of the oscillatory deformation in reduced units (docs/model.md, "Oscillatory
    shear"): the xz tilt xz(t) = A sin(omega t) with A = gamma0 L_z, its rate at the middle of
    the current step, A omega cos(omega (t - dt/2)) (what moves the atoms during the step, so
    the affine displacement matches the tilt increment to (omega dt)^2 / 24), and the same
    rate per unit height (the flow gradient, for the no-plugin route's atom variables)."""
    shear = scene.shear
    if not shear.oscillatory:
        return None
    omega = shear.angular_frequency * dv.time_unit
    amplitude = float(shear.strain_amplitude) * dv.box_lengths_red[2]  # the tilt is gamma L_z
    return {
        "amplitude": _num(amplitude),
        "omega": _num(omega),
        "rate_amplitude": _num(amplitude * omega),
        "gradient_amplitude": _num(float(shear.strain_amplitude) * omega),
        "period": _num(shear.period_s / dv.time_unit),
        "gamma0": f"{float(shear.strain_amplitude):.6g}",
        "frequency_Hz": f"{float(shear.frequency_Hz):.6g}",
    }


def deck_problems(scene: Scene, dv: Derived | None = None, *, positions_given: bool = False) -> list[str]:
    """What a valid scene asks that no deck can run, one line each (what `validate` adds to
    the schema's checks, and build_deck refuses): no force at all (the spheres, inserted
    without overlap, would never move; given positions may overlap and push), contacts too
    soft for the magnetic forces (model.timestep.timestep_problems), more steps than can
    ever run."""
    dv = dv or derive(scene)
    problems = timestep_problems(scene, dv, forceless_ok=positions_given)
    if problems:
        return problems
    ts = choose_timestep(scene, dv)
    problem = control_problem(scene, dv, ts.dt_s)
    if problem:
        problems.append(problem)
    steps = scene.run.time_s / ts.dt_s
    if not math.isfinite(steps) or steps > MAX_TOTAL_STEPS:
        problems.append(
            f"run.time_s = {scene.run.time_s:g} s at the time step {ts.dt_s:.3g} s (set by {ts.limited_by}) is "
            f"{steps:.3g} steps, more than {MAX_TOTAL_STEPS:.0e}: shorten run.time_s or change what sets the step")
    return problems


def sampling_problems(scene: Scene, dv: Derived | None = None, min_samples: int = MIN_WINDOW_SAMPLES) -> list[str]:
    """What `run` and `render` refuse of the scene's sampling before anything runs, one line
    each (check_sampling on the deck's own time step and schedule): a run shorter than one time
    step, an averaging window of fewer than ``min_samples`` samples. Empty if the scene has
    deck_problems (those come first)."""
    dv = dv or derive(scene)
    if deck_problems(scene, dv):
        return []
    ts = choose_timestep(scene, dv)
    if scene.shear.oscillatory:
        ts = oscillatory_timestep(scene, ts)
    if scene.stages:
        ts = staged_timestep(scene, ts)
    try:
        total_steps, sample_every, _ = _schedule(scene, ts.dt_s)
        check_sampling(scene, ts.dt_s, total_steps, sample_every, min_samples)
    except DeckError as exc:
        return [str(exc)]
    return []


# More steps than this are refused: ~3 years at 1e5 steps/s (and past 2^63, not even countable).
MAX_TOTAL_STEPS = 1e13


def build_deck(scene: Scene, plugin_path: str | Path | None, positions_d=None, *,
               resume: ResumePoint | None = None) -> Deck:
    """Render the deck for ``scene``. ``plugin_path`` is the compiled package plugin, or None
    where it cannot be built (then only what plain LAMMPS can do correctly is allowed).
    File names in the deck are relative: LAMMPS runs in the directory the deck is written to.
    ``positions_d``: optional (N, 3) initial positions in units of d, inside the box
    [0, L)^3, instead of random insertion (tests, prepared configurations). ``resume``: a
    continued run, which reads the box and the spheres from its restart file instead."""
    dv = derive(scene)
    problems = deck_problems(scene, dv, positions_given=positions_d is not None)
    if problems:
        raise DeckError("; ".join(problems))
    ts = choose_timestep(scene, dv)
    if scene.shear.oscillatory:
        ts = oscillatory_timestep(scene, ts)
    if scene.stages:
        ts = staged_timestep(scene, ts)
    total_steps, sample_every, dump_every = _schedule(scene, ts.dt_s, resume)
    use_plugin = plugin_path is not None
    # The adaptive step resets dt between runs, which LAMMPS's fix move (the no-plugin route) refuses.
    adaptive = scene.run.timestep_s == "auto" and scene.run.adaptive_timestep and use_plugin
    every_steps = dipole_every_steps(scene, dv)
    physics = contributions(scene, dv, every_steps, use_plugin)
    _check_plugin(physics, use_plugin)
    positions = _positions(scene, dv, positions_d)
    spheres = _spheres(scene, dv, positions_d)
    context = _context(scene, dv, ts, physics, plugin_path=plugin_path, positions=None if spheres else positions,
                       spheres=spheres, adaptive=adaptive, sample_every=sample_every, dump_every=dump_every)
    if resume is not None:
        context.update(restart_file=resume.restart_file, restart_step=int(resume.step))
        files_read = {name for c in physics for name in c.files()}
        if resume.restart_file in files_read:  # pragma: no cover - names are the package's own
            raise DeckError(f"the restart file {resume.restart_file} clashes with a file of the deck")
    stage_moments, stage_rates = _stages(scene, dv, context)
    template = environment().get_template("scene.lmp.j2")
    body = template.render(**context, file_dir=None, standalone_run_steps=None)
    standalone = _standalone_stages(scene, ts.dt_s, stage_moments, stage_rates, context)
    full = template.render(**context, file_dir=None, standalone_run_steps=run_commands(total_steps),
                           standalone_stages=standalone)
    assert full.startswith(body)
    files = {name: text for c in physics for name, text in c.files().items()}
    return Deck(
        scene=scene,
        derived=dv,
        timestep=ts,
        body=body,
        trailer=full[len(body):],
        total_steps=total_steps,
        sample_every=sample_every,
        dump_every=dump_every,
        contributions=[label for c in physics for label in c.labels],
        integrator=context["integrator"],
        plugin_path=context["plugin_path"],
        files=files,
        context=context,
        adaptive_timestep=adaptive,
        sample_interval_s=sample_every * ts.dt_s,
        every_steps=every_steps,
        dump_every_samples=dump_every // sample_every if dump_every else 0,
        physics=physics,
        resume=resume,
        stage_moments_red=stage_moments,
        stage_rates_red=stage_rates,
    )


def _standalone_stages(scene: Scene, dt_s: float, moments, rates, context) -> list[dict[str, Any]] | None:
    """The standalone trailer of a staged deck: each stage's commands and its run commands."""
    if not rates:
        return None
    out, previous = [], None
    for i, stage in enumerate(scene.stages):
        out.append({"index": i, "duration_s": f"{stage.duration_s:g}", "commands": stage_commands(context, moments, rates, i, previous),
                    "runs": run_commands(max(1, round(stage.duration_s / dt_s)))})
        previous = i
    return out
