"""A scene: one condition of the Pei et al. 2020 model (docs/model.md), validated.

SI units at the interface; each field's unit is in its name or docstring. A scene is built
in Python or loaded from TOML; unknown keys are rejected, every error names the field, the
value and the allowed range, and choices that the package does not implement yet are
refused instead of being silently ignored.
"""

from __future__ import annotations

import hashlib
import json
import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from mrlammps.scene.sizes import SizeError, box_edge_m, csv_digest, sizes_of
from mrlammps.scene.stages import Stage, stage_problems
from mrlammps.scene.tables import table_digest, table_problems

# A magnetization or field below this (A/m) but above 0 gives moments whose forces underflow
# (F0 ~ M^2 d^2): refused, 0 means none.
MIN_MAGNETIZATION_A_PER_M = 1.0


# Random sequential insertion jams near 38 vol%; LAMMPS's `create_atoms random overlap`
# gives up well before that. Above this a scene cannot be built by insertion.
MAX_INSERTABLE_VOLUME_FRACTION = 0.30


PRESETS: dict[str, dict[str, Any]] = {
    # docs/model.md, "Conditions studied in the paper": Table 1 of the paper.
    "general-coarse": {
        "diameter_m": 300e-9,
        "youngs_modulus_Pa": 1e9,
        "poisson_ratio": 0.25,
        "saturation_magnetization_A_per_m": 200e3,
    },
    "Fe3O4@SiO2": {
        "diameter_m": 280e-9,
        "youngs_modulus_Pa": 70e9,
        "poisson_ratio": 0.17,
        "saturation_magnetization_A_per_m": 200e3,
    },
}


PRESET_FRICTION = {"general-coarse": 0.27, "Fe3O4@SiO2": 0.227}


class _Section(BaseModel):
    # strict: TOML has real numbers and booleans, so "60", "0.5", "off" or true for a number
    # are mistakes, not values to coerce (an integer is still accepted for a float field).
    # no NaN or infinity: a number a scene gives is a finite number.
    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False, strict=True,
                              allow_inf_nan=False)


# Size classes of a lognormal or long list (atom types; one van der Waals table per pair of
# classes): 5 classes are 15 tables; at sigma_g = 1.2 truncated at 3 sigma each class spans
# 22 % in d, so a sphere's diameter is within 11 % of its class's (docs/model.md, "Polydispersity").
DEFAULT_SIZE_CLASSES = 5


DEFAULT_TRUNCATION_SIGMAS = 3.0


MAX_SIZE_CLASSES = 12


_Diameter = Annotated[float, Field(gt=1e-9, le=1e-4)]


class SizeDistribution(_Section):
    """Polydisperse spheres (docs/model.md, "Polydispersity"): each sphere's diameter from a
    truncated log-normal, a two-size mix, or a given list (inline or a CSV with one column
    ``diameter_m``). Drawn from system.seed."""

    kind: Literal["lognormal", "bidisperse", "list"] = Field(description="lognormal, bidisperse or list")
    median_diameter_m: float | None = Field(None, gt=1e-9, le=1e-4, description="lognormal: median diameter, m")
    geometric_std: float | None = Field(
        None, ge=1.0, le=3.0, description="lognormal: geometric standard deviation sigma_g = exp(std ln d), >= 1"
    )
    truncation_sigmas: float | None = Field(
        None, ge=1.0, le=5.0,
        description=f"lognormal: keep median * sigma_g^(+-t) (default {DEFAULT_TRUNCATION_SIGMAS:g})",
    )
    size_classes: int | None = Field(
        None, ge=1, le=MAX_SIZE_CLASSES,
        description=f"lognormal, list: size classes of the van der Waals tables (default {DEFAULT_SIZE_CLASSES})",
    )
    diameters_m: list[_Diameter] | None = Field(
        None, min_length=1, max_length=2_000_000,
        description="bidisperse: the two diameters, m; list: one diameter per sphere, m",
    )
    number_fractions: list[float] | None = Field(
        None, min_length=2, max_length=2, description="bidisperse: number fractions of the two sizes (sum 1)"
    )
    diameters_csv: str | None = Field(
        None, min_length=1, max_length=4096,
        description="list: CSV with one column diameter_m, one row per sphere (relative: to the scene file)",
    )

    @model_validator(mode="after")
    def _kind_parameters(self) -> "SizeDistribution":
        allowed = {
            "lognormal": {"median_diameter_m", "geometric_std", "truncation_sigmas", "size_classes"},
            "bidisperse": {"diameters_m", "number_fractions"},
            "list": {"diameters_m", "diameters_csv", "size_classes"},
        }[self.kind]
        problems = [
            f"{name} = {getattr(self, name)!r} applies only to another kind (now {self.kind!r}); remove it"
            for name in type(self).model_fields if name != "kind" and getattr(self, name) is not None
            and name not in allowed
        ]
        required = {"lognormal": ["median_diameter_m", "geometric_std"],
                    "bidisperse": ["diameters_m", "number_fractions"]}.get(self.kind, [])
        problems += [f"{name} is required for kind = {self.kind!r}" for name in required
                     if getattr(self, name) is None]
        if self.kind == "bidisperse":
            if self.diameters_m is not None and len(self.diameters_m) != 2:
                problems.append(f"diameters_m: bidisperse needs exactly 2 diameters, got {len(self.diameters_m)}")
            elif self.diameters_m is not None and self.diameters_m[0] == self.diameters_m[1]:
                problems.append("diameters_m: the two diameters are equal; use material.diameter_m")
            fr = self.number_fractions
            if fr is not None:
                if not all(0.0 < f < 1.0 for f in fr):
                    problems.append(f"number_fractions = {fr!r}: each must be in (0, 1)")
                elif abs(sum(fr) - 1.0) > 1e-6:
                    problems.append(f"number_fractions = {fr!r} sum to {sum(fr):.6g}; allowed: sum 1 (within 1e-6)")
        if self.kind == "list" and (self.diameters_m is None) == (self.diameters_csv is None):
            problems.append("kind = 'list' needs exactly one of diameters_m (inline) or diameters_csv (a file)")
        if problems:
            raise ValueError("\n".join(problems))
        return self

    @property
    def truncation(self) -> float:
        return DEFAULT_TRUNCATION_SIGMAS if self.truncation_sigmas is None else self.truncation_sigmas

    @property
    def classes(self) -> int:
        return DEFAULT_SIZE_CLASSES if self.size_classes is None else self.size_classes


class Material(_Section):
    """The spheres (docs/model.md, "Forces")."""

    preset: Literal["general-coarse", "Fe3O4@SiO2"] | None = Field(
        None, description="fill unset material fields from a paper material (docs/model.md, Conditions studied in the paper)"
    )
    diameter_m: float = Field(300e-9, gt=1e-9, le=1e-4, description="sphere diameter d, m")
    youngs_modulus_Pa: float = Field(1e9, gt=1e6, le=1e12, description="asperity Young modulus E, Pa")
    poisson_ratio: float = Field(0.25, ge=0.0, lt=0.5, description="asperity Poisson ratio nu")
    asperity_height_d: float = Field(
        0.01, ge=1e-4, le=0.2, description="asperity height h in units of d (paper: 1e-3..1e-1)"
    )
    saturation_magnetization_A_per_m: float = Field(
        200e3, ge=0.0, le=2e6, description="saturation magnetization Ms, A/m (0: no moments, else at least 1)"
    )
    hamaker_J: float = Field(3e-20, ge=0.0, le=1e-18, description="Hamaker constant A, J (0: no vdW)")
    # Only the inertial rotation uses a mass (kinetics.rotation = "inertial"): the overdamped
    # kinetics has none. No default, so that no run turns with a density nobody chose.
    density_kg_per_m3: float | None = Field(
        None, ge=500.0, le=25000.0,
        description="sphere density, kg/m^3 (carbonyl iron 7870, magnetite 5200), for kinetics.rotation = 'inertial'",
    )
    size_distribution: SizeDistribution | None = Field(
        None, description="polydisperse spheres (docs/model.md, Polydispersity); unset: all of diameter_m"
    )

    @field_validator("saturation_magnetization_A_per_m")
    @classmethod
    def _zero_or_magnetic(cls, v: float) -> float:
        if 0 < v < MIN_MAGNETIZATION_A_PER_M:
            raise ValueError(f"allowed: 0 (no moments) or [{MIN_MAGNETIZATION_A_PER_M:g}, 2e6] A/m (below, the "
                             "moments' forces underflow to nothing)")
        return v

    @model_validator(mode="before")
    @classmethod
    def _apply_preset(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("size_distribution") is not None and "diameter_m" in data:
            raise ValueError(
                "material.diameter_m applies only to equal spheres; with material.size_distribution the diameters "
                "come from the distribution: remove one of them"
            )
        if isinstance(data, dict) and data.get("preset") in PRESETS:
            merged = dict(PRESETS[data["preset"]])
            if data.get("size_distribution") is not None:
                merged.pop("diameter_m")  # the distribution gives the diameters
            merged.update(data)
            return merged
        return data


# Rolling / twisting spring stiffness when not given, as a multiple of the Mindlin
# coefficient k_t times d (see Friction). 0.1 keeps the elastic rolling angle at the limit
# below ~1e-3 rad at the paper's contact loads (near-rigid stick) while its time-step bound
# (model.timestep_bounds) stays above the contact bound for E <= 70 GPa.
DEFAULT_RESISTANCE_STIFFNESS = 0.1


class Friction(_Section):
    """Tangential contact friction, and optional rolling and twisting resistance (docs/model.md,
    "Rolling and twisting resistance"; LAMMPS pair granular's `rolling sds` and `twisting sds|marshall` models).

    Rolling: the relative rolling displacement xi_r = integral of R_eff (omega_i - omega_j) x n
    dt (R_eff = d/4) loads a spring k_roll = rolling_stiffness * k_t * d; the torque on i is
    R_eff n x F_r with F_r = -k_roll xi_r clipped at rolling_mu |F_n|, i.e. a resisting torque
    k_roll R_eff^2 theta_rel up to rolling_mu R_eff |F_n|. Twisting (sds): the twist angle
    theta_t = integral of (omega_i - omega_j).n dt gives a torque k_tw theta_t along n with
    k_tw = twisting_stiffness * k_t * d * R_eff^2, clipped at twisting_mu R_eff |F_n|.
    Twisting (marshall): LAMMPS derives it from the Mindlin spring and mu with the contact
    radius a: k_tw = k_t a^2 / 2, clipped at (2/3) mu a |F_n|. No damping (overdamped)."""

    mu: float = Field(0.27, ge=0.0, le=10.0, description="Coulomb friction coefficient (paper: 0.2..3.75)")
    spring: Literal["accumulated", "per-step"] = Field(
        "accumulated",
        description="tangential spring acts on the displacement accumulated since contact "
        "(Cundall-Strack) or, the paper's literal reading, on each step's increment",
    )
    rolling_mu: float = Field(
        0.0, ge=0.0, le=10.0,
        description="rolling resistance coefficient: torque clipped at rolling_mu R_eff |F_n| (0: none)",
    )
    rolling_stiffness: float | None = Field(
        None, gt=0.0, le=100.0,
        description=f"rolling spring k_roll / (k_t d), k_t the Mindlin coefficient (default {DEFAULT_RESISTANCE_STIFFNESS})",
    )
    twisting: Literal["none", "sds", "marshall"] = Field(
        "none", description="twisting resistance: none, sds (twisting_mu, twisting_stiffness) or marshall (from k_t, mu)"
    )
    twisting_mu: float = Field(
        0.0, ge=0.0, le=10.0, description="sds twisting coefficient: torque clipped at twisting_mu R_eff |F_n|"
    )
    twisting_stiffness: float | None = Field(
        None, gt=0.0, le=100.0,
        description=f"sds twisting spring k_tw / (k_t d R_eff^2) (default {DEFAULT_RESISTANCE_STIFFNESS})",
    )

    @model_validator(mode="after")
    def _resistance_parameters(self) -> "Friction":
        problems = []
        if self.rolling_stiffness is not None and self.rolling_mu == 0:
            problems.append(
                f"friction.rolling_stiffness = {self.rolling_stiffness!r} applies only with rolling "
                "resistance: set friction.rolling_mu > 0 or remove it"
            )
        if self.twisting == "sds" and self.twisting_mu == 0:
            problems.append("friction.twisting = 'sds' needs friction.twisting_mu > 0 (allowed: (0, 10])")
        if self.twisting != "sds":
            for name in ("twisting_mu", "twisting_stiffness"):
                given = getattr(self, name)
                if given is not None and given != 0:
                    problems.append(
                        f"friction.{name} = {given!r} applies only to friction.twisting = 'sds' (now "
                        f"{self.twisting!r}); remove it or select that option"
                    )
        if self.twisting == "marshall" and self.mu == 0:
            problems.append(
                "friction.twisting = 'marshall' takes its stiffness and limit from the Mindlin spring "
                "and mu, which are absent at friction.mu = 0: use twisting = 'sds' or mu > 0"
            )
        if self.spring == "per-step" and self.has_resistance:
            problems.append(
                "friction.rolling_mu / friction.twisting need LAMMPS pair granular; friction.spring = "
                "'per-step' uses the package pair mr/contact, which has no rolling or twisting model"
            )
        if problems:
            raise ValueError("\n".join(problems))
        return self

    @property
    def has_resistance(self) -> bool:
        """Rolling or twisting resistance is on."""
        return self.rolling_mu > 0 or self.twisting != "none"

    @property
    def rolling_stiffness_ratio(self) -> float:
        return DEFAULT_RESISTANCE_STIFFNESS if self.rolling_stiffness is None else self.rolling_stiffness

    @property
    def twisting_stiffness_ratio(self) -> float:
        return DEFAULT_RESISTANCE_STIFFNESS if self.twisting_stiffness is None else self.twisting_stiffness


class FieldSpec(_Section):
    """The external field and the magnetization law (docs/model.md, "Magnetization laws")."""

    H_kA_per_m: float = Field(
        34.0, ge=0.0, le=5000.0, description="external field H along z, kA/m (0: none, else at least 0.001)"
    )

    @field_validator("H_kA_per_m")
    @classmethod
    def _zero_or_field(cls, v: float) -> float:
        if 0 < v < MIN_MAGNETIZATION_A_PER_M / 1e3:
            raise ValueError(f"allowed: 0 (no field) or [{MIN_MAGNETIZATION_A_PER_M / 1e3:g}, 5000] kA/m (below, the "
                             "moments' forces underflow to nothing)")
        return v
    magnetization: Literal["saturated", "langevin", "linear", "frohlich-kennelly", "table"] = Field(
        "saturated", description="law giving the moment from the field"
    )
    multibody_correction: bool = Field(
        True, description="multiply dipole pair forces by c_m(r, theta) for r <= 1.5 d"
    )
    mutual_induction: bool = Field(False, description="moments follow the total local field")
    # Parameters of one law each (mrlammps/model/magnetization.py). Unset (None) means the law's
    # default where it has one; a parameter given for a law that is not selected is refused.
    magnetic_diameter_m: float | None = Field(
        None, ge=1e-9, le=1e-4, description="langevin: diameter of the magnetic volume V_m, m (default: the particle's)"
    )
    temperature_K: float | None = Field(None, gt=0.0, le=2000.0, description="langevin: temperature T, K (default 298)")
    particle_permeability: float | None = Field(
        None, gt=1.0, le=1e6, description="linear: relative permeability of the spheres mu_p (required)"
    )
    fluid_permeability: float | None = Field(
        None, gt=0.0, le=1e3, description="linear: relative permeability of the carrier liquid mu_f (default 1)"
    )
    initial_susceptibility: float | None = Field(
        None, gt=0.0, le=1e6, description="frohlich-kennelly: initial susceptibility chi0 (required)"
    )
    magnetization_table: str | None = Field(
        None, min_length=1, max_length=4096,
        description="table: CSV of a measured M(H), columns H_A_per_m, M_A_per_m (required; a relative "
        "path is relative to the scene file)",
    )
    induction_every_steps: int | None = Field(
        None, ge=1, le=10**7, description="mutual induction: steps between moment refreshes (default 10)"
    )
    induction_tolerance: float | None = Field(
        None, gt=0.0, le=1e-2, description="mutual induction: max relative moment change to stop (default 1e-8)"
    )

    @model_validator(mode="after")
    def _law_parameters(self) -> "FieldSpec":
        owners = {
            "magnetic_diameter_m": ("magnetization", "langevin"),
            "temperature_K": ("magnetization", "langevin"),
            "particle_permeability": ("magnetization", "linear"),
            "fluid_permeability": ("magnetization", "linear"),
            "initial_susceptibility": ("magnetization", "frohlich-kennelly"),
            "magnetization_table": ("magnetization", "table"),
            "induction_every_steps": ("mutual_induction", True),
            "induction_tolerance": ("mutual_induction", True),
        }
        problems = []
        for name, (switch, value) in owners.items():
            given = getattr(self, name)
            if given is not None and getattr(self, switch) != value:
                problems.append(
                    f"field.{name} = {given!r} applies only to field.{switch} = {value!r} (now "
                    f"{getattr(self, switch)!r}); remove it or select that option"
                )
        required = {"linear": ["particle_permeability"], "frohlich-kennelly": ["initial_susceptibility"],
                    "table": ["magnetization_table"]}
        for name in required.get(self.magnetization, []):
            if getattr(self, name) is None:
                problems.append(f"field.{name} is required for field.magnetization = {self.magnetization!r}")
        mu_f = 1.0 if self.fluid_permeability is None else self.fluid_permeability
        if self.magnetization == "linear" and self.particle_permeability is not None and self.particle_permeability <= mu_f:
            problems.append(
                f"field.particle_permeability = {self.particle_permeability!r} must exceed "
                f"field.fluid_permeability = {mu_f!r} (magnetizable spheres: beta > 0)"
            )
        if self.magnetization == "table" and self.magnetization_table is not None:

            problems += table_problems(self.magnetization_table, self.H_kA_per_m * 1e3)
        if problems:
            raise ValueError("\n".join(problems))
        return self


class Fluid(_Section):
    viscosity_Pa_s: float = Field(0.1, gt=1e-5, le=1e3, description="carrier liquid viscosity eta, Pa s")


# Oscillatory shear (docs/model.md, "Oscillatory shear"): the largest strain amplitude taken.
# Beyond a few strain units a "cycle" is a long steady-shear reversal rather than an
# oscillation test; the box flips (strain 0.5) are handled, so this is a sanity bound only.
MAX_STRAIN_AMPLITUDE = 10.0


MAX_SHEAR_RATE_PER_S = 1e5


class Shear(_Section):
    """Simple shear, flow x, gradient z: steady (``rate_per_s``) or oscillatory,
    strain gamma(t) = strain_amplitude sin(2 pi frequency_Hz t), whose peak rate
    gamma0 * 2 pi f then *is* ``rate_per_s`` (set from them; see _oscillation)."""

    mode: Literal["steady", "oscillatory", "stress"] = Field(
        "steady", description="steady: constant rate_per_s; oscillatory: gamma0 sin(omega t); stress: the shear "
        "stress stress_Pa imposed (creep), the rate set by a controller, at most rate_per_s"
    )
    rate_per_s: float = Field(100.0, ge=0.0, le=MAX_SHEAR_RATE_PER_S,
                              description="shear rate gdot, 1/s (flow x, gradient z); oscillatory: the peak rate")
    strain_amplitude: float | None = Field(
        None, gt=0.0, le=MAX_STRAIN_AMPLITUDE, description="oscillatory: strain amplitude gamma0 (required)"
    )
    frequency_Hz: float | None = Field(
        None, gt=0.0, le=1e5, description="oscillatory: frequency f, Hz (omega = 2 pi f; required)"
    )
    periods: int | None = Field(
        None, ge=1, le=100_000, description="oscillatory: run length in periods (sets run.time_s = periods / f)"
    )
    stress_Pa: float | None = Field(
        None, ge=0.0, le=1e6, description="stress: the imposed shear stress, Pa (required in that mode)"
    )

    @model_validator(mode="before")
    @classmethod
    def _oscillation(cls, data: Any) -> Any:
        # In oscillatory mode the rate is not a free field: it is the peak rate gamma0 omega,
        # so that everything that reads shear.rate_per_s (time-step bounds, the viscous force
        # scale, tables) sees the largest rate of the cycle. A given value is replaced (the
        # bundled default scene carries rate_per_s = 100); the run's notes say so.
        if isinstance(data, dict) and data.get("mode") == "oscillatory":
            amp, freq = data.get("strain_amplitude"), data.get("frequency_Hz")
            if all(isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in (amp, freq)):
                peak = float(amp) * 2 * math.pi * float(freq)
                if peak <= MAX_SHEAR_RATE_PER_S:
                    data = {**data, "rate_per_s": peak}
        return data

    @model_validator(mode="after")
    def _mode_parameters(self) -> "Shear":
        problems = []
        names = ("strain_amplitude", "frequency_Hz", "periods")
        if self.mode != "stress" and self.stress_Pa is not None:
            problems.append(f"shear.stress_Pa = {self.stress_Pa!r} applies only to shear.mode = 'stress' (now "
                            f"{self.mode!r}); remove it or select that mode")
        if self.mode != "oscillatory":
            for name in names:
                if getattr(self, name) is not None:
                    problems.append(f"shear.{name} = {getattr(self, name)!r} applies only to shear.mode = "
                                    f"'oscillatory' (now {self.mode!r}); remove it or select that mode")
            if self.mode == "stress" and self.stress_Pa is None:
                problems.append("shear.stress_Pa is required for shear.mode = 'stress' (the imposed shear stress, "
                                "Pa; allowed range [0, 1e6])")
            if self.mode == "stress" and self.rate_per_s <= 0:
                problems.append("shear.rate_per_s = 0: with shear.mode = 'stress' it is the largest rate the "
                                "controller may set (it sets the time step); allowed range (0, 1e5] 1/s")
        else:
            for name in names[:2]:
                if getattr(self, name) is None:
                    problems.append(f"shear.{name} is required for shear.mode = 'oscillatory'")
            if not problems and self.strain_amplitude * self.angular_frequency > MAX_SHEAR_RATE_PER_S:
                problems.append(
                    f"shear.strain_amplitude x 2 pi shear.frequency_Hz = peak rate "
                    f"{self.strain_amplitude * self.angular_frequency:.4g} 1/s exceeds {MAX_SHEAR_RATE_PER_S:g} 1/s: "
                    "lower the amplitude or the frequency"
                )
        if problems:
            raise ValueError("\n".join(problems))
        return self

    @property
    def oscillatory(self) -> bool:
        return self.mode == "oscillatory"

    @property
    def stress_controlled(self) -> bool:
        return self.mode == "stress"

    @property
    def angular_frequency(self) -> float:
        """omega = 2 pi f, rad/s (oscillatory mode)."""
        return 2 * math.pi * float(self.frequency_Hz)

    @property
    def period_s(self) -> float:
        return 1.0 / float(self.frequency_Hz)

    def strain_at(self, time_s: float) -> float:
        """The imposed strain at time t: gdot t (steady) or gamma0 sin(omega t)."""
        if self.oscillatory:
            return float(self.strain_amplitude) * math.sin(self.angular_frequency * time_s)
        return self.rate_per_s * time_s

    def rate_at(self, time_s: float) -> float:
        """The imposed shear rate at time t, 1/s: gdot, or gamma0 omega cos(omega t)."""
        if self.oscillatory:
            return float(self.strain_amplitude) * self.angular_frequency * math.cos(self.angular_frequency * time_s)
        return self.rate_per_s

    def strain_increment(self, time_s: float, dt_s: float) -> float:
        """The strain the box gained in the step of length dt_s that ended at time_s (the
        tilt increment the forces of that step did not see; docs/lammps-notes.md, the one-step lag)."""
        if not self.oscillatory:
            return self.rate_per_s * dt_s
        return self.strain_at(time_s) - self.strain_at(time_s - dt_s)


class System(_Section):
    volume_fraction: float = Field(
        0.10, gt=0.0, le=MAX_INSERTABLE_VOLUME_FRACTION,
        description="particle volume fraction phi (above 0.3 random insertion without overlap cannot place the spheres)"
    )
    n_particles: int = Field(2000, ge=2, le=2_000_000, description="number of spheres N")
    seed: int = Field(12345, ge=1, le=900_000_000, description="random seed for the initial placement")
    # An elongated box (issue #26 item 5): the edges in the ratio x : y : z (flow, vorticity,
    # gradient = field), the volume N V_p / phi unchanged; unset: the cube.
    box_aspect: list[float] | None = Field(
        None, description="box edges in the ratio [x, y, z] (each 0.25-8, longest / shortest <= 8), "
        "the volume unchanged; unset: a cube"
    )

    @field_validator("box_aspect")
    @classmethod
    def _aspect_range(cls, v: list[float] | None) -> list[float] | None:
        if v is None:
            return v
        if len(v) != 3:
            raise ValueError(f"three ratios [x, y, z], got {len(v)}: {list(v)}")
        if not all(math.isfinite(a) and 0.25 <= a <= 8.0 for a in v):
            raise ValueError(f"each ratio must lie in [0.25, 8], got {list(v)}")
        if max(v) / min(v) > 8.0:
            raise ValueError(f"the longest edge may be at most 8x the shortest, got {list(v)}")
        return v

    def box_lengths_d(self) -> tuple[float, float, float]:
        """The box edges (x, y, z) of equal spheres of diameter d, in d: the cube of volume
        N (pi/6) d^3 / phi, stretched to ``box_aspect`` at the same volume."""
        edge = (self.n_particles * math.pi / 6 / self.volume_fraction) ** (1 / 3)
        if self.box_aspect is None:
            return (edge, edge, edge)
        scale = edge / math.prod(self.box_aspect) ** (1 / 3)
        return tuple(a * scale for a in self.box_aspect)


class Dipole(_Section):
    """How the dipole-dipole interaction is evaluated."""

    style: Literal["point", "cut", "sf"] = Field(
        "point",
        description="point: exact point-dipole force (package plugin, supports c_m); "
        "cut: LAMMPS lj/cut/dipole/cut (exact inside the cut-off, no c_m); "
        "sf: LAMMPS lj/sf/dipole/sf (shifted force, smooth at the cut-off, no c_m)",
    )
    cutoff_d: float = Field(4.0, ge=1.5, le=20.0, description="dipole cut-off, in units of d")
    every_steps: int | Literal["auto"] = Field(
        "auto",
        description="multiple time stepping: evaluate the dipole forces every K steps and reuse "
        'them (with their virial) in between; point style only (1: every step; "auto": '
        "K = 8 for the point style where the dipolar-motion bound allows it, else 1)",
    )

    @field_validator("every_steps")
    @classmethod
    def _every_steps_range(cls, v: int | str) -> int | str:
        if v != "auto" and not (1 <= int(v) <= 100):
            raise ValueError(f'must be "auto" or an integer in [1, 100], got {v!r}')
        return v

    @model_validator(mode="after")
    def _every_steps_point_only(self) -> "Dipole":
        if self.every_steps not in (1, "auto") and self.style != "point":
            raise ValueError(
                f"dipole.every_steps = {self.every_steps} (multiple time stepping) needs the package "
                f"pair mr/dipole, dipole.style = 'point'; the native LAMMPS style {self.style!r} "
                "evaluates every step: set dipole.every_steps = 1 or dipole.style = 'point'"
            )
        return self


class Kinetics(_Section):
    """Overdamped kinetics (docs/model.md, "Kinetics and rotation")."""

    rotation: Literal["overdamped", "none", "inertial"] = Field(
        "overdamped", description="overdamped: omega = gdot/2 y + T/xi_r; none: spheres never rotate; inertial: "
        "I d omega/dt = T with the sphere's moment of inertia and no rotational drag (material.density_kg_per_m3)"
    )
    normal_force_cap: float | None = Field(
        None, gt=0, le=1000, description="cap |F_n| <= c_cap * F^m_max (paper: 10), or unset for none"
    )
    # Between the two extremes of rotation (issue #22): the rotational Stokes drag scaled, from
    # nearly free spinning (0.01) to nearly locked (100); 1 is the Stokes value pi eta d^3 c_h.
    rotational_drag_factor: float = Field(
        1.0, ge=0.01, le=100.0,
        description="rotational drag xi_r = factor x pi eta d^3 c_h (1: Stokes); with rotation = 'overdamped'",
    )
    mindlin_stiffness: Literal["uncapped", "capped"] = Field(
        "uncapped",
        description="with normal_force_cap: the Mindlin k_t = (2/7) |F_n| / delta from the Hertz force "
        "(uncapped) or from the capped normal force (capped: the paper's eq. 7 read with the capped F_n, "
        "so k_t falls as 1/delta above the cap)",
    )

    @model_validator(mode="after")
    def _mindlin_needs_cap(self) -> "Kinetics":
        if self.mindlin_stiffness == "capped" and self.normal_force_cap is None:
            raise ValueError(
                "kinetics.mindlin_stiffness = 'capped' reads the Mindlin stiffness from the capped normal "
                "force, and there is no cap: set kinetics.normal_force_cap (paper: 10) or use 'uncapped'"
            )
        return self


class Run(_Section):
    time_s: float = Field(0.05, gt=0, le=100.0, description="simulated time, s")
    average_from_s: float | None = Field(
        None, ge=0, description="start of the steady-state averaging window, s (default: half of time_s)"
    )
    timestep_s: float | Literal["auto"] = Field(
        "auto", description='time step in s, or "auto" (stability bound x safety factor)'
    )
    adaptive_timestep: bool = Field(
        True,
        description='with timestep_s = "auto": adapt dt between samples to the stiffest contact '
        "actually reached (samples stay at fixed intervals of simulated time); false: the fixed "
        "a-priori bound for the whole run",
    )
    target_sem_percent: float | None = Field(
        None, gt=0, le=50,
        description="precision on request: run on past time_s, a quarter of time_s at a time, until the "
        "standard error of the headline tau_plate is at most this percent of its mean (or max_time_s)",
    )
    max_time_s: float | None = Field(
        None, gt=0, le=100.0, description="with target_sem_percent: the longest the run may go on, s "
        "(default 4 x time_s)",
    )
    sample_every_steps: int | None = Field(
        None, ge=1, le=10**7, description="steps between stress samples (default: ~400 samples per run)"
    )
    dump_frames: int = Field(50, ge=0, le=100_000, description="number of per-atom dump frames (0: none)")
    dump_every_samples: int | None = Field(
        None, ge=1, le=10**7, description="with dump_frames > 0: a dump frame every this many samples instead of "
        "the cadence dump_frames gives (a continued run states the cadence that ran when no frame count gives it)"
    )
    vdw_cutoff_d: float = Field(1.5, gt=1.01, le=5.0, description="van der Waals cut-off, units of d")
    vdw_min_separation_d: float = Field(
        1.01, gt=1.0, le=1.2, description="vdW force evaluated at max(r, this * d) (docs/model.md: 1.01)"
    )

    @field_validator("timestep_s")
    @classmethod
    def _positive_dt(cls, v: float | str) -> float | str:
        if v != "auto" and not (0 < float(v) < 1e-2):
            raise ValueError(f'must be "auto" or a time step in (0, 1e-2) s, got {v!r}')
        return v


class Scene(_Section):
    """One condition of the model; docs/user-guide.md lists every field."""

    # A file name (the default run directory is runs/<name>): never "." or "..", no leading dot.
    name: str = Field(
        "scene", pattern=r"^[A-Za-z0-9_+-][A-Za-z0-9_.+-]{0,63}$",
        description="label and default run directory name (letters, digits, _.+-; not starting with a dot)",
    )
    material: Material = Material()
    friction: Friction = Friction()
    field: FieldSpec = FieldSpec()
    fluid: Fluid = Fluid()
    shear: Shear = Shear()
    system: System = System()
    dipole: Dipole = Dipole()
    kinetics: Kinetics = Kinetics()
    run: Run = Run()
    # A staged protocol (mrlammps.scene.stages): [[stages]] tables, each a duration with its
    # shear rate and field; None: the steady shear and field of [shear] and [field] throughout.
    stages: list[Stage] | None = None

    @model_validator(mode="before")
    @classmethod
    def _preset_friction(cls, data: Any) -> Any:
        # A material preset also carries the paper's friction coefficient, unless one is given.
        if isinstance(data, dict):
            preset = (data.get("material") or {}).get("preset") if isinstance(data.get("material"), dict) else None
            if preset in PRESET_FRICTION and isinstance(data.get("friction", {}), dict):
                friction = dict(data.get("friction") or {})
                friction.setdefault("mu", PRESET_FRICTION[preset])
                data = {**data, "friction": friction}
        return data

    @model_validator(mode="after")
    def _cross_checks(self) -> "Scene":
        problems: list[str] = []
        problems += _oscillation_checks(self)
        problems += stage_problems(self)  # sets run.time_s from the stages (before the checks below)
        if self.shear.stress_controlled and self.shear.stress_Pa is not None:
            newtonian = self.shear.stress_Pa / self.fluid.viscosity_Pa_s
            if newtonian > self.shear.rate_per_s * (1 + 1e-12):
                problems.append(
                    f"shear.stress_Pa / fluid.viscosity_Pa_s = {newtonian:.4g} 1/s (the rate without particles) "
                    f"exceeds shear.rate_per_s = {self.shear.rate_per_s:g}, the largest rate the controller may set "
                    f"(it sets the time step): raise shear.rate_per_s to at least {newtonian:.4g} (allowed up to 1e5)")
            if self.stages:
                problems.append("stages: not available with shear.mode = 'stress'")
        if self.run.max_time_s is not None and self.run.target_sem_percent is None:
            problems.append("run.max_time_s is the cap of run.target_sem_percent: set the target, or unset max_time_s")
        if self.run.dump_every_samples is not None and not self.run.dump_frames:
            problems.append("run.dump_every_samples is the cadence of the dump frames: set run.dump_frames > 0, or "
                            "unset dump_every_samples")
        if self.run.max_time_s is not None and self.run.max_time_s < self.run.time_s:
            problems.append(
                f"run.max_time_s = {self.run.max_time_s:g} s is shorter than run.time_s = {self.run.time_s:g} s; "
                "allowed range [time_s, 100] s"
            )
        if self.run.average_from_s is not None and self.run.average_from_s >= self.run.time_s:
            problems.append(
                f"run.average_from_s = {self.run.average_from_s:.12g} must be below run.time_s = {self.run.time_s:.12g}"
            )
        if self.dipole.style != "point" and self.field.multibody_correction and self.has_dipoles:
            problems.append(
                f"dipole.style = {self.dipole.style!r} has no multibody correction; set "
                "field.multibody_correction = false or use dipole.style = 'point'"
            )
        if self.dipole.style != "point" and self.kinetics.rotation != "none" and self.has_dipoles:
            problems.append(
                f"dipole.style = {self.dipole.style!r} (a native LAMMPS dipole style) adds magnetic "
                f"torques to the spheres, which would spin them under rotation = {self.kinetics.rotation!r} although "
                "the moments stay along the field (docs/model.md, Kinetics and rotation); use dipole.style = 'point' "
                "or kinetics.rotation = 'none'"
            )
        if self.friction.has_resistance and self.kinetics.normal_force_cap is not None:
            problems.append(
                "friction.rolling_mu / friction.twisting need LAMMPS pair granular; "
                "kinetics.normal_force_cap uses the package pair mr/contact, which has no rolling or "
                "twisting model: unset one of them"
            )
        rotation = self.kinetics.rotation
        if self.kinetics.rotational_drag_factor != 1.0 and rotation != "overdamped":
            why = ("never rotate with kinetics.rotation = 'none'" if rotation == "none" else
                   "turn without rotational drag with kinetics.rotation = 'inertial'")
            problems.append(
                f"kinetics.rotational_drag_factor = {self.kinetics.rotational_drag_factor:g} scales the drag of "
                f"rotating spheres, which {why}: use rotation = 'overdamped' or unset the factor"
            )
        if self.friction.has_resistance and rotation != "overdamped":
            why = "never rotate" if rotation == "none" else "have no rotational drag to damp their springs"
            problems.append(
                "friction.rolling_mu / friction.twisting resist the relative rotation of touching "
                f"spheres, which {why} with kinetics.rotation = {rotation!r}: use rotation = 'overdamped'"
            )
        if rotation == "inertial" and self.material.density_kg_per_m3 is None:
            problems.append(
                "kinetics.rotation = 'inertial' turns each sphere by its moment of inertia m d^2 / 10: set "
                "material.density_kg_per_m3 (allowed 500-25000; carbonyl iron 7870, magnetite 5200)"
            )
        poly = _polydispersity_checks(self)
        if poly is not None and not isinstance(poly, float):
            problems += poly
            raise ValueError("\n".join(problems))
        if poly is None:
            box_edge_d = min(self.system.box_lengths_d())  # the narrowest edge sets the minimum image
            reach = max(self.dipole.cutoff_d if self.has_dipoles else 0.0, self.run.vdw_cutoff_d)
        else:  # box edge in units of d_ref; the largest pair reaches vdw_cutoff_d x d_max
            box_edge_d, reach = poly, max(self.dipole.cutoff_d if self.has_dipoles else 0.0,
                                          self.run.vdw_cutoff_d * self.sizes.d_max_m / self.material.diameter_m)
        if box_edge_d < 2 * (reach + 0.3):
            shape = "" if self.system.box_aspect is None else (
                f" and system.box_aspect {list(self.system.box_aspect)}")
            narrowest = "" if self.system.box_aspect is None else " at its narrowest edge"
            problems.append(
                f"system.n_particles = {self.system.n_particles} at volume fraction "
                f"{self.system.volume_fraction}{shape} gives a box of {box_edge_d:.2f} d{narrowest}, smaller than twice "
                f"the interaction range {reach:g} d (+ skin); use more particles or a shorter cut-off"
            )
        problems += _not_implemented(self)
        if problems:
            raise ValueError("\n".join(problems))
        return self

    @property
    def has_dipoles(self) -> bool:
        return self.field.H_kA_per_m > 0 and self.material.saturation_magnetization_A_per_m > 0

    @property
    def average_from(self) -> float:
        """Start of the averaging window, s: run.average_from_s, else the second half of the
        run (of a staged run: of its last stage)."""
        if self.run.average_from_s is not None:
            return self.run.average_from_s
        if self.stages:
            return self.run.time_s - 0.5 * self.stages[-1].duration_s
        return 0.5 * self.run.time_s

    @property
    def sizes(self):
        """The diameters of a polydisperse scene (mrlammps.scene.sizes.Sizes), or None."""
        if self.material.size_distribution is None:
            return None

        return sizes_of(self)

    def resolved(self) -> dict[str, Any]:
        """Every field with its value, as plain data (the run's provenance). With a size
        distribution material.diameter_m is the derived reference D[4,3], not a given value:
        left out (the distribution gives it again)."""
        data = self.model_dump(mode="json")
        if data.get("stages") is None:  # unstaged: the resolved scene (and run key) of before stages existed
            data.pop("stages", None)
        else:
            data["stages"] = [{k: v for k, v in st.items() if v is not None} for st in data["stages"]]
        if self.material.size_distribution is None:  # equal spheres: the resolved scene (and run key) of before
            del data["material"]["size_distribution"]
        else:
            del data["material"]["diameter_m"]
            data["material"]["size_distribution"] = {
                k: v for k, v in data["material"]["size_distribution"].items() if v is not None}
        return data

    def identity_data(self, neutral_defaults: dict[tuple[str, str], Any]) -> dict[str, Any]:
        """The resolved scene as what makes its physics: the fields of ``neutral_defaults``
        left out while at their default, the density where it acts on nothing, and each user
        file (a magnetization table, a diameter list) by its content, not where it lies (a run's
        own copy, record.rundir.write_resolved_scene, is the same scene as its source)."""
        data = self.resolved()
        for (section, key), default in neutral_defaults.items():
            if key in data[section] and data[section][key] == default:
                del data[section][key]
        if self.kinetics.rotation != "inertial":  # the density acts on inertial rotation only
            data["material"].pop("density_kg_per_m3", None)
        if self.field.magnetization_table is not None:
            del data["field"]["magnetization_table"]
            data["field"]["magnetization_table_sha256"] = table_digest(self.field.magnetization_table)
        if self.material.size_distribution is not None and self.material.size_distribution.diameters_csv:
            del data["material"]["size_distribution"]["diameters_csv"]
            data["material"]["size_distribution"]["diameters_csv_sha256"] = csv_digest(
                self.material.size_distribution.diameters_csv)
        return data

    def content_hash(self) -> str:
        """Stable hash of the resolved scene (keys runs and decks). Fields added after a
        scene format was in use are left out while at their default (which reproduces the
        earlier physics), so that adding them does not change the hash of existing scenes."""
        data = self.identity_data(_HASH_NEUTRAL_DEFAULTS)
        blob = json.dumps(data, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]


# Later fields whose default is the earlier behaviour (see Scene.content_hash).
_HASH_NEUTRAL_DEFAULTS: dict[tuple[str, str], Any] = {
    ("kinetics", "rotational_drag_factor"): 1.0,
    ("friction", "rolling_mu"): 0.0,
    ("friction", "rolling_stiffness"): None,
    ("friction", "twisting"): "none",
    ("friction", "twisting_mu"): 0.0,
    ("friction", "twisting_stiffness"): None,
    ("run", "target_sem_percent"): None,
    ("run", "max_time_s"): None,
    ("shear", "mode"): "steady",
    ("shear", "strain_amplitude"): None,
    ("shear", "frequency_Hz"): None,
    ("shear", "periods"): None,
    ("shear", "stress_Pa"): None,
    ("field", "magnetization_table"): None,
    ("material", "size_distribution"): None,
    ("kinetics", "mindlin_stiffness"): "uncapped",
    ("material", "density_kg_per_m3"): None,
    ("system", "box_aspect"): None,
    ("run", "dump_every_samples"): None,
}


# The fields of _HASH_NEUTRAL_DEFAULTS added after the continuation identity
# (record.checkpoint.continuation_identity) was in use: left out of it at their default, so that a
# checkpoint written before them is continued. Every field added from now on goes here too.
_AFTER_CONTINUATION = (("material", "density_kg_per_m3"), ("system", "box_aspect"), ("run", "dump_every_samples"))
CONTINUATION_NEUTRAL_DEFAULTS: dict[tuple[str, str], Any] = {f: _HASH_NEUTRAL_DEFAULTS[f] for f in _AFTER_CONTINUATION}


def _polydispersity_checks(scene: "Scene") -> list[str] | float | None:
    """A polydisperse scene (material.size_distribution): its diameters drawn and checked, the
    reference diameter D[4,3] set as material.diameter_m (the reduced length, and the d of every
    `_d` field), and what the package does not do with unequal spheres refused. Returns None
    (monodisperse), the problems, or the box edge in units of d_ref."""
    if scene.material.size_distribution is None:
        return None

    try:
        sizes = scene.sizes
    except SizeError as exc:
        return [str(exc)]
    problems = []
    w = "material.size_distribution"
    if scene.field.mutual_induction:
        problems.append(f"field.mutual_induction = true is solved for equal spheres only: unset it or {w}")
    if scene.system.box_aspect is not None:
        problems.append(f"system.box_aspect: unequal spheres are packed in a cube only: unset it or {w}")
    if scene.kinetics.normal_force_cap is not None:
        problems.append(f"kinetics.normal_force_cap is a multiple of the equal-sphere dipole force 2 F0 c_m(d, 0), "
                        f"undefined for unequal spheres: unset it or {w}")
    if scene.friction.twisting == "sds":
        problems.append(f"friction.twisting = 'sds' clips the torque at a fixed length (twisting_mu R_eff of equal "
                        f"spheres), wrong for unequal pairs: use 'marshall' or 'none' with {w}")
    if problems:
        return problems
    scene.material.__dict__["diameter_m"] = sizes.d_ref_m  # the reduced length (not a given value)
    return box_edge_m(sizes, scene.system.volume_fraction) / sizes.d_ref_m


def _oscillation_checks(scene: "Scene") -> list[str]:
    """Oscillatory shear against the rest of the scene: shear.periods sets run.time_s (the
    run length in periods); the run must hold at least one whole period; the sampling is
    fixed by the period (deck.OSCILLATORY_SAMPLES_PER_PERIOD), so run.sample_every_steps is
    refused; no precision extension (it would end off a whole period)."""
    shear, run = scene.shear, scene.run
    if not shear.oscillatory:
        return []
    problems = []
    if shear.periods is not None:
        time_s = shear.periods * shear.period_s
        if time_s > 100.0:
            return [f"shear.periods = {shear.periods} at {shear.frequency_Hz:g} Hz is {time_s:.4g} s, above the "
                    "longest run.time_s (100 s)"]
        run.__dict__["time_s"] = time_s  # the run length in periods (a given run.time_s is replaced)
    if run.time_s < shear.period_s * (1 - 1e-9):
        problems.append(
            f"run.time_s = {run.time_s:g} s is shorter than one period of shear.frequency_Hz = "
            f"{shear.frequency_Hz:g} Hz ({shear.period_s:.4g} s): the G', G'' analysis needs whole periods "
            "after the first (set shear.periods >= 2)"
        )
    if run.sample_every_steps is not None:
        problems.append("run.sample_every_steps: oscillatory shear samples a fixed number of times per period; "
                        "remove it")
    if run.target_sem_percent is not None:
        problems.append("run.target_sem_percent: not available with oscillatory shear (the run ends on a whole "
                        "period); use shear.periods")
    return problems


# Options named in docs/model.md that exist in the schema but are not implemented yet: refused.
_UNIMPLEMENTED = {
}


def _not_implemented(scene: Scene) -> list[str]:
    out = []
    for (section, key, value), what in _UNIMPLEMENTED.items():
        if getattr(getattr(scene, section), key) == value:
            out.append(f"{section}.{key} = {value!r}: {what} is not implemented yet")
    return out
