"""The cache key of a robot's pairs: a hash of everything they depend on."""

from __future__ import annotations

import hashlib

import coal
import numpy as np
import pinocchio as pin

from rnnctl.robot.robot import Robot

#: Random configurations of a generation (MoveIt's setup assistant's default density).
DEFAULT_SAMPLES = 10_000
#: Bumped when the generation rules change: it is part of every cache key.
_VERSION = "rnnctl-pairs-2"


def _geometry_bytes(g: coal.CollisionGeometry) -> bytes:
    if isinstance(g, coal.BVHModelBase):
        return np.array(g.vertices(), dtype=float).tobytes() + str(g.num_tris).encode()
    if isinstance(g, coal.ConvexBase):
        return np.array(g.points(), dtype=float).tobytes()
    g.computeLocalAABB()  # a primitive's type and box fix its parameters
    return np.concatenate([g.aabb_local.min_, g.aabb_local.max_]).tobytes()


def robot_key(robot: Robot, samples: int = DEFAULT_SAMPLES, seed: int = 0) -> str:
    """A hash of what the pairs depend on: links, joints, limits, collision geometry, home, settings."""
    h = hashlib.sha256(f"{_VERSION} {samples} {seed}".encode())
    m = robot.model
    for j in range(1, m.njoints):
        joint = m.joints[j]
        h.update(f"{m.names[j]} {joint.shortname()} {m.parents[j]}".encode())
        h.update(m.jointPlacements[j].homogeneous.tobytes())
        h.update(np.array(m.lowerPositionLimit[joint.idx_q : joint.idx_q + joint.nq]).tobytes())
        h.update(np.array(m.upperPositionLimit[joint.idx_q : joint.idx_q + joint.nq]).tobytes())
    kinds = (pin.FrameType.BODY, pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT)
    for f in m.frames:
        if f.type in kinds:
            h.update(f"{f.name} {f.type.name} {f.parentJoint} {f.parentFrame}".encode())
            h.update(f.placement.homogeneous.tobytes())
    if robot.collision_model is not None:
        for go in robot.collision_model.geometryObjects:
            h.update(f"{go.name} {go.parentJoint} {go.parentFrame} {type(go.geometry).__name__}".encode())
            h.update(go.placement.homogeneous.tobytes())
            h.update(_geometry_bytes(go.geometry))
    h.update(np.asarray(robot.home, dtype=float).tobytes())
    return h.hexdigest()
