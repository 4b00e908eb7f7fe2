"""A :class:`Robot` from a checked :class:`~rnnctl.robot.spec.RobotSpec`.

Steps: load the URDF (or take the model given), read the home posture from the SRDF if the
spec names a ``group_state``, lock the joints the spec lists (``pinocchio.buildReducedModel``
on the model and its collision and visual geometry), pick the task frame, generate the
critical points from the collision geometry unless they are given, and check the home
configuration against the joint limits.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from rnnctl.exceptions import InvalidInput, RobotModelError
from rnnctl.robot.critical_points import CriticalPoint
from rnnctl.robot.robot import Robot, frame_id, model_from_urdf
from rnnctl.robot.spec import RobotSpec, RobotSpecError
from rnnctl.robot.spheres import generated_points

_POINTS_CACHE: dict[tuple, list[CriticalPoint]] = {}


def _joint_names(model: pin.Model) -> list[str]:
    return [model.names[i] for i in range(1, model.njoints)]


def _is_revolute(joint) -> bool:
    name = joint.shortname()
    return name.startswith("JointModelR") and "RUB" not in name


def srdf_state(model: pin.Model, srdf: Path | None, state: str, spec: RobotSpec) -> np.ndarray:
    """The configuration of ``model`` named ``state`` in the SRDF's ``group_state`` postures."""
    if srdf is None:
        raise RobotSpecError(spec.source, f"names the SRDF state {state!r} but gives no srdf", "home")
    if not srdf.is_file():
        raise RobotSpecError(spec.source, f"SRDF file {str(srdf)!r} does not exist", "srdf")
    try:
        pin.loadReferenceConfigurations(model, str(srdf), False)
    except (RuntimeError, ValueError) as exc:
        raise RobotSpecError(spec.source, f"cannot read {str(srdf)!r}: {exc}", "srdf") from exc
    states = {e.key(): np.array(e.data()) for e in model.referenceConfigurations}
    if state not in states:
        raise RobotSpecError(
            spec.source,
            f"SRDF state {state!r} not in {srdf.name}; its states: {', '.join(sorted(states))}",
            "home",
        )
    return states[state]


def locked_set(
    full: pin.Model, spec: RobotSpec, home_full: np.ndarray | None
) -> tuple[list[str], list[float]]:
    """The joints to lock and their positions: ``spec.locked_joints`` at ``locked_positions``
    (0 by default) and, with ``spec.joints``, every joint not named there, at the spec's home
    (an SRDF state, or a vector of the whole model's nq coordinates) if it gives one, else at
    0 moved into its limits (:func:`into_limits`)."""
    names = list(spec.locked_joints)
    values = list(spec.locked_positions or (0.0,) * len(names))
    if spec.joints is None:
        return names, values
    valid = _joint_names(full)
    unknown = [j for j in spec.joints if j not in valid]
    if unknown:
        raise RobotSpecError(
            spec.source,
            f"joints {unknown} do not exist in the model; valid joints: {', '.join(valid)}",
            "joints",
        )
    base = home_full if home_full is not None else into_limits(full, pin.neutral(full), clip=True)
    for name in valid:
        if name in spec.joints or name in names:
            continue
        joint = full.joints[full.getJointId(name)]
        if joint.nq == 1:
            values.append(float(base[joint.idx_q]))
        elif joint.nq == 2 and joint.nv == 1:
            values.append(math.atan2(base[joint.idx_q + 1], base[joint.idx_q]))
        else:
            raise RobotSpecError(
                spec.source,
                f"joint {name!r} has {joint.nq} coordinates; cannot lock it (keep it in joints)",
                "joints",
            )
        names.append(name)
    return names, values


def lock_joints(
    model: pin.Model,
    geometries: list[pin.GeometryModel | None],
    spec: RobotSpec,
    names: list[str] | None = None,
    values: list[float] | None = None,
) -> tuple[pin.Model, list[pin.GeometryModel | None]]:
    """Fix the joints ``names`` at ``values`` (default: ``spec.locked_joints`` at
    ``spec.locked_positions``, 0 each)."""
    if names is None:
        names = list(spec.locked_joints)
        values = list(spec.locked_positions or (0.0,) * len(names))
    if not names:
        return model, geometries
    valid = _joint_names(model)
    for name in names:
        if name not in valid:
            raise RobotSpecError(
                spec.source,
                f"joint {name!r} does not exist in the model; valid joints: {', '.join(valid)}",
                "locked_joints",
            )
    q = pin.neutral(model)
    for name, value in zip(names, values, strict=True):
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 1:
            q[joint.idx_q] = value
        elif joint.nq == 2 and joint.nv == 1:
            q[joint.idx_q : joint.idx_q + 2] = math.cos(value), math.sin(value)
        else:
            raise RobotSpecError(
                spec.source, f"joint {name!r} has {joint.nq} coordinates; cannot lock it", "locked_joints"
            )
    ids = [model.getJointId(name) for name in names]
    present = [g for g in geometries if g is not None]
    if not present:
        return pin.buildReducedModel(model, ids, q), geometries
    reduced, out = pin.buildReducedModel(model, present, ids, q)
    it = iter(out)
    return reduced, [None if g is None else next(it) for g in geometries]


def override_limits(model: pin.Model, spec: RobotSpec, full: pin.Model) -> pin.Model:
    """``model`` (a copy, if anything changes) with the spec's position and velocity limits.

    Entries are by joint name or, for a list, one per joint of ``model`` in order.
    """
    if spec.position_limits is None and spec.velocity_limits is None:
        return model
    model = pin.Model(model) if model is full else model  # never change a caller's model
    names = _joint_names(model)
    for key, entries in (
        ("position_limits", spec.position_limits),
        ("velocity_limits", spec.velocity_limits),
    ):
        if entries is None:
            continue
        if entries[0][0] is None and len(entries) != len(names):
            raise RobotSpecError(
                spec.source,
                f"expected {len(names)} entries, one per joint ({', '.join(names)}), got {len(entries)}",
                key,
            )
        for k, entry in enumerate(entries):
            name = names[k] if entry[0] is None else entry[0]
            if name not in names:
                raise RobotSpecError(
                    spec.source,
                    f"joint {name!r} is not a joint of the model; its joints: {', '.join(names)}",
                    key,
                )
            joint = model.joints[model.getJointId(name)]
            if key == "velocity_limits":
                model.velocityLimit[joint.idx_v] = entry[1]
            elif joint.nq != 1:
                raise RobotSpecError(
                    spec.source, f"joint {name!r} is continuous: it has no position limits", key
                )
            else:
                model.lowerPositionLimit[joint.idx_q] = entry[1]
                model.upperPositionLimit[joint.idx_q] = entry[2]
    return model


def reduce_configuration(full: pin.Model, reduced: pin.Model, q_full: np.ndarray) -> np.ndarray:
    """The coordinates of ``q_full`` (on ``full``) for the joints that ``reduced`` kept."""
    q = pin.neutral(reduced)
    for j in range(1, reduced.njoints):
        src = full.joints[full.getJointId(reduced.names[j])]
        dst = reduced.joints[j]
        q[dst.idx_q : dst.idx_q + dst.nq] = q_full[src.idx_q : src.idx_q + src.nq]
    return q


def into_limits(model: pin.Model, q: np.ndarray, clip: bool) -> np.ndarray:
    """Revolute angles outside their limits moved by ±2π inside (same posture); else clipped or left."""
    q = np.array(q, dtype=float)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq != 1:
            continue
        i = joint.idx_q
        if lo[i] <= q[i] <= hi[i]:
            continue
        if _is_revolute(joint):
            for k in (1, -1, 2, -2):
                if lo[i] <= q[i] + 2 * math.pi * k <= hi[i]:
                    q[i] += 2 * math.pi * k
                    break
        if clip and not lo[i] <= q[i] <= hi[i]:
            q[i] = min(max(q[i], lo[i]), hi[i])
    return q


def _leaf_bodies(model: pin.Model, joint: int) -> list[str]:
    """The body frames of ``joint`` that no other of its body frames hangs from (through fixed
    joints): the ends of the links the joint carries."""
    frames = model.frames
    bodies = [i for i, f in enumerate(frames) if f.parentJoint == joint and f.type == pin.FrameType.BODY]
    inner = set()
    for i in bodies:
        p = frames[i].parentFrame
        while p != i and frames[p].parentJoint == joint and p not in inner:
            if frames[p].type == pin.FrameType.BODY:
                inner.add(p)
            if frames[p].parentFrame == p:
                break
            i, p = p, frames[p].parentFrame
    return [frames[i].name for i in bodies if i not in inner]


def default_task_frame(model: pin.Model, source: str) -> str:
    """The end link of a serial chain. A model that ends in several links (joints branching,
    or fixed links branching off the last joint: a hand's fingers, UR's ``ee_link`` beside
    ``tool0``) has no default: :class:`AmbiguousTaskFrame` lists the candidates."""
    children = np.bincount(np.array(model.parents[1:], dtype=int), minlength=model.njoints)
    ends = [j for j in range(1, model.njoints) if children[j] == 0] or [0]
    names = [f.name for f in model.frames]
    candidates = [b for j in ends for b in _leaf_bodies(model, j) if names.count(b) == 1]
    if len(candidates) == 1 and len(ends) == 1:
        return candidates[0]
    if not candidates:
        raise RobotSpecError(
            source, f"joint {model.names[ends[-1]]!r} has no uniquely named body frame", "task_frame"
        )
    raise AmbiguousTaskFrame(source, candidates, [model.names[j] for j in ends])


class AmbiguousTaskFrame(RobotSpecError):
    """No task frame given and the model ends in several links.

    Attributes:
        candidates: The end links' body frames, any of which could be the task frame.
    """

    def __init__(self, source: str, candidates: list[str], end_joints: list[str]):
        self.candidates = list(candidates)
        super().__init__(
            source,
            f"the model ends in {len(candidates)} links (end joints {', '.join(end_joints)}): name the task "
            f"frame (task_frame=...); candidates: {', '.join(candidates)}",
            "task_frame",
        )


def _points(
    spec: RobotSpec, model: pin.Model, collision: pin.GeometryModel | None, cacheable: bool, locks=()
):
    if spec.critical_points is not None:
        return list(spec.critical_points)
    if collision is None:
        raise RobotSpecError(
            spec.source,
            "no critical points given and the model has no collision geometry to generate them from",
            "critical_points",
        )
    key = (str(spec.urdf), locks, spec.point_spacing, spec.max_radius, spec.overhang, spec.include_fixed)
    if cacheable and key in _POINTS_CACHE:
        return list(_POINTS_CACHE[key])
    points = generated_points(
        model, collision, spec.point_spacing, spec.max_radius, spec.overhang, spec.include_fixed
    )
    if cacheable:
        _POINTS_CACHE[key] = points
    return list(points)


def build_robot(
    spec: RobotSpec,
    model: pin.Model | None = None,
    collision: pin.GeometryModel | None = None,
    visual: pin.GeometryModel | None = None,
) -> Robot:
    """The robot a specification describes (``model`` and geometry given, or loaded from its URDF)."""
    from rnnctl.robot.files import collision_from_urdf

    from_urdf = model is None
    if from_urdf:
        if spec.urdf is None:
            raise RobotSpecError(spec.source, "missing required key", "urdf")
        if not spec.urdf.is_file():
            raise RobotSpecError(spec.source, f"URDF file {str(spec.urdf)!r} does not exist", "urdf")
        model = model_from_urdf(spec.urdf)
        collision = collision_from_urdf(model, spec.urdf)
    full = model
    home_full = srdf_state(full, spec.srdf, spec.home, spec) if isinstance(spec.home, str) else None
    if spec.joints is not None and isinstance(spec.home, tuple) and len(spec.home) == full.nq:
        home_full = np.array(spec.home)  # a home of the whole model: the locked joints stay there
    locked, positions = locked_set(full, spec, home_full)
    model, (collision, visual) = lock_joints(full, [collision, visual], spec, locked, positions)
    model = override_limits(model, spec, full)
    if home_full is not None:
        home = into_limits(model, reduce_configuration(full, model, home_full), clip=False)
    elif spec.home is not None:
        home = np.array(spec.home)
    else:
        home = into_limits(model, pin.neutral(model), clip=True)
    task_frame = spec.task_frame or default_task_frame(model, spec.source)
    frame_id(model, task_frame, f"{spec.source}: [task_frame]")
    locks = (tuple(locked), tuple(positions))
    points = _points(spec, model, collision, from_urdf, locks) + list(spec.extra_points)
    for p in points:
        frame_id(model, p.frame, f"{spec.source}: critical point {p.name!r}")
    try:
        robot = Robot(
            model,
            points,
            task_frame,
            spec.task_offset,
            spec.task_axes,
            name=spec.name,
            collision_model=collision,
            visual_model=visual,
            source=spec.urdf,
            home=home,
            srdf=spec.srdf,
        )
    except InvalidInput as exc:  # a home of the wrong length
        raise RobotSpecError(spec.source, str(exc), "home") from exc
    except RobotSpecError:
        raise
    except RobotModelError as exc:
        raise RobotSpecError(spec.source, str(exc)) from exc
    theta = robot.joint_angles(robot.home)
    outside = np.flatnonzero((theta < robot.q_min - 1e-9) | (theta > robot.q_max + 1e-9))
    if len(outside):
        j = outside[0]
        raise RobotSpecError(
            spec.source,
            f"joint {robot.joint_names[j]!r} at {theta[j]:.6g} rad is outside its limits "
            f"[{robot.q_min[j]:.6g}, {robot.q_max[j]:.6g}]",
            "home",
        )
    return robot
