"""Critical points of a robot (paper §2.1): representative points A_i on its body.

Each point is a fixed offset in the frame of a link; its radius is the margin by which
the robot body extends around it (0 for the paper's planar arm, the link radius for a
3-D arm), so the clearance of a point is its distance to an obstacle minus its radius.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rnnctl.exceptions import RobotModelError


@dataclass(frozen=True)
class CriticalPoint:
    """A point A_i rigidly attached to a frame of the robot.

    Attributes:
        name: Identifier used in logs and figures (e.g. ``"A1"``).
        frame: Name of the Pinocchio frame the point is attached to.
        offset: Position of the point in that frame, shape (3,), in [m].
        radius: Body margin around the point in [m]; clearance is measured from it.
    """

    name: str
    frame: str
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    radius: float = 0.0

    def __post_init__(self) -> None:
        offset = np.asarray(self.offset, dtype=float).reshape(-1)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            raise RobotModelError(
                f"critical point {self.name!r}: offset must be 3 finite numbers [m], got {self.offset!r}"
            )
        if not np.isfinite(self.radius) or self.radius < 0:
            raise RobotModelError(
                f"critical point {self.name!r}: radius must be >= 0 [m], got {self.radius!r}"
            )
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "radius", float(self.radius))

    @classmethod
    def from_dict(cls, entry: Mapping[str, Any], where: str) -> CriticalPoint:
        """Build a point from a TOML table with keys name, frame, offset?, radius?."""
        if not isinstance(entry, Mapping):
            raise RobotModelError(f"{where}: expected a table with keys name, frame, got {entry!r}")
        unknown = set(entry) - {"name", "frame", "offset", "radius"}
        if unknown:
            raise RobotModelError(
                f"{where}: unknown key(s) {sorted(unknown)}; expected name, frame, offset, radius"
            )
        for key in ("name", "frame"):
            if not isinstance(entry.get(key), str):
                raise RobotModelError(f"{where}: key {key!r} must be a string, got {entry.get(key)!r}")
        offset = entry.get("offset", [0.0, 0.0, 0.0])
        if not (
            isinstance(offset, list) and len(offset) == 3 and all(isinstance(v, (int, float)) for v in offset)
        ):
            raise RobotModelError(
                f"{where} ({entry['name']}): offset must be a list of 3 numbers [m], got {offset!r}"
            )
        radius = entry.get("radius", 0.0)
        if not isinstance(radius, (int, float)) or isinstance(radius, bool):
            raise RobotModelError(f"{where} ({entry['name']}): radius must be a number, got {radius!r}")
        return cls(entry["name"], entry["frame"], np.array(offset, dtype=float), float(radius))
