"""Pairs generated as MoveIt's setup assistant does, on the robot's real collision geometry."""

from __future__ import annotations

import time
from collections.abc import Iterable

import coal
import numpy as np
import pinocchio as pin

from rnnctl.exceptions import InvalidInput, RobotModelError
from rnnctl.robot.pairs.collision_pairs import CollisionPairs, Generation, pair_key
from rnnctl.robot.pairs.key import DEFAULT_SAMPLES, robot_key
from rnnctl.robot.pairs.links import LinkTree, link_tree
from rnnctl.robot.robot import Robot

#: Share of the first :data:`ALWAYS_SAMPLES` configurations above which a pair is "always" in collision.
ALWAYS_FRACTION = 0.95
ALWAYS_SAMPLES = 1_000


class _Collider:
    """Which link pairs are in collision at q: hulls first (cheap), then coal on the meshes."""

    def __init__(self, robot: Robot, t: LinkTree, pairs: Iterable[tuple[str, str]]):
        from rnnctl.robot.distance import hull_twin

        gm = robot.collision_model
        self._model, self._data = robot.model, robot.model.createData()
        self._hulls = pin.GeometryModel()
        for go in gm.geometryObjects:
            self._hulls.addGeometryObject(hull_twin(go))
        self._exact = [go.geometry for go in gm.geometryObjects]
        self._mesh = [isinstance(g, coal.BVHModelBase) for g in self._exact]
        wanted = set(pairs)
        self.link_pair: list[tuple[str, str]] = []
        for i in range(gm.ngeoms):
            for j in range(i + 1, gm.ngeoms):
                p = pair_key(t.geometry_links[i], t.geometry_links[j])
                if p in wanted:
                    self._hulls.addCollisionPair(pin.CollisionPair(i, j))
                    self.link_pair.append(p)
        self._gd = pin.GeometryData(self._hulls)
        self._results = [self._gd.collisionResults[k] for k in range(len(self.link_pair))]
        self._geoms = [(p.first, p.second) for p in self._hulls.collisionPairs]
        self._request, self._result = coal.CollisionRequest(), coal.CollisionResult()

    def drop(self, pair: tuple[str, str]) -> None:
        """Stop testing a link pair."""
        for k, p in enumerate(self.link_pair):
            if p == pair:
                self._gd.deactivateCollisionPair(k)

    def colliding(self, q: np.ndarray) -> set[tuple[str, str]]:
        """The (still tested) link pairs whose geometry intersects at q."""
        gd = self._gd
        pin.computeCollisions(self._model, self._data, self._hulls, gd, q, False)
        active = gd.activeCollisionPairs
        out = set()
        for k, res in enumerate(self._results):
            if not active[k] or not res.isCollision() or self.link_pair[k] in out:
                continue
            i, j = self._geoms[k]
            if self._mesh[i] or self._mesh[j]:  # the hulls meet: do the meshes?
                self._result.clear()
                if not coal.collide(
                    self._exact[i], gd.oMg[i], self._exact[j], gd.oMg[j], self._request, self._result
                ):
                    continue
            out.add(self.link_pair[k])
        return out


def _limits(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    return lo, hi


def generate(robot: Robot, samples: int = DEFAULT_SAMPLES, seed: int = 0) -> CollisionPairs:
    """Generate the pairs as MoveIt's setup assistant does, on the real collision geometry.

    Disabled, in this order: adjacent links; pairs in collision at ``robot.home``
    (``default``); pairs in collision in ≥ :data:`ALWAYS_FRACTION` of the first
    :data:`ALWAYS_SAMPLES` random configurations (``always``); pairs never in collision
    over all ``samples`` (``never``). Configurations are uniform within the joint limits
    (continuous joints over [−π, π]) from ``numpy.random.default_rng(seed)``: the same
    robot and arguments give the same pairs. A collision is coal's on the meshes (hulls only
    to skip pairs that cannot touch).

    Args:
        samples: Random configurations [count], ≥ 1.
        seed: Seed of the random configurations.

    Raises:
        RobotModelError: The robot has no collision geometry.
        InvalidInput: ``samples`` < 1.
    """
    if robot.collision_model is None or robot.collision_model.ngeoms == 0:
        raise RobotModelError(f"{robot.name} has no collision geometry to generate self-collision pairs from")
    if not isinstance(samples, (int, np.integer)) or samples < 1:
        raise InvalidInput(f"samples must be a positive integer, got {samples!r}")
    start = time.perf_counter()
    t = link_tree(robot.model, robot.collision_model)
    table = {p: "adjacent" for p in t.adjacent}
    b = t.bodies
    candidates = [(x, y) for k, x in enumerate(b) for y in b[k + 1 :] if pair_key(x, y) not in table]
    candidates = [pair_key(x, y) for x, y in candidates]
    collider = _Collider(robot, t, candidates)
    for p in collider.colliding(robot.home):
        table[p] = "default"
        collider.drop(p)
    active = {p for p in candidates if p not in table}
    seen: dict[tuple[str, str], int] = dict.fromkeys(active, 0)
    rng = np.random.default_rng(seed)
    lo, hi = _limits(robot)
    first = min(samples, ALWAYS_SAMPLES)
    for k in range(samples):
        q = robot.configuration(rng.uniform(lo, hi))
        hits = collider.colliding(q)
        for p in hits:
            seen[p] += 1
        if k + 1 == first:
            for p in sorted(active):
                if seen[p] >= ALWAYS_FRACTION * first:
                    table[p] = "always"
            done = {p for p in active if seen[p] > 0}
        elif k + 1 > first:
            done = hits
        else:
            continue
        for p in done:  # seen colliding (kept) or always: nothing more to learn
            collider.drop(p)
        active -= done
        if not active:
            break
    for p in active:
        table[p] = "never"
    seconds = time.perf_counter() - start
    return CollisionPairs(
        robot.name,
        t.links,
        t.bodies,
        tuple((a, b, r) for (a, b), r in table.items()),
        "generated",
        robot_key(robot, samples, seed),
        "",
        Generation(int(samples), int(seed), seconds),
    )
