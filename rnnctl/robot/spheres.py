r"""Critical points from collision geometry: every link covered by spheres that stay close to it.

The collision geometry of a robot (a Pinocchio ``GeometryModel``: coal meshes and
primitives) becomes critical points A_i of §2.1 with radii r_i such that, link by link,

- **coverage**: the union of the link's spheres contains its whole collision surface, and
- **overhang ≤ δ by construction** (``overhang``, default 1 cm): no point of a sphere lies
  farther than δ from the link's geometry.

Construction, per URDF link (:class:`~rnnctl.robot.solids.LinkSolid`: its geometry in the
link frame, with an exact signed distance sd, < 0 inside):

1. *Candidates.* Centres c inside the solid: a grid of step ``point_spacing`` over the link,
   and points at depths ¼δ … 2δ below an even sample of its surface (thin parts, edges).
   Each gets the radius R(c) = δ − sd(c) (at most ``max_radius``). The ball of radius
   −sd(c) around c lies inside the solid, so every point of (c, R) is within δ of it: this
   is the whole overhang argument, and it holds for any c.
2. *Cover.* The link's surface (meshes as they are, boxes exactly, curved primitives by
   circumscribing polyhedra with their gap as a margin) is cut to triangles with edges of
   at most δ/2. A ball *holds* a triangle when it holds its three vertices (with the
   margin): a ball is convex, so it holds the whole triangle. The greedy set cover
   (:mod:`rnnctl.robot.sphere_cover`) takes the candidate that holds the most uncovered
   area until every triangle is held; triangles no candidate holds (rare) get candidates at
   their own centroids, which always hold them. Redundant balls are dropped.
3. *Shrink.* Each triangle goes to the chosen ball where it reaches least beyond the ball
   inscribed there; each ball shrinks to the farthest triangle it keeps (still ≤ R(c)).

Sharp edges cost the most: a ball that holds a right-angled edge reaches √2·ρ to it from
depth ρ, so with R = ρ + δ it holds about 2.8δ of edge. Sphere counts therefore follow the
edge length of the meshes (tens per link, hundreds per arm at δ = 1 cm; README "Robot
specifications").

Spheres keep their link: a point hangs on the link's BODY frame (or, where that name is
ambiguous, on another frame of the same joint with ``link`` naming it). Links fixed to the
base (parent joint 0) are covered on request (``include_fixed``; off by default until the
QP flags their constant rows as unavoidable): their points have a zero Jacobian, immovable
bodies (:attr:`Robot.fixed_points`). Results are cached per link
(:mod:`rnnctl.robot.sphere_cache`), the catalogue arms' shipped with rnnctl.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from rnnctl.exceptions import RobotModelError
from rnnctl.robot import sphere_cache
from rnnctl.robot.critical_points import CriticalPoint
from rnnctl.robot.solids import LinkSolid, Surface, link_solids
from rnnctl.robot.sphere_cache import link_key
from rnnctl.robot.sphere_cover import assign, greedy_cover, incidence, prune, vertex_grid

#: Default bound on how far a generated sphere reaches beyond the collision geometry [m].
DEFAULT_OVERHANG = 0.01
#: Default step of the grid of candidate centres inside each link [m].
DEFAULT_SPACING = 0.01
#: Default largest radius of a generated sphere [m].
DEFAULT_MAX_RADIUS = 0.1
#: Depths of the candidate centres below sampled surface points, in units of the overhang bound.
_LADDER = (0.25, 0.5, 1.0, 2.0)


class Sphere(NamedTuple):
    """A covering sphere in the frame of its link.

    Attributes:
        link: Name of the URDF link (its BODY frame) whose geometry the sphere covers.
        frame: Id of that frame in the Pinocchio model.
        joint: Index of the Pinocchio joint that carries it (0: fixed to the base).
        center: Centre in the link frame, shape (3,), in [m].
        radius: Radius in [m].
    """

    link: str
    frame: int
    joint: int
    center: np.ndarray
    radius: float

    @property
    def fixed(self) -> bool:
        """True for a sphere on geometry fixed to the base (parent joint 0): an immovable body."""
        return self.joint == 0


def _check(overhang: float, spacing: float, max_radius: float) -> None:
    for name, value in (("overhang", overhang), ("point_spacing", spacing), ("max_radius", max_radius)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise RobotModelError(f"{name} must be a positive number [m], got {value!r}")


def _normals(surface: Surface) -> tuple[np.ndarray, np.ndarray]:
    """Triangle centroids and unit normals (either orientation) of a surface, shapes (T, 3)."""
    a, b, c = (surface.vertices[surface.triangles[:, k]] for k in range(3))
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return (a + b + c) / 3.0, np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)


def _ladder(points: np.ndarray, normals: np.ndarray, overhang: float) -> np.ndarray:
    """Points moved along ± their normals by the depths of :data:`_LADDER`, shape (8N, 3)."""
    steps = np.array([s * t * overhang for t in _LADDER for s in (-1.0, 1.0)])
    return (points[:, None, :] + steps[None, :, None] * normals[:, None, :]).reshape(-1, 3)


def _thin_out(points: np.ndarray, cell: float) -> np.ndarray:
    """Indices of one point per occupied cube of side ``cell`` (a cheap even subsample)."""
    keys = np.floor(points / cell).astype(np.int64)
    return np.unique(keys, axis=0, return_index=True)[1]


def _candidates(
    solid: LinkSolid, surface: Surface, overhang: float, spacing: float
) -> tuple[np.ndarray, np.ndarray]:
    """Candidate centres inside the link, (centres (C, 3), signed distances (C,) [m]).

    A grid of step ``spacing`` over the link's bounds, and points below an even subsample
    of the surface (one per cube of side overhang/2) at the depths of :data:`_LADDER`;
    those inside the solid are kept.
    """
    lo, hi = solid.bounds()
    axes = [np.arange(a + 0.5 * ((b - a) % spacing), b + 1e-12, spacing) for a, b in zip(lo, hi, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    centroids, normals = _normals(surface)
    pick = _thin_out(centroids, overhang)
    points = np.concatenate([grid, _ladder(centroids[pick], normals[pick], overhang)])
    sd = solid.signed_distance(points)
    inside = sd < 0.0
    return points[inside], sd[inside]


def _fallback(solid: LinkSolid, surface: Surface, missing: np.ndarray, overhang: float):
    """Candidates for triangles no candidate holds: their centroids, and points below them."""
    centroids, normals = _normals(surface)
    points = np.concatenate([centroids[missing], _ladder(centroids[missing], normals[missing], overhang)])
    return points, solid.signed_distance(points)


def _index(surface: Surface, cell: float):
    """The surface and its vertex grid as the kernels take them (:mod:`rnnctl.robot.sphere_cover`).

    Vertices are sorted by grid cell (a ball reads the cells it overlaps as contiguous runs).
    """
    v = surface.vertices
    lo, span = v.min(axis=0), np.ptp(v, axis=0)
    dims = np.minimum(np.ceil(span / cell).astype(np.int64) + 1, 256)
    cell = max(cell, float(np.max(span / dims)) * (1 + 1e-9))
    keys = vertex_grid(v, lo, cell, dims)
    order = np.argsort(keys, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    t = rank[surface.triangles]
    start = np.searchsorted(keys[order], np.arange(int(np.prod(dims)) + 1))
    by_first = np.argsort(t[:, 0], kind="stable")
    first_start = np.searchsorted(t[by_first, 0], np.arange(len(v) + 1))
    return (np.ascontiguousarray(v[order]), surface.margin[order], t, first_start, by_first), (
        lo,
        cell,
        dims,
        start,
    )


def cover_link(
    solid: LinkSolid,
    overhang: float = DEFAULT_OVERHANG,
    spacing: float = DEFAULT_SPACING,
    max_radius: float = DEFAULT_MAX_RADIUS,
) -> tuple[np.ndarray, np.ndarray]:
    """Spheres whose union holds a link's collision surface, none reaching ``overhang`` beyond it.

    Every candidate centre c has the radius R = overhang − sd(c) (at most ``max_radius``):
    the ball of radius −sd(c) lies in the solid, so every point of (c, R) is within
    ``overhang`` of it. The greedy set cover picks candidates until every triangle of the
    surface (cut to edges of min(overhang, max_radius)/2) is held; each triangle then goes
    to the chosen ball where it reaches least beyond that ball's inscribed radius, and each
    ball shrinks to the triangles it keeps.

    Returns:
        (centres (S, 3) in the link frame [m], radii (S,) [m]).

    Raises:
        RobotModelError: A triangle no ball can hold (a curved primitive coarser than the bound).
    """
    _check(overhang, spacing, max_radius)
    step = min(overhang, max_radius) / 2
    surface = solid.surface(step)
    nt = len(surface.triangles)
    weight = surface.area + 1e-3 * float(surface.area.mean())
    centres, sd = _candidates(solid, surface, overhang, spacing)
    radii = np.minimum(overhang - sd, max_radius)
    mesh, grid = _index(surface, max(float(np.median(radii)) if len(radii) else step, step))
    covered = np.zeros(nt, dtype=bool)
    inc_start, inc = incidence(mesh, grid, centres, radii)
    chosen = greedy_cover(weight, covered, inc_start, inc)
    if not covered.all():
        extra, extra_sd = _fallback(solid, surface, np.flatnonzero(~covered), overhang)
        keep = extra_sd < overhang
        centres, sd = np.concatenate([centres, extra[keep]]), np.concatenate([sd, extra_sd[keep]])
        radii = np.minimum(overhang - sd, max_radius)
        covered[:] = False
        inc_start, inc = incidence(mesh, grid, centres, radii)
        chosen = greedy_cover(weight, covered, inc_start, inc)
    if not covered.all():
        bad = surface.vertices[surface.triangles[np.flatnonzero(~covered)[0]]]
        raise RobotModelError(
            f"link {solid.link!r}: no sphere within overhang {overhang} m of the geometry holds the "
            f"triangle {np.round(bad, 4).tolist()} (a primitive too coarsely tessellated?)"
        )
    chosen = prune(nt, inc_start, inc, chosen)
    shrunk, _ = assign(nt, mesh, grid, centres, radii, -sd, chosen)
    used = np.flatnonzero(shrunk > 0)
    return centres[chosen[used]], shrunk[used]


def solids_for(model: pin.Model, geometry_model: pin.GeometryModel, overhang: float = DEFAULT_OVERHANG):
    """The link solids the generator covers for the bound ``overhang`` (primitives' polyhedra
    within overhang/20 of their true surfaces)."""
    return link_solids(model, geometry_model, tolerance=overhang / 20)


def cache_key(
    solid: LinkSolid,
    overhang: float = DEFAULT_OVERHANG,
    spacing: float = DEFAULT_SPACING,
    max_radius: float = DEFAULT_MAX_RADIUS,
) -> str:
    """The :mod:`~rnnctl.robot.sphere_cache` key of a link's spheres for these parameters."""
    return link_key(solid, overhang=overhang, spacing=spacing, max_radius=max_radius, tolerance=overhang / 20)


class LinkCover(NamedTuple):
    """The spheres of one link and where they came from.

    Attributes:
        solid: The link's geometry.
        key: Its :func:`~rnnctl.robot.sphere_cache.link_key`.
        centres: Sphere centres in the link frame, shape (S, 3) [m].
        radii: Radii, shape (S,) [m].
        generated: True if generated now, False if taken from the cache or shipped data.
    """

    solid: LinkSolid
    key: str
    centres: np.ndarray
    radii: np.ndarray
    generated: bool


def link_covers(
    model: pin.Model,
    geometry_model: pin.GeometryModel,
    overhang: float = DEFAULT_OVERHANG,
    spacing: float = DEFAULT_SPACING,
    max_radius: float = DEFAULT_MAX_RADIUS,
    include_fixed: bool = False,
    cache: bool = True,
) -> list[LinkCover]:
    """The spheres of every link with collision geometry (:func:`cover_link`), in frame order.

    Args:
        model: The kinematic model.
        geometry_model: Its collision geometry.
        overhang: Bound on how far a sphere reaches beyond its link's geometry [m].
        spacing: Step of the grid of candidate centres [m].
        max_radius: Largest sphere radius [m].
        include_fixed: Cover the links fixed to the base (parent joint 0) too.
        cache: Take a link's spheres from :mod:`rnnctl.robot.sphere_cache` when it has
            them (and store those generated); False: generate every link.
    """
    _check(overhang, spacing, max_radius)
    out = []
    for solid in solids_for(model, geometry_model, overhang):
        if solid.fixed and not include_fixed:
            continue
        key = cache_key(solid, overhang, spacing, max_radius)
        found = sphere_cache.lookup(key) if cache else None
        if found is None:
            centres, radii = cover_link(solid, overhang, spacing, max_radius)
            if cache:
                sphere_cache.store(key, solid.link, centres, radii)
            out.append(LinkCover(solid, key, centres, radii, True))
        else:
            out.append(LinkCover(solid, key, *found, False))
    return out


def covering_spheres(
    model: pin.Model,
    geometry_model: pin.GeometryModel,
    overhang: float = DEFAULT_OVERHANG,
    spacing: float = DEFAULT_SPACING,
    max_radius: float = DEFAULT_MAX_RADIUS,
    include_fixed: bool = False,
    cache: bool = True,
) -> list[Sphere]:
    """Spheres covering the collision geometry of every link, in link frames (:func:`link_covers`)."""
    covers = link_covers(model, geometry_model, overhang, spacing, max_radius, include_fixed, cache)
    return [
        Sphere(c.solid.link, c.solid.frame, c.solid.joint, centre, float(r))
        for c in covers
        for centre, r in zip(c.centres, c.radii, strict=True)
    ]


def _attach_frame(model: pin.Model, sphere: Sphere) -> int:
    """The link's frame if its name is unique, else a uniquely named frame on its joint (bodies first)."""
    names = [f.name for f in model.frames]
    if names.count(model.frames[sphere.frame].name) == 1:
        return sphere.frame
    same_joint = [
        i for i, f in enumerate(model.frames) if f.parentJoint == sphere.joint and names.count(f.name) == 1
    ]
    bodies = [i for i in same_joint if model.frames[i].type == pin.FrameType.BODY]
    for fid in bodies + same_joint:
        return fid
    raise RobotModelError(
        f"link {model.frames[sphere.frame].name!r}: no uniquely named frame on joint "
        f"{model.names[sphere.joint]!r} to attach its points to"
    )


def generated_points(
    model: pin.Model,
    geometry_model: pin.GeometryModel,
    spacing: float = DEFAULT_SPACING,
    max_radius: float = DEFAULT_MAX_RADIUS,
    overhang: float = DEFAULT_OVERHANG,
    include_fixed: bool = False,
) -> list[CriticalPoint]:
    """Critical points (name, frame, offset, radius) covering the robot's collision geometry.

    Each point is attached to the BODY frame of the link whose geometry it covers (where
    that frame's name is not unique, as z1's ``gripperStator``, to the first uniquely named
    frame of the same joint), its offset expressed in that frame. Names are ``<link>_<k>``.
    Points on links fixed to the base (``include_fixed``) have a zero Jacobian.
    """
    if geometry_model is None or geometry_model.ngeoms == 0:
        raise RobotModelError(f"{model.name}: no collision geometry to generate critical points from")
    points, count = [], {}
    for s in covering_spheres(model, geometry_model, overhang, spacing, max_radius, include_fixed):
        fid = _attach_frame(model, s)
        frame = model.frames[fid]
        offset = frame.placement.actInv(model.frames[s.frame].placement.act(s.center))
        k = count[s.link] = count.get(s.link, 0) + 1
        # Printed to 1 µm (points_toml): the radius is rounded up past the offset's rounding.
        radius = math.ceil((s.radius + 1e-6) * 1e6) / 1e6
        link = None if fid == s.frame else s.link
        points.append(CriticalPoint(f"{s.link}_{k}", frame.name, np.round(offset, 6), radius, link))
    if not points:
        raise RobotModelError(
            f"{model.name}: all its collision geometry is fixed to the base; nothing to cover"
        )
    return points


def points_toml(points: Sequence[CriticalPoint], header: str = "") -> str:
    """A ``[[critical_points]]`` TOML block of ``points`` (paste it into a robot spec)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    for p in points:
        off = ", ".join(f"{v + 0.0:.6f}" for v in p.offset)  # + 0.0: no "-0.000000"
        lines += ["", "[[critical_points]]", f'name = "{p.name}"', f'frame = "{p.frame}"']
        lines += [f"offset = [{off}]", f"radius = {p.radius:.6f}"]
        if p.link is not None:
            lines.append(f'link = "{p.link}"')
    return "\n".join(lines) + "\n"
