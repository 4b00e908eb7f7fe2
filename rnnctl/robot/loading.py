"""Load a :class:`Robot` from anything that describes one.

:func:`load_robot` takes a shipped name (``planar4``, ``iiwa14``, ``panda``), the name of an
arm example-robot-data ships (:mod:`rnnctl.robot.catalog`: ``ur5``, ``kinova``, …), the
path of a robot specification (TOML, :mod:`rnnctl.robot.spec`) or of a URDF, a
``pinocchio.Model`` (with an optional ``GeometryModel``) or a ``pinocchio.RobotWrapper``.
Keywords override the specification. Without hand-written critical points, points are
generated from the collision geometry (:mod:`rnnctl.robot.spheres`).
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import pinocchio as pin

from rnnctl.exceptions import RobotModelError
from rnnctl.robot.build import build_robot
from rnnctl.robot.catalog import ARMS, PACKAGE, catalog_table, installed_arms
from rnnctl.robot.files import (  # noqa: F401 - re-exported: users and tests import them from here
    collision_from_urdf,
    installed_package_file,
    models_dir,
    package_dirs,
    visual_from_urdf,
)
from rnnctl.robot.robot import Robot
from rnnctl.robot.spec import RobotSpec, RobotSpecError, as_table_values, parse_spec


def robot_from_spec(spec: dict[str, Any] | RobotSpec, spec_path: Path) -> Robot:
    """Build a robot from an already-parsed specification table (relative paths from ``spec_path``)."""
    if not isinstance(spec, RobotSpec):
        spec = parse_spec(spec, str(spec_path), Path(spec_path).parent)
    return build_robot(spec)


def shipped_robots() -> list[str]:
    """Names of the robot specifications shipped with rnnctl."""
    return sorted(p.stem for p in models_dir().glob("*.toml"))


def _read_spec_file(path: Path) -> tuple[dict[str, Any], str, Path]:
    if not path.is_file():
        raise RobotModelError(f"robot specification {str(path)!r} does not exist")
    try:
        return {"name": path.stem, **tomllib.loads(path.read_text())}, str(path), path.parent
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RobotSpecError(str(path), f"not valid TOML: {exc}") from exc


def available_robots() -> list[str]:
    """Names :func:`load_robot` accepts: shipped specifications, then installed catalogue arms."""
    shipped = shipped_robots()
    return shipped + [n for n in installed_arms() if n not in shipped]


def _named(name: str) -> tuple[dict[str, Any], str, Path | None]:
    if name in shipped_robots():
        return _read_spec_file(models_dir() / f"{name}.toml")
    if name in ARMS:
        if name not in installed_arms():
            raise RobotModelError(
                f"robot {name!r} needs example-robot-data, which does not ship its URDF here"
            )
        return catalog_table(name), f"{PACKAGE}:{name}", None
    raise RobotModelError(
        f"unknown robot {name!r}: not one of {', '.join(available_robots())} "
        "(or pass the path of a robot .toml specification or of a .urdf)"
    )


def load_robot(
    robot: str | Path | pin.Model | pin.RobotWrapper,
    *,
    geometry_model: pin.GeometryModel | None = None,
    **overrides: Any,
) -> Robot:
    """Load a robot from a name, a spec or URDF path, a ``pinocchio.Model`` or a ``RobotWrapper``.

    Args:
        robot: A shipped name (``planar4``, ``iiwa14``, ``panda``, ``panda-handplaced``), an
            example-robot-data arm (``ur3``, ``ur5``, ``ur10``, ``kinova``, ``z1``, ``xarm7``,
            ``so101``; see :func:`available_robots`), the path of a robot specification
            (``.toml``) or of a URDF (task frame: the last body frame of the chain, unless
            given), a ``pinocchio.Model`` or a ``pinocchio.RobotWrapper`` (its collision
            model is used).
        geometry_model: Collision geometry of a ``pinocchio.Model`` (to generate points from).
        **overrides: Any key of a robot specification, checked like one: ``task_frame``,
            ``task_offset``, ``task_axes``, ``locked_joints``, ``locked_positions``,
            ``critical_points`` (CriticalPoint objects or tables, or ``"generated"``),
            ``extra_points``, ``point_spacing``, ``max_radius``, ``overhang``,
            ``include_fixed``, ``home``, ``name``, ``description``; ``joints`` (keep only
            these joints: the others are locked at the spec's home, an SRDF state or a
            vector of the whole model's coordinates, if it gives one, else at 0 moved into
            their limits; a joint also in ``locked_joints`` is refused), ``position_limits`` ([lower,
            upper] per joint [rad or m]: a list of n pairs, or a dict {joint: pair} for
            some) and ``velocity_limits`` (positive [rad/s or m/s]: n numbers or a dict),
            which replace the URDF's limits of the joints kept.

    Raises:
        RobotModelError: Unknown robot (the message lists the available names), a missing or
            malformed file; RobotSpecError (a subclass) names the file and the key.
        InvalidFrame: The task frame or a point's frame is unknown or ambiguous.
        AmbiguousTaskFrame: No task frame given and the model ends in several links (a
            RobotSpecError; ``.candidates`` lists their frames).
    """
    model = collision = visual = None
    base: Path | None = None
    if isinstance(robot, pin.RobotWrapper):
        model, collision, visual = robot.model, robot.collision_model, robot.visual_model
        table, source = {"name": model.name}, f"RobotWrapper {model.name!r}"
    elif isinstance(robot, pin.Model):
        model, collision = robot, geometry_model
        table, source = {"name": robot.name}, f"pinocchio.Model {robot.name!r}"
    elif isinstance(robot, (str, Path)):
        path = Path(robot)
        if path.suffix == ".urdf":
            table, source = {"urdf": str(path), "name": path.stem}, str(path)
        elif path.suffix or len(path.parts) > 1:
            table, source, base = _read_spec_file(path)
        else:
            table, source, base = _named(str(robot))
    else:
        raise RobotModelError(
            "expected a robot name, a .toml or .urdf path, a pinocchio.Model or a RobotWrapper, "
            f"got {type(robot).__name__}"
        )
    if geometry_model is not None and model is not robot:
        raise RobotModelError("geometry_model goes with a pinocchio.Model; the other inputs bring their own")
    if overrides:
        table = {**table, **as_table_values(overrides)}
        source = f"{source} (with load_robot keywords {', '.join(sorted(overrides))})"
    spec = parse_spec(table, source, base, urdf_required=model is None)
    return build_robot(spec, model, collision, visual)
