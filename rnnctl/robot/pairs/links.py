"""The link tree (which links are adjacent) and the SRDF's disabled pairs, read by Pinocchio."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import coal
import pinocchio as pin

from rnnctl.exceptions import RobotModelError
from rnnctl.robot.pairs.collision_pairs import CollisionPairs, pair_key
from rnnctl.robot.pairs.key import robot_key
from rnnctl.robot.robot import Robot, link_of_frame


@dataclass(frozen=True)
class LinkTree:
    """The links of a model and which are adjacent.

    Attributes:
        links: BODY frame names, in frame order.
        bodies: The links with collision geometry.
        adjacent: Adjacent link pairs ``(a, b)``, ``a < b``.
        geometry_links: The link of each collision geometry object (in the geometry model's order).
    """

    links: tuple[str, ...]
    bodies: tuple[str, ...]
    adjacent: frozenset[tuple[str, str]]
    geometry_links: tuple[str, ...]


def link_tree(model: pin.Model, collision: pin.GeometryModel | None) -> LinkTree:
    """Links, links with geometry and adjacent pairs of a model (see the module's ``adjacent``).

    Raises:
        RobotModelError: Two BODY frames share a name (a link name must name one link).
    """
    frames = model.frames
    ids = [i for i, f in enumerate(frames) if f.type == pin.FrameType.BODY]
    links = [frames[i].name for i in ids]
    if len(set(links)) != len(links):
        dup = sorted({n for n in links if links.count(n) > 1})
        raise RobotModelError(f"{model.name}: several body frames are named {', '.join(dup)}")
    geometry_links = (
        tuple(link_of_frame(model, go.parentFrame) for go in collision.geometryObjects) if collision else ()
    )
    bodies = [n for n in links if n in set(geometry_links)]
    tree: set[tuple[str, str]] = set()
    for i in ids:
        f = frames[i].parentFrame
        while f != frames[f].parentFrame and frames[f].type != pin.FrameType.BODY:
            f = frames[f].parentFrame
        if frames[f].type == pin.FrameType.BODY and f != i:
            tree.add(pair_key(frames[i].name, frames[f].name))
    if collision is not None:  # links without geometry are transparent (MoveIt)
        empty = [n for n in links if n not in set(geometry_links)]
        changed = True
        while changed:
            changed = False
            for n in empty:
                near = sorted({a if b == n else b for a, b in tree if n in (a, b)})
                for k, a in enumerate(near):
                    for b in near[k + 1 :]:
                        if pair_key(a, b) not in tree:
                            tree.add(pair_key(a, b))
                            changed = True
    joint = {frames[i].name: frames[i].parentJoint for i in ids}
    rigid = {pair_key(a, b) for a in links for b in links if a != b and joint[a] == joint[b]}
    return LinkTree(tuple(links), tuple(bodies), frozenset(tree | rigid), geometry_links)


def structural_pairs(robot: Robot) -> CollisionPairs:
    """Only the adjacent pairs disabled: every other pair of links is checked."""
    t = link_tree(robot.model, robot.collision_model)
    return CollisionPairs(
        robot.name, t.links, t.bodies, tuple((a, b, "adjacent") for a, b in t.adjacent), "structure"
    )


def srdf_disabled(model: pin.Model, srdf: str | Path) -> frozenset[tuple[str, str]]:
    """The link pairs an SRDF's ``<disable_collisions>`` name, among the model's links.

    Read by Pinocchio's parser: one probe geometry per BODY frame, every pair of them added,
    ``pinocchio.removeCollisionPairs`` applied; the pairs it removed are the SRDF's (links
    the model does not have are skipped, as Pinocchio does).

    Raises:
        RobotModelError: The file is missing or not a valid SRDF.
    """
    path = Path(srdf)
    if not path.is_file():
        raise RobotModelError(f"SRDF file {str(path)!r} does not exist")
    probes = pin.GeometryModel()
    ids = [i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY]
    for i in ids:
        f = model.frames[i]
        probes.addGeometryObject(
            pin.GeometryObject(f.name, f.parentJoint, i, pin.SE3.Identity(), coal.Sphere(1e-3))
        )
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            probes.addCollisionPair(pin.CollisionPair(a, b))
    names = [model.frames[i].name for i in ids]

    def pairs() -> set[tuple[str, str]]:
        return {pair_key(names[p.first], names[p.second]) for p in probes.collisionPairs}

    before = pairs()
    try:
        pin.removeCollisionPairs(model, probes, str(path), False)
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError(f"cannot read SRDF {str(path)!r}: {exc}") from exc
    return frozenset(before - pairs())


def from_srdf(robot: Robot, srdf: str | Path | None = None) -> CollisionPairs:
    """The pairs of ``robot`` from an SRDF (default: :attr:`Robot.srdf`): adjacent + ``srdf``.

    Raises:
        RobotModelError: No SRDF, or it cannot be read.
    """
    srdf = srdf if srdf is not None else robot.srdf
    if srdf is None:
        raise RobotModelError(f"{robot.name} has no SRDF")
    t = link_tree(robot.model, robot.collision_model)
    table = {p: "srdf" for p in srdf_disabled(robot.model, srdf)}
    table.update({p: "adjacent" for p in t.adjacent})
    return CollisionPairs(
        robot.name,
        t.links,
        t.bodies,
        tuple((a, b, r) for (a, b), r in table.items()),
        "srdf",
        robot_key(robot),
        str(srdf),
    )
