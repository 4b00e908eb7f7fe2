"""Compile rnnctl's numba kernels into their cache once, at install (``make install`` runs it).

``python -m rnnctl.warmup`` builds a small live problem (the Panda, a measured sphere, a
point cloud) and runs :func:`rnnctl.warm_up` on it and a few updates and ticks, with the
RNN and DAQP: numba compiles the kernels of a tick, of an update and of a cloud's index and
writes them to its cache beside the installed package (``cache=True``), where later
processes load them (~0.1 s) instead of compiling (several seconds). A process still loads
the cache on its first call: :func:`rnnctl.warm_up` does that before a loop's first tick.
"""

from __future__ import annotations

import sys
import time

import numpy as np


def main() -> int:
    start = time.perf_counter()
    from rnnctl import Circle, Controller, ControlProblem, PointCloud, Sphere, load_robot, warm_up

    robot = load_robot("panda")
    rng = np.random.default_rng(0)
    cloud = PointCloud(rng.uniform(-0.5, 0.5, (500, 3)) + [0.6, 0.0, 0.2])
    sphere = Sphere([0.17, 0.32, 0.70], 0.08)
    target = Circle([0.4569, 0.0, 0.4869], 0.15, 0.5)
    for solver in ("rnn", "daqp"):
        problem = ControlProblem(robot, [sphere, cloud], target)
        controller = Controller(problem, solver, 1e-3)
        warm_up(controller, robot.home, ticks=3)
        for k in range(3):
            t = k * 1e-3
            problem.update_obstacles([[0.17, 0.32, 0.70], cloud.points if k else None], t=t)
            controller.step(robot.home, t)
        plain = Controller(ControlProblem(robot, [Sphere([0.17, 0.32, 0.70], 0.08)], target), solver, 1e-3)
        warm_up(plain, robot.home, ticks=3)
    print(f"rnnctl.warmup: numba kernels compiled into their cache in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
