"""Helpers shared by the tests of runs that are stopped and continued, and of the box tilt."""

from __future__ import annotations


def dump_tilts(path) -> dict[int, float]:
    """The xz tilt of each dump frame, by step (ITEM: BOX BOUNDS xy xz yz, second line)."""
    out = {}
    for block in path.read_text().split("ITEM: TIMESTEP\n")[1:]:
        lines = block.splitlines()
        box = next(k for k, line in enumerate(lines) if line.startswith("ITEM: BOX BOUNDS"))
        out[int(lines[0])] = float(lines[box + 2].split()[2])
    return out


def folded_tilt(strain: float, edge: float) -> float:
    """The tilt strain x L folded into [-L/2, L/2] by fix deform's box flips."""
    tilt = strain * edge
    return tilt - edge * round(tilt / edge)


class StopAt:
    """A stop request (engine.interrupts.StopRequest's interface) that the engine sees at its
    ``samples``-th sample: a run interrupted there, as by Ctrl-C."""

    def __init__(self, samples: int):
        self.samples, self.calls = samples, 0

    @property
    def requested(self) -> bool:
        self.calls += 1
        return self.calls >= self.samples

    def ask(self, signum=None) -> None:
        pass
