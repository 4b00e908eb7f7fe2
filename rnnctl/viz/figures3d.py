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

from rnnctl.exceptions import InvalidInput  # noqa: E402
from rnnctl.obstacles.cylinder import Cylinder  # noqa: E402
from rnnctl.obstacles.sphere import Sphere  # noqa: E402
from rnnctl.viz.geometry import align_z, cylinder_profile  # noqa: E402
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


def revolved_grid(ob: Cylinder, centre: np.ndarray, offset: float, z_clip=None, n: int = 40):
    """Surface grid of a cylinder (offset 0) or its keep-out surface, optionally clipped in z."""
    profile = cylinder_profile(ob.radius, ob.height, offset)
    if z_clip is not None and abs(ob.axis[2]) > 0.99:  # a tall upright cylinder: the part in view
        up = np.sign(ob.axis[2])
        h = np.clip(profile[:, 1] * up, z_clip[0] - centre[2], z_clip[1] - centre[2])
        # Where the view box cuts the side, leave the tube open: no false cap at the cut.
        cut = ~np.isclose(h, profile[:, 1] * up) & (profile[:, 0] < profile[:, 0].max() - 1e-12)
        profile = np.column_stack([profile[:, 0], h * up])[~cut]
    phi = np.linspace(0, 2 * np.pi, n)
    local = np.stack(
        [profile[:, :1] * np.cos(phi), profile[:, :1] * np.sin(phi), np.repeat(profile[:, 1:], n, axis=1)]
    )
    world = np.einsum("ij,jkl->ikl", align_z(ob.axis), local) + centre[:, None, None]
    return world[0], world[1], world[2]


def draw_obstacle(ax, ob, centre_or_points: np.ndarray, d: float, z_clip=None) -> None:
    """Draw an obstacle's body (surface) and its keep-out surface at ``d`` (wireframe)."""
    style = dict(color=OBSTACLE_COLOUR, lw=0.5, alpha=0.5)
    if isinstance(ob, Sphere):
        c = centre_or_points[0]
        ax.plot_surface(*sphere_grid(c, ob.radius), color=OBSTACLE_COLOUR, alpha=0.35, linewidth=0)
        ax.plot_wireframe(*sphere_grid(c, ob.radius + d), **style)
    elif isinstance(ob, Cylinder):
        c = centre_or_points[0]
        ax.plot_surface(*revolved_grid(ob, c, 0.0, z_clip), color=OBSTACLE_COLOUR, alpha=0.35, linewidth=0)
        ax.plot_wireframe(*revolved_grid(ob, c, d, z_clip), rstride=1, cstride=2, **style)
    else:
        pts = centre_or_points
        ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], color=OBSTACLE_COLOUR, marker="x", s=40)
        for p in pts:
            ax.plot_wireframe(*sphere_grid(p, d, 10), **style)


def obstacle_extent(ob, refs: np.ndarray, d: float, z_clip) -> np.ndarray:
    """Corners (k, 3) of a box around an obstacle's keep-out surface (z clipped for upright cylinders)."""
    if isinstance(ob, Cylinder):
        x, y, z = revolved_grid(ob, refs[0], d, z_clip, n=12)
        return np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    reach = d + (ob.radius if isinstance(ob, Sphere) else 0.0)
    return np.vstack([refs - reach, refs + reach])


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
    z_range = (float(arm[:, 2].min()) - 0.1, float(arm[:, 2].max()) + 0.1)
    for ob, cols in obstacle_columns(scenario):
        draw_obstacle(ax, ob, traj.obstacle_points[worst, cols], d, z_range)
        extent.append(obstacle_extent(ob, traj.obstacle_points[worst, cols], d, z_range))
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
            *np.array([pair.centre, pair.b]).T, color="k", lw=1.5, label=f"nearest pair, {pair.clearance:.3f} m"
        )
    equal_axes(ax, np.vstack(extent))
    ax.set_title(
        f"{scenario.name}: arm snapshots, min clearance "
        f"{result.metrics.get('min_clearance_m', float('nan')):.3f} m; keep-out at d = {d:g} m (wireframe)"
    )
    ax.legend(loc="upper left", fontsize=7)
    figures["snapshots3d.png"] = fig
    return figures
