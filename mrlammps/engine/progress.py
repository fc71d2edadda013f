"""Progress of one run: a tqdm bar in simulated time on a terminal, a few plain lines in a
log file."""

from __future__ import annotations

import sys
import time

from tqdm import tqdm

from mrlammps.deck.build import Deck
from mrlammps.deck.cost import format_duration

PLAIN_PROGRESS_LINES = 10  # without a terminal: one line per tenth of the run


class RunProgress:
    """tqdm bar in simulated time, with steps/s and ETA, on a terminal; a few plain lines
    when stdout or stderr is not a terminal (a log file); silent when not wanted."""

    def __init__(self, deck: Deck, enabled: bool, first_step: int = 0, first_time_s: float = 0.0):
        """``first_step``, ``first_time_s``: where a continued run starts (its rate and ETA
        count from there)."""
        self.first_step, self.first_time_s = first_step, first_time_s
        self.bar = None
        self.plain = enabled and not (sys.stderr.isatty() and sys.stdout.isatty())
        self.deck, self.started, self.next_line = deck, time.perf_counter(), 1
        if enabled and not self.plain:

            # In simulated milliseconds: with the adaptive step the number of steps is not known ahead.
            self.bar = tqdm(
                total=round(deck.scene.run.time_s * 1e3, 9), unit="ms", desc=deck.scene.name, file=sys.stderr,
                dynamic_ncols=True, smoothing=0.1, mininterval=0.5 if sys.stderr.isatty() else 10.0,
                bar_format="{l_bar}{bar}| {n:.3g}/{total:.3g} ms simulated [{elapsed}<{remaining}{postfix}]",
            )
        self.last = first_time_s * 1e3
        if self.bar is not None and first_time_s:
            self.bar.update(self.last)

    def __call__(self, row: dict[str, float], steps: int) -> None:
        if self.plain:
            self._line(row, steps)
        if self.bar is None:
            return
        now_ms = row["time_s"] * 1e3
        self.bar.update(now_ms - self.last)
        self.last = now_ms
        self.bar.set_postfix_str(
            f"sim time {row['time_s'] * 1e3:.2f} ms (step {steps}), tau_plate {row['tau_plate_total_Pa']:.3g} Pa, "
            f"contacts/sphere {row['contact_number']:.2f}",
            refresh=False,  # the bar redraws at its own pace (mininterval), not at every sample
        )

    def _line(self, row: dict[str, float], steps: int) -> None:
        # In simulated time: the adaptive step does not know its number of steps ahead.
        total, now = self.deck.scene.run.time_s, row["time_s"]
        if now * PLAIN_PROGRESS_LINES < self.next_line * total * (1 - 1e-9):
            return
        self.next_line = int(now * PLAIN_PROGRESS_LINES / total * (1 + 1e-9)) + 1
        wall = time.perf_counter() - self.started
        rate = (steps - self.first_step) / wall if wall > 0 else float("nan")
        done = now - self.first_time_s
        eta = wall * (total - now) / done if done > 0 else float("nan")
        print(f"{self.deck.scene.name}: {min(100, int(100 * now / total + 1e-9)):3d}% t = {now * 1e3:.4g} of "
              f"{total * 1e3:.4g} ms, step {steps}, tau_plate = {row['tau_plate_total_Pa']:.3g} Pa, "
              f"{rate:.0f} steps/s, ETA {format_duration(max(0.0, eta))}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
