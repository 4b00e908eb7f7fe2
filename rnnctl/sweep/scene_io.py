"""Scenes as scenario files: :func:`scenario_to_toml` writes what ``rnnctl simulate`` reads.

Floats are written with ``repr`` (shortest round-trip form), so a scene read back with
:func:`rnnctl.scenario.load_scenario` is the same scene, bit for bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rnnctl.atomic import atomic_write
from rnnctl.exceptions import InvalidInput
from rnnctl.obstacles.cylinder import Cylinder
from rnnctl.obstacles.point_set import PointSet
from rnnctl.obstacles.sphere import Sphere
from rnnctl.qp.targets import Circle
from rnnctl.scenario import Scenario


def _num(x) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return "[" + ", ".join(_num(x) for x in np.asarray(v, dtype=float).reshape(-1)) + "]"


def _str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _obstacle(ob) -> list[str]:
    moving = bool(np.any(ob.primitives()[:, 4:7] != 0))
    if isinstance(ob, PointSet):
        lines = ['kind = "points"', "points = [" + ", ".join(_vec(p) for p in ob.points0) + "]"]
    elif isinstance(ob, Sphere):
        lines = ['kind = "sphere"', f"center = {_vec(ob.center)}", f"radius = {_num(ob.radius)}"]
    elif isinstance(ob, Cylinder):
        lines = [
            'kind = "cylinder"',
            f"center = {_vec(ob.center)}",
            f"radius = {_num(ob.radius)}",
            f"height = {_num(ob.height)}",
            f"axis = {_vec(ob.axis)}",
        ]
    else:
        raise InvalidInput(f"scenario files cannot hold a {type(ob).__name__} obstacle")
    if moving:
        lines.append(f"velocity = {_vec(ob.velocity)}")
    return lines


def scenario_to_toml(scenario: Scenario) -> str:
    """The scenario file of ``scenario`` (circle or no target kinds other than a circle).

    Raises:
        InvalidInput: A target or obstacle kind that scenario files cannot hold.
    """
    s, p = scenario, scenario.parameters
    if not isinstance(s.target, Circle):
        raise InvalidInput(f"scenario files hold circle or point targets, got {type(s.target).__name__}")
    k = p.class_k
    if k.kind == "custom":
        raise InvalidInput("scenario files cannot hold a custom class-K callable")
    out = [
        f"name = {_str(s.name)}",
        f"description = {_str(s.description)}",
        f"robot = {_str(s.robot)}",
        f"duration = {_num(s.duration)}",
        f"control_dt = {_num(s.control_dt)}",
        f"q0 = {_vec(s.q0)}",
        f"steady_after = {_num(s.steady_after)}",
        "",
        "[controller]",
        f"gain = {_num(p.gain)}",
        f"joint_limit_gain = {_num(p.joint_limit_gain)}",
        f"safety_distance = {_num(p.safety_distance)}",
        f'class_k = {{ kind = "{k.kind}", gain = {_num(k.gain)}, slope = {_num(k.slope)} }}',
        f'variant = "{s.rnn.variant}"',
        "",
        "[target]",
        'kind = "circle"',
        f"center = {_vec(s.target.center)}",
        f"radius = {_num(s.target.radius)}",
        f"angular_velocity = {_num(s.target.omega)}",
        f"phase = {_num(s.target.phase)}",
    ]
    if s.target.dim == 3:
        out.append(f"axes = [{_vec(s.target.u)}, {_vec(s.target.v)}]")
    for ob in s.obstacles:
        out += ["", "[[obstacles]]", *_obstacle(ob)]
    return "\n".join(out) + "\n"


def write_scene(scenario: Scenario, path: str | Path) -> Path:
    """Write the scenario file of ``scenario`` to ``path`` atomically; return the path."""
    return atomic_write(path, scenario_to_toml(scenario))  # normal file modes (umask)
