"""Exceptions raised by rnnctl.

Every error a user can cause derives from :class:`RnnctlError`, so a script (and the
CLI) can catch one type and print one clear line.
"""

from __future__ import annotations

from collections.abc import Iterable


class RnnctlError(Exception):
    """Base class of every error rnnctl raises on bad input or an unsolvable state."""


class InvalidInput(RnnctlError, ValueError):
    """A value given to rnnctl has the wrong shape, type or range."""


class ScenarioError(RnnctlError):
    """A scenario file is missing, malformed, or holds a bad value.

    Attributes:
        source: The file (or scenario name) the error was found in.
        key: The dotted key of the offending entry, or ``None`` for the whole file.
    """

    def __init__(self, source: str, message: str, key: str | None = None):
        self.source = source
        self.key = key
        where = (f"{source}: " if source else "") + ("" if key is None else f"[{key}] ")
        super().__init__(where + message)


class RunTooLarge(ScenarioError):
    """A run would need more memory or solver work than rnnctl allows; refused before it starts.

    Attributes:
        estimate: What the run would need (bytes of trajectory log, or RNN substeps).
        limit: The largest amount allowed.
    """

    def __init__(self, source: str, message: str, key: str | None, estimate: float, limit: float):
        self.estimate = estimate
        self.limit = limit
        super().__init__(source, message, key)


class UnknownScenario(RnnctlError):
    """A scenario name is neither a shipped scenario nor an existing file."""

    def __init__(self, name: str, available: Iterable[str]):
        self.name = name
        self.available = sorted(available)
        super().__init__(
            f"unknown scenario {name!r}: not a file, and not one of " + ", ".join(self.available)
        )


class RobotModelError(RnnctlError):
    """A robot model (URDF or critical-point specification) cannot be loaded."""


class InvalidFrame(RobotModelError):
    """A frame name does not exist in the robot model, or names several frames.

    Attributes:
        frame: The name asked for.
        valid: Every frame name of the model (the candidates).
        ambiguous: Why the name is ambiguous, or ``""`` if it does not exist.
    """

    def __init__(self, frame: str, valid: Iterable[str], context: str = "", ambiguous: str = ""):
        self.frame = frame
        self.valid = sorted(valid)
        self.ambiguous = ambiguous
        prefix = f"{context}: " if context else ""
        what = f"is ambiguous: {ambiguous}" if ambiguous else "does not exist in the model"
        super().__init__(f"{prefix}frame {frame!r} {what}; valid frames: " + ", ".join(self.valid))


class UnknownLink(InvalidInput):
    """A link name (of a self-collision pair) is not a link of the robot.

    Attributes:
        link: The name asked for.
        valid: Every link name of the robot (the candidates).
    """

    def __init__(self, link: str, valid: Iterable[str], context: str = ""):
        self.link = link
        self.valid = sorted(valid)
        prefix = f"{context}: " if context else ""
        super().__init__(f"{prefix}link {link!r} does not exist; valid links: " + ", ".join(self.valid))


class PairsFileError(RobotModelError):
    """A collision-pairs file (TOML) is malformed or does not fit the robot.

    Attributes:
        source: The file (or text) the error was found in.
        key: The dotted key of the offending entry, or ``None`` for the whole file.
    """

    def __init__(self, source: str, message: str, key: str | None = None):
        self.source, self.key = source, key
        super().__init__(f"{source}: " + (message if key is None else f"[{key}] {message}"))


class InvalidObstacle(InvalidInput):
    """An obstacle (or a measurement of one) has the wrong shape or non-finite values."""


class StampError(InvalidObstacle):
    """A measurement's time stamp does not fit the controller's clock: older than the
    obstacle's previous update, or more than the problem's ``stamp_horizon`` ahead of the
    next tick (stamps are in the time base of ``Controller.step``'s t: see
    :class:`rnnctl.Clock`)."""


class EmptyPointCloud(InvalidObstacle):
    """A point cloud was given no point (an empty cloud would silently switch avoidance off)."""


class ObstacleFileError(InvalidObstacle):
    """A mesh or point-cloud file is missing or cannot be read.

    Attributes:
        path: The file.
    """

    def __init__(self, path, reason: str):
        self.path = str(path)
        super().__init__(f"{self.path}: {reason}")


class InvalidClassK(InvalidInput):
    """A function given as class-K is not one (g(0) != 0, or not increasing)."""


class SolverError(RnnctlError):
    """A QP solver is unknown, not installed, or failed in a way that cannot be recovered."""


class NumericalError(RnnctlError):
    """A computation produced a non-finite value from inputs that were accepted."""


class OutputError(RnnctlError):
    """An output path cannot be written, or holds something rnnctl must not replace.

    Attributes:
        path: The output file or folder.
        reason: What is wrong with it.
    """

    def __init__(self, path: str, reason: str):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{path}: {reason}")


class RunFolderError(RnnctlError):
    """A folder is not a complete run folder (as ``rnnctl simulate`` writes it), or a file in it is bad.

    Attributes:
        path: The folder (or the file in it) that was read.
    """

    def __init__(self, path, message: str):
        self.path = str(path)
        super().__init__(f"{self.path}: {message}")


class ToolNotFound(RnnctlError):
    """An external program that a requested output needs (e.g. ``ffmpeg`` for MP4) is not on PATH.

    Attributes:
        tool: The program's name.
    """

    def __init__(self, tool: str, needed_for: str, hint: str = ""):
        self.tool = tool
        super().__init__(
            f"{needed_for} needs {tool!r} on PATH, which was not found" + (f"; {hint}" if hint else "")
        )
