"""Generate the self-collision pairs shipped with the robots: robots/pairs/<name>.toml.

For every robot ``load_robot`` knows by name (shipped specifications and installed
example-robot-data arms) whose pairs :func:`rnnctl.robot.pairs.default_pairs` would generate
(no SRDF with ``disable_collisions``, collision geometry present), run
:func:`rnnctl.robot.pairs.generate` with the defaults (10,000 seeded samples) and write the
file, keyed by :func:`rnnctl.robot.pairs.robot_key`, so that users do not wait for it. Prints the
time and the counts per robot::

    python tools/ship_pairs.py            # every such robot
    python tools/ship_pairs.py iiwa14 z1  # these
    python tools/ship_pairs.py --check    # exit 1 if a shipped file is stale (its key differs)
"""

from __future__ import annotations

import sys
from pathlib import Path

from rnnctl.robot.loading import available_robots, load_robot
from rnnctl.robot.pairs import DEFAULT_SAMPLES, CollisionPairs, generate, robot_key, srdf_disabled

#: The source tree's robots/pairs (installed as rnnctl.models/pairs).
FOLDER = Path(__file__).resolve().parents[1] / "robots" / "pairs"


def check() -> int:
    """1 if a shipped file's key is not the robot's as loaded now (it would be regenerated)."""
    stale = 0
    for path in sorted(FOLDER.glob("*.toml")):
        shipped = CollisionPairs.load(path)
        robot = load_robot(path.stem)
        ok = shipped.key == robot_key(robot, DEFAULT_SAMPLES, 0)
        stale += not ok
        print(f"{path.stem}: {'current' if ok else 'STALE: python tools/ship_pairs.py ' + path.stem}")
    return 1 if stale else 0


def main(argv: list[str]) -> int:
    if argv == ["--check"]:
        return check()
    names = argv or available_robots()
    folder = FOLDER
    for name in names:
        robot = load_robot(name)
        if robot.srdf is not None and srdf_disabled(robot.model, robot.srdf):
            print(f"{name}: pairs from its SRDF, nothing to ship")
            continue
        if robot.collision_model is None:
            print(f"{name}: no collision geometry (adjacent pairs only), nothing to ship")
            continue
        pairs = generate(robot, DEFAULT_SAMPLES, 0)
        path = pairs.save(folder / f"{name}.toml")
        counts = ", ".join(f"{r} {n}" for r, n in pairs.counts().items() if n)
        print(
            f"{name}: {pairs.generation.seconds:.1f} s, {len(pairs.bodies)} links with geometry, "
            f"{len(pairs.checked)} checked pairs; disabled {counts} -> {path}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
