"""Initial configurations for the implicit-contact prototype, taken from real package runs.

Reads the dump frames of short `mrlammps run` runs of the paper's base scene at N = 300 and
writes the chosen frames (positions in d, box edges, xz tilt) to ``initial_frames.npz``.
The runs (about 16 s of CPU each, 20 ms = strain 2, adaptive dt, dipoles every 8 steps):

    for s in 1 2 3; do
      nice -n 15 mrlammps run examples/paper/base.toml --set system.n_particles=300 \
          --set system.seed=$s --set run.time_s=0.02 --set run.dump_frames=10 \
          -o /tmp/implicit-runs/seed$s --quiet --ranks 1
    done
    python bench/implicit/frames.py /tmp/implicit-runs/seed{1,2,3}

Frames at 12, 16 and 20 ms (strain 1.2, 1.6, 2.0: chained and sheared) of each run.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
FRAME_INDICES = (6, 8, 10)  # of 11 frames every 2 ms


def read_frames(path: Path) -> list[dict]:
    frames = []
    lines = path.read_text().splitlines()
    k = 0
    while k < len(lines):
        assert lines[k].startswith("ITEM: TIMESTEP")
        step = int(lines[k + 1])
        n = int(lines[k + 3])
        b = np.array([[float(v) for v in lines[k + 5 + i].split()] for i in range(3)])
        xz = b[1, 2]
        xlo = b[0, 0] - min(0.0, b[0, 2], xz, b[0, 2] + xz)
        xhi = b[0, 1] - max(0.0, b[0, 2], xz, b[0, 2] + xz)
        cols = lines[k + 8].split()[2:]
        data = np.array([[float(v) for v in lines[k + 9 + i].split()] for i in range(n)])
        order = np.argsort(data[:, cols.index("id")])
        x = data[order][:, [cols.index("x"), cols.index("y"), cols.index("z")]]
        box = np.array([xhi - xlo, b[1, 1] - b[1, 0], b[2, 1] - b[2, 0]])
        frames.append({"step": step, "x": x - np.array([xlo, b[1, 0], b[2, 0]]), "box": box, "tilt": xz})
        k += 9 + n
    return frames


def main(run_dirs: list[str]) -> None:
    xs, boxes, tilts, labels = [], [], [], []
    for rd in run_dirs:
        frames = read_frames(Path(rd) / "dump.lammpstrj")
        for i in FRAME_INDICES:
            f = frames[i]
            xs.append(f["x"])
            boxes.append(f["box"])
            tilts.append(f["tilt"])
            labels.append(f"{Path(rd).name}/frame{i}")
    np.savez_compressed(HERE / "initial_frames.npz", x=np.array(xs), box=np.array(boxes),
                        tilt=np.array(tilts), label=np.array(labels))
    print(f"wrote {len(xs)} frames to {HERE / 'initial_frames.npz'}")


if __name__ == "__main__":
    main(sys.argv[1:])
