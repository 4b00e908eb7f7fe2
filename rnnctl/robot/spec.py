"""Robot specifications (TOML): what to load and how, read and checked at entry.

A specification names the URDF, the task frame and the critical points (README, "Robot
specifications", lists every key)::

    name = "ur5"
    urdf = { package = "example-robot-data", path = "robots/ur_description/urdf/ur5_robot.urdf" }
    task_frame = "tool0"
    home = [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
    critical_points = "generated"       # the default; or [[critical_points]] tables
    overhang = 0.01                     # [m], bound on generated spheres beyond the geometry
    [[extra_points]]                    # added to the critical points
    name = "tool"
    frame = "tool0"
    offset = [0.0, 0.0, 0.05]
    radius = 0.04

Every number must be finite and of the right type; an error names the file and the key:
``robots/x.toml: [task_offset] expected 3 finite numbers [m], got [nan, 0, 0]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rnnctl.exceptions import RobotModelError
from rnnctl.reader import REQUIRED, TableReader, field_default
from rnnctl.robot.critical_points import CriticalPoint
from rnnctl.robot.spheres import DEFAULT_MAX_RADIUS, DEFAULT_OVERHANG, DEFAULT_SPACING

#: Value of ``critical_points`` asking for points generated from the collision geometry.
GENERATED = "generated"


class RobotSpecError(RobotModelError):
    """A robot specification holds a missing, malformed or non-finite value.

    Attributes:
        source: The specification file (or catalogue entry) the error was found in.
        key: The dotted key of the offending entry, or ``None`` for the whole file.
    """

    def __init__(self, source: str, message: str, key: str | None = None):
        self.source, self.key = source, key
        super().__init__(f"{source}: " + (message if key is None else f"[{key}] {message}"))


@dataclass(frozen=True)
class RobotSpec:
    """A parsed robot specification (defaults here, nowhere else).

    Attributes:
        name: Robot name.
        urdf: The URDF file (``None`` for a model given in memory).
        source: Where the specification came from (file or catalogue entry), for messages.
        description: One line for listings.
        srdf: Optional SRDF file (its ``group_state`` postures name home configurations).
        task_frame: Frame whose origin (plus ``task_offset``) is tracked; ``None``: the last
            body frame of a serial chain.
        task_offset: Offset of the tracked point in the task frame [m].
        task_axes: World axes of the task space.
        locked_joints: Joints fixed (removed from the model), e.g. fixed joints and grippers.
        locked_positions: Their positions [rad or m]; ``None``: 0 each.
        critical_points: Hand-written points, or ``None`` for points generated from the
            collision geometry.
        extra_points: Points added to the critical points (generated or not).
        point_spacing: Step of the grid of candidate centres inside each link, for generated
            points [m] (finer: fewer spheres, longer generation).
        max_radius: Largest radius of a generated sphere [m].
        overhang: Bound on how far a generated sphere reaches beyond its link's collision
            geometry [m].
        include_fixed: Generate spheres on the links fixed to the base (parent joint 0)
            too: immovable bodies, zero Jacobian (off until the QP flags their rows as
            unavoidable, issue 14).
        home: Default configuration: joint angles (n) or coordinates (nq), an SRDF
            ``group_state`` name, or ``None`` (the zero configuration, moved into the limits).
        joints: The joints kept (``None``: all); every other joint is locked, at its
            ``locked_positions`` entry if it is in ``locked_joints``, else at ``home`` (an
            SRDF state, or nq coordinates of the whole model) if given, else at 0 moved into
            its limits.
        position_limits: Overrides of the joints' position limits [rad or m]: entries
            (joint name or ``None`` for "the i-th joint", lower, upper); ``None``: the URDF's.
        velocity_limits: Overrides of the joints' velocity limits [rad/s or m/s]: entries
            (joint name or ``None``, limit).
    """

    name: str
    urdf: Path | None
    source: str
    description: str = ""
    srdf: Path | None = None
    task_frame: str | None = None
    task_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    task_axes: tuple[int, ...] = (0, 1, 2)
    locked_joints: tuple[str, ...] = ()
    locked_positions: tuple[float, ...] | None = None
    critical_points: tuple[CriticalPoint, ...] | None = None
    extra_points: tuple[CriticalPoint, ...] = ()
    point_spacing: float = DEFAULT_SPACING
    max_radius: float = DEFAULT_MAX_RADIUS
    overhang: float = DEFAULT_OVERHANG
    include_fixed: bool = False
    home: tuple[float, ...] | str | None = None
    joints: tuple[str, ...] | None = None
    position_limits: tuple[tuple[str | None, float, float], ...] | None = None
    velocity_limits: tuple[tuple[str | None, float], ...] | None = None


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and bool(np.isfinite(x))


def _limits(r: TableReader, key: str, pair: bool):
    """``position_limits`` (pair: [lower, upper] each) or ``velocity_limits`` (a positive
    number each), as a list (one entry per joint, in order) or a table {joint = entry}."""
    value = r.raw(key, None)
    if value is None:
        return None
    unit = "[rad or m]" if pair else "[rad/s or m/s]"
    want = f"[lower, upper] with lower < upper, finite {unit}" if pair else f"a positive finite number {unit}"
    if isinstance(value, Mapping):
        items = [(str(k), v) for k, v in value.items()]
    elif isinstance(value, (list, tuple)):
        items = [(None, v) for v in value]
    else:
        raise r.error(
            key, f"expected a list (one entry per joint) or a table {{joint = entry}}, got {value!r}"
        )
    if not items:
        raise r.error(key, "expected at least one entry, got none")
    out = []
    for name, v in items:
        where = f"joint {name!r}" if name is not None else f"entry {len(out)}"
        if isinstance(v, np.ndarray):
            v = v.tolist()
        if pair:
            ok = isinstance(v, (list, tuple)) and len(v) == 2 and all(_finite(x) for x in v) and v[0] < v[1]
            if not ok:
                raise r.error(key, f"{where}: expected {want}, got {v!r}")
            out.append((name, float(v[0]), float(v[1])))
        else:
            if not (_finite(v) and v > 0):
                raise r.error(key, f"{where}: expected {want}, got {v!r}")
            out.append((name, float(v)))
    return tuple(out)


def _file(r: TableReader, key: str, base: Path | None, default: Any = None) -> Path | None:
    from rnnctl.robot.files import installed_package_file

    value = r.raw(key, default)
    if value is None:
        return None
    if isinstance(value, str):
        p = Path(value)
        return p if p.is_absolute() or base is None else base / p
    if isinstance(value, Mapping) and set(value) == {"package", "path"}:
        if all(isinstance(v, str) for v in value.values()):
            try:
                return installed_package_file(value["package"], value["path"])
            except RobotModelError as exc:
                raise r.error(key, str(exc)) from exc
    raise r.error(key, f"expected a path or a table {{ package = ..., path = ... }}, got {value!r}")


def read_point(r: TableReader) -> CriticalPoint:
    """A critical point from its table: name, frame, offset? [m], radius? [m], link?."""
    point = CriticalPoint(
        r.string("name", REQUIRED),
        r.string("frame", REQUIRED),
        r.vector("offset", [0.0, 0.0, 0.0], 3, "m"),
        r.number("radius", 0.0, "m", nonnegative=True),
        r.string("link", None),
    )
    r.finish()
    return point


def _flag(r: TableReader, key: str, default: bool) -> bool:
    value = r.raw(key, default)
    if not isinstance(value, bool):
        raise r.error(key, f"expected true or false, got {value!r}")
    return value


def _home(r: TableReader) -> tuple[float, ...] | str | None:
    value = r.raw("home", None)
    if value is None or isinstance(value, str):
        return value
    return tuple(r.vector("home", None, unit="rad"))


def parse_spec(
    table: Mapping[str, Any], source: str, base: Path | None = None, urdf_required: bool = True
) -> RobotSpec:
    """Read and check a specification table.

    Args:
        table: The parsed TOML document (or a catalogue entry).
        source: Its file or name, for messages.
        base: Folder that relative paths are relative to (the file's folder).
        urdf_required: False when the model is given in memory.

    Raises:
        RobotSpecError: A missing, unknown or malformed key, naming file and key.
    """
    r = TableReader(source, table, RobotSpecError)
    urdf = _file(r, "urdf", base, REQUIRED if urdf_required else None)
    offset = r.vector("task_offset", list(field_default(RobotSpec, "task_offset")), 3, "m")
    axes = r.integers("task_axes", list(field_default(RobotSpec, "task_axes")), (0, 1, 2))
    if not axes or len(set(axes)) != len(axes):
        raise r.error("task_axes", f"expected distinct axes among 0, 1, 2, got {axes}")
    locked = r.strings("locked_joints", [])
    positions = r.vector("locked_positions", None, unit="rad or m")
    if positions is not None and len(positions) != len(locked):
        raise r.error(
            "locked_positions",
            f"expected {len(locked)} numbers (one per locked joint), got {positions.tolist()}",
        )
    points: tuple[CriticalPoint, ...] | None = None
    if r.has("critical_points") and r.table["critical_points"] != GENERATED:
        points = tuple(read_point(p) for p in r.tables("critical_points"))
        if not points:
            raise r.error("critical_points", f'expected [[critical_points]] tables or "{GENERATED}", got []')
    extra = tuple(read_point(p) for p in r.tables("extra_points"))
    spec = RobotSpec(
        name=r.string("name", Path(source).stem),
        urdf=urdf,
        source=source,
        description=r.string("description", field_default(RobotSpec, "description")),
        srdf=_file(r, "srdf", base),
        task_frame=r.string("task_frame", None),
        task_offset=tuple(offset),
        task_axes=tuple(axes),
        locked_joints=tuple(locked),
        locked_positions=None if positions is None else tuple(positions),
        critical_points=points,
        extra_points=extra,
        point_spacing=r.number(
            "point_spacing", field_default(RobotSpec, "point_spacing"), "m", positive=True
        ),
        max_radius=r.number("max_radius", field_default(RobotSpec, "max_radius"), "m", positive=True),
        overhang=r.number("overhang", field_default(RobotSpec, "overhang"), "m", positive=True),
        include_fixed=_flag(r, "include_fixed", field_default(RobotSpec, "include_fixed")),
        home=_home(r),
        joints=None if not r.has("joints") else tuple(r.strings("joints", None)),
        position_limits=_limits(r, "position_limits", True),
        velocity_limits=_limits(r, "velocity_limits", False),
    )
    if spec.joints is not None:
        if not spec.joints or len(set(spec.joints)) != len(spec.joints):
            raise r.error("joints", f"expected distinct joint names (at least one), got {list(spec.joints)}")
        kept = set(spec.joints) & set(spec.locked_joints)
        if kept:
            raise r.error(
                "joints", f"joints {sorted(kept)} are both kept (joints) and locked (locked_joints)"
            )
    r.finish()
    return spec


def as_table_values(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Keyword overrides as TOML-like values (lists, tables), so that :func:`parse_spec` checks them."""
    out = {}
    for key, value in overrides.items():
        if value is None:
            continue
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if key in ("critical_points", "extra_points") and isinstance(value, (list, tuple)):
            value = [
                {"name": p.name, "frame": p.frame, "offset": p.offset.tolist(), "radius": p.radius}
                | ({} if p.link is None else {"link": p.link})
                if isinstance(p, CriticalPoint)
                else p
                for p in value
            ]
        if isinstance(value, tuple):
            value = list(value)
        if isinstance(value, Mapping) and key in ("position_limits", "velocity_limits"):
            value = {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in value.items()}
        if isinstance(value, list) and key in ("position_limits", "velocity_limits"):
            value = [v.tolist() if isinstance(v, np.ndarray) else v for v in value]
        if isinstance(value, Path):
            value = str(value)
        out[key] = value
    return out
