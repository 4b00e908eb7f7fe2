"""``rnnctl reach``: reach methods × seeded problems among cuboids, then the report.

::

    rnnctl reach --robots panda=200,iiwa14-generated=200,pr2-right-arm=200 --out reaching
    rnnctl reach --report --out reaching              # tables from the rows alone
    rnnctl reach --export DIR --robots panda=5        # the problems as scenario files, no runs
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

from rnnctl.reach.bench import (
    DEFAULT_ROBOTS,
    REACH_METHODS,
    make_problem,
    plan_tasks,
    reach_table,
    run_benchmark,
)
from rnnctl.sweep.cli import _counts
from rnnctl.sweep.runner import SweepError, check_robots


def add_arguments(p) -> None:
    """The options of ``rnnctl reach``."""
    p.add_argument(
        "--robots",
        default=DEFAULT_ROBOTS,
        metavar="R=N,...",
        help=f"problems per robot: seeds 0..N-1 (default {DEFAULT_ROBOTS})",
    )
    p.add_argument(
        "--methods",
        default=",".join(REACH_METHODS),
        metavar="M,...",
        help=f"reach methods (default all: {', '.join(REACH_METHODS)})",
    )
    p.add_argument(
        "--time-limit", type=float, default=10.0, metavar="S", help="time limit of a reach [s] (default 10)"
    )
    p.add_argument("--out", default="reaching", metavar="DIR", help="results folder (default reaching)")
    p.add_argument("--workers", type=int, default=2, help="local cluster worker processes (default 2)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="use this Dask scheduler instead")
    p.add_argument("--chunk", type=int, default=20, help="rows per appended chunk file (default 20)")
    p.add_argument("--report", action="store_true", help="only write the report from the results in --out")
    p.add_argument("--no-report", action="store_true", help="do not write the report after the runs")
    p.add_argument(
        "--export", default=None, metavar="DIR", help="write the problems as scenario files and stop"
    )


def _export(robots: dict[str, int], time_limit: float, folder: str) -> int:
    from rnnctl.reach.scene_file import write_problem

    n = 0
    for robot, count in robots.items():
        for seed in range(count):
            scenario = make_problem(robot, seed, time_limit)
            write_problem(scenario, Path(folder) / f"{scenario.name}.toml")
            n += 1
    print(f"{n} scenario files in {folder}/")
    return 0


def _log(out: str, entry: dict) -> None:
    Path(out).mkdir(parents=True, exist_ok=True)
    with open(Path(out) / "runs.jsonl", "a") as f:
        f.write(json.dumps(entry) + "\n")


def run(args) -> int:
    """Run ``rnnctl reach`` with parsed ``args``; the exit code."""
    from rnnctl.reach.report import write_report

    if args.report:
        try:
            path = write_report(args.out)
        except FileNotFoundError as exc:
            raise SweepError(str(exc)) from exc
        print(f"report in {path}")
        return 0
    robots = _counts(args.robots, "--robots")
    if not (isinstance(args.time_limit, float) and 0 < args.time_limit <= 600):
        raise SweepError(f"--time-limit must be in (0, 600] s, got {args.time_limit!r}")
    if args.export:
        return _export(robots, args.time_limit, args.export)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [m for m in methods if m not in REACH_METHODS]
    if unknown or not methods:
        raise SweepError(
            f"--methods: unknown {', '.join(map(repr, unknown)) or '(empty)'}; expected some of "
            f"{', '.join(REACH_METHODS)}"
        )
    if args.workers < 1 or args.chunk < 1:
        raise SweepError(f"--workers and --chunk must be >= 1, got {args.workers} and {args.chunk}")
    from tqdm import tqdm

    check_robots(robots)
    tasks = plan_tasks(robots, methods, args.time_limit)
    done = reach_table(args.out).finished()
    entry = {
        "when": time.strftime("%Y-%m-%d %H:%M:%S"),
        "command": "rnnctl " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["reach"] else "rnnctl reach",
        "workers": args.workers if not args.scheduler else None,
        "scheduler": args.scheduler,
        "cpu": platform.processor() or platform.machine(),
    }
    with tqdm(total=len(tasks), unit="run", desc="reach", file=sys.stderr) as bar:
        bar.update(sum(t.key in done for t in tasks))
        try:
            stats = run_benchmark(tasks, args.out, args.workers, args.scheduler, args.chunk, bar.update)
        except KeyboardInterrupt:
            ran = reach_table(args.out).rows().num_rows - len(done)
            _log(args.out, {**entry, "interrupted": True, "planned": len(tasks), "ran": ran,
                            "wall_s": bar.format_dict["elapsed"]})  # fmt: skip
            raise
    entry.update(stats)
    if stats["ran"]:
        _log(args.out, entry)
    print(f"{stats['ran']} runs in {stats['wall_s']:.1f} s ({stats['skipped']} already done) -> {args.out}/")
    if not args.no_report:
        print(f"report in {write_report(args.out)}")
    return 0
