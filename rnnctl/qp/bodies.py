"""The robot's bodies and which pairs of them are kept apart: the tables of the pair rows.

A *body* is a critical sphere (A_i, r_i). The pair rows (:mod:`rnnctl.qp.obstacle_rows`)
need, fixed for a problem:

- the *groups*: the spheres carried by one Pinocchio joint (a rigid body), with a bounding
  sphere in that joint's frame (centre, radius ≥ |c_i − c| + r_i for every member), so that
  the broadphase can skip a whole group;
- the *self pairs*: sphere pairs (i, k) on different joints whose URDF links the
  self-collision settings allow (:class:`SelfCollision`), grouped by their pair of groups.

:class:`SelfCollision` is the user's setting (``ControlProblem(…, self_collision=…)``,
the scenario table ``[self_collision]``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from rnnctl.exceptions import InvalidInput

#: Default distance kept between the robot's own non-adjacent links [m].
SELF_MARGIN = 0.01


@dataclass(frozen=True)
class SelfCollision:
    """Self-collision rows: the robot's links kept ``margin`` apart.

    Attributes:
        enabled: Whether the rows are built. They need the link pairs to check: from
            ``pairs``, or else the robot's own (SRDF, or generated from its collision
            geometry). A robot with neither has no self-collision rows.
        margin: Distance kept between two bodies of non-adjacent links [m] (the self
            pairs' d), ≥ 0.
        pairs: The link pairs checked (an object with ``allowed(link_a, link_b) -> bool``,
            such as :class:`rnnctl.robot.pairs.CollisionPairs`); None: the robot's default.
    """

    enabled: bool = True
    margin: float = SELF_MARGIN
    pairs: Any = None

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, (bool, np.bool_)):
            raise InvalidInput(f"self_collision enabled must be true or false, got {self.enabled!r}")
        m = self.margin
        ok = isinstance(m, (int, float, np.integer, np.floating)) and not isinstance(m, (bool, np.bool_))
        if not (ok and np.isfinite(m) and 0 <= m < 1.0):
            raise InvalidInput(f"self_collision margin must be a number in [0, 1) [m], got {m!r}")
        if self.pairs is not None and not callable(getattr(self.pairs, "allowed", None)):
            raise InvalidInput(
                f"self_collision pairs must have an allowed(link_a, link_b) method, got {self.pairs!r}"
            )


class BodyTables(NamedTuple):
    """The fixed tables of the pair rows (int arrays except ``bounds``).

    Attributes:
        group: Group of each sphere, shape (a,).
        start, members: The spheres of group g are ``members[start[g]:start[g + 1]]``.
        joints: The joint of each group, shape (groups,).
        bounds: Each group's bounding sphere: centre in its joint's frame [m], radius [m],
            shape (groups, 4).
        self_pairs: Sphere pairs (i, k), i < k, shape (pairs, 2), sorted by group pair.
        group_pairs: The group pairs that have self pairs, shape (group pairs, 2).
        pair_start: The self pairs of group pair q are ``self_pairs[pair_start[q]:pair_start[q + 1]]``.
        links: The URDF link of each sphere (names, for logs).
    """

    group: np.ndarray
    start: np.ndarray
    members: np.ndarray
    joints: np.ndarray
    bounds: np.ndarray
    self_pairs: np.ndarray
    group_pairs: np.ndarray
    pair_start: np.ndarray
    links: tuple[str, ...]


def adjacent_joints(model) -> set[frozenset[int]]:
    """Joint pairs (parent, child) of a Pinocchio model, joint 0 (the world) included."""
    return {frozenset((int(model.parents[j]), j)) for j in range(1, model.njoints)}


def body_tables(robot, self_collision: SelfCollision | None) -> BodyTables:
    """The groups and self pairs of ``robot``'s critical spheres under ``self_collision``."""
    a = robot.a
    joints_of = robot.layout.ints[1:, 0].astype(np.int64)
    centres = robot.layout.floats[1:, 9:12]
    radii = robot.radii
    group_joints = sorted(set(joints_of.tolist()))
    index = {j: g for g, j in enumerate(group_joints)}
    group = np.array([index[j] for j in joints_of.tolist()], dtype=np.int64)
    members = np.argsort(group, kind="stable").astype(np.int64)
    start = np.searchsorted(group[members], np.arange(len(group_joints) + 1)).astype(np.int64)
    bounds = np.zeros((len(group_joints), 4))
    for g in range(len(group_joints)):
        ids = members[start[g] : start[g + 1]]
        c = centres[ids].mean(axis=0)
        bounds[g, :3] = c
        bounds[g, 3] = float(np.max(np.linalg.norm(centres[ids] - c, axis=1) + radii[ids]))
    links = robot.point_links
    pairs = _self_pairs(robot, self_collision, joints_of, links, group) if a else []
    pairs.sort(key=lambda p: (group[p[0]], group[p[1]], p[0], p[1]))
    self_pairs = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    gp = [(int(group[i]), int(group[k])) for i, k in pairs]
    group_pairs, pair_start = [], [0]
    for idx, key in enumerate(gp):
        if not group_pairs or group_pairs[-1] != key:
            if group_pairs:
                pair_start.append(idx)
            group_pairs.append(key)
    pair_start.append(len(gp))
    if not group_pairs:
        pair_start = [0]
    return BodyTables(
        group,
        start,
        members,
        np.array(group_joints, dtype=np.int64),
        bounds,
        self_pairs,
        np.array(group_pairs, dtype=np.int64).reshape(-1, 2),
        np.array(pair_start, dtype=np.int64),
        links,
    )


def _self_pairs(robot, settings: SelfCollision | None, joints_of, links, group) -> list[tuple[int, int]]:
    """Sphere pairs (i, k) of the allowed links, on different joints, not both fixed."""
    if settings is None or not settings.enabled:
        return []
    rule = settings.pairs if settings.pairs is not None else robot.collision_pairs()
    if rule is None:
        return []
    adjacent = adjacent_joints(robot.model)
    out = []
    a = len(links)
    allowed: dict[tuple[str, str], bool] = {}
    for i in range(a):
        for k in range(i + 1, a):
            ji, jk = int(joints_of[i]), int(joints_of[k])
            if ji == jk or (ji == 0 and jk == 0) or frozenset((ji, jk)) in adjacent:
                continue
            key = (links[i], links[k])
            ok = allowed.get(key)
            if ok is None:
                ok = allowed[key] = links[i] != links[k] and bool(rule.allowed(links[i], links[k]))
            if ok:
                out.append((i, k) if group[i] <= group[k] else (k, i))
    return out
