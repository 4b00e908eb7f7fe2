"""A 1 kHz control loop on the wall clock: a sphere measured every tick, a 10,000-point cloud at 30 Hz.

The Panda tracks a circle above a table that a depth sensor sees as 10,000 noisy points
(a fresh cloud every 1/30 s), while a tracked sphere drifts past its forearm. The loop is
paced by ``loop_rate_limiters.RateLimiter`` (the package pink's examples use) and runs on
one time base, the controller's, on ``time.monotonic()`` (:class:`rnnctl.Clock`): every
measurement is stamped with ``clock.stamp(...)`` of the time it was taken, every tick with
``clock.now()``. The robot is simulated: it executes each command until the next tick, but
for at most ``WATCHDOG`` (2 periods), then holds, as a robot's driver does when its
commands stop coming.

Overrun policy. A tick that finishes late is not caught up: the rate limiter schedules the
next one a period after it, and that tick computes its command at its own time (target and
obstacles where they are then). ``controller.info.deadline_misses`` counts the ticks that
came more than 1.5 periods after the previous one. A gap of more than ``STOP_GAP`` (10
periods: the arm ran that long on a stale command) stops the arm for that tick (θ̇ = 0,
inside every limit) and is counted apart.

Before the first tick, :func:`rnnctl.warm_up` compiles (or loads from numba's cache) what a
tick and an update run, so the first tick costs what the others do.

Run: ``python examples/live_loop.py [seconds] [--realtime]`` (default 10 s; the test suite
runs 1 s, with ``--realtime``'s SCHED_FIFO priority where the system allows it: on a machine
whose cores other jobs share, a loop at normal priority gets ticks 5–10 ms apart, and then
no controller keeps d against a sphere moving at 0.08 m/s).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np
from loop_rate_limiters import RateLimiter

from rnnctl import Circle, Clock, Controller, ControlParameters, ControlProblem, load_robot, warm_up
from rnnctl.obstacles import PointCloud, Sphere

RATE = 1000.0  # [Hz] control
CLOUD_RATE = 30.0  # [Hz] depth sensor
D = 0.05  # [m] safety distance
STOP_GAP = 10  # periods: a longer gap between ticks stops the arm for one tick
WATCHDOG = 2  # periods: the robot executes a command for at most this long, then holds
Q0 = np.array([0.0444, -0.1043, -0.0074, -1.9157, -0.0796, 2.2210, 0.7854])
SPHERE_RADIUS = 0.08


def sphere_centre(t: float) -> np.ndarray:
    """The true sphere [m]: to and fro beside the forearm every 4 s, at up to 0.08 m/s (at
    t = 1 s it would come within 0.03 m of the arm's start posture; d is 0.05 m)."""
    return np.array([0.17, 0.19 + 0.05 * np.cos(0.5 * np.pi * t), 0.70])


def table(rng: np.random.Generator, noise: float = 0.002) -> np.ndarray:
    """A 1 m x 1 m table at z = 0.2 m in front of the robot, 100 x 100 points, noisy [m]."""
    x, y = np.meshgrid(np.linspace(0.2, 1.2, 100), np.linspace(-0.5, 0.5, 100))
    points = np.stack([x.ravel(), y.ravel(), np.full(x.size, 0.2)], axis=1)
    return points + rng.normal(0.0, noise, points.shape)


def realtime() -> bool:
    """Run this thread with SCHED_FIFO priority 50, as a robot's control loop runs (root, or
    CAP_SYS_NICE); False if the system refuses."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
        return True
    except (AttributeError, PermissionError, OSError):
        return False


def run(duration: float = 10.0, seed: int = 0, fifo: bool = False) -> dict:
    """The loop for ``duration`` seconds of wall time; returns what it measured.

    Args:
        fifo: Run with real-time priority (:func:`realtime`) if the system allows it; the
            policy in force before is restored at the end.
    """
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        scheduler = "fifo" if fifo and realtime() else "normal"
        return {**_loop(duration, seed), "scheduler": scheduler}
    finally:
        os.sched_setscheduler(0, policy, param)


def _loop(duration: float, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    robot = load_robot("panda")
    cloud = PointCloud(table(rng), neighbours=8, influence=0.3)
    sphere = Sphere(sphere_centre(0.0), SPHERE_RADIUS)
    target = Circle([0.4569, 0.0, 0.4869], 0.15, 0.5, phase=0.088907)
    problem = ControlProblem(robot, [sphere, cloud], target, ControlParameters(safety_distance=D))
    controller = Controller(problem, "rnn", control_dt=1.0 / RATE)
    warm = warm_up(controller, Q0)

    clock = Clock()  # t = 0 now, on time.monotonic()
    rate = RateLimiter(RATE, name="live loop", warn=False)
    q, t_prev, qdot = Q0.copy(), None, np.zeros(7)
    next_cloud, stops = 0.0, 0
    tick_us, first_us, worst_sphere, worst_table = [], None, np.inf, np.inf
    while True:
        t = clock.now()
        if t >= duration:
            break
        if t_prev is not None:  # the robot ran the previous command until now (its watchdog: 2 periods)
            q = robot.integrate(q, qdot, min(t - t_prev, WATCHDOG / RATE))
        # the sensors: measurements, each stamped when it was taken (here: now, same clock)
        entries = [sphere_centre(t), None]
        if t >= next_cloud:
            entries[1] = table(rng)
            next_cloud += 1.0 / CLOUD_RATE
        stamp = clock.stamp(time.monotonic())
        start = time.perf_counter()  # the tick: update + step
        problem.update_obstacles(entries, t=stamp)
        qdot = controller.step(q, t)
        if t_prev is not None and t - t_prev > STOP_GAP / RATE:
            qdot, stops = np.zeros_like(qdot), stops + 1
        elapsed = time.perf_counter() - start
        first_us = elapsed * 1e6 if first_us is None else first_us
        tick_us.append(elapsed * 1e6)
        points = robot.kinematics(q).points
        gap = np.linalg.norm(points - sphere_centre(t), axis=1) - SPHERE_RADIUS - robot.radii
        worst_sphere = min(worst_sphere, float(gap.min()))
        nearest = np.clip(points, [0.2, -0.5, 0.2], [1.2, 0.5, 0.2])  # on the table's rectangle
        worst_table = min(worst_table, float(np.min(np.linalg.norm(points - nearest, axis=1) - robot.radii)))
        t_prev = t
        rate.sleep()
    us = np.array(tick_us)
    return {
        "ticks": len(us),
        "deadline_misses": controller.info.deadline_misses,
        "stops": stops,
        "warm_up_last_step_us": warm * 1e6,
        "first_tick_us": first_us,
        "p50_us": float(np.percentile(us, 50)),
        "p99_us": float(np.percentile(us, 99)),
        "max_us": float(us.max()),
        "min_clearance_sphere_m": worst_sphere,
        "min_clearance_table_m": worst_table,
    }


def main(argv: list[str]) -> None:
    fifo = "--realtime" in argv
    args = [a for a in argv[1:] if a != "--realtime"]
    duration = float(args[0]) if args else 10.0
    r = run(duration, fifo=fifo)
    print(f"Panda at {RATE:.0f} Hz for {duration:g} s: a sphere every tick, a 10,000-point cloud at "
          f"{CLOUD_RATE:.0f} Hz, d = {D} m ({r['scheduler']} scheduling)")  # fmt: skip
    print(f"  ticks {r['ticks']}, deadline misses {r['deadline_misses']}, stops {r['stops']}")
    print(f"  update + step: first {r['first_tick_us']:.0f} us (after warm-up), p50 {r['p50_us']:.0f} us, "
          f"p99 {r['p99_us']:.0f} us, max {r['max_us']:.0f} us")  # fmt: skip
    print(f"  true clearance: sphere {r['min_clearance_sphere_m']:.4f} m, table "
          f"{r['min_clearance_table_m']:.4f} m (bar: d - 1 mm = {D - 1e-3:.3f} m)")  # fmt: skip


if __name__ == "__main__":
    main(sys.argv)
