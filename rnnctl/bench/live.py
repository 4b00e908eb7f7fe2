"""The ``live`` rows of the benchmark: a 1 kHz loop with a fresh 10,000-point cloud (issue 15).

The Panda tracks a circle (closed loop, simulated) above a 1 m x 1 m table seen as 100 x
100 points, noisy (σ = 2 mm) or exactly flat, with a measured sphere beside its forearm
updated every tick. The cloud is replaced every tick, or at 30 Hz. The loop is paced at
1 kHz (it sleeps until the next period; a late tick starts at once). Per configuration,
10,000 ticks after :func:`rnnctl.warm_up`: ``update_obstacles`` and ``Controller.step``
timed apart (``perf_counter_ns``) and together, p50 / p99 / max [µs], the ticks whose
update + step took more than 1 ms, the deadline misses the controller counted
(``TickInfo.deadline_misses``), the first step after the warm-up, and the load average.

Run: ``python -m rnnctl.bench.live [--ticks N] [--out DIR] [--realtime]`` (about 45 s;
``--realtime``: SCHED_FIFO priority, as a robot's control loop runs, root only): writes
``DIR/live.csv`` and ``DIR/live.md`` (default ``benchmarks``), each whole or not at all.
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import sys
import time
from pathlib import Path

import numpy as np

#: Columns of live.csv.
COLUMNS = (
    "table", "cloud_rate", "ticks", "update_p50_us", "update_p99_us", "update_max_us", "step_p50_us",
    "step_p99_us", "step_max_us", "total_p50_us", "total_p99_us", "total_max_us", "over_1ms",
    "deadline_misses", "first_step_us", "load_before", "load_after", "scheduler",
)  # fmt: skip
Q0 = np.array([0.0444, -0.1043, -0.0074, -1.9157, -0.0796, 2.2210, 0.7854])


def table(rng: np.random.Generator, noise: float) -> np.ndarray:
    """100 x 100 points over [0.2, 1.2] x [−0.5, 0.5] at z = 0.2 m, Gaussian noise σ [m] (0: flat)."""
    x, y = np.meshgrid(np.linspace(0.2, 1.2, 100), np.linspace(-0.5, 0.5, 100))
    points = np.stack([x.ravel(), y.ravel(), np.full(x.size, 0.2)], axis=1)
    return points + rng.normal(0.0, noise, points.shape) if noise else points


def live_row(noise: float, every_tick: bool, ticks: int = 10_000, seed: int = 0) -> dict:
    """One configuration: 1 kHz, a sphere every tick, the cloud every tick or at 30 Hz."""
    from rnnctl import Circle, Controller, ControlParameters, ControlProblem, load_robot, warm_up
    from rnnctl.obstacles import PointCloud, Sphere

    rng = np.random.default_rng(seed)
    robot = load_robot("panda")
    frames = [table(rng, noise) + (rng.normal(0.0, 1e-4, 3) if not noise else 0.0) for _ in range(16)]
    cloud = PointCloud(frames[0])
    problem = ControlProblem(robot, [Sphere([0.17, 0.26, 0.70], 0.08), cloud],
                             Circle([0.4569, 0.0, 0.4869], 0.15, 0.5, phase=0.088907),
                             ControlParameters(safety_distance=0.05))  # fmt: skip
    dt = 1e-3
    controller = Controller(problem, "rnn", dt)
    warm_up(controller, Q0)
    load_before = os.getloadavg()[0]
    update, step = np.zeros(ticks, dtype=np.int64), np.zeros(ticks, dtype=np.int64)
    clock, q = time.perf_counter_ns, Q0.copy()
    period = int(dt * 1e9)
    start = clock()
    for k in range(ticks):
        due = start + k * period
        wait = (due - clock()) * 1e-9 - 1e-4
        if wait > 0:  # pace at 1 kHz: sleep, then spin the last 0.1 ms (a late tick starts at once)
            time.sleep(wait)
        while clock() < due:
            pass
        t = (clock() - start) * 1e-9
        sphere = np.array([0.17, 0.21 + 0.05 * np.cos(np.pi * t), 0.70])
        fresh = every_tick or k % 33 == 0  # 30 Hz
        entries = [sphere, frames[k % 16] if fresh else None]
        a = clock()
        problem.update_obstacles(entries, t=t)
        b = clock()
        qdot = controller.step(q, t)
        c = clock()
        update[k], step[k] = b - a, c - b
        q = robot.integrate(q, qdot, dt)
    us_u, us_s, us_t = update / 1e3, step / 1e3, (update + step) / 1e3
    row = {"table": "noisy" if noise else "flat", "cloud_rate": "every tick" if every_tick else "30 Hz",
           "ticks": ticks}  # fmt: skip
    for name, x in (("update", us_u), ("step", us_s), ("total", us_t)):
        row[f"{name}_p50_us"] = float(np.percentile(x, 50))
        row[f"{name}_p99_us"] = float(np.percentile(x, 99))
        row[f"{name}_max_us"] = float(x.max())
    row["over_1ms"] = int((us_t > 1000.0).sum())
    row["deadline_misses"] = controller.info.deadline_misses
    row["first_step_us"] = float(us_s[0])
    row["load_before"], row["load_after"] = load_before, os.getloadavg()[0]
    row["scheduler"] = "fifo" if os.sched_getscheduler(0) == os.SCHED_FIFO else "normal"
    return row


def live_rows(ticks: int = 10_000) -> list[dict]:
    """The four configurations: noisy and flat table x cloud every tick and at 30 Hz."""
    return [live_row(noise, every, ticks) for every in (True, False) for noise in (0.002, 0.0)]


def markdown(rows: list[dict]) -> str:
    """The rows as a Markdown table, with the flat/noisy ratio of p99 per cloud rate."""
    head = (
        "| table | cloud | update p50 / p99 / max [µs] | step p50 / p99 / max [µs] | update + step p50 / "
        "p99 / max [µs] | ticks > 1 ms | deadline misses | first step [µs] | load avg | scheduler |"
    )
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        cells = [r["table"], r["cloud_rate"]]
        for n in ("update", "step", "total"):
            cells.append(" / ".join(f"{r[f'{n}_{s}_us']:.0f}" for s in ("p50", "p99", "max")))
        cells += [f"{r['over_1ms']} of {r['ticks']}", str(r["deadline_misses"]), f"{r['first_step_us']:.0f}",
                  f"{r['load_before']:.1f}–{r['load_after']:.1f}", r["scheduler"]]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    for rate in ("every tick", "30 Hz"):
        pair = {r["table"]: r for r in rows if r["cloud_rate"] == rate}
        if {"flat", "noisy"} <= set(pair):
            ratio = pair["flat"]["total_p99_us"] / pair["noisy"]["total_p99_us"]
            lines.append(f"\nflat / noisy, p99 of update + step, cloud {rate}: {ratio:.2f}")
    return "\n".join(lines) + "\n"


def _write(path: Path, text: str) -> None:
    from rnnctl.atomic import atomic_write

    atomic_write(path, text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rnnctl.bench.live", description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=10_000)
    parser.add_argument("--out", default="benchmarks")
    parser.add_argument(
        "--realtime",
        action="store_true",
        help="run the loop with SCHED_FIFO priority 50, as a robot's control loop would (root)",
    )
    args = parser.parse_args(argv)
    if args.realtime:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
        except (PermissionError, OSError) as exc:
            print(f"rnnctl: error: --realtime: cannot set SCHED_FIFO: {exc}", file=sys.stderr)
            return 2
    out = Path(args.out)
    if args.ticks < 100 or not out.is_dir():
        print(f"rnnctl: error: --ticks must be >= 100 and --out an existing folder, got {args.ticks}, {out}",
              file=sys.stderr)  # fmt: skip
        return 2
    rows = live_rows(args.ticks)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS)
    writer.writeheader()
    for r in rows:
        writer.writerow({k: (f"{v:.1f}" if isinstance(v, float) else v) for k, v in r.items()})
    _write(out / "live.csv", buf.getvalue())
    stamp = time.strftime("%Y-%m-%d %H:%M")
    flag = " --realtime" if args.realtime else ""
    text = (f"# Live loop ({stamp}, `python -m rnnctl.bench.live --ticks {args.ticks}{flag}`)\n\n"
            f"{markdown(rows)}")  # fmt: skip
    _write(out / "live.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
