"""The snapshot view (task plane; 3-D runs projected on x–y): arm, critical points, obstacles at true size.

Drawn at their true size in [m]: every obstacle's body (a sphere's or a cylinder's
projection; a point as a cross) and its keep-out outline at distance d (a circle of radius
d around a point, R + d around a sphere or an upright cylinder, the projected offset
surface otherwise: :mod:`rnnctl.viz.geometry`); the critical points with their radii r_i;
the instant of minimum clearance with its nearest (critical point, obstacle) pair.
The same artists serve the animation (:mod:`rnnctl.viz.animation`).
"""

from __future__ import annotations

from typing import NamedTuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch, Polygon  # noqa: E402

from rnnctl.obstacles import DEFAULT_KIND  # noqa: E402
from rnnctl.viz.geometry import Outline, outlines, view_around  # noqa: E402

OBSTACLE_COLOUR = "tab:red"
WORST_COLOUR = "crimson"
#: Marker radius [m] of a critical point whose body radius is 0 (the planar arm's).
POINT_MARKER = 3.0  # points


def obstacle_columns(scenario) -> list[tuple[object, list[int]]]:
    """Each obstacle with its columns in ``trajectory.obstacle_points`` (its reference points)."""
    out, start = [], 0
    for ob in scenario.obstacles:
        out.append((ob, list(range(start, start + ob.count))))
        start += ob.count
    return out


def arm_chain(robot, q: np.ndarray) -> np.ndarray:
    """Joint positions then the task point on the task axes, shape (n + 1, m)."""
    joints, tip = robot.positions_3d(q)
    return np.vstack([joints, tip])[:, list(robot.task_axes)]


def pair_name(robot, i: int, j: int) -> str:
    """Name ``A–Oj`` of the pair (critical point i, obstacle primitive j)."""
    return f"{robot.critical_points[i].name}–O{j + 1}"


class Pair(NamedTuple):
    """The nearest (critical sphere, obstacle) pair of one tick.

    Attributes:
        a, b: The sphere's and the obstacle's surface points, on the task axes [m].
        centre: The sphere's centre [m]. clearance: [m]. name: ``A–Oj``.
        point: The critical point's index.
    """

    a: np.ndarray
    b: np.ndarray
    centre: np.ndarray
    clearance: float
    name: str
    point: int


def nearest_pair(traj, robot, k: int, scenario=None) -> Pair | None:
    """The nearest (critical point, obstacle) pair at tick ``k``.

    The log holds it when it was within the controller's activation distance; beyond that
    (the controller only knew a lower bound) it is measured here from ``scenario``'s
    obstacles, if given. None: no obstacle.
    """
    i, j = (int(x) for x in traj.closest_pair[k])
    if i >= 0 and j >= 0:
        a, b = traj.closest_points[k]
        centre = robot.points_at(traj.q[k])[0, i]
        return Pair(a, b, centre, float(traj.clearance[k]), pair_name(robot, i, j), i)
    if scenario is None or not scenario.obstacles:
        return None
    centres = robot.points_at(traj.q[k])[0]
    best = None
    start = 0
    for ob in scenario.obstacles:
        near = ob.proximity(centres, float(traj.t[k]))
        clear = near.distance - robot.radii[:, None]
        i, c = np.unravel_index(int(np.argmin(clear)), clear.shape)
        if best is None or clear[i, c] < best[0]:
            best = (float(clear[i, c]), i, start + c, near.normal[i, c], near.witness[i, c])
        start += near.distance.shape[1]
    clear, i, j, normal, witness = best
    return Pair(
        centres[i] - robot.radii[i] * normal, witness, centres[i], clear, pair_name(robot, i, j), int(i)
    )


def worst_tick(traj) -> int:
    """The tick of minimum clearance (0 without obstacles)."""
    finite = np.isfinite(traj.clearance)
    return int(np.argmin(np.where(finite, traj.clearance, np.inf))) if finite.any() else 0


def _lift3(p: np.ndarray) -> np.ndarray:
    """A 2-D or 3-D point as 3 numbers (z = 0 for the task plane)."""
    out = np.zeros(3)
    out[: p.shape[0]] = p
    return out


def _outline_patch(outline: Outline, centre: np.ndarray, **style):
    if outline.radius is not None:
        return Circle(tuple(centre), outline.radius, **style)
    return Polygon(outline.polygon + centre, closed=True, **style)


class ObstacleArtists:
    """Patches of every obstacle's body and keep-out outline, placed at its reference points.

    Patch gids: ``obstacle-body-C`` and ``obstacle-keepout-C`` for column C of
    ``obstacle_points`` (a point has no body patch: a cross marks it).
    """

    def __init__(self, ax, scenario, d: float, refs: np.ndarray, box=None):
        self.items: list[tuple[object, Outline | None]] = []
        for ob, cols in obstacle_columns(scenario):
            for c in cols:
                view = None if box is None else view_around(*box, _lift3(refs[c]))
                body, keep = outlines(ob, d, (0, 1), view)
                centre = refs[c, :2]
                if body is None:
                    (marker,) = ax.plot(*centre, "x", color=OBSTACLE_COLOUR, ms=7, mew=1.5, zorder=4)
                    self.items.append((marker, None))
                else:
                    patch = _outline_patch(body, centre, fc=OBSTACLE_COLOUR, ec="darkred", alpha=0.45, lw=1)
                    patch.set_gid(f"obstacle-body-{c}")
                    self.items.append((ax.add_patch(patch), body))
                ring = _outline_patch(keep, centre, fill=False, ec=OBSTACLE_COLOUR, ls="--", lw=1.1)
                ring.set_gid(f"obstacle-keepout-{c}")
                self.items.append((ax.add_patch(ring), keep))
        self._columns = [c for _, cols in obstacle_columns(scenario) for c in cols]

    def move(self, refs: np.ndarray) -> None:
        """Place every artist at the reference points ``refs`` (b, m) of one tick."""
        artists = iter(self.items)
        for c in self._columns:
            centre = refs[c, :2]
            for artist, outline in (next(artists), next(artists)):
                if isinstance(artist, Line2D):
                    artist.set_data([centre[0]], [centre[1]])
                elif outline.radius is not None:
                    artist.set_center(tuple(centre))
                else:
                    artist.set_xy(outline.polygon + centre)


def legend_handles(result, at: float | None = None) -> list:
    """Legend entries for obstacles and keep-out outlines (with their sizes), drawn at time ``at`` [s]."""
    d = float(result.metrics["safety_distance_m"])
    shapes = {ob.kind: ob.surface(0.0) is None for ob in result.scenario.obstacles}
    when = "" if at is None else f" at t = {at:.2f} s"
    handles = []
    for kind, point in sorted(shapes.items()):
        if point:
            label = ("obstacle point" if kind == DEFAULT_KIND else f"{kind} point") + when
            handles.append(Line2D([], [], color=OBSTACLE_COLOUR, marker="x", ls="", label=label))
        else:
            handles.append(Patch(fc=OBSTACLE_COLOUR, alpha=0.45, label=f"{kind} (true size){when}"))
    if shapes:
        handles.append(Line2D([], [], color=OBSTACLE_COLOUR, ls="--", label=f"keep-out at d = {d:g} m"))
    return handles


def draw_critical_points(ax, robot, points: np.ndarray, colour) -> list:
    """Circles of radius r_i at the critical points (markers where r_i = 0); return the artists."""
    artists = []
    for p, r in zip(points, robot.radii, strict=True):
        if r > 0:
            artists.append(ax.add_patch(Circle(tuple(p[:2]), r, fill=False, ec=colour, lw=0.9, zorder=5)))
        else:
            artists += ax.plot(p[0], p[1], "o", color=colour, ms=POINT_MARKER, zorder=5)
    return artists


def plot_snapshots(result, title: str, every: float = 0.5):
    """The snapshot figure: arm every ``every`` seconds, obstacles, paths, the worst instant.

    Returns:
        The matplotlib figure (not saved).
    """
    log, robot = result.trajectory, result.robot
    d = float(result.metrics["safety_distance_m"])
    fig, ax = plt.subplots(figsize=(6.4, 6.6))
    dt = float(log.t[1] - log.t[0]) if len(log.t) > 1 else 1.0
    idx = np.arange(0, len(log.t), max(1, int(round(every / dt))))
    cmap = plt.cm.viridis
    for i in idx:
        chain = arm_chain(robot, log.q[i])
        ax.plot(
            chain[:, 0],
            chain[:, 1],
            "-o",
            color=cmap(log.t[i] / max(log.t[-1], 1e-12)),
            ms=2,
            lw=0.8,
            alpha=0.6,
        )
    ax.plot(log.xd[:, 0], log.xd[:, 1], "k--", lw=1, label="desired path x_d")
    ax.plot(log.x[:, 0], log.x[:, 1], color="tab:blue", lw=1, label="end effector x")
    handles = []
    b = log.obstacle_points.shape[1]
    if b:
        k = worst_tick(log)
        reach = np.vstack([arm_chain(robot, log.q[i]) for i in idx] + [log.x, log.xd])
        box = (np.r_[reach.min(axis=0), [0.0] * (3 - reach.shape[1])] - 0.1,
               np.r_[reach.max(axis=0), [0.0] * (3 - reach.shape[1])] + 0.1)  # fmt: skip
        ObstacleArtists(ax, result.scenario, d, log.obstacle_points[k], box)
        refs = log.obstacle_points[:, :, :2]
        if np.ptp(refs, axis=0).max() > 1e-9:  # moving obstacles: their paths
            for c in range(b):
                ax.plot(
                    refs[:, c, 0],
                    refs[:, c, 1],
                    ":",
                    color=OBSTACLE_COLOUR,
                    lw=1.4,
                    label="obstacle path" if c == 0 else None,
                )
        chain = arm_chain(robot, log.q[k])
        ax.plot(chain[:, 0], chain[:, 1], "-", color=WORST_COLOUR, lw=2.2, zorder=5)
        draw_critical_points(ax, robot, robot.points_at(log.q[k])[0], WORST_COLOUR)
        pair = nearest_pair(log, robot, k, result.scenario)
        if pair is not None:
            ax.plot([pair.centre[0], pair.b[0]], [pair.centre[1], pair.b[1]], color="k", lw=1.2, zorder=6)
        worst = f"t = {log.t[k]:.2f} s: min clearance {log.clearance[k]:.4f} m"
        worst += f" ({pair.name})" if pair is not None else ""
        radii = "radius r_i" if robot.radii.max() > 0 else "r_i = 0"
        handles += [
            Line2D([], [], color=WORST_COLOUR, lw=2.2, label=worst),
            Line2D(
                [],
                [],
                color=WORST_COLOUR,
                marker="o",
                ms=POINT_MARKER if robot.radii.max() == 0 else 6,
                mfc=WORST_COLOUR if robot.radii.max() == 0 else "none",
                ls="",
                label=f"critical points ({radii})",
            ),
            Line2D([], [], color="k", lw=1.2, label="nearest pair"),
            *legend_handles(result, float(log.t[k]) if np.ptp(refs, axis=0).max() > 1e-9 else None),
        ]
    ax.legend(
        handles=ax.get_legend_handles_labels()[0] + handles,
        fontsize=7,
        ncol=2,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.1),
    )
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(log.t[0], log.t[-1]))
    fig.colorbar(sm, ax=ax, label=f"snapshot time t [s] (every {every:g} s)", shrink=0.8)
    ax.set_aspect("equal", adjustable="datalim")
    axis_names = "xyz"
    plane = [axis_names[a] for a in robot.task_axes[:2]]
    note = "" if robot.m == 2 else " (projection on the x–y plane)"
    ax.set(xlabel=f"{plane[0]} [m]", ylabel=f"{plane[1]} [m]", title=title + note)
    return fig
