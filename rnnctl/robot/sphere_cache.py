"""Generated spheres kept between runs, keyed by what they were generated from.

Covering a link takes from a fraction of a second to about a minute (a 40,000-triangle
gripper). The spheres of a link depend only on its geometry in the link frame and on the
generator's parameters, so :func:`link_key` hashes exactly those (every part's kind,
vertices, triangles, placement and inflation; overhang, spacing, largest radius and the
generator's :data:`VERSION`), and two places keep results under that key:

- the data shipped with rnnctl (``rnnctl/robot/data/spheres.json``) for the catalogue arms
  and iiwa 14 at the default parameters, written by ``tools/sphere_data.py``; a different
  example-robot-data release changes the meshes, hence the keys, and its links are
  generated again;
- the user's cache folder: ``$RNNCTL_CACHE_DIR`` if set (empty or ``off``: no cache), else
  ``$XDG_CACHE_HOME/rnnctl`` or ``~/.cache/rnnctl``, in ``spheres/<key>.json``, written
  atomically; if it cannot be written, spheres are generated every time.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.resources
import json
import os
from pathlib import Path

import numpy as np

from rnnctl.atomic import atomic_write
from rnnctl.exceptions import OutputError
from rnnctl.robot.solids import LinkSolid

#: Changes whenever the generator would give other spheres for the same input.
VERSION = 1


def link_key(solid: LinkSolid, **parameters: float) -> str:
    """The hexadecimal SHA-256 of a link's geometry (in its frame) and the generator's parameters."""
    h = hashlib.sha256(f"rnnctl-spheres-v{VERSION}".encode())
    for name in sorted(parameters):
        h.update(f"{name}={float(parameters[name])!r};".encode())
    for part in solid.parts:
        h.update(type(part.geometry).__name__.encode())
        for array in (part.local_vertices, part.triangles, part.placement.homogeneous):
            h.update(np.ascontiguousarray(array, dtype=float).tobytes())
        h.update(f"{part.swept!r},{part.margin!r}".encode())
    return h.hexdigest()


def cache_dir() -> Path | None:
    """The user's cache folder for spheres, or None when caching is off."""
    env = os.environ.get("RNNCTL_CACHE_DIR")
    if env is not None:
        return None if env.strip() in ("", "off") else Path(env) / "spheres"
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "rnnctl" / "spheres"


def _decode(entry: dict) -> tuple[np.ndarray, np.ndarray]:
    centres = np.array(entry["centres"], dtype=float).reshape(-1, 3)
    radii = np.array(entry["radii"], dtype=float)
    if len(centres) != len(radii) or not (np.all(np.isfinite(centres)) and np.all(radii > 0)):
        raise ValueError("malformed sphere entry")
    return centres, radii


def encode(link: str, centres: np.ndarray, radii: np.ndarray) -> dict:
    """A JSON-ready entry (floats written exactly, as ``repr`` round-trips them)."""
    return {"link": link, "centres": np.asarray(centres).tolist(), "radii": np.asarray(radii).tolist()}


@functools.cache
def shipped() -> dict[str, dict]:
    """The shipped entries, key -> entry ({} if the file is missing or unreadable)."""
    try:
        text = (importlib.resources.files("rnnctl.robot") / "data" / "spheres.json").read_text()
        data = json.loads(text)
    except (OSError, ValueError):
        return {}
    return data.get("links", {}) if data.get("version") == VERSION else {}


def lookup(key: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(centres, radii) stored under ``key`` (shipped data first, then the user cache), or None."""
    entry = shipped().get(key)
    folder = cache_dir()
    if entry is None and folder is not None:
        try:
            entry = json.loads((folder / f"{key}.json").read_text())
        except (OSError, ValueError):
            entry = None
    if entry is None:
        return None
    try:
        return _decode(entry)
    except (KeyError, TypeError, ValueError):
        return None  # a damaged cache file: generate again (and overwrite it)


def store(key: str, link: str, centres: np.ndarray, radii: np.ndarray) -> None:
    """Keep spheres in the user cache; silently nothing if it is off or cannot be written."""
    folder = cache_dir()
    if folder is None:
        return
    try:
        atomic_write(folder / f"{key}.json", json.dumps(encode(link, centres, radii)))
    except (OutputError, OSError):
        pass
