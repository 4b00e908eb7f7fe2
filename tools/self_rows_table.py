"""The self-penetration scenes with and without the self-collision rows (README "The whole robot").

Each ``rnnctl/scenarios/self-<arm>.toml`` is run twice per solver through
:func:`rnnctl.sim.simulate`: with ``[self_collision]`` disabled (the arm goes through itself)
and as shipped (the rows on). Graded by :class:`rnnctl.robot.distance.SelfClearance` (coal on
the real collision geometry, signed through convex hulls) over every pair
:func:`rnnctl.robot.pairs.default_pairs` checks, every ``--every`` ticks; also printed: the
critical spheres' own closest self pair (the rows' measure, every tick), the tracking error at
the end, ticks with an unavoidable row, and the tick's median wall time::

    python tools/self_rows_table.py                     # every scene, rnn osqp proxqp daqp
    python tools/self_rows_table.py --solvers rnn --every 1
"""

from __future__ import annotations

import argparse

import numpy as np

from rnnctl.robot.distance import SelfClearance
from rnnctl.robot.pairs import default_pairs
from rnnctl.scenario import load_scenario
from rnnctl.sim import simulate

SCENES = ("self-panda", "self-ur5", "self-xarm7", "self-iiwa14")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", nargs="*", default=list(SCENES))
    p.add_argument("--solvers", nargs="*", default=["rnn", "osqp", "proxqp", "daqp"])
    p.add_argument("--every", type=int, default=10, help="grade the geometry every N ticks (default 10)")
    args = p.parse_args()
    print("| scene | solver | rows | min self clearance, geometry [mm] | spheres [mm] | final error [m] "
          "| unavoidable ticks | infeasible ticks | tick p50 [µs] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.scenes:
        shipped = load_scenario(name)
        for solver in args.solvers:
            for rows in (False, True):
                sc = shipped.with_overrides(self_collision=rows)
                res = simulate(sc, solver, geometry=False)
                grader = SelfClearance(res.robot, default_pairs(res.robot))
                q = res.trajectory.q
                graded = [grader.distance(x).distance for x in q[:: args.every]] + [grader.distance(q[-1]).distance]
                m = res.metrics
                spheres = res.trajectory.self_clearance
                sphere_text = f"{np.min(spheres) * 1000:.1f}" if rows else "—"
                print(
                    f"| {name} | {solver} | {'on' if rows else 'off'} | {min(graded) * 1000:.1f} | {sphere_text} "
                    f"| {m.tracking_error_final_m:.1e} | {m.unavoidable_ticks} | {m.infeasible_ticks} "
                    f"| {np.median(res.trajectory.tick_time) * 1e6:.0f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
