r"""How far a robot's spheres reach beyond the collision geometry they cover, measured.

The *overhang* of a link's spheres is, over points on the outer surface of their union,
the distance to the link's collision geometry (0 for points inside it). The points are a
Fibonacci lattice on each sphere, about one per ``spacing``² of area (so pooled statistics
weigh surface area evenly); a point on sphere i that lies inside another sphere of the same
link is inside the union, not on its surface, and is dropped. Distances come from
:meth:`rnnctl.robot.solids.LinkSolid.signed_distance` (libigl's exact point-to-mesh
distance with the winding-number sign; closed forms for primitives).

Spheres and geometry are both fixed in their link's frame, so the overhang does not depend
on the configuration. The distance is 1-Lipschitz along the surface, so the true maximum
exceeds the sampled one by at most about ``spacing``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from rnnctl.exceptions import RobotModelError
from rnnctl.robot.robot import Robot
from rnnctl.robot.solids import LinkSolid, fibonacci_sphere, link_solids

#: Default spacing of the samples on the spheres [m].
DEFAULT_SPACING = 0.003


class LinkOverhang(NamedTuple):
    """The overhang of one link's spheres.

    Attributes:
        link: The link's name.
        spheres: Number of spheres on it.
        samples: Samples on the outer surface of their union.
        p95: 95th percentile of the overhang over those samples [m].
        max: Largest overhang [m].
        mean: Mean overhang [m].
    """

    link: str
    spheres: int
    samples: int
    p95: float
    max: float
    mean: float


class Overhang(NamedTuple):
    """The overhang of a robot's spheres, pooled over its links (samples weigh area evenly).

    Attributes:
        p95: 95th percentile over every link's samples [m].
        max: Largest overhang [m].
        mean: Mean [m].
        samples: Number of samples.
        links: Per link, in frame order.
        bare: Names of the critical points whose link has no collision geometry (not measured).
    """

    p95: float
    max: float
    mean: float
    samples: int
    links: tuple[LinkOverhang, ...]
    bare: tuple[str, ...]


def union_surface(centres: np.ndarray, radii: np.ndarray, spacing: float = DEFAULT_SPACING) -> np.ndarray:
    """Points on the outer surface of a union of spheres, about one per ``spacing``² [m], shape (N, 3).

    Args:
        centres: Shape (S, 3) [m].
        radii: Shape (S,) [m].
        spacing: Sample spacing [m].
    """
    centres, radii = np.asarray(centres, dtype=float).reshape(-1, 3), np.asarray(radii, dtype=float)
    out = []
    for i, (c, r) in enumerate(zip(centres, radii, strict=True)):
        n = max(12, math.ceil(4 * math.pi * r * r / spacing**2))
        p = c + r * fibonacci_sphere(n)
        near = np.linalg.norm(centres - c, axis=1) < radii + r
        near[i] = False
        others = np.flatnonzero(near)
        if len(others):
            d = np.linalg.norm(p[:, None, :] - centres[None, others, :], axis=2)
            p = p[np.all(d >= radii[others] - 1e-12, axis=1)]
        out.append(p)
    return np.concatenate(out) if out else np.zeros((0, 3))


def link_overhang(
    solid: LinkSolid, centres: np.ndarray, radii: np.ndarray, spacing: float = DEFAULT_SPACING
) -> np.ndarray:
    """The overhang [m] at each sample of the union's outer surface of spheres on ``solid``'s link.

    Args:
        solid: The link's geometry.
        centres: Sphere centres in the link frame, shape (S, 3) [m].
        radii: Radii, shape (S,) [m].
        spacing: Sample spacing [m].
    """
    samples = union_surface(centres, radii, spacing)
    return np.maximum(solid.signed_distance(samples), 0.0) if len(samples) else np.zeros(0)


def _summary(values: np.ndarray) -> tuple[float, float, float]:
    if not len(values):
        return 0.0, 0.0, 0.0
    return float(np.percentile(values, 95)), float(values.max()), float(values.mean())


def overhang(robot: Robot, spacing: float = DEFAULT_SPACING, links: Sequence[str] | None = None) -> Overhang:
    """The overhang of a robot's critical-point spheres over its collision geometry.

    Each critical point belongs to the link (BODY frame) at or above its frame; its sphere
    is measured against that link's geometry, together with the link's other spheres.

    Args:
        robot: A robot with a collision model.
        spacing: Sample spacing on the spheres [m].
        links: Only these links (default: every link with geometry and points).

    Raises:
        RobotModelError: The robot has no collision model, or ``spacing`` is not positive.
    """
    if robot.collision_model is None:
        raise RobotModelError(f"{robot.name} has no collision model to measure the overhang on")
    if not (math.isfinite(spacing) and spacing > 0):
        raise RobotModelError(f"spacing must be a positive number [m], got {spacing!r}")
    model = robot.model
    solids = {s.link: s for s in link_solids(model, robot.collision_model)}
    grouped: dict[str, list[tuple[np.ndarray, float]]] = {}
    bare = []
    for cp, fid, link in zip(robot.critical_points, robot.point_frame_ids, robot.point_links, strict=True):
        if link not in solids:
            bare.append(cp.name)
            continue
        # both frames hang on the same joint: the point in the link frame
        centre = model.frames[solids[link].frame].placement.actInv(model.frames[fid].placement.translation)
        grouped.setdefault(link, []).append((centre, cp.radius))
    per_link, pooled = [], []
    for solid in sorted((solids[k] for k in grouped), key=lambda s: s.frame):
        spheres = grouped[solid.link]
        if links is not None and solid.link not in links:
            continue
        centres = np.array([c for c, _ in spheres])
        radii = np.array([r for _, r in spheres])
        values = link_overhang(solid, centres, radii, spacing)
        pooled.append(values)
        per_link.append(LinkOverhang(solid.link, len(spheres), len(values), *_summary(values)))
    values = np.concatenate(pooled) if pooled else np.zeros(0)
    return Overhang(*_summary(values), len(values), tuple(per_link), tuple(bare))
