"""Derived quantities of a scene (docs/model.md, "Scene and box" to "Kinetics and rotation") and its reduced LAMMPS units.

LAMMPS runs in `units lj` with length d, force F_u and time t_u = d xi / F_u, so the
translational drag is exactly 1 and the rotational drag 1/3 (xi_r = xi d^2 / 3). F_u is the
dipolar force scale F0 = 3 mu0 m^2 / (4 pi d^4) when the spheres carry moments; without
moments it falls back to a contact force scale, so every scene has O(1) reduced numbers.
Everything here is plain arithmetic on SI values; no LAMMPS syntax.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from mrlammps.model.constants import MU0
from mrlammps.model.magnetization import magnetization
from mrlammps.scene.schema import Material, Scene
from mrlammps.scene.sizes import box_edge_m

# Mindlin tangential stiffness as a fraction of the Hertz normal one (docs/model.md, "Mindlin
# spring and Coulomb friction"): k_t = (2/7) k_n, both multiplied by the contact radius.
MINDLIN_RATIO = 2 / 7


ZETA3 = 1.2020569031595942


def crowding_factor(phi: float) -> float:
    """c_h of docs/model.md, "Drag" (Re term neglected)."""
    return (1 + 5.81 * phi) / (1 - phi) ** 3 + 0.48 * phi ** (1 / 3) / (1 - phi) ** 4


def multibody_correction(r_over_d, theta_deg):
    """c_m(r, theta) of docs/model.md, "Dipoles, with the multibody correction c_m"; theta folded into [0, 90] degrees. Works on arrays."""

    r = np.asarray(r_over_d, dtype=float)
    th = np.asarray(theta_deg, dtype=float)
    th = np.where(th > 90.0, 180.0 - th, th)
    corr = 1 + (3 - 2 * r) ** 2 * (0.6017 / (1 + np.exp((th - 34.55) / 12.52)) - 0.2279)
    return np.where(r <= 1.5, corr, 1.0)


def hertz_kn_Pa(material: Material) -> float:
    """k_n (Pa) of LAMMPS's granular `hertz` model, F_n = k_n a delta with a = sqrt(R_eff delta),
    R_eff = d/4, for the asperity law of docs/model.md, "Hertz normal contact":
    k_n = (4/3) E/(1-nu^2) sqrt(h/d). ``hertz_prefactor`` is the same law as F_n = K delta^1.5."""
    m = material
    return (4 / 3) * m.youngs_modulus_Pa / (1 - m.poisson_ratio**2) * math.sqrt(m.asperity_height_d)


def hertz_prefactor(material: Material) -> float:
    """K (N / m^1.5) of F_n = K delta^(3/2) = (2/3) E/(1-nu^2) h^(1/2) delta^(3/2) (h in m),
    i.e. k_n sqrt(d) / 2 of ``hertz_kn_Pa`` (written out here so that its rounding, and the
    time steps derived from it, stay as they were)."""
    m = material
    return (2 / 3) * m.youngs_modulus_Pa / (1 - m.poisson_ratio**2) * math.sqrt(m.asperity_height_d * m.diameter_m)


def normal_force_cap_N(scene: Scene, dv: "Derived") -> float | None:
    """The cap on the normal contact force (docs/model.md, "Hertz normal contact"), N:
    c_cap F^m_max with F^m_max = 2 F0 c_m(d, 0), the largest dipolar pair force (head to tail
    at contact, c_m when field.multibody_correction is on); None without kinetics.normal_force_cap."""
    cap = scene.kinetics.normal_force_cap
    if cap is None:
        return None
    c_m = float(multibody_correction(1.0, 0.0)) if scene.field.multibody_correction else 1.0
    return cap * 2.0 * dv.F0 * c_m


def zeeman_energy_J(moment_A_m2: float, H_kA_per_m: float) -> float:
    """-mu0 m H: the energy (J) of one moment along the external field."""
    return -MU0 * moment_A_m2 * H_kA_per_m * 1e3


@dataclass(frozen=True)
class Derived:
    """SI quantities and the reduced-unit scales of one scene."""

    d: float  # m
    volume_particle: float  # m^3
    moment: float  # A m^2, magnitude of every sphere's moment
    F0: float  # N, dipolar force scale (0 without moments)
    drag: float  # xi, N s / m
    drag_rot: float  # xi_r, N m s
    box_edge: float  # m, the cube's edge, or the cube-equivalent V^(1/3) of an elongated box
    k_hertz: float  # N / m^1.5: F_n = k_hertz delta^1.5
    force_unit: float  # N
    time_unit: float  # s
    length_unit: float  # m
    crowding: float
    # Polydisperse scenes only (None for equal spheres; d above is then the reference D[4,3]):
    d_min: float | None = None  # m, the smallest sphere (sets the contact and dipolar bounds)
    d_max: float | None = None  # m, the largest sphere
    mean_volume_ratio: float | None = None  # <d^3> / d^3: the mean moment over the reference one
    # Inertial rotation only (kinetics.rotation = "inertial"): the moment of inertia of the
    # reference sphere, m d^2 / 10 = rho pi d^5 / 60 (kg m^2); a sphere of d_i has (d_i / d)^5 of it
    inertia: float | None = None
    # An elongated box (system.box_aspect): its edges (x, y, z), m; None for the cube
    box_lengths: tuple[float, float, float] | None = None

    # --- reduced (LAMMPS) numbers --------------------------------------------------
    @property
    def stress_unit(self) -> float:
        """Pa per reduced stress unit (F_u / d^2)."""
        return self.force_unit / self.length_unit**2

    @property
    def energy_unit(self) -> float:
        return self.force_unit * self.length_unit

    @property
    def box_edge_red(self) -> float:
        return self.box_edge / self.d

    @property
    def box_lengths_m(self) -> tuple[float, float, float]:
        """The box edges (x, y, z), m: the cube's three, or an elongated box's."""
        return self.box_lengths if self.box_lengths is not None else (self.box_edge,) * 3

    @property
    def box_lengths_red(self) -> tuple[float, float, float]:
        return tuple(v / self.d for v in self.box_lengths_m)

    def moment_red(self) -> float:
        """Reduced dipole moment p with p^2 = mu0 m^2 / (4 pi F_u d^4)."""
        return math.sqrt(MU0 * self.moment**2 / (4 * math.pi) / (self.force_unit * self.d**4))

    def as_dict(self) -> dict:
        out = asdict(self)
        for key in ("d_min", "d_max", "mean_volume_ratio", "inertia", "box_lengths"):  # as before where unused
            if out[key] is None:
                del out[key]
        return out

    def inertia_red(self) -> float:
        """The reference sphere's moment of inertia in reduced units, I / (F_u d t_u^2) (torque
        F_u d over angular acceleration 1 / t_u^2)."""
        if self.inertia is None:
            raise ValueError("no moment of inertia: only kinetics.rotation = 'inertial' has one")
        return self.inertia / (self.force_unit * self.length_unit * self.time_unit**2)

    @property
    def smallest_ratio(self) -> float:
        """d_min / d (1 for equal spheres)."""
        return 1.0 if self.d_min is None else self.d_min / self.d

    @property
    def smallest_drag(self) -> float:
        """xi of the smallest sphere, 3 pi eta d_min c_h (N s / m)."""
        return self.drag * self.smallest_ratio

    @property
    def smallest_k_hertz(self) -> float:
        """K of a pair of the smallest spheres (N / m^1.5): F = K delta^1.5 with K proportional
        to sqrt(R_eff) (LAMMPS hertz, fixed k_n)."""
        return self.k_hertz * math.sqrt(self.smallest_ratio)

    @property
    def mean_moment(self) -> float:
        """The mean moment per sphere, A m^2 (the Zeeman energy per particle)."""
        return self.moment * (1.0 if self.mean_volume_ratio is None else self.mean_volume_ratio)


def derive(scene: Scene) -> Derived:
    m = scene.material
    d = m.diameter_m
    vp = math.pi * d**3 / 6
    moment = moment_magnitude(scene) * vp
    F0 = 3 * MU0 * moment**2 / (4 * math.pi * d**4)
    phi = scene.system.volume_fraction
    ch = crowding_factor(phi)
    xi = 3 * math.pi * scene.fluid.viscosity_Pa_s * d * ch
    xi_r = scene.kinetics.rotational_drag_factor * math.pi * scene.fluid.viscosity_Pa_s * d**3 * ch
    box = (scene.system.n_particles * vp / phi) ** (1 / 3)
    sizes = scene.sizes
    poly = {}
    if sizes is not None:  # docs/model.md, "Polydispersity": d is the reference D[4,3]

        box = box_edge_m(sizes, phi)
        poly = {"d_min": sizes.d_min_m, "d_max": sizes.d_max_m, "mean_volume_ratio": sizes.mean_volume_ratio}
    if scene.system.box_aspect is not None:  # equal spheres only (schema): the same volume, stretched
        poly["box_lengths"] = tuple(v * d for v in scene.system.box_lengths_d())
    if scene.kinetics.rotation == "inertial":
        poly["inertia"] = m.density_kg_per_m3 * math.pi * d**5 / 60  # m d^2 / 10, m = rho pi d^3 / 6
    k_hertz = hertz_prefactor(m)
    # Contact force scale for moment-free scenes: the Hertz force at 1e-3 d overlap.
    force_unit = F0 if F0 > 0 else k_hertz * (1e-3 * d) ** 1.5
    return Derived(
        d=d,
        volume_particle=vp,
        moment=moment,
        F0=F0,
        drag=xi,
        drag_rot=xi_r,
        box_edge=box,
        k_hertz=k_hertz,
        force_unit=force_unit,
        time_unit=d * xi / force_unit,
        length_unit=d,
        crowding=ch,
        **poly,
    )


def in_field(scene: Scene, H_kA_per_m: float) -> Scene:
    """``scene`` in another external field (a stage's, mrlammps.scene.stages): the same scene
    otherwise, not validated again (a stage's field is checked against the scene's)."""
    return scene.model_copy(update={"field": scene.field.model_copy(update={"H_kA_per_m": H_kA_per_m})})


def at_rate(scene: Scene, rate_per_s: float) -> Scene:
    """``scene`` at another shear rate (a stage's, or a stress-controlled run's mean rate),
    not validated again."""
    return scene.model_copy(update={"shear": scene.shear.model_copy(update={"rate_per_s": rate_per_s})})


def moment_magnitude(scene: Scene) -> float:
    """Magnetization |M| (A/m) of the scene's law (field.magnetization) in the external field
    H (mrlammps/model/magnetization.py): the moment of a sphere in the uniform field is M V_p."""
    if scene.field.H_kA_per_m <= 0:
        return 0.0
    return float(magnetization(scene, scene.field.H_kA_per_m * 1e3))


def sphere_moments_red(scene: Scene, dv: Derived):
    """Reduced moments p_i of a polydisperse scene's spheres (atom order): m_i = M_i V_i with
    V_i = pi d_i^3 / 6 and M_i the scene's law in the external field, at each sphere's own
    magnetic volume for the Langevin law without field.magnetic_diameter_m (else one M for
    all), relative to the reference sphere's moment (Derived.moment_red)."""

    sizes = scene.sizes
    ratio = (sizes.diameters_m / dv.d) ** 3
    M_ref = moment_magnitude(scene)
    if M_ref <= 0:
        return np.zeros_like(ratio)
    if scene.field.magnetization == "langevin" and scene.field.magnetic_diameter_m is None:
        H = scene.field.H_kA_per_m * 1e3
        distinct, index = np.unique(sizes.diameters_m, return_inverse=True)
        M = np.array([float(magnetization(scene, H, math.pi * di**3 / 6)) for di in distinct])[index]
        ratio = ratio * M / M_ref
    return dv.moment_red() * ratio


# Mason number (docs/model.md, "Mason number"): viscous over magnetic force. With the force
# scale F0 = 3 mu0 m^2 / (4 pi d^4) and m = M pi d^3 / 6, the Stokes force 6 pi eta_f a^2 gdot
# on a sphere of radius a = d/2 over F0 is 72 eta_f gdot / (mu0 M^2); for linear spheres
# (M = 3 beta H) that is 8 eta_f gdot / (mu0 beta^2 H^2), the form of the MR literature.
MASON_PREFACTOR = 72.0


def mason_number(scene: Scene) -> float | None:
    """Mn = 72 eta_f gdot / (mu0 M^2) (dimensionless) of the scene: eta_f the carrier liquid's
    viscosity, gdot the shear rate, M the particle magnetization of the scene's law in the
    external field (moment_magnitude; with mutual induction still the uniform-field value).
    None when the spheres carry no moment (H = 0, Ms = 0): no magnetic force scale."""
    M = moment_magnitude(scene) if scene.has_dipoles else 0.0
    if M <= 0:
        return None
    return MASON_PREFACTOR * scene.fluid.viscosity_Pa_s * scene.shear.rate_per_s / (MU0 * M**2)
