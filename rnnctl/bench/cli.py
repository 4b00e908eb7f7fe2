"""``rnnctl bench``: run the benchmark, write ``results.csv``, ``report.md`` and the plot.

Wired into ``rnnctl`` by :mod:`rnnctl.cli` through :func:`add_arguments` and :func:`run`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rnnctl.exceptions import RnnctlError

DEFAULT_OUT = Path("benchmarks/results")


def default_solvers() -> list[str]:
    """rnn, osqp, proxqp, then every other installed qpsolvers backend."""
    import qpsolvers

    others = sorted(s for s in qpsolvers.available_solvers if s not in ("osqp", "proxqp"))
    return ["rnn", "osqp", "proxqp", *others]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``rnnctl bench``."""
    parser.add_argument(
        "--scenarios", nargs="+", metavar="NAME", help="scenario names or files (default: all shipped)"
    )
    parser.add_argument(
        "--solvers",
        nargs="+",
        metavar="NAME",
        help="rnn and/or QP solvers (default: rnn, osqp, proxqp and every other installed backend)",
    )
    parser.add_argument(
        "--settings",
        choices=("default", "high"),
        default="high",
        help="accuracy preset of the QP solvers (default: high)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        help=f"output folder for results.csv, report.md and the plot (default: {DEFAULT_OUT})",
    )
    parser.add_argument("--duration", type=float, default=None, help="override the scenarios' duration [s]")
    parser.add_argument("--window", type=int, default=1000, help="ticks per same-QP window (default 1000)")
    parser.add_argument("--windows", type=int, default=2, help="same-QP windows per scenario (default 2)")
    parser.add_argument("--no-closed-loop", action="store_true", help="skip the closed-loop runs")
    parser.add_argument("--no-fast", action="store_true", help="skip the fast-tick and batched rows")
    parser.add_argument(
        "--batch", type=int, default=1000, help="arms of the batched fast controller (default 1000)"
    )
    parser.add_argument("--timeout", type=float, default=300.0, help="budget per scenario and solver [s]")


def run(args: argparse.Namespace) -> int:
    """Run the benchmark described by ``args``; 0 on success, 2 on bad input."""
    from tqdm import tqdm

    from rnnctl.bench.report import write_report
    from rnnctl.bench.runner import BenchConfig, run_benchmark
    from rnnctl.scenario import shipped_scenarios
    from rnnctl.solvers import available_solvers

    scenarios = args.scenarios or list(shipped_scenarios())
    solvers = args.solvers or default_solvers()
    known = set(available_solvers())
    bad = [s for s in solvers if s not in known]
    if bad:
        print(
            f"rnnctl bench: unknown solver(s) {', '.join(bad)}; available: {', '.join(sorted(known))}",
            file=sys.stderr,
        )
        return 2
    if args.window < 1 or args.windows < 1 or args.batch < 1:
        print("rnnctl bench: --window, --windows and --batch must be >= 1", file=sys.stderr)
        return 2
    config = BenchConfig(
        scenarios=scenarios,
        solvers=solvers,
        settings=args.settings,
        duration=args.duration,
        window=args.window,
        windows=args.windows,
        closed_loop=not args.no_closed_loop,
        fast=not args.no_fast,
        batch=args.batch,
        timeout=args.timeout,
    )
    out = Path(args.out)
    csv_path = out / "results.csv"
    try:
        with tqdm(total=len(scenarios), desc="bench", unit="scenario", file=sys.stderr) as bar:
            run_benchmark(
                config,
                csv_path,
                progress=lambda msg: bar.set_postfix_str(msg, refresh=True),
                advance=bar.update,
            )
        report = write_report(
            csv_path, out / "report.md", command=" ".join(["rnnctl", "bench", *_argv(args)])
        )
    except RnnctlError as exc:
        print(f"rnnctl bench: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {csv_path} and {report}")
    return 0


def _argv(args: argparse.Namespace) -> list[str]:
    out = []
    if args.scenarios:
        out += ["--scenarios", *args.scenarios]
    if args.solvers:
        out += ["--solvers", *args.solvers]
    out += ["--settings", args.settings, "--out", str(args.out)]
    if args.duration is not None:
        out += ["--duration", f"{args.duration:g}"]
    if args.window != 1000:
        out += ["--window", str(args.window)]
    if args.windows != 2:
        out += ["--windows", str(args.windows)]
    if args.no_closed_loop:
        out.append("--no-closed-loop")
    if args.no_fast:
        out.append("--no-fast")
    if args.batch != 1000:
        out += ["--batch", str(args.batch)]
    if args.timeout != 300.0:
        out += ["--timeout", f"{args.timeout:g}"]
    return out


def main(argv: list[str] | None = None) -> int:
    """Standalone entry: ``python -m rnnctl.bench.cli …`` (same options as ``rnnctl bench``)."""
    parser = argparse.ArgumentParser(prog="rnnctl bench", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
