"""Stress-controlled shear (creep; docs/model.md, "Stress-controlled shear"): the shear rate
of each sample interval set from the stress measured at the sample before it.

In the overdamped model the imposed shear stress sigma is carried by the liquid and the
particles, sigma = eta gdot + tau_p. The particles' plate stress tau_p answers the rate at once
(spheres pushed into each other by the flow: a particle viscosity eta_p, which can exceed the
liquid's) and the strain over time (the structure's elasticity). The controller drives the
error sigma - eta gdot - tau_p to zero: each sample interval's rate is the last one plus
gain x error / eta (from the last sample), clipped to +- shear.rate_per_s (which sets the time
step). The plain fixed point gdot = (sigma - tau_p) / eta would oscillate as soon as
eta_p > eta; the relaxation with gain g converges for eta_p / eta < 2 / g - 1 (7 at the first
gain 0.25), and where the rate still swings from one interval to the next (its increments
alternating in sign over a window of samples) the gain is halved, down to 1/64. The rate and
the gain of each interval are in the time series, so a continued run goes on from its last
sample. A stress below what the structure holds drives the rate to zero (creep to a stop); one
above it keeps the suspension flowing at the rate that carries the stress. The interval is
short against eta / G (deck.build.control_interval_s).
"""

from __future__ import annotations

# The stress the controller reads: the headline plate stress of the particles.
CONTROLLED_STRESS = "tau_plate_total_Pa"


FIRST_GAIN = 0.25
MIN_GAIN = 1.0 / 64
SWING_WINDOW = 8  # samples: the rate swings when its increments alternate in sign over them


class StressControl:
    """The rate of each interval of a stress-controlled run and the strain it imposed.
    ``rows``: the samples a continued run starts from (its state is in them)."""

    def __init__(self, scene, rows: list[dict[str, float]] | None = None):
        shear = scene.shear
        self.stress_Pa = float(shear.stress_Pa)
        self.viscosity_Pa_s = float(scene.fluid.viscosity_Pa_s)
        self.cap_per_s = float(shear.rate_per_s)
        self.rate_per_s = 0.0  # of the interval that ended at the last sample
        self.gain = FIRST_GAIN  # of that interval
        self.strain = 0.0
        if rows:
            last = rows[-1]
            self.rate_per_s, self.strain = float(last["strain_rate_per_s"]), float(last["strain"])
            self.gain = float(last["control_gain"])

    def next_rate(self, rows: list[dict[str, float]]) -> tuple[float, float]:
        """(rate, gain) for the interval after the last of ``rows``."""
        last = rows[-1]
        gain = self.gain
        recent = rows[-(SWING_WINDOW + 1):]
        if len(recent) == SWING_WINDOW + 1 and gain > MIN_GAIN and all(r["control_gain"] == gain for r in recent):
            steps = [b["strain_rate_per_s"] - a["strain_rate_per_s"] for a, b in zip(recent, recent[1:])]
            flips = sum(1 for a, b in zip(steps, steps[1:]) if a * b < 0)
            if flips >= SWING_WINDOW - 2:  # swinging: halve the gain (once per window)
                gain = max(MIN_GAIN, gain / 2)
        error = self.stress_Pa - self.viscosity_Pa_s * float(last["strain_rate_per_s"]) - float(last[CONTROLLED_STRESS])
        rate = float(last["strain_rate_per_s"]) + gain * error / self.viscosity_Pa_s
        return max(-self.cap_per_s, min(self.cap_per_s, rate)), gain

    def advance(self, rate_per_s: float, gain: float, duration_s: float) -> None:
        """Book an interval of ``duration_s`` run at ``rate_per_s`` (chosen with ``gain``)."""
        self.rate_per_s, self.gain = rate_per_s, gain
        self.strain += rate_per_s * duration_s
