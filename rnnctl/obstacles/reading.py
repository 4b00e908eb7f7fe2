"""Keys that several obstacle kinds read from their ``[[obstacles]]`` table, read one way.

Each kind's :meth:`~rnnctl.obstacles.Obstacle.from_table` reads its own keys with a
:class:`~rnnctl.reader.TableReader` (errors name the file and the key) and takes these
shared ones from here: ``margin``, ``velocity``, an ``axis``, a ``rotation`` and a ``file``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rnnctl.reader import TableReader


def margin(r: TableReader) -> float:
    """The optional ``margin`` [m] added to d for this obstacle (noise allowance)."""
    return r.number("margin", 0.0, "m", nonnegative=True)


def velocity(r: TableReader, dim: int = 3) -> np.ndarray | None:
    """The optional ``velocity`` [m/s] of ``dim`` numbers."""
    return r.vector("velocity", None, dim)


def axis(r: TableReader, default) -> np.ndarray:
    """A non-zero ``axis`` vector (3 numbers; ``default`` if absent)."""
    value = r.vector("axis", list(default), 3)
    if not np.linalg.norm(value) > 0:
        raise r.error("axis", f"expected a non-zero vector, got {value.tolist()!r}")
    return value


def rotation(r: TableReader) -> np.ndarray | None:
    """The optional ``rotation``: 3 rows of a rotation matrix (frame → world)."""
    raw = r.raw("rotation", None)
    if raw is None:
        return None
    R = r.rows("rotation", raw, (3,), "rows of a rotation matrix", count=3)
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
        raise r.error(
            "rotation", f"expected a rotation matrix (orthonormal rows, det +1, to 1e-9), got {raw!r}"
        )
    return R


def file(r: TableReader) -> Path:
    """The ``file`` key: a path relative to the scenario file's folder, which must exist."""
    name = r.string("file")
    path = Path(name)
    if not path.is_absolute() and r.source:
        path = Path(r.source).parent / path
    try:
        exists = path.is_file()
    except (OSError, ValueError):  # a name the OS refuses (NUL, too long)
        exists = False
    if not exists:
        raise r.error("file", f"no such file: {str(path)!r} (a path relative to the scenario file)")
    return path


def one_of(r: TableReader, inline: str) -> str:
    """Which of ``inline`` and ``file`` the table gives (exactly one)."""
    given = [k for k in (inline, "file") if r.has(k)]
    if len(given) != 1:
        raise r.error(inline, f"expected exactly one of {inline!r} and 'file', got {len(given)}")
    return given[0]
