"""Pictures of a run's dump: snapshots of one frame and movies of the whole run.

Two renderers draw the same thing, spheres to scale coloured by cluster class
(``mrlammps.analyses.structure``: single, chain, thick_chain, plate, compact), the sliding (tilted)
box, and the simulated time in ms:

- ``"ovito"``: OVITO's Tachyon ray tracer (ambient occlusion), a side view along y (x the
  flow, z the field and gradient) and a top view down z, one image. Optional:
  ``pip install ovito`` (in the source checkout: ``pip install ".[ovito]"``); headless rendering needs the system's Vulkan loader and
  Mesa drivers (Debian/Ubuntu: ``apt-get install libvulkan1 mesa-vulkan-drivers``).
- ``"matplotlib"``: the same two projections drawn flat, each sphere a circle of radius
  d/2 in data units (equal aspect), stacked by depth, nearer spheres brighter.

``"auto"`` uses OVITO when it can be imported and matplotlib otherwise. Lengths are in d
(the dump's unit), times the frames' simulated times (``mrlammps.analyses.dumps.open_dump``).

Public API: ``snapshot(run_dir, frame=-1, out_png=None, time_s=None, renderer="auto",
size=(1600, 800))`` -> PNG path; ``movie(run_dir, out, renderer="matplotlib", fps=4,
size=(1200, 600))`` -> MP4 (imageio-ffmpeg) or GIF (Pillow) path; ``frame_view``,
``render_matplotlib``, ``render_ovito``, ``ovito_unavailable`` (the reason, or None).
"""

from __future__ import annotations

import ctypes
import sys
import tempfile
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.colors import to_hex, to_rgb
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from MDAnalysis.lib.mdamath import triclinic_vectors

from mrlammps.analyses.dumps import open_dump
from mrlammps.analyses.plots import caption_conditions, condition, subplots
from mrlammps.analyses.structure import (
    CLASS_COLORS,
    CLASSES,
    CONTACT_TOL,
    frame_clusters,
)
from mrlammps.record.files import SNAPSHOT_PREFIX
from mrlammps.record.run_record import RunRecord
from mrlammps.scene.tomlio import dotted_fields

RENDERERS = ("auto", "ovito", "matplotlib")
# How to install an optional renderer or writer: the packages themselves (whatever installed
# mrlammps), or the extra of the source checkout (mrlammps is not on PyPI).
OVITO_INSTALL = 'pip install ovito (in the mrlammps source checkout: pip install ".[ovito]")'
MOVIE_INSTALL = 'pip install imageio imageio-ffmpeg (in the mrlammps source checkout: pip install ".[movie]")'
PAGE_IN = 12.0  # matplotlib snapshots: layout width in inches


class SnapshotError(ValueError):
    """A bad frame, time or renderer request (one line, for the command line)."""

@dataclass
class FrameView:
    """One dump frame, ready to draw: positions and radii in d, box (MDAnalysis dimensions),
    the box's three edge vectors, the cluster class of every particle (file order), and
    the frame's step, time and the run's fixed conditions for the title."""

    frame: int
    step: int
    time_s: float
    positions: np.ndarray
    radii: np.ndarray
    ids: np.ndarray
    dimensions: np.ndarray
    cell: np.ndarray  # rows a, b, c (d)
    classes: np.ndarray
    conditions: str = ""


SNAPSHOT_FIELDS = ("system.n_particles", "system.volume_fraction", "field.H_kA_per_m", "shear.rate_per_s",
                   "friction.mu")


def _conditions(run_dir: Path) -> str:
    """N, phi, H, rate, mu, then every field the run sets away from the default scene (its
    rotation, cap, Ms ...: a picture of the literal preset is not one of the default model)."""
    try:
        fields = dotted_fields(RunRecord(run_dir).scene_data)
        return ", ".join(condition(k, v) for k, v in caption_conditions(fields, first=SNAPSHOT_FIELDS).items())
    except Exception:  # noqa: BLE001  - a title without conditions is still a picture
        return ""


def frame_index(run_dir: str | Path, frame: int | None = None, time_s: float | None = None) -> int:
    """Index of the frame asked for: by time (nearest frame) or by index (negative from the end)."""

    u = open_dump(run_dir)
    n = u.trajectory.n_frames
    if time_s is not None:
        times = np.array([ts.time for ts in u.trajectory])
        if u.trajectory.units.get("time") != "s":
            raise SnapshotError(f"{run_dir}: no summary.json, so the dump's times are unknown; give a frame index")
        slack = (times[-1] - times[0]) / max(1, n - 1) / 2  # half a frame spacing
        if not times[0] - slack <= time_s <= times[-1] + slack:
            raise SnapshotError(f"--time {time_s * 1e3:.4g} ms: the dump's frames cover "
                                f"{times[0] * 1e3:.4g}-{times[-1] * 1e3:.4g} ms")
        return int(np.argmin(np.abs(times - time_s)))
    frame = -1 if frame is None else frame
    if not -n <= frame < n:
        raise SnapshotError(f"frame {frame} out of range: the dump has {n} frames (0..{n - 1}, or -1 for the last)")
    return frame % n


def frame_step_time(run_dir: str | Path, frame: int) -> tuple[int, float]:
    """(step, simulated time in s) of dump frame ``frame`` (time NaN when the run's times are unknown)."""
    u = open_dump(run_dir)
    ts = u.trajectory[frame]
    return int(ts.data["step"]), float(ts.time) if u.trajectory.units.get("time") == "s" else float("nan")


def frame_view(run_dir: str | Path, frame: int = -1, tol: float | None = None) -> FrameView:
    """Positions, radii, box and cluster classes of one frame (``analyses.structure.frame_clusters``)."""

    run_dir = Path(run_dir)
    u = open_dump(run_dir)
    ts = u.trajectory[frame_index(run_dir, frame)]
    pos = u.atoms.positions.astype(np.float64)
    radii = (np.asarray(ts.data["radius"], dtype=np.float64) if "radius" in ts.data
             else np.full(len(pos), 0.5))
    fc = frame_clusters(pos, ts.dimensions, CONTACT_TOL if tol is None else tol)
    classes = np.asarray(fc["clusters"]["class"][fc["labels"]], dtype=object)
    time_s = float(ts.time) if u.trajectory.units.get("time") == "s" else float("nan")
    return FrameView(frame=int(ts.frame), step=int(ts.data["step"]), time_s=time_s, positions=pos, radii=radii,
                     ids=np.asarray(u.atoms.ids), dimensions=np.asarray(ts.dimensions, dtype=np.float64),
                     cell=np.asarray(triclinic_vectors(ts.dimensions), dtype=np.float64), classes=classes,
                     conditions=_conditions(run_dir))


def _time_text(view: FrameView) -> str:
    t = f"t = {view.time_s * 1e3:.3g} ms" if np.isfinite(view.time_s) else f"step {view.step}"
    return f"{t} (frame {view.frame}, step {view.step})"


def _class_counts(view: FrameView) -> dict[str, int]:
    return {name: int((view.classes == name).sum()) for name in CLASSES}


def _box_segments(cell: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The 12 edges of the parallelepiped spanned by the rows of ``cell`` (origin 0)."""
    a, b, c = cell
    corners = {(i, j, k): i * a + j * b + k * c for i in (0, 1) for j in (0, 1) for k in (0, 1)}
    segs = []
    for key, p in corners.items():
        for axis in range(3):
            if key[axis] == 0:
                other = list(key)
                other[axis] = 1
                segs.append((p, corners[tuple(other)]))
    return segs


# Projections: (title, horizontal axis, vertical axis, depth axis, +1 if larger depth is nearer)
VIEWS = (("side view (xz): flow x, field and gradient z", 0, 2, 1, -1),
         ("top view (xy), looking down z", 0, 1, 2, +1))


def render_matplotlib(view: FrameView, out_png: str | Path, size: tuple[int, int] = (1600, 800)):
    """Side (xz) and top (xy) projections, each sphere a circle of radius r in data units.
    Returns (path, figure axes) with the figure closed; the axes keep their collections."""

    # The layout is drawn on a 12-inch-wide page and the dpi scales it to the pixels asked
    # for, so that a small image is the same picture, smaller (nothing clipped or collapsed).
    dpi = size[0] / PAGE_IN

    fig, axs = subplots(1, 2, figsize=(PAGE_IN, PAGE_IN * size[1] / size[0]), dpi=dpi, layout="constrained")
    rgb = np.array([to_rgb(CLASS_COLORS[c]) for c in view.classes])
    segs = _box_segments(view.cell)
    for ax, (title, h, v, depth, sign) in zip(axs, VIEWS):
        z = sign * view.positions[:, depth]
        order = np.argsort(z)  # far first, near last (drawn on top)
        shade = 0.55 + 0.45 * (z - z.min()) / max(np.ptp(z), 1e-9)  # nearer: brighter
        circles = [Circle((view.positions[i, h], view.positions[i, v]), view.radii[i]) for i in order]
        faces = np.clip(rgb[order] * shade[order, None] + (1 - shade[order, None]) * 0.25, 0, 1)
        coll = PatchCollection(circles, facecolors=faces, edgecolors="0.15", linewidths=0.3)
        coll.set_gid("spheres")
        ax.add_collection(coll)
        ax.add_collection(LineCollection([[(p[h], p[v]), (q[h], q[v])] for p, q in segs], colors="k", linewidths=1.0))
        lo = np.min([np.minimum(p, q) for p, q in segs], axis=0) - 0.6
        hi = np.max([np.maximum(p, q) for p, q in segs], axis=0) + 0.6
        ax.set_xlim(lo[h], hi[h])
        ax.set_ylim(lo[v], hi[v])
        ax.set_aspect("equal")
        ax.set_xlabel(f"{'xyz'[h]} / d")
        ax.set_ylabel(f"{'xyz'[v]} / d")
        ax.set_title(title, fontsize=10)
    handles = [Line2D([], [], marker="o", ls="", markersize=9, markerfacecolor=CLASS_COLORS[name], markeredgecolor="0.15",
                      label=f"{name.replace('_', ' ')} ({n})") for name, n in _class_counts(view).items()]
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=9,
               title="cluster class (particles)", title_fontsize=9, frameon=False)
    title = "\n".join(textwrap.wrap(f"{_time_text(view)}; {view.conditions}; spheres to scale (d = 1)", 120))
    fig.suptitle(title, fontsize=12)
    out_png = Path(out_png)
    fig.savefig(out_png, dpi=dpi)
    return out_png, axs


def ovito_unavailable() -> str | None:
    """Why the OVITO renderer cannot be used here, or None if it can."""
    try:
        import ovito  # noqa: F401, PLC0415
        import ovito.vis  # noqa: F401, PLC0415
    except Exception as exc:  # noqa: BLE001  - ImportError, or a missing system library
        return f"ovito cannot be imported ({exc}); {OVITO_INSTALL}"
    if sys.platform.startswith("linux"):

        try:  # OVITO's renderers load the Vulkan loader at render time, not at import
            ctypes.CDLL("libvulkan.so.1")
        except OSError:
            return ("the system's Vulkan loader libvulkan.so.1 is missing (Debian/Ubuntu: "
                    "apt-get install libvulkan1 mesa-vulkan-drivers)")
    return None


def render_ovito(view: FrameView, run_dir: str | Path, out_png: str | Path, size: tuple[int, int] = (1600, 800),
                 quality: str = "high") -> Path:
    """Side and top view in one image by OVITO's Tachyon renderer (``quality="draft"``: no
    ambient occlusion, fewer samples)."""
    from ovito.io import import_file  # noqa: PLC0415
    from ovito.pipeline import Pipeline, StaticSource  # noqa: PLC0415
    from ovito.vis import TachyonRenderer, TextLabelOverlay, Viewport  # noqa: PLC0415


    source = import_file(str(RunRecord(Path(run_dir)).dump_path), multiple_frames=True)
    # every frame of the file (multiple_frames), counted first: asked for a frame while OVITO still scans the
    # file, compute() may give frame 0 (seen under load in CI, 2026-12-23), and the snapshot
    # would show the unsheared start under the title of the frame asked for
    frames = source.source.num_frames
    data = source.compute(view.frame)
    if frames <= view.frame or data.attributes.get("Timestep") != view.step:
        raise SnapshotError(f"OVITO read step {data.attributes.get('Timestep')} of the dump ({frames} frames) for "
                            f"frame {view.frame} (step {view.step}); use --renderer matplotlib")
    # Colour by class, matched by atom id (OVITO keeps the file's order; MDAnalysis sorts by id)
    by_id = dict(zip(view.ids.tolist(), view.classes.tolist()))
    ids = np.asarray(data.particles["Particle Identifier"])
    data.particles_.create_property("Color", data=np.array([to_rgb(CLASS_COLORS[by_id[i]]) for i in ids]))
    data.cell.vis.line_width = 0.06
    data.cell.vis.rendering_color = (0.0, 0.0, 0.0)
    # A static pipeline of this one frame: zoom_all() fits the scene at animation frame 0,
    # which for the whole trajectory would be the unsheared frame-0 cell.
    pipeline = Pipeline(source=StaticSource(data=data))
    pipeline.add_to_scene()
    try:
        half = (size[0] // 2, size[1])
        side = Viewport(type=Viewport.Type.Ortho, camera_dir=(0, 1, 0), camera_up=(0, 0, 1))
        top = Viewport(type=Viewport.Type.Ortho, camera_dir=(0, 0, -1), camera_up=(0, 1, 0))
        condition_lines = textwrap.wrap(view.conditions, 52)
        extra = 0.09 * max(0, len(condition_lines) - 2)  # more lines of conditions than the two the zoom leaves room for
        for vp, name in ((side, "side view (xz)"), (top, "top view (xy)")):
            vp.zoom_all(size=half)
            vp.fov *= 1.2 + extra  # room for the labels
            up = np.asarray(vp.camera_up, dtype=float)
            vp.camera_pos = tuple(np.asarray(vp.camera_pos, dtype=float) - up / np.linalg.norm(up) * vp.fov * extra * 0.5)
            vp.overlays.append(TextLabelOverlay(text=name, font_size=0.045, offset_y=-0.005,
                                                text_color=(0.1, 0.1, 0.1)))
        side.overlays.append(TextLabelOverlay(text=_time_text(view), font_size=0.04, offset_y=-0.06,
                                              text_color=(0.1, 0.1, 0.1)))
        # the class legend, each name in its own colour (OVITO labels take HTML), two lines
        items = [f'<span style="color:{to_hex(CLASS_COLORS[name])}">&#9679; {name.replace("_", " ")} ({n})</span>'
                 for name, n in _class_counts(view).items()]
        legend = ('<span style="font-family:sans-serif">' + "&nbsp; ".join(items[:3]) + "<br>"
                  + "&nbsp; ".join(items[3:]) + "</span>")
        top.overlays.append(TextLabelOverlay(text=legend, font_size=0.035, alignment=_qt_bottom_left(),
                                             offset_y=0.01, text_color=(0.1, 0.1, 0.1)))
        conditions = '<span style="font-family:sans-serif">' + "<br>".join(condition_lines) + "</span>"
        side.overlays.append(TextLabelOverlay(text=conditions, font_size=0.035,
                                              alignment=_qt_bottom_left(), offset_y=0.01,
                                              text_color=(0.1, 0.1, 0.1)))
        renderer = (TachyonRenderer(ambient_occlusion=True, antialiasing_samples=12) if quality == "high"
                    else TachyonRenderer(ambient_occlusion=False, shadows=False, antialiasing_samples=2))
        out_png = Path(out_png)
        side.render_image(size=tuple(size), filename=str(out_png), renderer=renderer,
                          layout=[(side, (0.0, 0.0, 0.5, 1.0)), (top, (0.5, 0.0, 0.5, 1.0))])
    finally:
        pipeline.remove_from_scene()
    return out_png


def _qt_bottom_left():
    from PySide6.QtCore import Qt  # noqa: PLC0415  (ships with ovito)

    return Qt.AlignmentFlag.AlignBottom | Qt.AlignmentFlag.AlignLeft


def choose_renderer(renderer: str) -> str:
    """The renderer ``renderer`` resolves to on this machine ("auto": OVITO if it imports);
    SnapshotError for an unknown one or OVITO asked for and missing."""
    if renderer not in RENDERERS:
        raise SnapshotError(f"renderer {renderer!r}: choose one of {', '.join(RENDERERS)}")
    if renderer == "auto":
        return "matplotlib" if ovito_unavailable() else "ovito"
    if renderer == "ovito":
        reason = ovito_unavailable()
        if reason:
            raise SnapshotError(f"renderer 'ovito': {reason}")
    return renderer


def snapshot(run_dir: str | Path, frame: int = -1, out_png: str | Path | None = None, *,
             time_s: float | None = None, renderer: str = "auto", size: tuple[int, int] = (1600, 800),
             tol: float | None = None) -> Path:
    """PNG of one frame (by index, or the nearest to ``time_s``) of ``size`` pixels; ``tol``:
    the contact tolerance of the cluster classes (analyses.structure.CONTACT_TOL). Default file:
    run_dir/snapshot_<step>.png."""
    run_dir = Path(run_dir)
    which = choose_renderer(renderer)
    view = frame_view(run_dir, frame_index(run_dir, frame, time_s), tol)
    if not out_png:  # the package's own name in the run directory: in its file list
        out_png = run_dir / f"{SNAPSHOT_PREFIX}{view.step}.png"
        RunRecord(run_dir).claim(out_png.name)
    out_png = Path(out_png)
    if which == "ovito":
        return render_ovito(view, run_dir, out_png, size)
    return render_matplotlib(view, out_png, size)[0]


def movie(run_dir: str | Path, out: str | Path, *, renderer: str = "matplotlib", fps: float = 4.0,
          size: tuple[int, int] = (1200, 600)) -> Path:
    """Every dump frame drawn by the renderer, written as .mp4 (imageio with imageio-ffmpeg,
    H.264) or .gif (Pillow)."""

    out = Path(out)
    if out.suffix.lower() not in (".mp4", ".gif"):
        raise SnapshotError(f"movie file {out.name}: the name must end in .mp4 or .gif")
    which = choose_renderer(renderer)
    missing = movie_writer_unavailable(out)
    if missing:  # before drawing a single frame
        raise SnapshotError(missing)
    run_dir = Path(run_dir)
    n = open_dump(run_dir).trajectory.n_frames
    # even pixel sizes: H.264 with yuv420p needs them
    size = (size[0] // 2 * 2, size[1] // 2 * 2)
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for k in range(n):
            view = frame_view(run_dir, k)
            png = Path(tmp) / f"frame_{k:05d}.png"
            if which == "ovito":
                render_ovito(view, run_dir, png, size, quality="draft")
            else:
                render_matplotlib(view, png, size)
            paths.append(png)
        _write_movie(paths, out, fps)
    return out


def movie_writer_unavailable(out: str | Path) -> str | None:
    """Why the movie ``out`` cannot be written here (an MP4 needs imageio and imageio-ffmpeg;
    a GIF only Pillow, a dependency of matplotlib), or None if it can."""
    if Path(out).suffix.lower() != ".mp4":
        return None
    try:
        import imageio.v2  # noqa: F401, PLC0415
        import imageio_ffmpeg  # noqa: F401, PLC0415
    except ImportError as exc:
        return f"an MP4 movie needs imageio and imageio-ffmpeg ({exc}): {MOVIE_INSTALL}; or write a .gif"
    return None


def _write_movie(frames: list[Path], out: Path, fps: float) -> None:
    from PIL import Image  # noqa: PLC0415

    if out.suffix.lower() == ".gif":
        images = [Image.open(p).convert("RGB") for p in frames]
        images[0].save(out, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
        return
    import imageio.v2 as imageio  # noqa: PLC0415  (checked by movie_writer_unavailable)

    with imageio.get_writer(out, fps=fps, codec="libx264", macro_block_size=2, pixelformat="yuv420p") as w:
        for p in frames:
            w.append_data(np.asarray(Image.open(p).convert("RGB")))
