"""``rnnctl sweep``: methods × random scenes on Dask, then the Table-1 report.

::

    rnnctl sweep --robots planar4=1000,iiwa14=1000,panda=200 --subset pink=200 --out sweeps
    rnnctl sweep --report --out sweeps          # figures and tables from the results alone
    rnnctl sweep --export DIR --robots iiwa14=5  # the scenes as scenario files, no runs
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

from rnnctl.sweep.runner import SweepError

DEFAULT_ROBOTS = "planar4=1000,iiwa14=1000,panda=200"


def _counts(text: str, what: str, allow_zero: bool = False) -> dict[str, int]:
    out = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, sep, value = part.partition("=")
        try:
            count = int(value)
        except ValueError:
            count = -1
        if not sep or not name or count < (0 if allow_zero else 1):
            raise SweepError(
                f"{what} must be NAME=COUNT pairs with counts >= {0 if allow_zero else 1}, got {part!r}"
            )
        out[name.strip()] = count
    if not out and not allow_zero:
        raise SweepError(f"{what} is empty")
    return out


def add_arguments(p) -> None:
    """The options of ``rnnctl sweep``."""
    from rnnctl.methods import METHODS

    p.add_argument(
        "--robots",
        default=DEFAULT_ROBOTS,
        metavar="R=N,...",
        help=f"scenes per robot: seeds 0..N-1 (default {DEFAULT_ROBOTS})",
    )
    p.add_argument(
        "--methods",
        default=",".join(METHODS),
        metavar="M,...",
        help=f"methods to run (default all: {', '.join(METHODS)})",
    )
    p.add_argument(
        "--subset",
        default="pink=200",
        metavar="M=N,...",
        help="run a method on the first N scenes of each robot only (default pink=200)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=5.0,
        metavar="S",
        help="run length [s], at most the scenes' 5 s horizon (default 5); a scene does not depend on it",
    )
    p.add_argument("--out", default="sweeps", metavar="DIR", help="results folder (default sweeps)")
    p.add_argument("--workers", type=int, default=2, help="local cluster worker processes (default 2)")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="use the Dask scheduler at ADDRESS (e.g. tcp://10.0.0.5:8786) instead of a local cluster",
    )
    p.add_argument(
        "--worker-timeout",
        type=float,
        default=60.0,
        metavar="S",
        help="stop with an error after S seconds without any Dask worker (default 60)",
    )
    p.add_argument("--chunk", type=int, default=50, help="rows per appended chunk file (default 50)")
    p.add_argument("--report", action="store_true", help="only write the report from the results in --out")
    p.add_argument("--no-report", action="store_true", help="do not write the report after the sweep")
    p.add_argument(
        "--export", default=None, metavar="DIR", help="write the scenes as scenario files and stop"
    )


def _export(robots: dict[str, int], duration: float, folder: str) -> int:
    from rnnctl.sweep.runner import make_scene
    from rnnctl.sweep.scene_io import write_scene
    from rnnctl.sweep.scenes import SceneGenerationError

    n, missing = 0, []
    for robot, count in robots.items():
        for seed in range(count):
            try:
                scene = make_scene(robot, seed, duration)
            except SceneGenerationError:
                missing.append(f"{robot}-{seed:06d}")
                continue
            write_scene(scene, Path(folder) / f"{scene.name}.toml")
            n += 1
    print(f"{n} scenario files in {folder}/")
    if missing:
        print(f"{len(missing)} seeds gave no valid scene (unplaceable): {', '.join(missing)}")
    return 0


def _log(args, entry: dict) -> None:
    """Append one invocation's facts to ``OUT/runs.jsonl``."""
    Path(args.out).mkdir(parents=True, exist_ok=True)
    with open(Path(args.out) / "runs.jsonl", "a") as f:
        f.write(json.dumps(entry) + "\n")


def run(args) -> int:
    """Run ``rnnctl sweep`` with parsed ``args``; the exit code."""
    from rnnctl.methods import METHODS, UnknownMethod
    from rnnctl.sweep.report import write_report

    if args.report:
        try:
            path = write_report(args.out)
        except FileNotFoundError as exc:
            raise SweepError(str(exc)) from exc
        print(f"report in {path}")
        return 0
    from rnnctl.sweep.scenes import spec_for

    robots = _counts(args.robots, "--robots")
    horizon = min(spec_for(r).duration for r in robots)
    if not (isinstance(args.duration, float) and 0 < args.duration <= horizon):
        raise SweepError(
            f"--duration must be in (0, {horizon:g}] s (the horizon the scenes are drawn and checked "
            f"over; a shorter run cuts them), got {args.duration!r}"
        )
    if not (isinstance(args.worker_timeout, float) and args.worker_timeout > 0):
        raise SweepError(f"--worker-timeout must be a positive number [s], got {args.worker_timeout!r}")
    if args.export:
        return _export(robots, args.duration, args.export)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    for m in methods:
        if m not in METHODS:
            raise UnknownMethod(m)
    if not methods:
        raise SweepError("--methods is empty")
    subsets = _counts(args.subset, "--subset", allow_zero=True)
    if args.scheduler:
        from distributed.comm import parse_address

        try:
            parse_address(args.scheduler)
        except (ValueError, TypeError) as exc:
            raise SweepError(f"--scheduler {args.scheduler!r}: not a Dask address ({exc})") from exc
    if args.workers < 1 or args.chunk < 1:
        raise SweepError(f"--workers and --chunk must be >= 1, got {args.workers} and {args.chunk}")
    from tqdm import tqdm

    from rnnctl.sweep.runner import check_robots, plan, remaining, run_sweep
    from rnnctl.sweep.table import ResultsTable

    check_robots(robots)

    tasks = plan(robots, methods, args.duration, subsets)
    done = ResultsTable(args.out).finished()
    already = len(tasks) - len(remaining(tasks, done))
    entry = {
        "when": time.strftime("%Y-%m-%d %H:%M:%S"),
        "command": "rnnctl " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["sweep"] else "rnnctl sweep",
        "workers": args.workers if not args.scheduler else None,
        "scheduler": args.scheduler,
        "cpu": platform.processor() or platform.machine(),
    }
    started = time.perf_counter()
    quiet = not sys.stderr.isatty()  # a bar on a terminal only: logs and pipes get the lines below
    with tqdm(total=len(tasks), unit="run", desc="sweep", file=sys.stderr, disable=quiet) as bar:
        bar.update(already)
        try:
            stats = run_sweep(
                tasks, args.out, args.workers, args.scheduler, args.chunk, bar.update, args.worker_timeout
            )
        except KeyboardInterrupt:
            ran = ResultsTable(args.out).rows().num_rows - len(done)
            _log(
                args,
                {
                    **entry,
                    "interrupted": True,
                    "planned": len(tasks),
                    "ran": ran,
                    "wall_s": time.perf_counter() - started,
                },
            )
            raise
    entry.update(stats)
    if stats["ran"]:
        _log(args, entry)
    print(f"{stats['ran']} runs in {stats['wall_s']:.1f} s ({stats['skipped']} already done) -> {args.out}/")
    if not args.no_report:
        print(f"report in {write_report(args.out)}")
    return 0
