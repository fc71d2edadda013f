"""Contacts: Hertz normal force through asperities, Mindlin spring with Coulomb friction,
optional rolling / twisting resistance, the normal-force cap and the per-step spring
(docs/model.md, "Hertz normal contact" to "Rolling and twisting resistance")."""

from __future__ import annotations

from typing import Any

import numpy as np

from mrlammps.deck.errors import DeckError
from mrlammps.deck.physics.base import (
    PLUGIN_MISSING,
    Contribution,
    PairTerm,
    Reading,
    SampleFrame,
    lammps_number,
    syntax,
)
from mrlammps.model import stress
from mrlammps.model.derived import (
    MINDLIN_RATIO,
    Derived,
    hertz_kn_Pa,
    multibody_correction,
    normal_force_cap_N,
)
from mrlammps.scene.schema import Scene

CONTACT_STYLE = "granular"  # LAMMPS hertz + mindlin: the default route
CONTACT_STYLE_PLUGIN = "mr/contact"  # package plugin: normal-force cap and/or per-step spring
# R_eff = R_i R_j / (R_i + R_j) of two equal spheres, in units of d (the reduced length).
R_EFF_D = 0.25


def resistance_models(scene: Scene, kt: float) -> tuple[dict | None, dict | str | None, str]:
    """The rolling and twisting models of the granular pair_coeff (reduced units, d = 1):
    ({"k", "mu"} or None, {"k", "mu"} or "marshall" or None, their comment; "" when the scene
    has neither). ``kt``: the Mindlin coefficient, F_u / d^2. LAMMPS's sds rolling clips the
    rolling "force" at mu_roll |F_n| and torques by R_eff times it; its sds twisting clips the
    torque at mu_twist |F_n|, so mu_twist is a length: twisting_mu R_eff (see scene.Friction)."""
    f = scene.friction
    rolling, twisting, notes = None, None, []
    if f.rolling_mu > 0:
        k_roll = f.rolling_stiffness_ratio * kt  # F_u / d: k_t (F_u / d^2) times d = 1
        rolling = {"k": lammps_number(k_roll), "mu": lammps_number(f.rolling_mu)}
        notes.append(
            f"rolling sds k_roll = {f.rolling_stiffness_ratio:g} k_t d, torque <= {f.rolling_mu:g} R_eff |F_n|"
        )
    if f.twisting == "sds":
        k_tw = f.twisting_stiffness_ratio * kt * R_EFF_D**2
        twisting = {"k": lammps_number(k_tw), "mu": lammps_number(f.twisting_mu * R_EFF_D)}
        notes.append(
            f"twisting sds k_tw = {f.twisting_stiffness_ratio:g} k_t d R_eff^2, torque <= {f.twisting_mu:g} R_eff |F_n|"
        )
    elif f.twisting == "marshall":
        twisting = "marshall"
        notes.append("twisting marshall k_tw = k_t a^2 / 2, torque <= (2/3) mu a |F_n|")
    return rolling, twisting, "".join(f"; {n}" for n in notes) + (", no damping" if notes else "")


class Contacts(Contribution):
    """The package's pair mr/contact (hertz, mindlin, the cap, the per-step spring; the law of
    LAMMPS granular step for step) where the plugin is there, else LAMMPS pair granular (hertz,
    mindlin), which is also the route of rolling / twisting resistance."""

    read_first = True

    def __init__(self, scene: Scene, dv: Derived, use_plugin: bool):
        self.scene, self.dv, self.use_plugin = scene, dv, use_plugin
        self.cap = scene.kinetics.normal_force_cap
        self.capped_mindlin = scene.kinetics.mindlin_stiffness == "capped"
        self.per_step = scene.friction.spring == "per-step"
        # pair mr/contact is LAMMPS granular's hertz + mindlin law step for step
        # (tests/test_contact_options.py), at a fraction of its cost per contact, on a short
        # neighbour list and on OpenMP threads: the route wherever the plugin is there, except
        # for rolling / twisting resistance, which only granular has
        self.resistance = scene.friction.rolling_mu > 0 or scene.friction.twisting != "none"
        self.plugin_pair = self.cap is not None or self.per_step or (use_plugin and not self.resistance)
        self.style = CONTACT_STYLE_PLUGIN if self.plugin_pair else CONTACT_STYLE
        self.labels = ("normal", "tangential") if scene.friction.mu > 0 else ("normal",)
        # Hertz through asperities in LAMMPS's hertz form (model.hertz_kn_Pa), Mindlin k_t = 2/7 k_n.
        self.kn_si = hertz_kn_Pa(scene.material)
        self.kn = self.kn_si * dv.d**2 / dv.force_unit
        self.kt = MINDLIN_RATIO * self.kn

    def check(self, use_plugin: bool) -> None:
        if self.plugin_pair and not use_plugin:
            raise DeckError(PLUGIN_MISSING + "; ".join(
                ([] if self.cap is None else ["kinetics.normal_force_cap"])
                + (["friction.spring = 'per-step'"] if self.per_step else [])
            ))
        if self.cap is not None and not self.scene.has_dipoles:
            raise DeckError(
                "kinetics.normal_force_cap is a multiple of the largest dipolar pair force "
                "F^m_max = 2 F0 c_m(d, 0), which is zero without moments (field.H_kA_per_m or "
                "material.saturation_magnetization_A_per_m is 0): unset the cap"
            )

    def _hertz_comment(self) -> str:
        mat, mu = self.scene.material, self.scene.friction.mu
        return (f"Hertz normal k_n = {self.kn_si:.6g} Pa (E = {mat.youngs_modulus_Pa:g} Pa, nu = {mat.poisson_ratio:g}, "
                f"h = {mat.asperity_height_d:g} d) + Mindlin tangential k_t = 2/7 k_n, Coulomb mu = {mu:g}, no damping")

    def _plugin_term(self) -> PairTerm:
        scene, dv = self.scene, self.dv
        fcap, notes = 0.0, []
        if self.cap is not None:
            c_m = float(multibody_correction(1.0, 0.0)) if scene.field.multibody_correction else 1.0
            fcap = normal_force_cap_N(scene, dv) / dv.force_unit
            notes.append(
                f"|F_n| capped at {self.cap:g} F^m_max = {self.cap:g} x 2 F0 x c_m(d, 0) = {fcap * dv.force_unit:.6g} N "
                f"(c_m(d, 0) = {c_m:.6g})"
            )
            if self.capped_mindlin:
                notes.append("Mindlin k_t = (2/7) |F_n| / delta with the capped F_n (kinetics.mindlin_stiffness)")
        if self.per_step:
            notes.append("tangential spring on each step's increment, F_t = -k_t v_t dt (time-step dependent)")
        n = lammps_number
        coeff = syntax("mr_contact_coeff", kn=n(self.kn), kt=n(self.kt), mu=n(scene.friction.mu), fcap=n(fcap),
                       spring="per-step" if self.per_step else "accumulated", capped_mindlin=self.capped_mindlin)
        return PairTerm(
            name=self.style, style_args=self.style,
            coeff_args=coeff,
            comment=self._hertz_comment() + " (package mr/contact: KN KT MU FCAP SPRING)" + "".join(f"; {note}" for note in notes),
        )

    def _granular_term(self) -> PairTerm:
        mu = self.scene.friction.mu
        if mu > 0:
            comment = self._hertz_comment()
        else:  # no tangential history at all
            comment = f"Hertz normal k_n = {self.kn_si:.6g} Pa, frictionless (mu = 0: no tangential history)"
        rolling, twisting, resistance_comment = resistance_models(self.scene, self.kt)
        coeff = syntax("granular_coeff", kn=lammps_number(self.kn), kt=lammps_number(self.kt), mu=lammps_number(mu),
                       friction=mu > 0, rolling=rolling, twisting=twisting)
        return PairTerm(name=self.style, style_args=self.style, coeff_args=coeff, comment=comment + resistance_comment)

    def pair_terms(self) -> list[PairTerm]:
        return [self._plugin_term() if self.plugin_pair else self._granular_term()]

    def pressure_computes(self) -> list[dict[str, str]]:
        return [{"id": "pres_contact", "substyle": self.style}]

    def context(self) -> dict[str, Any]:
        return {
            # Contact diagnostics: the plugin's compute mr/contacts (global sums over all MPI
            # ranks, read by the Sampler); without the plugin, compute pair/local (this rank's
            # contacts only: one rank).
            "contacts_compute": self.style if self.use_plugin else None,
            "contact_local": not self.use_plugin,
            # per-atom tangential contact virial halves in the dump (compute mr/contacts per-atom
            # output): the analysis needs dz Ft_x per atom, which stress/atom cannot hold
            "dump_contact_virial": bool(self.use_plugin and "tangential" in self.labels),
        }

    def notes(self, deck) -> list[str]:
        scene, out = self.scene, []
        if self.per_step and scene.friction.mu > 0:
            out.append(
                f"friction.spring = 'per-step' (the paper's literal reading): F_t = -k_t v_t dt, clipped at "
                f"mu |F_n|, acts on each step's increment only, so below the Coulomb clip the tangential force "
                f"is proportional to the time step (dt = {deck.timestep.dt_s:.3g} s here): results depend on dt"
            )
        if self.cap is not None:
            out.append(
                f"kinetics.normal_force_cap = {self.cap:g}: |F_n| <= c_cap * 2 F0 c_m(d, 0) "
                "(pair mr/contact); the Coulomb limit uses the capped |F_n|, "
                + ("the Mindlin stiffness k_t = (2/7) |F_n| / delta uses it too (kinetics.mindlin_stiffness = 'capped')"
                   if self.capped_mindlin else "the Mindlin stiffness k_t = 2/7 k_n a is not capped")
                + "; above the cap nothing stops two spheres from passing into each other: overlaps are bounded "
                "only by the flow (docs/model.md, \"Running through the cap\"); contacts_at_cap_fraction and "
                "overlap_p99_d in the time series"
            )
        return out

    def tangential_virial(self, sampler, lmp, volume: float) -> tuple[np.ndarray, int, dict[str, float]]:
        """(tangential contact virial W_t, number of contacts, the overlap columns: largest
        overlap and its 99th percentile in d, fraction of contacts at the normal-force cap)."""
        if self.use_plugin:
            v = sampler.vector(lmp, "contacts", 13)  # compute mr/contacts: over all ranks
            n = int(round(v[9]))
            return v[:9].reshape(3, 3) / volume, n, {
                "max_overlap_d": float(v[10]), "overlap_p99_d": float(v[12]),
                "contacts_at_cap_fraction": float(v[11]) / n if n else 0.0}
        rows = sampler.contacts(lmp)  # compute pair/local: one rank (checked before the run)
        w_t = stress.pair_sum_tensor(rows[:, 1:4], rows[:, 4:7], volume)
        overlaps = 1.0 - rows[:, 0]
        # granular has no cap; the percentile by nearest rank, as compute mr/contacts takes it
        p99 = float(np.sort(overlaps)[max(0, int(np.ceil(0.99 * len(overlaps))) - 1)]) if len(rows) else 0.0
        return w_t, len(rows), {"max_overlap_d": float(np.max(overlaps)) if len(rows) else 0.0,
                                "overlap_p99_d": p99, "contacts_at_cap_fraction": 0.0}

    def read(self, sampler, lmp, frame: SampleFrame) -> Reading:
        volume = frame.volume
        w_t, n_contacts, overlap_columns = self.tangential_virial(sampler, lmp, volume)
        contact6 = sampler.vector(lmp, "pres_contact", 6)
        # contact_split takes per-contact rows; the rows e_a, W_t[a, :] * V sum to W_t exactly
        w_n, w_t = stress.contact_split(contact6, np.eye(3), w_t * volume, volume)
        tensors = {"normal": w_n}
        if "tangential" in self.labels:
            tensors["tangential"] = w_t
        return Reading(tensors=tensors, columns={"contact_number": 2.0 * n_contacts / sampler.n, **overlap_columns})
