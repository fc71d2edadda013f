"""One sample of every diagnostic from a live LAMMPS instance: the stress per contribution
and kind (plate, xz, paper), the normal-stress diagonal, energies, contact number and
largest overlap, in SI units."""

from __future__ import annotations

import numpy as np

from mrlammps.deck.build import Deck
from mrlammps.deck.physics.base import SampleFrame
from mrlammps.engine.lammps_loader import lammps_module
from mrlammps.model import stress
from mrlammps.model.units import Units


def timeseries_columns(contributions: list[str], oscillatory: bool = False, staged: bool = False,
                       stress_controlled: bool = False, induction_fix: bool = False) -> list[str]:
    # oscillatory shear adds the imposed rate gamma0 omega cos(omega t) (the Lissajous plot's
    # second axis); "strain" is then gamma0 sin(omega t), the box tilt / L_z. A staged run
    # adds its stage (0, 1, ...: the stage of the interval that ended at the sample; the
    # sample on a boundary ends the earlier stage), with that stage's rate and field.
    cols = ["step", "time_s", "strain", "dt_s"] + (["strain_rate_per_s"] if oscillatory else [])
    if staged:
        cols += ["stage", "strain_rate_per_s", "H_kA_per_m"]
    if stress_controlled:  # the rate (and gain) the controller set for the interval that ended at the sample
        cols += ["strain_rate_per_s", "control_gain"]
    for kind in stress.STRESS_KINDS:
        cols += [f"tau_{kind}_{c}_Pa" for c in contributions] + [f"tau_{kind}_total_Pa"]
    cols += ["W_xx_total_Pa", "W_yy_total_Pa", "W_zz_total_Pa"]
    if "magnetic" in contributions:
        cols.append("magnetic_energy_per_particle_J")
    # the overlap distribution's tail and the share of contacts at the normal-force cap (0
    # without one): what tells yielding through the cap from a blow-up (docs/model.md)
    cols += ["contact_number", "max_overlap_d", "overlap_p99_d", "contacts_at_cap_fraction"]
    if induction_fix:  # fix mr/induction's refreshes taken stalled (model.induction.STALL_ACCEPT)
        cols += ["induction_stalled_refreshes", "induction_stalled_max_change"]
    return cols


class Sampler:
    """Reads one sample of every diagnostic from a live LAMMPS instance (reduced units in,
    SI out)."""

    def __init__(self, deck: Deck):
        self.deck = deck
        self.dv = deck.derived
        self.units = Units.of(deck.derived)  # the one conversion of reduced stress to Pa
        self.n = deck.scene.system.n_particles
        self.gdot_red = float(deck.context["shear_rate"])  # reduced shear rate: tilt strain per reduced time
        self.protocol = deck.protocol  # the rate and field at each time (a staged run's stages)
        self.stage = 0  # the stage of the sample being read (Dipoles.read: its field's Zeeman energy)
        self.control = None  # stress-controlled shear: the engine's StressControl (strain and rate)
        mod = lammps_module()
        self.GLOBAL, self.LOCAL = mod.LMP_STYLE_GLOBAL, mod.LMP_STYLE_LOCAL
        self.SCALAR, self.VECTOR, self.ARRAY = mod.LMP_TYPE_SCALAR, mod.LMP_TYPE_VECTOR, mod.LMP_TYPE_ARRAY

    def vector(self, lmp, cid: str, n: int) -> np.ndarray:
        """The first ``n`` entries of global compute ``cid``'s vector."""
        v = lmp.numpy.extract_compute(cid, self.GLOBAL, self.VECTOR)
        return np.array(v[:n], dtype=float)

    def contacts(self, lmp) -> np.ndarray:
        """This rank's rows of the deck's `compute contacts` (read_contacts)."""
        return read_contacts(lmp)

    def gather(self, lmp, name: str) -> np.ndarray:
        """Per-atom ``name`` (3 columns) of all atoms on every rank, ordered by atom id
        (collective: every rank must call it)."""
        raw = lmp.gather_atoms(name, 1, 3)
        return np.ctypeslib.as_array(raw).reshape(self.n, 3).copy()

    def sample(self, lmp, time_s: float | None = None, dt_s: float | None = None) -> dict[str, float]:
        """One row at the current step. ``time_s``: the simulated time (default step x the
        deck's dt; the adaptive schedule passes its own); ``dt_s``: the last step's dt.
        Each physics contribution reads its own virial (mrlammps.deck.physics); the contacts first."""
        scene = self.deck.scene
        dt_s = self.deck.timestep.dt_s if dt_s is None else dt_s
        boxlo, boxhi, xy, yz, xz, _, _ = lmp.extract_box()
        lx, ly, lz = (boxhi[k] - boxlo[k] for k in range(3))
        step = int(lmp.get_thermo("step"))
        # The tilt strain of the last step, which its forces did not see (docs/lammps-notes.md: the
        # one-step lag); read by the contributions that recompute pairs from positions.
        t_now = step * self.deck.timestep.dt_s if time_s is None else time_s
        self.last_step_strain = self.protocol.strain_increment(t_now, dt_s) if step > 0 else 0.0
        if self.control is not None:
            self.last_step_strain = self.control.rate_per_s * dt_s if step > 0 else 0.0
        self.stage = self.protocol.index_at(t_now)
        frame = SampleFrame(np.asarray(boxlo), lx, ly, lz, xy, xz, yz, step, dt_s)
        readings = {id(c): c.read(self, lmp, frame) for c in sorted(self.deck.physics, key=lambda c: not c.read_first)}
        tensors = {label: t for c in self.deck.physics for label, t in readings[id(c)].tensors.items()}
        contributions = self.deck.contributions

        time_s = step * self.deck.timestep.dt_s if time_s is None else time_s
        row: dict[str, float] = {
            "step": step,
            "time_s": time_s,
            "strain": self.protocol.strain_at(time_s),
            "dt_s": dt_s,  # of the step that ended here (the adaptive step changes it between samples)
        }
        if scene.shear.oscillatory:
            row["strain_rate_per_s"] = scene.shear.rate_at(time_s)
        if self.control is not None:
            row.update(strain=self.control.strain, strain_rate_per_s=self.control.rate_per_s,
                       control_gain=self.control.gain)
        if self.protocol.staged:
            row.update(stage=self.stage, strain_rate_per_s=self.protocol.rate_of(self.stage),
                       H_kA_per_m=self.protocol.field_of(self.stage))
        for kind in stress.STRESS_KINDS:
            total = 0.0
            for c in contributions:
                value = self.units.stress_to_Pa(stress.shear_numbers(c, tensors[c])[kind])
                row[f"tau_{kind}_{c}_Pa"] = value
                total += value
            row[f"tau_{kind}_total_Pa"] = total
        w_total = sum(tensors[c] for c in contributions)
        for a, axis in enumerate("xyz"):
            row[f"W_{axis}{axis}_total_Pa"] = self.units.stress_to_Pa(w_total[a, a])
        for c in self.deck.physics:  # magnetic energy, then contact number and largest overlap
            row.update(readings[id(c)].columns)
        return row


def read_contacts(lmp) -> np.ndarray:
    """Rows of the deck's `compute contacts` (dist dx dy dz p1 p2 p3: overlapping pairs,
    dx = x_i - x_j, p = tangential force on i), reduced units: compute mr/contacts (plugin)
    or pair/local. Local data: this rank's contacts only (complete on one rank)."""
    mod = lammps_module()
    nrows = lmp.extract_compute("contacts", mod.LMP_STYLE_LOCAL, mod.LMP_SIZE_ROWS)
    if not nrows:
        return np.zeros((0, 7))
    arr = lmp.numpy.extract_compute("contacts", mod.LMP_STYLE_LOCAL, mod.LMP_TYPE_ARRAY)
    return np.array(arr, dtype=float).reshape(-1, 7)
