"""``rnnctl robots`` (what can be loaded) and ``rnnctl robot NAME`` (one robot, its points, its pairs).

Hooked into :mod:`rnnctl.cli` by :func:`add_parsers`; errors are ``RnnctlError`` and become
the CLI's one line with exit code 2 there.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from rnnctl.exceptions import InvalidInput, RnnctlError


def _summary(name: str) -> str:
    from rnnctl.robot.loading import load_robot

    try:
        r = load_robot(name)
    except RnnctlError as exc:
        return f"  {name:17s} (cannot load: {exc})"
    return f"  {name:17s} {r.nq:>2d}/{r.n:<2d}  {r.task_frame:24s} {r.a:>3d}"


def cmd_robots(args) -> int:
    """List the shipped robots and the installed example-robot-data arms."""
    from rnnctl.robot.catalog import ARMS, installed_arms
    from rnnctl.robot.loading import shipped_robots

    shipped = shipped_robots()
    arms = [n for n in installed_arms() if n not in shipped]
    print(f"  {'name':17s} nq/nv  {'task frame':24s} points")
    print("shipped (robots/*.toml):")
    for name in shipped:
        print(_summary(name), flush=True)
    print("example-robot-data arms (generated points):")
    for name in arms:
        print(_summary(name) + f"  {ARMS[name]['description']}", flush=True)
    missing = sorted(set(ARMS) - set(installed_arms()))
    if missing:
        print("not installed: " + ", ".join(missing))
    return 0


def _coverage_line(robot, samples: int = 3) -> str:
    from rnnctl.robot.coverage import coverage

    if robot.collision_model is None:
        return "no collision geometry: coverage not measured"
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    qs = [robot.home] + [robot.configuration(rng.uniform(lo, hi)) for _ in range(samples)]
    results = [coverage(robot, q, surface_samples_per_object=500, seed=k) for k, q in enumerate(qs)]
    share = min(c.share for c in results)
    worst = max(c.worst for c in results)
    return (
        f"coverage: {100 * share:.2f}% of {results[0].points} collision vertices and surface samples "
        f"inside the spheres (worst of home + {samples} random configurations; farthest outside "
        f"{max(worst, 0.0) * 1000:.1f} mm)"
    )


def cmd_robot(args) -> int:
    """Describe one robot; print its critical points as TOML; draw them."""
    from rnnctl.robot.loading import load_robot
    from rnnctl.robot.spheres import points_toml

    folder = Path(args.figure or ".").parent
    if not folder.is_dir():  # checked before the work, not after
        raise InvalidInput(f"--figure {args.figure!r}: folder {str(folder)!r} does not exist")
    overrides = {} if args.spacing is None else {"point_spacing": args.spacing}
    robot = load_robot(args.name, **overrides)
    if args.points:
        header = (
            f"{robot.name}: {robot.a} critical points (task frame {robot.task_frame})\n"
            f"{_coverage_line(robot)}\n"
            "Geometry fixed to the base (parent joint 0) is not covered: it never moves."
        )
        sys.stdout.write(points_toml(robot.critical_points, header))
    if args.pairs:
        from rnnctl.robot.pairs import default_pairs, describe

        print("\n".join(describe(default_pairs(robot))), flush=True)
    if args.figure:
        from rnnctl.robot.figure import draw_points

        path = draw_points(robot, args.figure)
        print(f"figure in {path}", file=sys.stderr if args.points else sys.stdout)
    if not (args.points or args.figure or args.pairs):
        print(f"{robot.name}: nq = {robot.nq}, nv = {robot.n}, task frame {robot.task_frame}")
        print(f"  {robot.a} critical points")
        print(f"  joints: {', '.join(robot.joint_names)}")
        print(f"  home: {np.array2string(robot.joint_angles(robot.home), precision=4)} [rad]")
        print(f"  {_coverage_line(robot)}")
        if robot.source is not None:
            print(f"  urdf: {robot.source}")
    return 0


def add_parsers(subparsers: argparse._SubParsersAction) -> None:
    """Add ``robots`` and ``robot`` to the ``rnnctl`` command's subparsers."""
    p = subparsers.add_parser(
        "robots", help="list the robots load_robot knows (shipped and example-robot-data)"
    )
    p.set_defaults(func=cmd_robots)
    p = subparsers.add_parser("robot", help="one robot: summary, --points (TOML), --pairs, --figure FILE")
    p.add_argument("name", metavar="NAME_OR_FILE", help="robot name, or path of a robot .toml or .urdf")
    p.add_argument(
        "--points", action="store_true", help="print the critical points as [[critical_points]] TOML"
    )
    p.add_argument(
        "--pairs",
        action="store_true",
        help="list the link pairs checked for self-collision and the disabled ones with the reason",
    )
    p.add_argument("--figure", metavar="FILE", help="draw the points over the collision geometry (PNG)")
    p.add_argument(
        "--spacing", type=float, default=None, metavar="M", help="point_spacing for generated points [m]"
    )
    p.set_defaults(func=cmd_robot)
