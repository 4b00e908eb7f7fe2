"""Where the pairs of a robot come from (:func:`default_pairs`), the caches and the listing."""

from __future__ import annotations

import os
from pathlib import Path

from rnnctl.exceptions import RnnctlError
from rnnctl.robot.pairs.collision_pairs import REASONS, CollisionPairs
from rnnctl.robot.pairs.generation import generate
from rnnctl.robot.pairs.key import DEFAULT_SAMPLES, robot_key
from rnnctl.robot.pairs.links import from_srdf, srdf_disabled, structural_pairs
from rnnctl.robot.robot import Robot


def cache_dir() -> Path:
    """The user cache of generated pairs: ``$RNNCTL_CACHE_DIR`` (or XDG's cache)/``pairs``."""
    root = os.environ.get("RNNCTL_CACHE_DIR")
    if not root:
        root = os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "rnnctl")
    return Path(root) / "pairs"


def shipped_pairs_dir() -> Path:
    """Folder of the pair files shipped with the robots (``robots/pairs``)."""
    from rnnctl.robot.files import models_dir

    return models_dir() / "pairs"


def _read_cached(path: Path, key: str) -> CollisionPairs | None:
    """The pairs in ``path`` if it exists, is readable and was made for ``key``."""
    if not path.is_file():
        return None
    try:
        pairs = CollisionPairs.load(path)
    except RnnctlError:
        return None  # a damaged cache entry is regenerated, not fatal
    return pairs if pairs.key == key else None


def default_pairs(robot: Robot, cache: bool = True) -> CollisionPairs:
    """The self-collision pairs of ``robot``: from its SRDF, a shipped file, the cache, or generated.

    See the module's docstring for the order. Generation takes seconds to a minute (the
    robot's mesh sizes); its result is stored in :func:`cache_dir` unless ``cache`` is False
    or the folder cannot be written.

    Raises:
        RobotModelError: The robot's SRDF cannot be read.
    """
    if robot.srdf is not None and srdf_disabled(robot.model, robot.srdf):
        return from_srdf(robot)
    if robot.collision_model is None or robot.collision_model.ngeoms == 0:
        return structural_pairs(robot)
    key = robot_key(robot, DEFAULT_SAMPLES, 0)
    found = _read_cached(shipped_pairs_dir() / f"{robot.name}.toml", key)
    if found is None and cache:
        found = _read_cached(cache_dir() / f"{key}.toml", key)
    if found is not None:
        return found
    pairs = generate(robot, DEFAULT_SAMPLES, 0)
    if cache:
        try:
            pairs.save(cache_dir() / f"{key}.toml")
        except (RnnctlError, OSError):
            pass  # not writable: generated again next time
    return pairs


def describe(pairs: CollisionPairs) -> list[str]:
    """Lines for ``rnnctl robot NAME --pairs``: a header, the checked pairs, the disabled ones."""
    bodies = set(pairs.bodies) or set(pairs.links)
    disabled = [(a, b, r) for a, b, r in pairs.reasons if a in bodies and b in bodies]
    counts: dict[str, int] = {}
    for _, _, r in disabled:
        counts[r] = counts.get(r, 0) + 1
    where = {
        "srdf": f"from the SRDF {pairs.srdf}",
        "structure": "from the link tree (no collision geometry)",
    }.get(pairs.source, "generated on the collision geometry")
    n = len(bodies)
    what = "links with collision geometry" if pairs.bodies else "links"
    head = [
        f"{pairs.robot}: self-collision pairs {where}",
        f"  {n} {what}, {n * (n - 1) // 2} pairs: {len(pairs.checked)} checked, "
        f"{len(disabled)} disabled (" + ", ".join(f"{r} {counts[r]}" for r in REASONS if r in counts) + ")",
    ]
    if pairs.generation is not None:
        g = pairs.generation
        head.append(
            f"  generated from {g.samples} random configurations (seed {g.seed}) in {g.seconds:.1f} s"
        )
    lines = head + ["checked:"] + [f"  {a} {b}" for a, b in pairs.checked]
    lines += ["disabled:"] + [f"  {a} {b} {r}" for a, b, r in disabled]
    return lines
