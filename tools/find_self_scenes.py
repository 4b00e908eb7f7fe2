"""Search the self-penetration scenes rnnctl/scenarios/self-<arm>.toml (issue 14, "Done means").

Each scene is a start posture q0 and a fixed target point for the tool that today's
controller (``Controller(problem, "rnn")``, no obstacles, no self-collision rows) tracks
while two of the arm's own links interpenetrate. The grader is
:class:`rnnctl.robot.distance.SelfClearance` on the real collision geometry (coal), over every
link pair :func:`rnnctl.robot.pairs.default_pairs` checks (non-adjacent, not disabled by the
SRDF where the arm has one, generated otherwise). The shipped files are plain TOML; this
script is how their numbers were found, and finds them again::

    python tools/find_self_scenes.py panda --point 0 0.1 0.3   # one target, graded
    python tools/find_self_scenes.py ur5                        # grid search, best 8 printed
    python tools/find_self_scenes.py ur5 --write                # ... and the best one written

For one arm:

1. targets on a grid (``--step``) in a box around the base (``BOXES``), from q0 (the arm's
   home or ``Q0``); each tracked for ``--duration`` s at 1 kHz WITHOUT self-collision rows,
   the self clearance graded every ``--every`` ticks;
2. kept if the tool reaches the target (error ≤ 1 mm at the end), q0 is clear of itself by
   ≥ ``MIN_START`` and the clearance goes below ``-min_depth`` (the arm penetrates itself);
3. ranked: a collision-free way to the target must exist for the scene to be fair to a
   controller with the rows, so a target is kept only if damped least-squares IK from seeded
   random starts finds a configuration on it whose self clearance is ≥ ``REACH_CLEARANCE``;
   then a first penetration late enough to be seen (≥ 0.2 s), then a depth near
   ``PREFERRED_DEPTH`` (deep enough to be unmistakable, shallow enough to be avoidable);
4. the chosen scene is run again from its TOML through :func:`rnnctl.sim.simulate` and
   graded at EVERY tick; the file records the depth, its time and every penetrating pair.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from rnnctl import Controller, ControlProblem, FixedPoint, load_robot
from rnnctl.robot.distance import SelfClearance
from rnnctl.robot.pairs import default_pairs
from rnnctl.scenario import parse_scenario
from rnnctl.sim import simulate

SCENARIOS = Path(__file__).resolve().parents[1] / "rnnctl" / "scenarios"

#: Start postures other than the arm's home (joint angles [rad]).
Q0 = {
    # iiwa14's home is the zero posture (straight up, singular): start bent, as iiwa-cylinder does.
    "iiwa14": [0.0, 0.6, 0.0, -1.4, 0.0, 1.0, 0.0],
}
#: Search box of the targets per arm: (low corner, high corner) [m].
BOXES = {
    "panda": ([-0.3, -0.3, 0.1], [0.5, 0.3, 0.7]),
    "iiwa14": ([-0.4, -0.4, 0.1], [0.6, 0.4, 1.0]),
    "ur5": ([-0.5, -0.5, 0.1], [0.5, 0.5, 0.6]),
    "xarm7": ([-0.4, -0.4, 0.1], [0.5, 0.4, 0.8]),
}
#: How each shipped scene was found (written into its file).
FOUND = {
    "panda": "the issue's example, Franka's ready posture and the tool to (0, 0.1, 0.3) m "
    "(`--point 0 0.1 0.3`)",
    "ur5": "first of the ranking of `python tools/find_self_scenes.py ur5` (grid step 0.1 m)",
    "xarm7": "first of the ranking of `python tools/find_self_scenes.py xarm7` (grid step 0.1 m)",
    "iiwa14": "first of the ranking of `python tools/find_self_scenes.py iiwa14` (grid step 0.1 m; "
    "every target there drives joint 6 to its 120 degree limit, where link7 is 19.9 mm into link5)",
}
MIN_START = 0.015  # [m] self clearance of q0: the self margin (0.01 m) + 5 mm
REACH_CLEARANCE = 0.015  # [m] of a collision-free IK solution on the target (as MIN_START)
PREFERRED_DEPTH = 0.02  # [m] among fair scenes, the depth nearest this first (the 12-26 mm)
CONTROL = {
    "gain": 8.0,
    "joint_limit_gain": 8.0,
    "safety_distance": 0.05,
    "class_k": {"kind": "linear", "gain": 200.0},
}


def start(robot, arm: str) -> np.ndarray:
    return robot.configuration(Q0[arm]) if arm in Q0 else robot.home.copy()


def track(robot, grader, q0, point, duration, every=1):
    """Track ``point`` from q0 without self-collision rows; (clearances, ticks graded, q's, error)."""
    controller = Controller(ControlProblem(robot, [], FixedPoint(point)), "rnn", control_dt=1e-3)
    q = q0.copy()
    ticks = int(round(duration / 1e-3)) + 1
    grades, qs = [], []
    for k in range(ticks):
        qdot = controller.step(q, k * 1e-3)
        if k % every == 0 or k == ticks - 1:
            grades.append((k, grader.distance(q)))
            qs.append(q.copy())
        q = robot.integrate(q, qdot, 1e-3)
    error = float(np.linalg.norm(robot.kinematics(q).x - np.asarray(point)))
    return grades, qs, error


def reachable(robot, grader, point, seed=0, starts=40, clearance=REACH_CLEARANCE):
    """The self clearance of the best collision-free IK solution found on ``point`` (−inf if none)."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    best = -np.inf
    for _ in range(starts):
        theta = rng.uniform(lo, hi)
        for _ in range(100):
            kin = robot.kinematics(robot.configuration(theta))
            e = np.asarray(point) - kin.x
            if np.linalg.norm(e) < 1e-5:
                break
            J = kin.J
            theta = np.clip(theta + J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(len(e)), e), lo, hi)
        else:
            continue
        d = grader.distance(robot.configuration(theta)).distance
        best = max(best, d)
        if best >= clearance:
            break
    return best


def candidates(arm: str, step: float):
    lo, hi = (np.array(v) for v in BOXES[arm])
    axes = [np.arange(lo[i], hi[i] + 1e-9, step) for i in range(3)]
    return [np.round(np.array(p), 4) + 0.0 for p in itertools.product(*axes)]  # + 0.0: no -0.0


def scenario_table(arm: str, q0_angles, point, duration: float, notes: dict) -> dict:
    return {
        "name": f"self-{arm}",
        "description": notes["description"],
        "robot": arm,
        "duration": duration,
        "control_dt": 0.001,
        "steady_after": max(duration - 1.0, 0.0),
        "q0": [round(float(v), 6) for v in q0_angles],
        "controller": dict(CONTROL),
        "target": {"kind": "point", "point": [float(v) for v in point]},
    }


def grade_file(table: dict, robot, grader):
    """Run the scenario through rnnctl.sim.simulate; self clearance at every tick and per pair."""
    res = simulate(parse_scenario(table, "find_self_scenes"), "rnn", geometry=False)
    qs = res.trajectory.q
    per_tick = np.empty(len(qs))
    pairs: dict[tuple[str, str], tuple[float, int]] = {}
    for k, q in enumerate(qs):
        c = grader.distance(q)
        per_tick[k] = c.distance
        if c.distance < 0:
            for pair, d in grader.link_distances(q).items():
                if d < 0 and d < pairs.get(pair, (np.inf, 0))[0]:
                    pairs[pair] = (d, k)
    return res, per_tick, pairs


def toml_text(table: dict, header: list[str]) -> str:
    def value(v):
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return repr(v)

    lines = [f"# {h}" if h else "#" for h in header]
    for key in ("name", "description", "robot", "duration", "control_dt", "steady_after", "q0"):
        lines.append(f"{key} = {value(table[key])}")
    lines += ["", "[controller]"] + [f"{k} = {value(v)}" for k, v in table["controller"].items()]
    lines += ["", "[target]"] + [f"{k} = {value(v)}" for k, v in table["target"].items()]
    return "\n".join(lines) + "\n"


def describe_scene(arm, robot, grader, q0, point, duration, write: bool, search_note: str) -> int:
    q0_angles = robot.joint_angles(q0)
    table = scenario_table(arm, q0_angles, point, duration, {"description": ""})
    res, per_tick, pairs = grade_file(table, robot, grader)
    k = int(np.argmin(per_tick))
    worst = grader.distance(res.trajectory.q[k])
    first = int(np.argmax(per_tick < 0)) if (per_tick < 0).any() else -1
    m = res.metrics
    a, b = worst.links
    into = f"{b} {abs(worst.distance) * 1000:.1f} mm into {a}"
    goes = f"{b} goes {abs(worst.distance) * 1000:.1f} mm into {a}"
    print(
        f"{arm}: target {point.tolist()} from q0 {np.round(q0_angles, 4).tolist()}: min self clearance "
        f"{worst.distance:.4f} m at t = {k / 1000:.3f} s ({into}); first < 0 at t = "
        f"{first / 1000:.3f} s; final error {m.tracking_error_final_m:.1e} m"
    )
    for (x, y), (d, kk) in sorted(pairs.items(), key=lambda e: e[1][0]):
        print(f"  penetrating: {x} - {y}: {d * 1000:.1f} mm at t = {kk / 1000:.3f} s")
    if not write:
        return 0
    if per_tick.min() >= 0:
        print("not written: the arm does not penetrate itself", file=sys.stderr)
        return 1
    source = default_pairs(robot).source
    penetrating = ", ".join(
        f"{x} - {y} ({d * 1000:.1f} mm at t = {kk / 1000:.2f} s)"
        for (x, y), (d, kk) in sorted(pairs.items(), key=lambda e: e[1][0])
    )
    table["description"] = (
        f"{arm} tracks a fixed point; without self-collision rows {goes} (t = {k / 1000:.2f} s)"
    )
    found = FOUND.get(arm, search_note)
    header = textwrap.wrap(
        f"{arm}: self-penetration scene (issue 14, Done means): the tool goes from q0 to a fixed "
        "point; today's controller (rnn, no obstacles, NO self-collision rows) tracks it while "
        f"the arm goes through itself. Found by tools/find_self_scenes.py: {found}. Graded by "
        "rnnctl.robot.distance.SelfClearance (coal on the real collision geometry, depths from "
        f"convex hulls) over every pair default_pairs({arm}) checks ("
        + ("from its SRDF" if source == "srdf" else "generated")
        + ": non-adjacent, not disabled), at every tick:",
        95,
    )
    header += [
        f"  min self clearance {worst.distance:.4f} m at t = {k / 1000:.3f} s: {goes};",
        f"  first below 0 at t = {first / 1000:.3f} s; {per_tick[-1]:.4f} m at the end (t = {duration:g} s);",
        f"  q0 {per_tick[0]:.4f} m; tracking error at the end {m.tracking_error_final_m:.1e} m.",
    ]
    header += textwrap.wrap(
        f"Penetrating pairs (self clearance < 0 at some tick, deepest): {penetrating}.", 95
    )
    header += ["No obstacles (safety_distance is unused)."]
    path = SCENARIOS / f"self-{arm}.toml"
    path.write_text(toml_text(table, header))
    print(f"written {path}")
    return 0


def search(arm, robot, grader, q0, duration, step, every, min_depth, seed, verbose):
    start_clear = grader.distance(q0).distance
    if start_clear < MIN_START:
        raise SystemExit(f"{arm}: q0 self clearance {start_clear:.4f} m < {MIN_START} m; choose another q0")
    found = []
    points = candidates(arm, step)
    t0 = time.perf_counter()
    for n, point in enumerate(points):
        grades, _, error = track(robot, grader, q0, point, duration, every)
        d = np.array([g.distance for _, g in grades])
        if error > 1e-3 or d.min() > -min_depth:
            continue
        k = int(np.argmin(d))
        first = grades[int(np.argmax(d < 0))][0]
        found.append((point, float(d.min()), grades[k][1].links, first / 1000, error))
        if verbose:
            print(
                f"  [{n + 1}/{len(points)}] {point.tolist()}: {d.min():.4f} m {grades[k][1].links} "
                f"first {first / 1000:.2f} s"
            )
    print(f"{arm}: {len(points)} targets tracked in {time.perf_counter() - t0:.0f} s, {len(found)} penetrate")
    ranked = []
    for point, depth, links, first, _ in sorted(found, key=lambda f: f[1]):
        reach = reachable(robot, grader, point, seed)
        ranked.append((reach >= REACH_CLEARANCE, first >= 0.2, -depth, point, depth, links, first, reach))
    ranked.sort(key=lambda r: (not r[0], not r[1], abs(r[2] - PREFERRED_DEPTH)))
    for ok, _, _, point, depth, links, first, reach in ranked[:8]:
        print(
            f"  {point.tolist()}: {depth * 1000:.1f} mm {links}, first < 0 at {first:.2f} s, "
            f"collision-free IK solution {reach:.4f} m{'' if ok else ' (none found)'}"
        )
    return ranked[0][3] if ranked and ranked[0][0] else None


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("arm", choices=sorted(BOXES))
    p.add_argument("--point", type=float, nargs=3, metavar=("X", "Y", "Z"), help="grade this target only [m]")
    p.add_argument("--duration", type=float, default=3.0, help="[s] per run (default 3)")
    p.add_argument("--step", type=float, default=0.1, help="grid step of the targets [m]")
    p.add_argument("--every", type=int, default=10, help="grade every N ticks in the search")
    p.add_argument("--min-depth", type=float, default=0.003, help="[m] penetration kept in the search")
    p.add_argument("--seed", type=int, default=0, help="seed of the IK starts")
    p.add_argument("--write", action="store_true", help="write rnnctl/scenarios/self-ARM.toml")
    p.add_argument("-v", "--verbose", action="store_true")
    args = p.parse_args(argv)
    robot = load_robot(args.arm)
    pairs = default_pairs(robot)
    grader = SelfClearance(robot, pairs)
    q0 = start(robot, args.arm)
    pin.seed(args.seed)
    if args.point is not None:
        point, note = np.array(args.point), f"--point {' '.join(f'{v:g}' for v in args.point)}"
    else:
        point = search(
            args.arm,
            robot,
            grader,
            q0,
            args.duration,
            args.step,
            args.every,
            args.min_depth,
            args.seed,
            args.verbose,
        )
        if point is None:
            print(f"{args.arm}: no scene found", file=sys.stderr)
            return 1
        note = f"grid step {args.step:g} m over {BOXES[args.arm]}, best of the ranking"
    return describe_scene(args.arm, robot, grader, q0, point, args.duration, args.write, note)


if __name__ == "__main__":
    raise SystemExit(main())
