r"""Goal configurations of a goal pose: damped least squares on Pinocchio, then the checker.

The planner needs joint configurations, the reach gives a tool pose (or position). From
each seed θ (the current configuration, then random ones inside the limits),

.. math::  \Delta\theta = J^T (J J^T + \lambda^2 I)^{-1} e, \qquad
           e = \begin{bmatrix} p_g - p \\ \log(R_g R^T) \end{bmatrix}

(position rows only for a position goal), with J the task frame's LOCAL_WORLD_ALIGNED
Jacobian — the rows of the controller's task (11b) — until |e| is within the tolerances;
solutions outside the joint limits or refused by the
:class:`~rnnctl.planning.validity.StateChecker` are dropped.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from rnnctl.planning.validity import StateChecker
from rnnctl.qp.tasks import log3

#: λ of the damped pseudo-inverse [m], iterations per seed, and the step cap [rad].
DAMPING, ITERATIONS, MAX_STEP = 1e-2, 150, 0.3


class Goal(NamedTuple):
    """A reach goal: a position [m] and, for a pose goal, an orientation (3, 3), else None."""

    position: np.ndarray
    rotation: np.ndarray | None


def pose_error(goal: Goal, p: np.ndarray, R: np.ndarray) -> tuple[float, float]:
    """(|p_g − p| [m], |log(R_g Rᵀ)| [rad]; 0 for a position goal)."""
    pos = float(np.linalg.norm(goal.position - p))
    if goal.rotation is None:
        return pos, 0.0
    return pos, float(np.linalg.norm(log3(goal.rotation @ R.T)))


def solve_ik(
    checker: StateChecker,
    goal: Goal,
    seeds: list[np.ndarray],
    tolerance: tuple[float, float] = (1e-4, 1e-3),
    wanted: int = 4,
) -> list[np.ndarray]:
    """Valid configurations (nq,) whose task frame reaches ``goal``, at most ``wanted``.

    Args:
        checker: Decides validity (and holds the Pinocchio data IK runs on).
        goal: The goal pose or position.
        seeds: Start configurations (nq,), tried in order.
        tolerance: Position [m] and orientation [rad] accuracy asked of a solution.
        wanted: Stop after this many valid solutions.
    """
    robot = checker.robot
    model, data, frame = robot.model, checker.data, robot.task_frame_id
    rows = 3 if goal.rotation is None else 6
    lo, hi = robot.q_min, robot.q_max
    out: list[np.ndarray] = []
    for seed in seeds:
        q = np.array(seed, dtype=float)
        for _ in range(ITERATIONS):
            pin.forwardKinematics(model, data, q)
            M = pin.updateFramePlacement(model, data, frame)
            e = np.zeros(rows)
            e[:3] = goal.position - M.translation
            if rows == 6:
                e[3:] = log3(goal.rotation @ M.rotation.T)
            if np.linalg.norm(e[:3]) < tolerance[0] and (rows == 3 or np.linalg.norm(e[3:]) < tolerance[1]):
                theta = robot.joint_angles(q)
                if np.all((theta >= lo - 1e-9) | ~robot.bounded) and np.all(
                    (theta <= hi + 1e-9) | ~robot.bounded
                ):
                    if checker.valid(q):
                        out.append(q.copy())
                break
            J = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)[:rows]
            step = J.T @ np.linalg.solve(J @ J.T + DAMPING**2 * np.eye(rows), e)
            step *= min(1.0, MAX_STEP / max(np.abs(step).max(), 1e-12))
            q = pin.integrate(model, q, step)
            theta = np.where(robot.bounded, np.clip(robot.joint_angles(q), lo, hi), robot.joint_angles(q))
            q = robot.configuration(theta)
        if len(out) >= wanted:
            break
    return out


def random_seeds(robot, rng: np.random.Generator, count: int) -> list[np.ndarray]:
    """``count`` configurations drawn uniformly inside the joint limits (continuous: [−π, π])."""
    lo = np.where(robot.bounded, robot.q_min, -np.pi)
    hi = np.where(robot.bounded, robot.q_max, np.pi)
    return [robot.configuration(rng.uniform(lo, hi)) for _ in range(count)]
