"""Start-up of steady shear: the stress overshoot (docs/model.md, "Start-up of steady shear").

Field and shear start together at t = 0, so a steady run's time series begins with the
start-up transient. Its peak is taken from the series smoothed by a centred running mean of
``smooth_samples`` samples (the largest raw sample of a noisy series is biased upward by the
noise), over the samples before the averaging window; the steady value is the window's mean.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

STARTUP_SMOOTH_SAMPLES = 5


def startup_overshoot(time_s, strain, stress_Pa, average_from_s: float,
                      smooth_samples: int = STARTUP_SMOOTH_SAMPLES) -> dict[str, Any] | None:
    """Peak stress of the start-up (before ``average_from_s``), the strain at the peak, the
    steady mean (from ``average_from_s`` on) and their ratio. None when either part is empty."""
    t = np.asarray(time_s, dtype=float)
    g = np.asarray(strain, dtype=float)
    tau = np.asarray(stress_Pa, dtype=float)
    before, window = t < average_from_s, t >= average_from_s
    if before.sum() < 1 or window.sum() < 1:
        return None
    k = max(1, int(smooth_samples))
    if k > 1 and len(tau) >= k:
        # centred running mean; the ends average over the samples there are
        kernel = np.ones(k)
        smooth = np.convolve(tau, kernel, "same") / np.convolve(np.ones_like(tau), kernel, "same")
    else:
        smooth = tau
    i = int(np.argmax(np.where(before, smooth, -np.inf)))
    steady = float(tau[window].mean())
    peak = float(smooth[i])
    return {
        "startup_peak_Pa": peak,
        "startup_peak_strain": float(g[i]),
        "startup_peak_time_s": float(t[i]),
        "startup_steady_Pa": steady,
        "overshoot_ratio": peak / steady if steady != 0 else math.nan,
        "smooth_samples": k,
    }
