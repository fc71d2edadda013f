"""The stability bounds on the time step of a scene (docs/model.md, "Time step"), the
a-priori choice, the adaptive contact bound from the largest overlap reached, and the
dipole evaluation interval K. Plain arithmetic on SI values."""

from __future__ import annotations

import math
from dataclasses import dataclass

from mrlammps.model.derived import MINDLIN_RATIO, Derived, derive, normal_force_cap_N
from mrlammps.model.hamaker import hamaker_force
from mrlammps.scene.schema import Scene

# A contact deeper than this (in d) means the contacts are far too soft for the forces or the
# time step far too large: the run stops (engine.health), and a scene whose magnetic forces
# alone would press contacts this deep is refused before it runs (timestep_problems).
RUNAWAY_OVERLAP_D = 0.15


# Explicit overdamped Euler is stable for dt < ~0.65 xi / k_eff (docs/lammps-notes.md, "Stability").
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
# the force never taken below MIN_FORCE_FACTOR force units before that margin (2 F0 is a head-to-tail
# pair at contact, reached as soon as chains form; with the margin at least 4 force units). dt may grow by at most DT_GROWTH per sample interval.
FORCE_MARGIN = 2.0


MIN_FORCE_FACTOR = 2.0


DT_GROWTH = 1.5


# Inertial rotation (kinetics.rotation = "inertial"): a stuck Mindlin spring k_t between two
# spheres that turn freely is an undamped oscillator, I d omega/dt = -R k_t xi on each sphere and
# d xi/dt = 2 R omega, of angular frequency w0 = sqrt(2 k_t R^2 / I) (= sqrt(5 k_t / m) for
# I = m d^2 / 10). The symplectic Euler of fix mr/overdamped (omega first, then the spring with
# the new omega) is stable for dt w < 2. A sphere with z stuck contacts turning the same way is
# stiffer, w^2 = 2 R^2 k_t sum_c (1 - n_c n_c) / I: sqrt(2) w0 in a chain, 2 w0 with 6 contacts,
# 2.8 w0 in a close-packed cluster. dt w0 <= INERTIAL_SAFETY = 0.5 / sqrt(2) keeps dt w <= 1 in
# such a cluster (about 1.1 with the adaptive step's force margin), half the limit.
INERTIAL_SAFETY = 0.5 / math.sqrt(2)


# Multiple time stepping chosen from the scene (dipole.every_steps = "auto"): K dipole-free
# steps must stay within the dipolar-motion bound, i.e. K * dt <= DIPOLAR_STEP_FRACTION d xi / F0
# (a sphere under F0 moves at most 0.01 d between two evaluations). bench/README.md measured
# K = 8 within 0.1 % of K = 1 on the plate stress; larger K gains little (the dipole pair is
# then no longer the dominant cost).
AUTO_EVERY_STEPS = 8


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


def vdw_contact_force(scene: Scene, dv: Derived) -> float:
    """The van der Waals attraction of two touching spheres (N): A/d |F(s_min)| of
    model.hamaker at the regularised contact distance run.vdw_min_separation_d (0 without it)."""
    if scene.material.hamaker_J <= 0:
        return 0.0
    return scene.material.hamaker_J / dv.d * abs(float(hamaker_force(scene.run.vdw_min_separation_d)))


def expected_contact_force(scene: Scene, dv: Derived) -> float:
    """EXPECTED_FORCE_FACTOR x the largest of the force scales that press spheres together
    (N): the dipolar F0, the viscous force on a box-spanning chain and the van der Waals
    attraction at contact (which alone drives a scene without field and shear); 0 if none."""
    viscous_chain = dv.drag * scene.shear.rate_per_s * dv.box_lengths_m[2] ** 2 / (8 * dv.d)  # a chain across L_z
    return EXPECTED_FORCE_FACTOR * max(dv.F0, viscous_chain, vdw_contact_force(scene, dv))


def timestep_bounds(scene: Scene, dv: Derived | None = None) -> dict[str, float]:
    """Upper bounds on dt (s) of docs/model.md, "Time step", each already including its safety factor."""
    dv = dv or derive(scene)
    f_expected = max(expected_contact_force(scene, dv), 1e-300)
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
    rotating = tangential_rotation_factor(scene)
    if rotating > 1.0:
        bounds["tangential spring with rotation"] = bounds["contact stiffness"] / rotating
    mass = rotational_mass(scene, dv)
    if mass is not None:
        # Mindlin k_t = (2/7) F / delta at the expected force's Hertz overlap, on a pair of the smallest spheres
        delta = (f_expected / dv.smallest_k_hertz) ** (2 / 3)
        bounds["rotational inertia"] = inertial_bound(mass, MINDLIN_RATIO * f_expected / delta)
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


# Mindlin's tangential coefficient over the Hertz normal stiffness at the same overlap:
# k_t = (2/7) k_n a against dF_n/d delta = (3/2) k_n a (docs/model.md, "Mindlin spring").
TANGENTIAL_OVER_NORMAL_STIFFNESS = (2 / 7) / (3 / 2)


def tangential_rate(scene: Scene) -> float:
    """How much faster a stuck Mindlin spring k_t relaxes than a normal spring of the same
    stiffness: the tangential displacement of a pair relaxes at k_t (1/xi_i + 1/xi_j +
    R_i^2/xi_r,i + R_j^2/xi_r,j), the normal one at k (1/xi_i + 1/xi_j). With overdamped
    rotation (R = d/2, xi_r = f xi d^2 / 3, f = kinetics.rotational_drag_factor) that is
    1 + 0.75 / f (1.75 with Stokes drag); without rotation 1; 0 without friction (no spring)."""
    if scene.friction.mu <= 0:
        return 0.0
    if scene.kinetics.rotation != "overdamped":
        return 1.0
    return 1.0 + 0.75 / scene.kinetics.rotational_drag_factor


def rotational_mass(scene: Scene, dv: Derived) -> float | None:
    """The mass of the rotational oscillator of two touching, freely turning spheres (kg),
    I / (2 R^2) for a pair of the smallest spheres (I ~ d^5, R^2 ~ d^2): m_rot = k_t / w0^2.
    None without inertial rotation, or without friction (no tangential spring, no torque)."""
    if dv.inertia is None or scene.friction.mu <= 0:
        return None
    ratio = dv.smallest_ratio
    return dv.inertia * ratio**5 / (2 * (dv.d * ratio / 2) ** 2)


def inertial_bound(mass_kg: float, k_tangential: float) -> float:
    """INERTIAL_SAFETY / w0, w0 = sqrt(k_t / m_rot) (s)."""
    return INERTIAL_SAFETY * math.sqrt(mass_kg / max(k_tangential, 1e-300))


@dataclass(frozen=True)
class ContactLaw:
    """What of the contact law the adaptive step needs beyond the Hertz prefactor: the cap on
    the normal force (N, None without), whether the Mindlin stiffness uses the capped force,
    and how fast the tangential spring relaxes for its stiffness (``tangential_rate``)."""

    cap_N: float | None = None
    capped_mindlin: bool = False
    tangential_rate: float = 1.75
    rotational_mass_kg: float | None = None  # inertial rotation: the oscillator's mass (rotational_mass)


def contact_law(scene: Scene, dv: Derived) -> ContactLaw:
    return ContactLaw(cap_N=normal_force_cap_N(scene, dv), capped_mindlin=scene.kinetics.mindlin_stiffness == "capped",
                      tangential_rate=tangential_rate(scene), rotational_mass_kg=rotational_mass(scene, dv))


def contact_bound_from_overlap(dv: Derived, max_overlap_d: float, law: ContactLaw | None = None) -> float:
    """Stability bound (s) of the contact springs given the largest overlap reached (in d):
    the Hertz stiffness at FORCE_MARGIN x the force of that overlap (at least MIN_FORCE_FACTOR
    force units), times CONTACT_SAFETY. Same law as the a-priori bound of timestep_bounds.

    With a normal-force cap (``law.cap_N``) the overlap is no measure of the normal stiffness:
    above the cap the normal force is constant (stiffness zero), so the normal spring is at most
    as stiff as Hertz at the cap force, however deep the overlap. What does grow with the overlap
    is the uncapped Mindlin spring, k_t = (2/7) K sqrt(delta) (F = K delta^1.5), bounded by the
    overlap itself; the capped one, (2/7) min(F_hertz, F_cap) / delta, is stiffest at the cap
    overlap, which every deeper contact has passed. The bound is the tighter of the two (the
    Mindlin one at the overlap that the force margin implies, FORCE_MARGIN^(2/3) x the largest
    overlap, at least that of MIN_FORCE_FACTOR force units, and for the capped spring at most the
    cap overlap), so it stays finite whatever the overlap."""
    # polydisperse: the overlap taken on a pair of the smallest spheres, the least stable one
    # at a given overlap (rate k_eff (1/xi_i + 1/xi_j) ~ R_eff^(-1/2)); equal spheres: as before
    k = dv.smallest_k_hertz
    f_reached = k * (max(max_overlap_d, 0.0) * dv.d) ** 1.5
    f_est = FORCE_MARGIN * max(f_reached, MIN_FORCE_FACTOR * dv.force_unit)
    if law is None or law.cap_N is None:
        k_eff = 1.5 * k ** (2 / 3) * f_est ** (1 / 3)
        # the Mindlin spring, 4/21 of it, bounds the step of freely spinning spheres only
        rate = 1.0 if law is None else max(1.0, TANGENTIAL_OVER_NORMAL_STIFFNESS * law.tangential_rate)
        bound = CONTACT_SAFETY * dv.smallest_drag / (k_eff * rate)
        if law is not None and law.rotational_mass_kg is not None:
            # Mindlin at the Hertz overlap of f_est (k_t = (2/7) F / delta = (2/7) K sqrt(delta))
            delta = (f_est / k) ** (2 / 3)
            bound = min(bound, inertial_bound(law.rotational_mass_kg, MINDLIN_RATIO * f_est / delta))
        return bound
    k_normal = 1.5 * k ** (2 / 3) * min(f_est, law.cap_N) ** (1 / 3)
    # The Mindlin spring at the Hertz overlap of f_est (FORCE_MARGIN^(2/3) x the largest overlap,
    # or that of MIN_FORCE_FACTOR force units): k_t = (2/7) K sqrt(delta). The capped spring,
    # (2/7) min(K delta^1.5, F_cap) / delta, is stiffest at the cap overlap and softer beyond;
    # every contact pushed deeper passes the cap overlap, so the bound holds there.
    delta = (f_est / k) ** (2 / 3)
    if law.capped_mindlin:
        delta = min(delta, (law.cap_N / k) ** (2 / 3))
    k_mindlin = MINDLIN_RATIO * k * math.sqrt(delta)
    bound = CONTACT_SAFETY * dv.smallest_drag / max(k_normal, k_mindlin * law.tangential_rate)
    if law.rotational_mass_kg is not None:
        bound = min(bound, inertial_bound(law.rotational_mass_kg, k_mindlin))
    return bound


def dipole_every_steps(scene: Scene, dv: Derived | None = None) -> int:
    """K of pair mr/dipole (dipole.every_steps): the scene's number, or for "auto"
    AUTO_EVERY_STEPS where the dipolar-motion bound allows K steps of the contact bound."""
    k = scene.dipole.every_steps
    if k != "auto":
        return int(k)
    if not scene.has_dipoles or scene.dipole.style != "point":
        return 1
    bounds = timestep_bounds(scene, dv)
    room = bounds.get("dipolar motion", math.inf) / min(bounds["contact stiffness"], bounds.get("shear strain per step", math.inf))
    return max(1, int(min(AUTO_EVERY_STEPS, room)))


def choose_timestep(scene: Scene, dv: Derived | None = None) -> TimestepChoice:
    bounds = timestep_bounds(scene, dv)
    limited_by = min(bounds, key=bounds.get)
    bound = bounds[limited_by]
    dt = bound if scene.run.timestep_s == "auto" else float(scene.run.timestep_s)
    return TimestepChoice(dt_s=dt, bound_s=bound, limited_by=limited_by, bounds_s=bounds)


def tangential_rotation_factor(scene: Scene) -> float:
    """How much faster than the normal spring the tangential spring relaxes, at least 1
    (4/21 x tangential_rate): with Stokes drag the tangential spring is 0.33x as fast as the
    normal one and bounds nothing; below kinetics.rotational_drag_factor = 0.18 (nearly free
    spinning) it is the faster one, and the contact time step is divided by this factor."""
    return max(1.0, TANGENTIAL_OVER_NORMAL_STIFFNESS * tangential_rate(scene))


def hertz_overlap_d(dv: Derived, force_N: float) -> float:
    """The Hertz overlap (in d) of a pair of the smallest spheres pressed by ``force_N``."""
    return (force_N / dv.smallest_k_hertz) ** (2 / 3) / dv.d


def timestep_problems(scene: Scene, dv: Derived | None = None, forceless_ok: bool = False) -> list[str]:
    """What no time step can run (one line each, naming the scene fields to change): no force
    at all (nothing moves, the bounds are infinite), and contacts so soft that the magnetic
    forces of a chain (EXPECTED_FORCE_FACTOR x F0, the force the contact bound is made for)
    would press two spheres deeper than RUNAWAY_OVERLAP_D, where a run stops. ``forceless_ok``:
    no force is not a problem (given initial positions, whose overlaps push)."""
    dv = dv or derive(scene)
    if expected_contact_force(scene, dv) <= 0 and not forceless_ok:
        return ["no force acts on the spheres (no magnetic moments: field.H_kA_per_m = "
                f"{scene.field.H_kA_per_m:g} / material.saturation_magnetization_A_per_m; shear.rate_per_s = 0; "
                "material.hamaker_J = 0): nothing would move; give a field, a shear rate or a Hamaker constant"]
    if dv.F0 <= 0 or scene.kinetics.normal_force_cap is not None:
        # with the cap a deep overlap is the model's yielding, not a stop (docs/model.md,
        # "Running through the cap"): no overlap limit to refuse against
        return []
    overlap = hertz_overlap_d(dv, EXPECTED_FORCE_FACTOR * dv.F0)
    if overlap <= RUNAWAY_OVERLAP_D:
        return []
    m = scene.material
    factor = (overlap / RUNAWAY_OVERLAP_D) ** 1.5  # K (~ E sqrt(h)) needed, relative to now
    M = dv.moment / dv.volume_particle
    return [
        f"material.youngs_modulus_Pa = {m.youngs_modulus_Pa:.3g} Pa is too soft for the magnetic forces: at "
        f"M = {M:.3g} A/m (field.magnetization = {scene.field.magnetization!r}, field.H_kA_per_m = "
        f"{scene.field.H_kA_per_m:g}) a chain's contacts carry ~{EXPECTED_FORCE_FACTOR:g} F0 = "
        f"{EXPECTED_FORCE_FACTOR * dv.F0:.3g} N, which would press two spheres {overlap:.3g} d into each other "
        f"(a run stops at {RUNAWAY_OVERLAP_D} d), whatever the time step: raise material.youngs_modulus_Pa to at "
        f"least {m.youngs_modulus_Pa * factor:.3g} Pa (allowed up to 1e12) or material.asperity_height_d "
        f"(now {m.asperity_height_d:g}), or lower the magnetization (smaller field or moment)"]
