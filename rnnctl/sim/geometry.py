"""The true clearance of a run, measured every tick: robot collision geometry ↔ obstacles (coal).

Critical points approximate the robot; this measures the robot itself, independently of
them: :class:`~rnnctl.robot.distance.CollisionClearance` (coal) between the robot's URDF
collision geometry at q and every obstacle's shape where the problem has it at t.
"""

from __future__ import annotations

import numpy as np

from rnnctl.exceptions import InvalidInput
from rnnctl.robot.distance import CollisionClearance


class GeometryMeter:
    """Distance between the robot's collision geometry and the obstacles of a problem.

    Args:
        problem: The :class:`~rnnctl.qp.ControlProblem` (3-D, with obstacles).
        exact: coal's exact distance to meshes (True), or the convex-hull lower bound.
    """

    def __init__(self, problem, exact: bool = True):
        self.problem = problem
        self.clearance = CollisionClearance(problem.robot, exact=exact)
        # One (coal geometry, its obstacle) per primitive: each kind places its own shape.
        self.geometries = [(g, ob) for ob in problem.obstacles for g in ob.coal_geometries()]

    @classmethod
    def for_controller(cls, controller, required: bool = False) -> GeometryMeter | None:
        """A meter for ``controller``'s problem, or None where there is nothing to measure.

        Raises:
            InvalidInput: ``required`` and the robot has no collision geometry, the task
                space is planar, or there is no obstacle.
        """
        p = controller.problem
        why = None
        if p.robot.collision_model is None:
            why = f"{p.robot.name} has no collision geometry"
        elif p.space_dim != 3:
            why = "the task space is planar"
        elif not p.obstacles:
            why = "there is no obstacle"
        if why is not None:
            if required:
                raise InvalidInput(f"cannot measure the geometry clearance: {why}")
            return None
        return cls(p)

    def distance(self, q: np.ndarray, t: float) -> float:
        """Distance [m] at configuration ``q`` and time ``t`` (negative: penetration)."""
        prims = self.problem.prims
        centers = self.problem.reference_points(t)
        shapes = [(g, ob.coal_placement(prims[j], centers[j])) for j, (g, ob) in enumerate(self.geometries)]
        return self.clearance.distance(q, shapes).distance
