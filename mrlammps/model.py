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

from mrlammps.constants import MU0
from mrlammps.magnetization import magnetization
from mrlammps.scene import Material, Scene

# Mindlin tangential stiffness as a fraction of the Hertz normal one (docs/model.md, "Mindlin
# spring and Coulomb friction"): k_t = (2/7) k_n, both multiplied by the contact radius.
MINDLIN_RATIO = 2 / 7
ZETA3 = 1.2020569031595942

# Explicit overdamped Euler is stable for dt < ~0.65 xi / k_eff (LAMMPS-NOTES.md "Stability").
CONTACT_SAFETY = 0.5
# Largest contact force expected in a sheared chained state, in units of the larger of F0
# and the viscous force on a box-spanning chain (measured: ~5 F0 in the base condition).
EXPECTED_FORCE_FACTOR = 10.0
# A sphere must move a small fraction of d per step under the dipolar force scale ...
DIPOLAR_STEP_FRACTION = 0.01
# ... and the box must tilt by a small strain per step.
STRAIN_PER_STEP_MAX = 1e-3

# Adaptive step (run.adaptive_timestep): the contact bound is taken from the largest overlap
# actually reached so far, with the force it implies multiplied by FORCE_MARGIN (a margin for
# growth within one sample interval: x2 in force is x1.59 in overlap, x1.26 in stiffness), and
# never below MIN_FORCE_FACTOR force units (2 F0 is a head-to-tail pair at contact, reached as
# soon as chains form). dt may grow by at most DT_GROWTH per sample interval.
FORCE_MARGIN = 2.0
MIN_FORCE_FACTOR = 2.0
DT_GROWTH = 1.5
# Multiple time stepping chosen from the scene (dipole.every_steps = "auto"): K dipole-free
# steps must stay within the dipolar-motion bound, i.e. K * dt <= DIPOLAR_STEP_FRACTION d xi / F0
# (a sphere under F0 moves at most 0.01 d between two evaluations). bench/README.md measured
# K = 8 within 0.1 % of K = 1 on the plate stress; larger K gains little (the dipole pair is
# then no longer the dominant cost).
AUTO_EVERY_STEPS = 8


def crowding_factor(phi: float) -> float:
    """c_h of docs/model.md, "Drag" (Re term neglected)."""
    return (1 + 5.81 * phi) / (1 - phi) ** 3 + 0.48 * phi ** (1 / 3) / (1 - phi) ** 4


def multibody_correction(r_over_d, theta_deg):
    """c_m(r, theta) of docs/model.md, "Dipoles, with the multibody correction c_m"; theta folded into [0, 90] degrees. Works on arrays."""
    import numpy as np  # noqa: PLC0415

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
    box_edge: float  # m
    k_hertz: float  # N / m^1.5: F_n = k_hertz delta^1.5
    force_unit: float  # N
    time_unit: float  # s
    length_unit: float  # m
    crowding: float
    # Polydisperse scenes only (None for equal spheres; d above is then the reference D[4,3]):
    d_min: float | None = None  # m, the smallest sphere (sets the contact and dipolar bounds)
    d_max: float | None = None  # m, the largest sphere
    mean_volume_ratio: float | None = None  # <d^3> / d^3: the mean moment over the reference one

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

    def moment_red(self) -> float:
        """Reduced dipole moment p with p^2 = mu0 m^2 / (4 pi F_u d^4)."""
        return math.sqrt(MU0 * self.moment**2 / (4 * math.pi) / (self.force_unit * self.d**4))

    def as_dict(self) -> dict:
        out = asdict(self)
        for key in ("d_min", "d_max", "mean_volume_ratio"):  # equal spheres: as before
            if out[key] is None:
                del out[key]
        return out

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
    xi_r = math.pi * scene.fluid.viscosity_Pa_s * d**3 * ch
    box = (scene.system.n_particles * vp / phi) ** (1 / 3)
    sizes = scene.sizes
    poly = {}
    if sizes is not None:  # docs/model.md, "Polydispersity": d is the reference D[4,3]
        from mrlammps.sizes import box_edge_m  # noqa: PLC0415

        box = box_edge_m(sizes, phi)
        poly = {"d_min": sizes.d_min_m, "d_max": sizes.d_max_m, "mean_volume_ratio": sizes.mean_volume_ratio}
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


def moment_magnitude(scene: Scene) -> float:
    """Magnetization |M| (A/m) of the scene's law (field.magnetization) in the external field
    H (mrlammps/magnetization.py): the moment of a sphere in the uniform field is M V_p."""
    if scene.field.H_kA_per_m <= 0:
        return 0.0
    return float(magnetization(scene, scene.field.H_kA_per_m * 1e3))


def sphere_moments_red(scene: Scene, dv: Derived):
    """Reduced moments p_i of a polydisperse scene's spheres (atom order): m_i = M_i V_i with
    V_i = pi d_i^3 / 6 and M_i the scene's law in the external field, at each sphere's own
    magnetic volume for the Langevin law without field.magnetic_diameter_m (else one M for
    all), relative to the reference sphere's moment (Derived.moment_red)."""
    import numpy as np  # noqa: PLC0415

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


@dataclass(frozen=True)
class TimestepChoice:
    dt_s: float
    bound_s: float  # the tightest stability bound
    limited_by: str  # which bound
    bounds_s: dict[str, float]


def resistance_torque_stiffness(scene: Scene) -> float:
    """Largest torque per radian (N m) of the sds rolling / twisting springs (scene.Friction):
    k_roll R_eff^2 and k_tw, both ratio * k_t * d * R_eff^2 with k_t the Mindlin coefficient
    MINDLIN_RATIO * hertz_kn_Pa in Pa; 0 without them. (Marshall twisting,
    k_t a^2 / 2 with the contact radius a << d, is far softer and bounds nothing.)"""
    f, m = scene.friction, scene.material
    d = m.diameter_m
    # MINDLIN_RATIO * hertz_kn_Pa(m), written out in the order that sets the time steps of
    # existing scenes to the last bit
    kt = (2 / 7) * (4 / 3) * m.youngs_modulus_Pa / (1 - m.poisson_ratio**2) * math.sqrt(m.asperity_height_d)
    ratios = ([f.rolling_stiffness_ratio] if f.rolling_mu > 0 else []) + (
        [f.twisting_stiffness_ratio] if f.twisting == "sds" else []
    )
    return max(ratios, default=0.0) * kt * d * (d / 4) ** 2


def timestep_bounds(scene: Scene, dv: Derived | None = None) -> dict[str, float]:
    """Upper bounds on dt (s) of docs/model.md, "Time step", each already including its safety factor."""
    dv = dv or derive(scene)
    viscous_chain = dv.drag * scene.shear.rate_per_s * dv.box_edge**2 / (8 * dv.d)
    f_expected = EXPECTED_FORCE_FACTOR * max(dv.F0, viscous_chain, 1e-300)
    # Hertz: F = K delta^1.5, k_eff = dF/d delta = 1.5 K^(2/3) F^(1/3). Polydisperse: a pair of
    # the smallest spheres (least drag, softest K ~ sqrt(R_eff): its bound is the lowest,
    # (d_min/d)^(2/3) of the reference pair's at the same force).
    k_eff = 1.5 * dv.smallest_k_hertz ** (2 / 3) * f_expected ** (1 / 3)
    bounds = {"contact stiffness": CONTACT_SAFETY * dv.smallest_drag / k_eff}
    k_rot = resistance_torque_stiffness(scene)
    if k_rot > 0:
        # relative rotation of a pair: d theta/dt = -2 k_rot theta / xi_r, as the contact bound
        # polydisperse: a pair of the smallest spheres, xi_r ~ d_min^3 over k_rot ~ R_eff^2 ~ d_min^2
        bounds["rolling/twisting stiffness"] = CONTACT_SAFETY * dv.drag_rot / k_rot * dv.smallest_ratio
    if dv.F0 > 0:
        bounds["dipolar motion"] = DIPOLAR_STEP_FRACTION * dv.d * dv.drag / dv.F0 / dipolar_pair_factor(dv)
    if scene.shear.rate_per_s > 0:
        bounds["shear strain per step"] = STRAIN_PER_STEP_MAX / scene.shear.rate_per_s
    return bounds


def dipolar_pair_factor(dv: Derived) -> float:
    """Polydisperse dipolar-motion bound: the step must keep the smallest sphere d_s within
    0.01 d_s per step under the head-to-tail force of a partner d_L = k d_s at contact,
    3 mu0 m_s m_L / (4 pi ((d_s + d_L)/2)^4). Relative to the reference pair's 0.01 d xi / F0
    that bound is divided by g(k) = 16 k^3 / (1 + k)^4, largest at k = 3 (1.69): k is
    d_max / d_min, or 3 when the spread allows it. 1 for equal spheres."""
    if dv.d_min is None:
        return 1.0
    k = min(dv.d_max / dv.d_min, 3.0)
    return 16 * k**3 / (1 + k) ** 4


def contact_bound_from_overlap(dv: Derived, max_overlap_d: float) -> float:
    """Stability bound (s) of the contact springs given the largest overlap reached (in d):
    the Hertz stiffness at FORCE_MARGIN x the force of that overlap (at least MIN_FORCE_FACTOR
    force units), times CONTACT_SAFETY. Same law as the a-priori bound of timestep_bounds."""
    # polydisperse: the overlap taken on a pair of the smallest spheres, the least stable one
    # at a given overlap (rate k_eff (1/xi_i + 1/xi_j) ~ R_eff^(-1/2)); equal spheres: as before
    k = dv.smallest_k_hertz
    f_reached = k * (max(max_overlap_d, 0.0) * dv.d) ** 1.5
    f_est = FORCE_MARGIN * max(f_reached, MIN_FORCE_FACTOR * dv.force_unit)
    k_eff = 1.5 * k ** (2 / 3) * f_est ** (1 / 3)
    return CONTACT_SAFETY * dv.smallest_drag / k_eff


def dipole_every_steps(scene: Scene, dv: Derived | None = None) -> int:
    """K of pair mr/dipole (dipole.every_steps): the scene's number, or for "auto"
    AUTO_EVERY_STEPS where the dipolar-motion bound allows K steps of the contact bound."""
    k = scene.dipole.every_steps
    if k != "auto":
        return int(k)
    if not scene.has_dipoles or scene.dipole.style != "point":
        return 1
    bounds = timestep_bounds(scene, dv)
    room = bounds["dipolar motion"] / min(bounds["contact stiffness"], bounds.get("shear strain per step", math.inf))
    return max(1, min(AUTO_EVERY_STEPS, int(room)))


def choose_timestep(scene: Scene, dv: Derived | None = None) -> TimestepChoice:
    bounds = timestep_bounds(scene, dv)
    limited_by = min(bounds, key=bounds.get)
    bound = bounds[limited_by]
    dt = bound if scene.run.timestep_s == "auto" else float(scene.run.timestep_s)
    return TimestepChoice(dt_s=dt, bound_s=bound, limited_by=limited_by, bounds_s=bounds)
