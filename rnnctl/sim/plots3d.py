"""Figures of a 3-D run (robot.m == 3): end-effector path and arm snapshots with obstacles.

:func:`plot_3d` writes ``path3d.png`` (actual vs desired task path) and
``snapshots3d.png`` (the arm, drawn through its joint positions, at a few instants, with
every obstacle drawn as its surface: cylinder, sphere, or a point set as markers).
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

#: Number of arm snapshots drawn in ``snapshots3d.png``.
SNAPSHOTS = 6


def _equal_axes(ax, points: np.ndarray) -> None:
    """Same scale on the three axes, around ``points`` (shape (k, 3))."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 0.05)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def _draw_obstacle(ax, ob, t: float, clip_z: tuple[float, float] | None = None) -> np.ndarray:
    """Draw one obstacle at time ``t`` [s]; return points that bound it (for the axes)."""
    if isinstance(ob, Sphere):
        c = ob.center_at(t)
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 30), np.linspace(0, np.pi, 15))
        xs = c[0] + ob.radius * np.cos(u) * np.sin(v)
        ys = c[1] + ob.radius * np.sin(u) * np.sin(v)
        zs = c[2] + ob.radius * np.cos(v)
        ax.plot_surface(xs, ys, zs, color="tab:red", alpha=0.35, linewidth=0)
        return np.array([c - ob.radius, c + ob.radius])
    if isinstance(ob, Cylinder):
        c, axis = ob.center_at(t), ob.axis
        helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
        e1 = np.cross(axis, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        lo, hi = -ob.height / 2, ob.height / 2
        if clip_z is not None and abs(axis[2]) > 0.99:  # a tall vertical cylinder: draw the part in view
            lo = max(lo, (clip_z[0] - c[2]) * np.sign(axis[2]))
            hi = min(hi, (clip_z[1] - c[2]) * np.sign(axis[2]))
            lo, hi = min(lo, hi), max(lo, hi)
        phi, h = np.meshgrid(np.linspace(0, 2 * np.pi, 40), np.linspace(lo, hi, 2))
        ring = np.cos(phi) * e1[:, None, None] + np.sin(phi) * e2[:, None, None]
        pts = c[:, None, None] + ob.radius * ring + h * axis[:, None, None]
        ax.plot_surface(pts[0], pts[1], pts[2], color="tab:red", alpha=0.35, linewidth=0)
        ends = np.array([c + lo * axis, c + hi * axis])
        return np.vstack([ends - ob.radius, ends + ob.radius])
    pts = np.asarray(ob.reference_points(t))
    ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], color="tab:red", marker="x", s=40)
    return pts


def plot_3d(result, out_dir: Path) -> list[Path]:
    """Write ``path3d.png`` and ``snapshots3d.png`` for a 3-D run.

    Args:
        result: A :class:`rnnctl.sim.SimulationResult` whose robot has ``m == 3``.
        out_dir: Folder to write to (created if needed).

    Returns:
        The paths of the two figures.

    Raises:
        InvalidInput: The run is not in 3-D.
    """
    robot, traj, scenario = result.robot, result.trajectory, result.scenario
    if robot.m != 3:
        raise InvalidInput(f"plot_3d needs a 3-D task space, {robot.name} has m = {robot.m}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*traj.x.T, color="tab:blue", lw=2.5, alpha=0.7, label="end effector $x$")
    ax.plot(*traj.xd.T, "k--", lw=1.0, label="desired path $x_d$")
    ax.scatter(*traj.x[0], color="tab:blue", marker="o", s=25, label="start")
    _equal_axes(ax, np.vstack([traj.x, traj.xd]))
    ax.set_title(f"{scenario.name}: end-effector path ({result.metrics.get('solver', '')})")
    ax.legend(loc="upper left", fontsize=8)
    path = out_dir / "path3d.png"
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    paths.append(path)

    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    ticks = np.linspace(0, len(traj.t) - 1, SNAPSHOTS).astype(int)
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(ticks)))
    extent = [np.vstack([traj.x, traj.xd, np.zeros((1, 3))])]
    for k, colour in zip(ticks, colours, strict=True):
        joints, tip = robot.positions_3d(traj.q[k])
        chain = np.vstack([np.zeros(3), joints, tip])
        ax.plot(*chain.T, "-o", color=colour, lw=2, ms=3, label=f"t = {traj.t[k]:.1f} s")
        extent.append(chain)
    ax.plot(*traj.xd.T, "k--", lw=1, label="desired path")
    arm = np.vstack(extent)
    z_range = (float(arm[:, 2].min()) - 0.1, float(arm[:, 2].max()) + 0.1)
    for ob in scenario.obstacles:
        _draw_obstacle(ax, ob, float(traj.t[-1]), z_range)
    _equal_axes(ax, arm)
    ax.set_title(
        f"{scenario.name}: arm snapshots, min clearance "
        f"{result.metrics.get('min_clearance_m', float('nan')):.3f} m"
    )
    ax.legend(loc="upper left", fontsize=7)
    path = out_dir / "snapshots3d.png"
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    paths.append(path)
    return paths
