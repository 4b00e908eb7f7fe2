"""Critical points of a robot (paper §2.1): representative points A_i on its body.

Each point is a fixed offset in the frame of a link; its radius is the margin by which
the robot body extends around it (0 for the paper's planar arm, the link radius for a
3-D arm), so the clearance of a point is its distance to an obstacle minus its radius.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
        link: The URDF link whose body the sphere stands for, when it is not the link of
            ``frame`` (the BODY frame at or above it): generated points of a link whose
            frame name is ambiguous (z1's ``gripperStator`` names a joint frame and a body)
            hang on another frame of the same joint and name their link here. ``None``:
            the link of ``frame``.
    """

    name: str
    frame: str
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    radius: float = 0.0
    link: str | None = None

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
        if self.link is not None and not (isinstance(self.link, str) and self.link):
            raise RobotModelError(
                f"critical point {self.name!r}: link must be a link name, got {self.link!r}"
            )
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "radius", float(self.radius))
