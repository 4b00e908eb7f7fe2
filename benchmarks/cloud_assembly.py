"""Cost of a point-cloud obstacle per control tick (issue 9.4): prints µs per tick.

The iiwa 14 (9 critical points) tracks iiwa-cylinder's circle next to a cloud of N points
(K = 8 nearest per critical point, influence 0.3 m: 72 rows whatever N). Measured, after
a warm-up, with ``perf_counter_ns``:

- ``CloudGrid``: checking, copying and indexing the points (once per update, O(N));
- ``nearest_k``: the compiled selection alone (per tick);
- ``assembly``: the whole assembly of QP (11) per tick (Pinocchio + the EXTERNAL fill +
  the compiled assembly: ``robot.compute`` + :meth:`Assembly.fill`);
- ``Controller.step``: the full RNN tick (assembly + network, 72 obstacle rows);
- ``update_obstacles``: handing a fresh cloud over (its checks and its index);
- ``update + assembly``: a fresh cloud handed to ``update_obstacles`` every tick (a
  sensor at the control rate: checks + index + selection) and the assembly;
- the assembly with one sphere, one box, or the same box as a convex mesh (coal, one
  distance per critical point per tick) instead of the cloud, for comparison.

Run: ``.venv/bin/python benchmarks/cloud_assembly.py [N ...]`` (default 10000).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from rnnctl import Controller, ControlProblem, load_scenario
from rnnctl.obstacles import Box, ConvexMesh, PointCloud, Sphere
from rnnctl.obstacles.point_cloud import CloudGrid, nearest_k


def _stats(samples_ns) -> str:
    us = np.asarray(samples_ns) / 1e3
    p50, p95, p99 = np.percentile(us, [50, 95, 99])
    return f"median {p50:8.1f} µs   p95 {p95:8.1f} µs   p99 {p99:8.1f} µs"


def _time(fn, ticks: int = 2000, warmup: int = 200) -> list[int]:
    for k in range(warmup):
        fn(k)
    out = []
    clock = time.perf_counter_ns
    for k in range(ticks):
        start = clock()
        fn(warmup + k)
        out.append(clock() - start)
    return out


def _one_size(robot, sc, n: int, rng) -> None:
    dt, q = sc.control_dt, sc.q0.copy()
    points = rng.uniform(-0.5, 0.5, (n, 3)) + [0.2, -0.3, 0.35]
    cloud = PointCloud(points, neighbours=8, influence=0.3)
    problem = ControlProblem(robot, [cloud], sc.target, sc.parameters)
    A, radii = robot.kinematics(q).points.copy(), robot.radii
    near = np.linalg.norm(A[:, None] - points, axis=2) - radii[:, None] <= 0.3
    print(f"\nN = {n:,} points ({int(near.any(axis=0).sum()):,} within influence of a critical point), "
          f"rows = {problem.n_rows}")  # fmt: skip
    out, best = np.zeros((robot.a, 8, 10)), np.zeros((robot.a, 8), dtype=np.int64)
    print("  CloudGrid (per update)  ", _stats(_time(lambda k: CloudGrid(points))))
    index = CloudGrid(points).index
    select = lambda k: nearest_k(index, 0.0, A, radii, 0.3, out, best)  # noqa: E731
    print("  nearest_k (per tick)    ", _stats(_time(select)))
    ctl = Controller(problem, "rnn", dt)
    asm = ctl.assembly

    def assemble(k):
        robot.compute(q)
        asm.fill(q, k * dt)

    print("  assembly (fill)         ", _stats(_time(assemble)))
    print("  Controller.step (rnn)   ", _stats(_time(lambda k: ctl.step(q, k * dt))))
    clouds = [rng.uniform(-0.5, 0.5, (n, 3)) + [0.2, -0.3, 0.35] for _ in range(8)]
    ctl.reset()

    stamp = lambda k: problem.update_obstacles(clouds[k % 8], t=k * dt)  # noqa: E731
    print("  update_obstacles        ", _stats(_time(stamp)))

    def sensed(k):  # stamps go on from those of the previous measurement (they never go back)
        problem.update_obstacles(clouds[k % 8], t=(k + 3000) * dt)
        robot.compute(q)
        asm.fill(q, (k + 3000) * dt)

    print("  update + assembly       ", _stats(_time(sensed)))


def main(sizes: list[int]) -> None:
    sc = load_scenario("iiwa-cylinder")
    robot = sc.load_robot()
    rng = np.random.default_rng(0)
    print(f"iiwa 14, a = {robot.a} critical points, K = 8, influence 0.3 m")
    for n in sizes:
        _one_size(robot, sc, n, rng)
    q = sc.q0.copy()
    print()
    cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * 0.05
    others = (
        ("one sphere", Sphere([0.2, -0.3, 0.35], 0.1)),
        ("one box", Box([0.2, -0.3, 0.35], [0.05] * 3)),
        ("one convex mesh (the same box, coal)", ConvexMesh(cube, [0.2, -0.3, 0.35])),
    )
    for name, obstacle in others:
        problem = ControlProblem(robot, [obstacle], sc.target, sc.parameters)
        asm = Controller(problem, "rnn", sc.control_dt).assembly

        def assemble(k, asm=asm):
            robot.compute(q)
            asm.fill(q, k * sc.control_dt)

        print(f"{name + ': assembly (fill)':48}", _stats(_time(assemble)))


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [10_000])
