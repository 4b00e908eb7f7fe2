"""The scenario-file writer: a :class:`~rnnctl.scenario.model.Scenario` → the TOML its reader reads.

One writer per table of :mod:`rnnctl.scenario.reader`, in the same order; each obstacle
writes its own table (:meth:`rnnctl.obstacles.Obstacle.to_table`). Floats are written with
``repr`` (the shortest form that reads back to the same float), so read → write → read
gives the same scenario (``tests/test_scenario.py`` checks it for every obstacle kind).
What a file cannot hold is refused (:class:`~rnnctl.exceptions.InvalidInput`): a target
given as a Python callable, a custom class-K function. ``avoidance`` is a run option
(``--no-avoidance``), not a file key: it is not written.
"""

from __future__ import annotations

import json
import math
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from rnnctl.atomic import atomic_write
from rnnctl.exceptions import InvalidInput
from rnnctl.qp.targets import Circle, FixedPoint, Target
from rnnctl.qp.targets import Path as PathTarget
from rnnctl.scenario.model import Scenario
from rnnctl.scenario.reader import RNN_KEYS
from rnnctl.solvers.rnn import RNNSettings


def scenario_document(scenario: Scenario) -> dict[str, Any]:
    """The scenario as the TOML document its file holds (plain numbers, strings, lists, tables)."""
    s = scenario
    doc: dict[str, Any] = {
        "name": s.name,
        "description": s.description,
        "robot": s.robot,
        "duration": float(s.duration),
        "control_dt": float(s.control_dt),
        "q0": np.asarray(s.q0, dtype=float).tolist(),
        "steady_after": float(s.steady_after),
        "controller": _controller(s),
        "task": {"kind": s.task},
        "target": _target(s.target),
    }
    if s.posture is not None:
        doc["posture"] = _posture(s.posture)
    doc["self_collision"] = _self_collision(s.self_collision)
    if s.reach is not None:
        doc["reach"] = {f.name: getattr(s.reach, f.name) for f in fields(s.reach)}
    if s.obstacles:
        doc["obstacles"] = [ob.to_table() for ob in s.obstacles]
    return doc


def _controller(s: Scenario) -> dict:
    p, k = s.parameters, s.parameters.class_k
    if k.kind == "custom":
        raise InvalidInput("scenario files cannot hold a custom class-K callable")
    out = {
        "gain": float(p.gain),
        "joint_limit_gain": float(p.joint_limit_gain),
        "safety_distance": float(p.safety_distance),
        "class_k": {"kind": k.kind, "gain": float(k.gain), "slope": float(k.slope)},
        "activation_distance": float(p.activation_distance),
        "row_budget": int(p.row_budget),
        "variant": s.rnn.variant,
    }
    base = RNNSettings() if s.rnn.variant == "newton" else RNNSettings.paper()
    names = {f.name for f in fields(RNNSettings)}
    for key in RNN_KEYS:  # the file's overrides, and whatever else differs from the variant
        if key in names and (key in s.rnn_overrides or getattr(s.rnn, key) != getattr(base, key)):
            out[key] = getattr(s.rnn, key)
    return out


def _target(t: Target) -> dict:
    if isinstance(t, Circle):
        out = {
            "kind": "circle",
            "center": t.center.tolist(),
            "radius": t.radius,
            "angular_velocity": t.omega,
            "phase": t.phase,
            "axes": [t.u.tolist(), t.v.tolist()],
        }
    elif isinstance(t, FixedPoint):
        out = {"kind": "point", "point": t.point.tolist()}
    elif isinstance(t, PathTarget):
        out = {
            "kind": "path",
            "waypoints": t.waypoints.tolist(),
            "times": t.times.tolist(),
            "interpolation": t.interpolation,
        }
    else:
        raise InvalidInput(f"scenario files hold circle, point and path targets, got {type(t).__name__}")
    if t.orientation is not None:
        out["orientation"] = t.orientation.tolist()
    return out


def _posture(posture) -> dict:
    w = posture.weights
    out: dict[str, Any] = {"weights": [float(v) for v in w] if np.ndim(w) else float(w)}
    if posture.configuration is not None:
        out["configuration"] = [float(v) for v in posture.configuration]
    out["gain"] = float(posture.gain)
    return out


def _self_collision(sc) -> dict:
    if sc.pairs is not None:
        raise InvalidInput(
            "scenario files cannot hold a self_collision pairs object "
            "(the robot's SRDF or pair file gives them)"
        )
    return {"enabled": bool(sc.enabled), "margin": float(sc.margin)}


def scenario_to_toml(scenario: Scenario) -> str:
    """The text of the scenario file of ``scenario``.

    Raises:
        InvalidInput: A target or class-K function that scenario files cannot hold.
    """
    return dumps(scenario_document(scenario))


def write_scenario(scenario: Scenario, path: str | Path) -> Path:
    """Write the scenario file of ``scenario`` to ``path``, whole or not at all (:mod:`rnnctl.atomic`)."""
    return atomic_write(path, scenario_to_toml(scenario))


# -- TOML text ----------------------------------------------------------------------------------


def _value(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if not math.isfinite(x):
            raise InvalidInput(f"scenario files hold finite numbers, got {x!r}")
        return repr(x)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # JSON's escapes are TOML basic-string escapes
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise InvalidInput(f"scenario files cannot hold a {type(v).__name__} value")


def _is_tables(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dumps(doc: dict[str, Any]) -> str:
    """TOML text of a document: scalars and arrays first, then ``[tables]`` (their sub-tables
    inline), then ``[[arrays of tables]]``."""
    lines = [f"{k} = {_value(v)}" for k, v in doc.items() if not isinstance(v, dict) and not _is_tables(v)]
    for key, table in doc.items():
        if isinstance(table, dict):
            lines += ["", f"[{key}]", *(f"{k} = {_value(v)}" for k, v in table.items())]
    for key, tables in doc.items():
        if _is_tables(tables):
            for table in tables:
                lines += ["", f"[[{key}]]", *(f"{k} = {_value(v)}" for k, v in table.items())]
    return "\n".join(lines) + "\n"
