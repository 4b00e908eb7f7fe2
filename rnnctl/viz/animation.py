"""``animation.gif`` / ``animation.mp4``: the snapshot view of a run, moving (matplotlib writers).

Planar runs animate the task-plane view of :mod:`rnnctl.viz.snapshots` (arm, critical
points with their radii, obstacles at true size with keep-out outlines, the nearest pair,
target path and end-effector trace); 3-D runs the 3-D view of :mod:`rnnctl.viz.figures3d`.
Frames are the logged ticks nearest to k·speed/fps seconds: ``speed = 1`` plays in real
time, 2 twice as fast. GIFs use Pillow at 10 frames/s (GIF delays are whole centiseconds,
so 10 fps keeps real time exact), every frame on the first frame's palette
(:class:`SharedPaletteGifWriter`); MP4s use matplotlib's ``FFMpegWriter`` at 15 frames/s.
"""

from __future__ import annotations

import io
import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation as mpl_animation  # noqa: E402
from matplotlib.artist import Artist  # noqa: E402

from rnnctl.atomic import atomic_path  # noqa: E402
from rnnctl.exceptions import InvalidInput, ToolNotFound  # noqa: E402
from rnnctl.viz.figures3d import draw_obstacle, equal_axes, obstacle_extent, view_box  # noqa: E402
from rnnctl.viz.snapshots import (  # noqa: E402
    WORST_COLOUR,
    ObstacleArtists,
    arm_chain,
    legend_handles,
    nearest_pair,
    obstacle_columns,
)

#: Frames per second of each format.
FPS = {"gif": 10, "mp4": 15}
DPI = {"gif": 72, "mp4": 100}


def frame_ticks(t: np.ndarray, speed: float, fps: float) -> np.ndarray:
    """Indices of the ticks shown in each frame: nearest to times k·speed/fps [s], k = 0, 1, …"""
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    times = np.arange(0.0, float(t[-1]) + 1e-9, speed / fps)
    return np.unique(np.clip(np.round(times / dt).astype(int), 0, len(t) - 1))


def _reach(ob, d: float) -> float:
    """How far an obstacle's keep-out outline (task plane) reaches from its reference point [m]."""
    outline = ob.outline(d, (0, 1))
    if outline is None:
        return d
    return outline.radius if outline.radius is not None else float(np.abs(outline.polygon).max())


def _planar_view(result, fig):
    """Build the task-plane view; return ``update(tick)`` that redraws the moving artists."""
    log, robot = result.trajectory, result.robot
    d = float(result.metrics["safety_distance_m"])
    ax = fig.add_subplot()
    ax.plot(log.xd[:, 0], log.xd[:, 1], "k--", lw=1, label="desired path x_d")
    (trace,) = ax.plot([], [], color="tab:blue", lw=1.2, label="end effector x")
    b = log.obstacle_points.shape[1]
    obstacles = ObstacleArtists(ax, result.scenario, d, log.obstacle_points[0]) if b else None
    (arm,) = ax.plot([], [], "-o", color="0.25", lw=2.5, ms=4, zorder=5)
    circles = [
        ax.add_patch(plt.Circle((0, 0), r, fill=False, ec=WORST_COLOUR, lw=0.9, zorder=6))
        for r in robot.radii
        if r > 0
    ]
    (markers,) = ax.plot([], [], "o", color=WORST_COLOUR, ms=3, zorder=6, label="critical points")
    (pair,) = ax.plot([], [], color="m", lw=1.5, zorder=7, label="nearest pair")
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9, family="monospace")
    chains = [arm_chain(robot, log.q[k])[:, :2] for k in range(0, len(log.t), 100)]
    every = np.vstack([log.x[:, :2], log.xd[:, :2], *chains, log.obstacle_points[:, :, :2].reshape(-1, 2)])
    margin = 0.05 + max([_reach(ob, d) for ob in result.scenario.obstacles], default=d)
    lo, hi = every.min(axis=0) - margin, every.max(axis=0) + margin
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set(xlabel="x [m]", ylabel="y [m]", title=f"{result.scenario.name} — {result.metrics['solver']}")
    ax.legend(
        handles=ax.get_legend_handles_labels()[0] + (legend_handles(result) if b else []),
        fontsize=7,
        loc="lower right",
    )

    def update(k: int) -> None:
        chain = arm_chain(robot, log.q[k])
        arm.set_data(chain[:, 0], chain[:, 1])
        trace.set_data(log.x[: k + 1, 0], log.x[: k + 1, 1])
        pts = robot.points_at(log.q[k])[0]
        markers.set_data(pts[:, 0], pts[:, 1])
        for circle, p in zip(circles, pts[robot.radii > 0], strict=True):
            circle.set_center(tuple(p[:2]))
        text = f"t = {log.t[k]:5.2f} s" + ("  QP (11) infeasible" if log.infeasible[k] else "")
        if b:
            obstacles.move(log.obstacle_points[k])
            near = nearest_pair(log, robot, k, result.scenario)
            if near is not None:
                pair.set_data([near.centre[0], near.b[0]], [near.centre[1], near.b[1]])
                text += f"\n{near.name}: {near.clearance:.4f} m (d = {d:g} m)"
        clock.set_text(text)

    moving = b and np.ptp(log.obstacle_points, axis=0).max() > 1e-9
    dynamic = [trace, arm, *circles, markers, pair, clock] + (
        [a for a, _ in obstacles.items] if moving else []
    )
    return update, dynamic


def _spatial_view(result, fig):
    """Build the 3-D view; return ``update(tick)``."""
    log, robot = result.trajectory, result.robot
    d = float(result.metrics["safety_distance_m"])
    ax = fig.add_subplot(projection="3d")
    ax.plot(*log.xd.T, "k--", lw=1, label="desired path x_d")
    (trace,) = ax.plot([], [], [], color="tab:blue", lw=1.5, label="end effector x")
    (arm,) = ax.plot([], [], [], "-o", color="0.25", lw=2.5, ms=3)
    (pts,) = ax.plot([], [], [], "o", color=WORST_COLOUR, ms=4, mfc="none", label="critical points (centres)")
    (pair,) = ax.plot([], [], [], color="m", lw=1.8, label="nearest pair")
    chains = np.vstack(
        [np.vstack([np.zeros(3), *robot.positions_3d(log.q[k])]) for k in range(0, len(log.t), 500)]
    )
    extent = np.vstack([chains, log.x, log.xd])
    box = view_box(extent)
    b = log.obstacle_points.shape[1]
    moving = b and np.ptp(log.obstacle_points, axis=0).max() > 1e-9
    drawn: list = []

    def draw_obstacles(k: int) -> None:
        for artist in drawn:
            artist.remove()
        before = set(ax.collections)
        for ob, cols in obstacle_columns(result.scenario):
            draw_obstacle(ax, ob, log.obstacle_points[k, cols], d, box)
        drawn[:] = [c for c in ax.collections if c not in before]

    if b:
        draw_obstacles(0)
    boxes = [
        obstacle_extent(ob, log.obstacle_points[k, cols], d, box)
        for ob, cols in obstacle_columns(result.scenario)
        for k in (0, len(log.t) - 1)
    ]
    equal_axes(ax, np.vstack([extent, *boxes]))
    ax.set_title(
        f"{result.scenario.name} — {result.metrics['solver']}; keep-out at d = {d:g} m (wireframe)",
        fontsize=9,
    )
    ax.legend(loc="upper left", fontsize=7)
    clock = ax.text2D(
        0.98, 0.97, "", transform=ax.transAxes, ha="right", va="top", fontsize=8, family="monospace"
    )

    def update(k: int) -> None:
        joints, tip = robot.positions_3d(log.q[k])
        chain = np.vstack([np.zeros(3), joints, tip])
        arm.set_data_3d(*chain.T)
        trace.set_data_3d(*log.x[: k + 1].T)
        pts.set_data_3d(*robot.points_at(log.q[k])[0].T)
        text = f"t = {log.t[k]:5.2f} s" + ("  QP (11) infeasible" if log.infeasible[k] else "")
        if b:
            if moving:
                draw_obstacles(k)
            near = nearest_pair(log, robot, k, result.scenario)
            if near is not None:
                pair.set_data_3d(*np.array([near.centre, near.b]).T)
                text += f"\n{near.name}: {near.clearance:.4f} m"
        clock.set_text(text)

    return update, [trace, arm, pts, pair, clock] + (drawn if moving else [])


class SharedPaletteGifWriter(mpl_animation.AbstractMovieWriter):
    """A GIF writer (Pillow) that maps every frame onto the first frame's 256-colour palette.

    matplotlib's ``PillowWriter`` lets Pillow choose a new palette for each frame (a median
    cut, ~30–50 ms a frame here, and every pixel's index changes, so GIF cannot store only
    what moved). One palette makes a frame cost ~1 ms to quantise and the file a few times
    smaller. The first frame holds every colour that moves later: the legend shows them all.
    """

    def setup(self, fig, outfile, dpi=None):
        super().setup(fig, outfile, dpi=dpi)
        self._frames, self._palette = [], None

    def grab_frame(self, **savefig_kwargs):
        from PIL import Image

        buf = io.BytesIO()
        self.fig.savefig(buf, **{**savefig_kwargs, "format": "rgba", "dpi": self.dpi})
        frame = Image.frombuffer("RGBA", self.frame_size, buf.getbuffer(), "raw", "RGBA", 0, 1).convert("RGB")
        if self._palette is None:
            self._palette = frame.quantize(256, method=Image.Quantize.MEDIANCUT)
        self._frames.append(frame.quantize(palette=self._palette, dither=Image.Dither.NONE))

    def finish(self):
        self._frames[0].save(
            self.outfile,
            save_all=True,
            append_images=self._frames[1:],
            duration=int(round(1000 / self.fps)),
            loop=0,
        )


class _Bitmap(Artist):
    """A figure-sized RGBA bitmap drawn as is (no resampling: ~2 ms a frame, against ~50 for figimage)."""

    def __init__(self, rgba: np.ndarray):
        super().__init__()
        self._rows = np.ascontiguousarray(rgba[::-1])  # the renderer takes rows bottom-up
        self.set_zorder(-10)

    def draw(self, renderer) -> None:
        gc = renderer.new_gc()
        renderer.draw_image(gc, 0, 0, self._rows)
        gc.restore()


def freeze_background(fig, dynamic: list) -> None:
    """Render everything but ``dynamic`` once, and show it from then on as one bitmap.

    A frame then draws one image and the moving artists instead of the whole figure (axes,
    ticks, legend, obstacle surfaces): about ten times less work per frame. The figure
    must not change size or dpi afterwards.
    """
    keep = {id(a) for a in dynamic}
    for artist in dynamic:
        artist.set_visible(False)
    fig.canvas.draw()
    background = np.asarray(fig.canvas.buffer_rgba()).copy()
    for ax in fig.axes:
        for child in ax.get_children():
            if id(child) not in keep:
                child.set_visible(False)
        ax.patch.set_visible(False)
        if hasattr(ax, "set_axis_off"):
            ax.set_axis_off()
    for artist in (*fig.texts, *fig.legends, fig.patch):
        artist.set_visible(False)
    fig.add_artist(_Bitmap(background))
    for artist in dynamic:
        artist.set_visible(True)


def write_animation(result, path: str | Path, speed: float = 1.0) -> Path:
    """Render the run as an animation; the format follows the suffix (``.gif`` or ``.mp4``).

    Args:
        result: A :class:`rnnctl.sim.SimulationResult` or a :class:`rnnctl.viz.RunFolder`
            read with its scenario.
        path: File to write (its folder must exist); written atomically.
        speed: Playback speed factor: 1 is real time.

    Returns:
        ``path``.

    Raises:
        InvalidInput: Unknown suffix, or a speed that is not a positive number.
        ToolNotFound: An MP4 is asked for and ``ffmpeg`` is not on PATH.
    """
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in FPS:
        raise InvalidInput(f"animation format must be .gif or .mp4, got {path.name!r}")
    if not (isinstance(speed, (int, float)) and np.isfinite(speed) and speed > 0):
        raise InvalidInput(f"animation speed must be a positive number, got {speed!r}")
    if fmt == "mp4":
        if shutil.which("ffmpeg") is None:
            raise ToolNotFound(
                "ffmpeg", "an MP4 animation", "install it (apt-get install ffmpeg) or write a GIF"
            )
        writer = mpl_animation.FFMpegWriter(fps=FPS[fmt], codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    else:
        writer = SharedPaletteGifWriter(fps=FPS[fmt])
    fig = plt.figure(figsize=(6.4, 6.0), dpi=DPI[fmt])
    update, dynamic = (_planar_view if result.robot.m == 2 else _spatial_view)(result, fig)
    fig.tight_layout()
    fig.set_layout_engine(None)  # tight_layout leaves a placeholder engine: one more draw a frame
    update(0)
    freeze_background(fig, dynamic)
    try:
        with atomic_path(path) as tmp, writer.saving(fig, str(tmp), dpi=DPI[fmt]):
            for k in frame_ticks(result.trajectory.t, speed, FPS[fmt]):
                update(int(k))
                writer.grab_frame()
    finally:
        plt.close(fig)
    return path
