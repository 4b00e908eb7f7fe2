"""A picture of a robot's critical points over its collision geometry (matplotlib, 3-D)."""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from rnnctl.exceptions import InvalidInput
from rnnctl.robot.coverage import surface_samples
from rnnctl.robot.robot import Robot
from rnnctl.robot.tessellation import mesh_vertices

_MAX_DOTS = 15000


def geometry_points_world(robot: Robot, q: np.ndarray, seed: int = 0) -> list[tuple[np.ndarray, bool]]:
    """Per collision object: its vertices (primitives: surface samples) at ``q`` [m], and whether it moves."""
    gm = robot.collision_model
    if gm is None:
        return []
    data, gdata = robot.model.createData(), pin.GeometryData(gm)
    pin.updateGeometryPlacements(robot.model, data, gm, gdata, q)
    rng = np.random.default_rng(seed)
    out = []
    for i, go in enumerate(gm.geometryObjects):
        g = go.geometry
        local = mesh_vertices(g) if isinstance(g, coal.BVHModelBase) else surface_samples(g, 400, rng)
        M = gdata.oMg[i]
        out.append((local @ M.rotation.T + M.translation, go.parentJoint != 0))
    return out


def draw_points(robot: Robot, path: str | Path, q: np.ndarray | None = None, title: str = "") -> Path:
    """Draw the critical-point spheres (wireframes) over the collision geometry at ``q`` (default: home).

    Collision vertices are dots (grey: fixed base, blue: moving links), the joint chain a
    line, each sphere a wireframe. Writes a PNG (or any format matplotlib knows by suffix).

    Raises:
        InvalidInput: The folder of ``path`` does not exist.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    if not path.parent.is_dir():
        raise InvalidInput(f"--figure {str(path)!r}: folder {str(path.parent)!r} does not exist")
    q = robot.home if q is None else robot.check_configuration(q)
    fig = plt.figure(figsize=(8, 8))
    ax = fig.add_subplot(projection="3d")
    clouds = geometry_points_world(robot, q)
    total = sum(len(p) for p, _ in clouds) or 1
    rng = np.random.default_rng(0)
    share = min(1.0, _MAX_DOTS / total)  # at most ~_MAX_DOTS dots in all
    size = 3.0 if total < 5000 else 1.0
    everything = []
    for pts, moving in clouds:
        keep = pts if share >= 1 else pts[rng.uniform(size=len(pts)) < share]
        ax.scatter(*keep.T, s=size, c="navy" if moving else "0.5", alpha=0.8, linewidths=0)
        everything.append(pts)
    joints, tip = robot.positions_3d(q)
    chain = np.vstack([np.zeros(3), joints, tip])
    ax.plot(*chain.T, "k-o", ms=3, lw=1.5)
    pin.updateFramePlacements(robot.model, robot.data)
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 16), np.linspace(0, np.pi, 9))
    unit = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    colours = plt.get_cmap("tab10")
    frames = sorted({cp.frame for cp in robot.critical_points})
    for cp, fid, r in zip(robot.critical_points, robot.point_frame_ids, robot.radii, strict=True):
        c = robot.data.oMf[fid].translation
        ball = c[:, None, None] + max(r, 1e-3) * unit
        ax.plot_wireframe(*ball, color=colours(frames.index(cp.frame) % 10), lw=0.4, alpha=0.45)
        everything.append(c[None] + r)
        everything.append(c[None] - r)
    allp = np.vstack([chain, *everything])
    lo, hi = allp.min(0), allp.max(0)
    mid, half = 0.5 * (lo + hi), 0.5 * float((hi - lo).max())
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title or f"{robot.name}: {robot.a} critical points over the collision geometry")
    fig.tight_layout()
    from rnnctl.atomic import atomic_path

    with atomic_path(path) as staged:  # the figure appears whole or not at all
        fig.savefig(staged, dpi=110)
    plt.close(fig)
    return path
