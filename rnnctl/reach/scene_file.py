"""A reaching problem as a scenario file (``rnnctl reach --export``), for ``rnnctl simulate``.

What a problem holds: the robot, q0, d, a pose (or position) task with the goal as a
``point`` target, cuboids, and ``[reach]``. Floats are written with ``repr`` (shortest
round-trip form); the goal's rotation matrix is re-orthonormalised by the reader (to ~1e-16).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rnnctl.atomic import atomic_write
from rnnctl.exceptions import InvalidInput
from rnnctl.obstacles.box import Box
from rnnctl.qp.targets import FixedPoint


def _num(x) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return "[" + ", ".join(_num(x) for x in np.asarray(v, dtype=float).reshape(-1)) + "]"


def _str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def problem_to_toml(scenario) -> str:
    """The scenario file of a reaching problem.

    Raises:
        InvalidInput: Not a problem of this kind (a target other than a point, an obstacle
            other than a box, no ``[reach]``).
    """
    s, p, r = scenario, scenario.parameters, scenario.reach
    if r is None or not isinstance(s.target, FixedPoint):
        raise InvalidInput("a reaching problem needs [reach] and a point target")
    out = [
        f"name = {_str(s.name)}",
        f"description = {_str(s.description)}",
        f"robot = {_str(s.robot)}",
        f"control_dt = {_num(s.control_dt)}",
        f"q0 = {_vec(s.q0)}",
        "",
        "[controller]",
        f"safety_distance = {_num(p.safety_distance)}",
        "",
        "[task]",
        f"kind = {_str(s.task)}",
        "",
        "[target]",
        'kind = "point"',
        f"point = {_vec(s.target.point)}",
    ]
    if s.target.orientation is not None:
        out.append("orientation = [" + ", ".join(_vec(row) for row in s.target.orientation) + "]")
    out += [
        "",
        "[reach]",
        f"position_tolerance = {_num(r.position_tolerance)}",
        f"orientation_tolerance = {_num(r.orientation_tolerance)}",
        f"time_limit = {_num(r.time_limit)}",
        f"guide = {_str(r.guide)}",
    ]
    for ob in s.obstacles:
        if not isinstance(ob, Box) or np.any(ob.velocity != 0):
            raise InvalidInput(f"a reaching problem holds static boxes, got {ob!r}")
        out += [
            "",
            "[[obstacles]]",
            'kind = "box"',
            f"center = {_vec(ob.center)}",
            f"half_extents = {_vec(ob.half_extents)}",
            "rotation = [" + ", ".join(_vec(row) for row in ob.rotation) + "]",
        ]
    return "\n".join(out) + "\n"


def write_problem(scenario, path: str | Path) -> Path:
    """Write the scenario file of a reaching problem to ``path`` atomically; return the path."""
    return atomic_write(path, problem_to_toml(scenario))
