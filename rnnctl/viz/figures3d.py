"""Figures of a 3-D run (robot.m == 3): end-effector path and arm snapshots with obstacles.

:func:`plot_3d` writes ``path3d.png`` (actual vs desired task path) and ``snapshots3d.png``:
the arm (through its joint positions) at a few instants and at the instant of minimum
clearance, where its critical-point spheres (radius r_i) and the nearest pair are drawn;
every obstacle at its true size at that instant (sphere, cylinder, points as crosses) with
its keep-out surface at distance d as a wireframe (:mod:`rnnctl.viz.geometry`).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from rnnctl.exceptions import InvalidInput  # noqa: E402
from rnnctl.viz.geometry import Ball, surface_points, view_around  # noqa: E402
from rnnctl.viz.snapshots import OBSTACLE_COLOUR, WORST_COLOUR, nearest_pair, obstacle_columns, worst_tick  # noqa: E402

#: Number of evenly spaced arm snapshots drawn in ``snapshots3d.png`` (plus the worst instant).
SNAPSHOTS = 6


def equal_axes(ax, points: np.ndarray) -> None:
    """Same scale on the three axes, around ``points`` (shape (k, 3)); axis labels in [m]."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 0.05)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def sphere_grid(centre: np.ndarray, radius: float, n: int = 16) -> tuple[np.ndarray, ...]:
    """Surface grid (x, y, z) of a sphere."""
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 2 * n), np.linspace(0, np.pi, n))
    return (
        centre[0] + radius * np.cos(u) * np.sin(v),
        centre[1] + radius * np.sin(u) * np.sin(v),
        centre[2] + radius * np.cos(v),
    )


def _polygons(mesh, rotation: np.ndarray, ref: np.ndarray) -> list[np.ndarray]:
    """The faces of a mesh placed at ``ref``, turned by ``rotation``: one (k, 3) array each."""
    world = mesh.vertices @ np.asarray(rotation).T + ref
    return [world[f] for f in mesh.faces]


def _draw_surface(ax, surface, rotation, ref, wire: bool, n: int = 16) -> None:
    """A body (translucent surface) or a keep-out surface (wireframe) at ``ref``."""
    style = dict(color=OBSTACLE_COLOUR, lw=0.5, alpha=0.5)
    if isinstance(surface, Ball):
        grid = sphere_grid(ref, surface.radius, n)
        if wire:
            ax.plot_wireframe(*grid, **style)
        else:
            ax.plot_surface(*grid, color=OBSTACLE_COLOUR, alpha=0.35, linewidth=0)
        return
    faces = _polygons(surface, rotation, ref)
    if wire:
        ax.add_collection3d(Poly3DCollection(faces, facecolors="none", edgecolors=OBSTACLE_COLOUR, **style))
    else:
        ax.add_collection3d(
            Poly3DCollection(faces, facecolors=OBSTACLE_COLOUR, edgecolors="none", alpha=0.35)
        )


def draw_obstacle(ax, ob, centre_or_points: np.ndarray, d: float, view_box=None) -> None:
    """Draw an obstacle's body (surface; a cross for a point) and its keep-out surface at ``d``
    (wireframe) at each of its reference points ``centre_or_points`` (k, 3).

    ``view_box`` (lo (3,), hi (3,)) [m], world: what is worth drawing of a large obstacle.
    """
    rotation = ob.frame_rotation
    for ref in centre_or_points:
        view = None if view_box is None else view_around(*view_box, ref)
        body, keep = ob.surface(0.0, view), ob.surface(d, view)
        if body is None:
            ax.scatter(*ref, color=OBSTACLE_COLOUR, marker="x", s=40)
        else:
            _draw_surface(ax, body, rotation, ref, wire=False)
        if keep is not None:
            _draw_surface(ax, keep, rotation, ref, wire=True, n=10 if body is None else 16)


def obstacle_extent(ob, refs: np.ndarray, d: float, view_box=None) -> np.ndarray:
    """Points (k, 3) that bound an obstacle's keep-out surface (cut to ``view_box``)."""
    out = []
    for ref in refs:
        view = None if view_box is None else view_around(*view_box, ref)
        out.append(surface_points(ob.surface(d, view), ob.frame_rotation, ref))
    return np.vstack(out)


def view_box(points: np.ndarray, margin: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """The world box (lo, hi) [m] around ``points`` (k, 3) and ``margin`` more: where a large
    obstacle (a tall column, a plane) is worth drawing."""
    return points.min(axis=0) - margin, points.max(axis=0) + margin


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_3d(result, out_dir: Path) -> list[Path]:
    """Write ``path3d.png`` and ``snapshots3d.png`` for a 3-D run.

    Args:
        result: A :class:`rnnctl.sim.SimulationResult` (or :class:`rnnctl.viz.RunFolder`)
            whose robot has ``m == 3``.
        out_dir: Folder to write to (created if needed).

    Returns:
        The paths of the two figures.

    Raises:
        InvalidInput: The run is not in 3-D.
    """
    if result.robot.m != 3:
        raise InvalidInput(f"plot_3d needs a 3-D task space, {result.robot.name} has m = {result.robot.m}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [_save(fig, out_dir / name) for name, fig in build_figures_3d(result).items()]


def build_figures_3d(result) -> dict:
    """``path3d.png`` and ``snapshots3d.png`` as open figures, by file name."""
    robot, traj, scenario = result.robot, result.trajectory, result.scenario
    solver, d = result.metrics.get("solver", ""), float(result.metrics["safety_distance_m"])

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*traj.x.T, color="tab:blue", lw=2.5, alpha=0.7, label="end effector $x$")
    ax.plot(*traj.xd.T, "k--", lw=1.0, label="desired path $x_d$")
    ax.scatter(*traj.x[0], color="tab:blue", marker="o", s=25, label="start")
    equal_axes(ax, np.vstack([traj.x, traj.xd]))
    ax.set_title(f"{scenario.name}: end-effector path ({solver})")
    ax.legend(loc="upper left", fontsize=8)
    figures = {"path3d.png": fig}

    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    worst = worst_tick(traj)
    ticks = np.linspace(0, len(traj.t) - 1, SNAPSHOTS).astype(int)
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(ticks)))
    extent = [np.vstack([traj.x, traj.xd, np.zeros((1, 3))])]
    for k, colour in zip(ticks, colours, strict=True):
        joints, tip = robot.positions_3d(traj.q[k])
        chain = np.vstack([np.zeros(3), joints, tip])
        ax.plot(*chain.T, "-o", color=colour, lw=1.5, ms=2.5, alpha=0.8, label=f"t = {traj.t[k]:.1f} s")
        extent.append(chain)
    ax.plot(*traj.xd.T, "k--", lw=1, label="desired path")
    arm = np.vstack(extent)
    box = view_box(arm)
    for ob, cols in obstacle_columns(scenario):
        draw_obstacle(ax, ob, traj.obstacle_points[worst, cols], d, box)
        extent.append(obstacle_extent(ob, traj.obstacle_points[worst, cols], d, box))
    pair = nearest_pair(traj, robot, worst, scenario)
    if pair is not None:
        joints, tip = robot.positions_3d(traj.q[worst])
        chain = np.vstack([np.zeros(3), joints, tip])
        ax.plot(*chain.T, "-", color=WORST_COLOUR, lw=2.5, label=f"t = {traj.t[worst]:.2f} s (min clearance)")
        for a_i, r in zip(robot.points_at(traj.q[worst])[0], robot.radii, strict=True):
            if r > 0:
                ax.plot_wireframe(*sphere_grid(a_i, r, 8), color=WORST_COLOUR, lw=0.4, alpha=0.6)
            else:
                ax.scatter(*a_i, color=WORST_COLOUR, s=6)
        ax.plot(
            *np.array([pair.centre, pair.b]).T,
            color="k",
            lw=1.5,
            label=f"nearest pair, {pair.clearance:.3f} m",
        )
    equal_axes(ax, np.vstack(extent))
    ax.set_title(
        f"{scenario.name}: arm snapshots, min clearance "
        f"{result.metrics.get('min_clearance_m', float('nan')):.3f} m; keep-out at d = {d:g} m (wireframe)"
    )
    ax.legend(loc="upper left", fontsize=7)
    figures["snapshots3d.png"] = fig
    return figures
