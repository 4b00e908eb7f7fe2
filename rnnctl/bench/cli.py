"""``rnnctl bench``: run the benchmark, write ``results.csv``, ``report.md`` and the figure.

Wired into ``rnnctl`` by :mod:`rnnctl.cli` through :func:`add_arguments` and :func:`run`;
``python -m rnnctl.bench.cli`` takes the same options. Bad options (an unknown scenario or
solver, a duration ≤ 0, …) raise a :class:`~rnnctl.exceptions.RnnctlError` before anything
runs: ``rnnctl`` prints it as one line ``rnnctl: error: …`` and exits with code 2.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from rnnctl.bench.config import BenchConfig, default_solvers
from rnnctl.exceptions import RnnctlError

DEFAULT_OUT = Path("benchmarks/results")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``rnnctl bench``."""
    d = BenchConfig((), ())
    add = parser.add_argument
    add(
        "--scenarios",
        nargs="+",
        metavar="NAME",
        help="scenario names or files (default: the paper's, all shipped but the arm-* and self-* sets)",
    )
    add(
        "--solvers",
        nargs="+",
        metavar="NAME",
        help="rnn and/or QP solvers (default: rnn, osqp, proxqp and every other installed backend); "
        "DAQP raw is always measured",
    )
    add(
        "--settings",
        choices=("default", "high"),
        default=d.settings,
        help="accuracy preset of the QP solvers",
    )
    add(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        metavar="DIR",
        help=f"folder of results.csv, report.md and the figure (default: {DEFAULT_OUT})",
    )
    add(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="shorten the reference runs and closed loops to S seconds (default: the files' durations)",
    )
    add("--window", type=int, default=d.window, metavar="N", help="counted ticks per recorded window")
    add("--warmup", type=int, default=d.warmup, metavar="N", help="uncounted ticks before each window")
    add("--timeout", type=float, default=d.timeout, metavar="S", help="budget of one measurement [s]")
    add("--no-closed-loop", action="store_true", help="skip the closed-loop rows")
    add("--no-fast", action="store_true", help="skip the tick and batched rows")
    add("--fast-ticks", type=int, default=d.fast_ticks, metavar="N", help="closed-loop ticks per tick row")
    add("--batch", type=int, default=d.batch, metavar="N", help="arms of the batched rows")
    add(
        "--export",
        type=Path,
        default=None,
        metavar="DIR",
        help="write the recorded QPs (qpsolvers Problem files, reference solutions, testset.json) "
        "into DIR and stop (no measurement); qpbenchmark runs them through benchmarks/rnnctl_qps.py",
    )
    add(
        "--export-every",
        type=int,
        default=1,
        metavar="N",
        help="with --export: keep one counted tick in N",
    )
    add(
        "--batch-steps",
        type=int,
        default=d.batch_steps,
        metavar="N",
        help="measured steps per batched window",
    )


def default_scenarios() -> tuple[str, ...]:
    """The paper's scenarios (planar, iiwa, panda): every shipped one but the ``arm-*`` set,
    which ``make check-robots`` runs in closed loop, and the ``self-*`` self-penetration scenes."""
    from rnnctl.scenario import shipped_scenarios

    return tuple(name for name in shipped_scenarios() if not name.startswith(("arm-", "self-")))


def config_of(args: argparse.Namespace) -> BenchConfig:
    """The :class:`BenchConfig` of parsed options."""
    return BenchConfig(
        scenarios=tuple(args.scenarios or default_scenarios()),
        solvers=tuple(args.solvers or default_solvers()),
        settings=args.settings,
        duration=args.duration,
        window=args.window,
        warmup=args.warmup,
        closed_loop=not args.no_closed_loop,
        fast=not args.no_fast,
        fast_ticks=args.fast_ticks,
        batch=args.batch,
        batch_steps=args.batch_steps,
        timeout=args.timeout,
    )


def command_of(args: argparse.Namespace) -> str:
    """The ``rnnctl bench`` command line that repeats ``args`` (options that differ from the defaults)."""
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    defaults = vars(parser.parse_args([]))
    words = ["rnnctl", "bench"]
    for key, value in vars(args).items():
        if key not in defaults or value == defaults[key]:
            continue
        flag = "--" + key.replace("_", "-")
        if value is True:
            words.append(flag)
        elif isinstance(value, list):
            words += [flag, *map(str, value)]
        else:
            words += [flag, f"{value:g}" if isinstance(value, float) else str(value)]
    return shlex.join(words)


def run(args: argparse.Namespace) -> int:
    """Run the benchmark of ``args``; 0 on success.

    Raises:
        RnnctlError: Bad options (checked before anything runs).
    """
    from tqdm import tqdm

    from rnnctl.atomic import check_writable_folder
    from rnnctl.bench.report import write_report
    from rnnctl.bench.runner import run_benchmark

    config = config_of(args)
    if args.export is not None:
        return export(args, config)
    config.check()
    out = check_writable_folder(Path(args.out))  # a bad --out: one line, before any work
    csv_path = out / "results.csv"
    command = command_of(args)
    with tqdm(total=len(config.scenarios), desc="bench", unit="scenario", file=sys.stderr) as bar:
        run_benchmark(
            config, csv_path, command, lambda msg: bar.set_postfix_str(msg, refresh=True), bar.update
        )
    report = write_report(csv_path, out / "report.md")
    print(f"wrote {csv_path} and {report}")
    return 0


def export(args: argparse.Namespace, config: BenchConfig) -> int:
    """``rnnctl bench --export DIR``: write the test set (:mod:`rnnctl.bench.export`); 0 on success."""
    from tqdm import tqdm

    from rnnctl.bench.export import check_export_target, export_testset
    from rnnctl.exceptions import InvalidInput

    if not (isinstance(args.export_every, int) and args.export_every >= 1):
        raise InvalidInput(f"--export-every must be an integer >= 1, got {args.export_every!r}")
    config.check()
    check_export_target(args.export)  # a bad DIR: one line, before any work
    with tqdm(total=len(config.scenarios), desc="export", unit="scenario", file=sys.stderr) as bar:
        listed = export_testset(config, args.export, args.export_every, lambda m: bar.set_postfix_str(m))
        bar.update(bar.total)
    infeasible = sum(not e.feasible for e in listed)
    print(f"wrote {len(listed)} problems ({infeasible} with QP (11) infeasible) into {args.export}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m rnnctl.bench.cli …``: errors as one line on stderr, exit code 2."""
    parser = argparse.ArgumentParser(prog="rnnctl bench", description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except RnnctlError as exc:
        print(f"rnnctl: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
