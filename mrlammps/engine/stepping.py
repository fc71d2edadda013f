"""The time-step schedule of a run: how many steps, of which dt, until the next sample.

Samples are taken at fixed intervals of simulated time (``Deck.sample_interval_s``). With a
fixed time step (a number in ``run.timestep_s``, or ``run.adaptive_timestep = false``) every
interval is ``Deck.sample_every`` steps of the deck's dt, exactly the standalone deck's
schedule. With the adaptive step (the default for ``timestep_s = "auto"``) the dt of each
interval comes from the stiffest contact reached so far (``model.contact_bound_from_overlap``
on the largest overlap of all samples up to now), capped by the dipolar-motion bound divided
by the dipole evaluation interval K and by the strain-per-step bound, may grow by at most
``model.DT_GROWTH`` per interval, and is shrunk so that a whole number of steps ends exactly
on the next sample time. The first interval uses the a-priori bound of ``model.timestep_bounds``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mrlammps.model.timestep import (
    DT_GROWTH,
    contact_bound_from_overlap,
    contact_law,
    timestep_bounds,
)

# The a-priori bounds the adaptive contact bound (from the largest overlap reached) replaces.
CONTACT_BOUNDS = ("contact stiffness", "tangential spring with rotation", "rotational inertia")


@dataclass(frozen=True)
class Interval:
    n_steps: int
    dt_s: float
    end_time_s: float
    dump: bool  # a dump frame is due at the end of this interval (adaptive schedule only)


class TimeStepper:
    """Plans the sample intervals of one run. ``observe(row)`` after every sample,
    ``next_interval()`` before running one, ``advance(interval)`` after it has run."""

    def __init__(self, deck) -> None:
        self.deck = deck
        self.adaptive = bool(deck.adaptive_timestep)
        self.dt_s = deck.timestep.dt_s
        self.steps_done = 0
        self.time_s = 0.0
        self.intervals_done = 0
        self.max_overlap_d = 0.0
        self.total_steps = deck.total_steps  # fixed schedule (extend() adds to it)
        self.end_time_s = deck.scene.run.time_s  # adaptive schedule (extend() adds to it)
        self.dt_min_s = math.inf
        self.dt_max_s = 0.0
        self.contact_law = contact_law(deck.scene, deck.derived)  # the cap: the overlap bounds no force
        if self.adaptive:
            # Every a-priori bound but the contact ones (which the overlaps replace) still caps
            # dt; the dipolar one over K steps between two dipole evaluations.
            bounds = timestep_bounds(deck.scene, deck.derived)
            caps = [v / (max(1, deck.every_steps) if k == "dipolar motion" else 1)
                    for k, v in bounds.items() if k not in CONTACT_BOUNDS]
            self.cap_s = min(caps, default=math.inf)
            self.n_intervals = max(1, math.ceil(self.end_time_s / deck.sample_interval_s - 1e-9))

    @property
    def done(self) -> bool:
        if self.adaptive:
            return self.intervals_done >= self.n_intervals
        return self.steps_done >= self.total_steps

    def extend(self, extra_s: float) -> None:
        """Run on for about ``extra_s`` more simulated seconds, at the same sample cadence."""
        if self.adaptive:
            # Samples go on on the grid k x sample_interval_s, the last one at the new end.
            self.end_time_s = self.time_s + extra_s
            last_on_grid = math.ceil(self.end_time_s / self.deck.sample_interval_s - 1e-9)
            self.n_intervals = max(self.intervals_done + 1, last_on_grid)
        else:
            self.total_steps = self.steps_done + max(1, math.ceil(extra_s / self.dt_s - 1e-9))

    def observe(self, row: dict[str, float]) -> None:
        overlap = row.get("max_overlap_d", 0.0)
        if math.isfinite(overlap):
            self.max_overlap_d = max(self.max_overlap_d, overlap)

    def bound_s(self) -> float:
        """The adaptive bound for the next interval (before rounding to the sample time)."""
        bound = min(contact_bound_from_overlap(self.deck.derived, self.max_overlap_d, self.contact_law), self.cap_s)
        if self.intervals_done == 0:
            bound = min(bound, self.deck.timestep.bound_s)
        return min(bound, DT_GROWTH * self.dt_s) if self.intervals_done else bound

    def next_interval(self) -> Interval:
        deck = self.deck
        if not self.adaptive:
            n = min(deck.sample_every, self.total_steps - self.steps_done)
            return Interval(n, self.dt_s, (self.steps_done + n) * self.dt_s, False)
        k = self.intervals_done + 1
        end = self.end_time_s if k == self.n_intervals else k * deck.sample_interval_s
        length = end - self.time_s
        n = max(1, math.ceil(length / self.bound_s() - 1e-9))
        dump = bool(deck.dump_every) and (k % deck.dump_every_samples == 0)
        return Interval(n, length / n, end, dump)

    def advance(self, interval: Interval, steps_run: int | None = None) -> None:
        """Book an interval that has run (``steps_run`` < n_steps: it was cut short)."""
        steps = interval.n_steps if steps_run is None else steps_run
        self.steps_done += steps
        self.dt_s = interval.dt_s
        self.dt_min_s = min(self.dt_min_s, interval.dt_s)
        self.dt_max_s = max(self.dt_max_s, interval.dt_s)
        if steps == interval.n_steps:
            self.time_s = interval.end_time_s
            self.intervals_done += 1
        else:
            self.time_s += steps * interval.dt_s

    # What a checkpoint keeps of the schedule (record.checkpoint): with it, a continued run
    # plans its intervals as the run it continues would have (tests/test_continue.py).
    STATE = ("steps_done", "time_s", "intervals_done", "max_overlap_d", "dt_s", "dt_min_s", "dt_max_s")

    def state(self) -> dict[str, float | int | None]:
        return {k: (v if math.isfinite(v) else None) for k in self.STATE for v in [getattr(self, k)]}

    def restore(self, state: dict[str, float | int | None]) -> None:
        """Continue from ``state`` (a checkpoint's) towards this deck's end: run.time_s of the
        continued scene, on the same grid of sample times."""
        for k in self.STATE:
            v = state[k]
            setattr(self, k, (int(v) if k in ("steps_done", "intervals_done") else float(v)) if v is not None
                    else math.inf)
        if self.adaptive:
            self.n_intervals = max(self.intervals_done + 1,
                                   math.ceil(self.end_time_s / self.deck.sample_interval_s - 1e-9))

    def describe(self) -> dict[str, float | str]:
        return {
            "policy": "adaptive" if self.adaptive else "fixed",
            "dt_min_s": self.dt_min_s if math.isfinite(self.dt_min_s) else self.dt_s,
            "dt_max_s": self.dt_max_s or self.dt_s,
            "dt_mean_s": self.time_s / self.steps_done if self.steps_done else self.dt_s,
            "max_overlap_d_seen": self.max_overlap_d,
        }
