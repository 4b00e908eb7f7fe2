"""Command line: ``rnnctl list``, ``rnnctl simulate``, ``rnnctl bench``.

Every failure prints exactly one line on stderr, never a traceback, and sets the exit code:

- 0: success.
- 2: bad input — unknown scenario, robot or solver, a malformed file or value
  (``rnnctl: error: FILE: [key] what``), an unusable ``--out`` (``rnnctl: error: --out DIR:
  what``), a run too large to hold, an OS error reading or writing, out of memory.
- 3: ``simulate --fail-on-violation`` and a safety or limit bar failed (the results are
  written first; ``rnnctl: violation: …`` names the bar).
- 130: interrupted by Ctrl-C (``rnnctl: interrupted``); nothing of the run is left behind.
- 1: an internal error — an exception rnnctl does not expect, i.e. a bug or a check that
  is missing: one line ``rnnctl: internal error: …`` with where it happened. Set
  ``RNNCTL_TRACEBACK=1`` to get the traceback as well.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback
from collections.abc import Callable
from pathlib import Path

from rnnctl.atomic import slug
from rnnctl.exceptions import OutputError, RnnctlError
from rnnctl.viz import cli as viz_cli

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_VIOLATION, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
TRACEBACK_ENV = "RNNCTL_TRACEBACK"


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.missing: dict[str, Callable[[list[str]], int]] = {}  # commands whose extra is absent

    def error(self, message: str):  # argparse's own errors: one line, exit 2
        self.exit(EXIT_BAD_INPUT, f"rnnctl: error: {_one_line(message)}\n")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _say(line: str) -> None:
    try:
        print(_one_line(line), file=sys.stderr, flush=True)
    except (OSError, ValueError):  # stderr closed: the exit code still tells
        pass


def _interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` is, or was caused by, a Ctrl-C.

    A SIGINT that arrives while numba-compiled code runs surfaces as ``SystemError: …
    returned a result with an exception set``, chained to the KeyboardInterrupt.
    """
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _internal(exc: BaseException) -> int:
    frames = traceback.extract_tb(exc.__traceback__)
    ours = [f for f in frames if "rnnctl" in f.filename] or frames
    where = f" (at {Path(ours[-1].filename).name}:{ours[-1].lineno})" if ours else ""
    if os.environ.get(TRACEBACK_ENV):
        traceback.print_exception(exc)
    _say(
        f"rnnctl: internal error: {type(exc).__name__}: {exc}{where}; this is a bug in rnnctl, please "
        f"report it with the command and the scenario file ({TRACEBACK_ENV}=1 prints the traceback)"
    )
    return EXIT_INTERNAL


def guarded(command: Callable[[], int]) -> int:
    """Run ``command`` and turn every failure into one stderr line and an exit code."""
    try:
        return int(command() or 0)
    except KeyboardInterrupt:
        _say("rnnctl: interrupted")
        return EXIT_INTERRUPTED
    except OutputError as exc:
        _say(f"rnnctl: error: --out {exc}")
    except RnnctlError as exc:
        _say(f"rnnctl: error: {exc}")
    except MemoryError as exc:
        _say(f"rnnctl: error: out of memory ({exc or 'allocation failed'}); shorten the run")
    except OSError as exc:
        name = f"{exc.filename}: " if exc.filename else ""
        _say(f"rnnctl: error: {name}{exc.strerror or exc}")
    except Exception as exc:
        if _interrupted(exc):
            _say("rnnctl: interrupted")
            return EXIT_INTERRUPTED
        return _internal(exc)
    return EXIT_BAD_INPUT


def default_out(name: str, solver: str, avoidance: bool = True, self_collision: bool = True) -> Path:
    """``out/NAME-SOLVER`` (``-noavoid`` appended without avoidance, ``-noself`` without
    self-collision rows), NAME slugged."""
    tail = ("" if avoidance else "-noavoid") + ("" if self_collision else "-noself")
    return Path("out") / f"{slug(name)}-{slug(solver)}{tail}"


def _f(value, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


def _summary(m) -> str:
    """The few lines ``simulate`` prints about a run's :class:`~rnnctl.sim.Metrics`."""
    return "\n".join(
        [
            f"{m.scenario} [{m.solver}{'' if m.avoidance else ', no avoidance'}]: {m.ticks} ticks in "
            f"{m.wall_time_s:.2f} s wall (+ {m.compile_time_s:.2f} s warm-up)",
            f"  min clearance {_f(m.min_clearance_m, '.4f')} m at t = {_f(m.min_clearance_time_s, '.3f')} s "
            f"(d = {m.safety_distance_m} m)",
            f"  min self clearance {_f(m.min_self_clearance_m, '.4f')} m"
            f"{' (' + ' / '.join(m.min_self_clearance_pair) + ')' if m.min_self_clearance_pair else ''}"
            f"{'' if m.self_collision else ' (no self-collision rows)'}"
            f", unavoidable ticks {m.unavoidable_ticks}",
            f"  tracking error final {m.tracking_error_final_m:.2e} m, steady max "
            f"(t >= {m.steady_after_s:g} s) {_f(m.tracking_error_steady_max_m, '.2e')} m",
            f"  infeasible ticks {m.infeasible_ticks}, stopped {m.stopped_ticks}, joint-limit violation "
            f"{m.max_joint_limit_violation_rad:.1e} rad, velocity violation "
            f"{m.max_velocity_limit_violation_rad_s:.1e} rad/s",
        ]
        + (
            [
                f"  reach: {m.reach_outcome}"
                + (f" at t = {m.time_to_reach_s:.3f} s" if m.time_to_reach_s is not None else "")
                + (f", planning {m.planning_time_s:.2f} s" if m.planning_time_s is not None else "")
            ]
            if m.reach_outcome is not None
            else []
        )
    )


def _cmd_list(args) -> int:
    from rnnctl.robot.loading import shipped_robots
    from rnnctl.scenario import load_scenario, shipped_scenarios
    from rnnctl.solvers import available_solvers

    print("scenarios:")
    for name in shipped_scenarios():
        try:
            desc = load_scenario(name).description
        except RnnctlError as exc:
            desc = f"(broken: {_one_line(str(exc))})"
        print(f"  {name:20s} {desc}")
    print("robots:  " + ", ".join(shipped_robots()))
    print("solvers: " + ", ".join(available_solvers()))
    return EXIT_OK


def _cmd_simulate(args) -> int:
    from rnnctl.scenario import load_scenario
    from rnnctl.sim import simulate
    from rnnctl.sim.run_folder import open_run_folder, write_run_files

    scenario = load_scenario(args.scenario)
    scenario = scenario.with_overrides(
        duration=args.duration,
        avoidance=False if args.no_avoidance else None,
        self_collision=False if args.no_self_collision else None,
    )
    controller = None
    if args.solver in table1_methods():  # a Table-1 method that is not a QP solver (pink, neo, apf, …)
        from rnnctl.methods import make_controller

        controller = make_controller(args.solver, scenario.control_problem(), scenario.control_dt)
    out = (
        Path(args.out)
        if args.out is not None
        else default_out(scenario.name, args.solver, not args.no_avoidance, not args.no_self_collision)
    )
    stage = open_run_folder(out)  # --out is checked, and proved writable, before any work
    bar = progress_bar(scenario.name, quiet=args.quiet)
    try:
        if controller is None:
            result = simulate(scenario, args.solver, settings=args.settings, progress=bar)
        else:
            result = simulate(scenario, controller=controller, progress=bar)
        figures = None
        if not args.no_figures:
            from rnnctl.viz.figures import write_figures as figures
        write_run_files(result, stage.path, figures)
        extras = viz_cli.write_extras(args, result, stage.path, announce=False)
        stage.commit()
    finally:
        if bar is not None:
            bar.close()
        stage.abort()  # after a failure or Ctrl-C: nothing of this run is left
    if not args.quiet:
        print(_summary(result.metrics))
        print(f"  results in {out}/", flush=True)
        for path in extras:
            print(f"  wrote {out / path.name}")
    failed = result.metrics.violations() if args.fail_on_violation else []
    if failed:
        _say("rnnctl: violation: " + "; ".join(failed))
        return EXIT_VIOLATION
    return EXIT_OK


class _ProgressBar:
    """``simulate``'s ``progress(tick, ticks)`` callback drawing a tqdm bar on ``stream``."""

    def __init__(self, label: str, stream):
        from tqdm import tqdm

        self._bar = tqdm(total=0, desc=label, unit="tick", unit_scale=True, file=stream, leave=False)

    def __call__(self, tick: int, ticks: int) -> None:
        if self._bar.total != ticks:
            self._bar.reset(total=ticks)
        self._bar.update(tick - self._bar.n)
        if tick == ticks:
            self._bar.refresh()  # the last state is drawn even inside tqdm's minimum interval

    def close(self) -> None:
        self._bar.close()


def progress_bar(label: str, quiet: bool = False, stream=None) -> _ProgressBar | None:
    """A progress bar on ``stream`` (stderr) if it is a terminal and not ``quiet``; else None."""
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    if quiet or isatty is None or not isatty():
        return None
    return _ProgressBar(label, stream)


#: Commands whose modules need an optional extra: (name, module, extra, help).
COMMANDS_WITH_EXTRAS = (
    ("bench", "rnnctl.bench.cli", "extra-solvers", "compare the RNN with QP solvers on the same QPs (11)"),
    ("sweep", "rnnctl.sweep.cli", "sweep", "methods x random scenes on Dask: the quantitative Table 1"),
    ("reach", "rnnctl.reach.cli", "sweep", "reaching in clutter: methods x seeded cuboid problems on Dask"),
)


def _needs_extra(name: str, extra: str, exc: ImportError) -> Callable[[list[str]], int]:
    def run(argv: list[str]) -> int:
        raise RnnctlError(f"`rnnctl {name}` needs the extra: pip install 'rnnctl[{extra}]' ({exc})")

    return run


def table1_methods() -> list[str]:
    """The Table-1 methods (:mod:`rnnctl.methods`) that are not solver names: ``simulate --solver``
    runs them too, so that one scene of a sweep can be rerun with any of its methods."""
    from rnnctl.methods import METHODS
    from rnnctl.solvers import available_solvers

    solvers = set(available_solvers())
    return [m for m in METHODS if m not in solvers]


def build_parser() -> argparse.ArgumentParser:
    """The ``rnnctl`` argument parser."""
    from rnnctl.solvers import available_solvers

    parser = _Parser(prog="rnnctl", description="RNN obstacle-avoidance control of redundant manipulators")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("list", help="list shipped scenarios, robots and solvers")
    p.set_defaults(func=_cmd_list)
    p = sub.add_parser("simulate", help="run a scenario in closed loop and write its results")
    p.add_argument("scenario", metavar="NAME_OR_FILE", help="shipped scenario name or path of a .toml file")
    p.add_argument(
        "--solver",
        default="rnn",
        choices=[*available_solvers(), *table1_methods()],
        help="rnn (default), rnn-paper (the paper's (15) as written), osqp, proxqp, …, or a Table-1 "
        "method of `rnnctl sweep` (zhang-wang, apf, null-space, damper, neo, pink)",
    )
    p.add_argument("--no-avoidance", action="store_true", help="drop the obstacle rows (11d)")
    p.add_argument(
        "--no-self-collision",
        action="store_true",
        help="drop the self-collision rows (the robot's own links)",
    )
    p.add_argument("--duration", type=float, default=None, metavar="S", help="override the duration [s]")
    p.add_argument(
        "--out", default=None, metavar="DIR", help="output folder, replaced whole (default out/NAME-SOLVER)"
    )
    p.add_argument(
        "--settings",
        default="high",
        choices=("default", "high"),
        help="accuracy preset of QP solvers (default: high)",
    )
    p.add_argument("--no-figures", action="store_true", help="write metrics.json and trajectory.npz only")
    p.add_argument(
        "--fail-on-violation",
        action="store_true",
        help="exit 3 if clearance fell below d - 1 mm or a joint-position or velocity limit was exceeded",
    )
    p.add_argument(
        "--quiet",
        action="store_true",
        help="print nothing but errors (no progress bar, no summary); the bar shows only on a terminal",
    )
    viz_cli.add_simulate_arguments(p)
    p.set_defaults(func=_cmd_simulate)
    viz_cli.add_replay_parser(sub)
    for name, module, extra, text in COMMANDS_WITH_EXTRAS:
        p = sub.add_parser(name, help=text)
        try:
            cli = importlib.import_module(module)
        except ImportError as exc:  # the command is listed, and says what to install
            parser.missing[name] = _needs_extra(name, extra, exc)
            continue
        cli.add_arguments(p)
        p.set_defaults(func=cli.run)
    from rnnctl.robot.cli import add_parsers as add_robot_parsers  # rnnctl robots, rnnctl robot NAME

    add_robot_parsers(sub)
    return parser


def _dispatch(argv: list[str] | None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in parser.missing:
        return parser.missing[argv[0]](argv[1:])
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0), or a usage error already printed as one line (2)
        return exc.code if isinstance(exc.code, int) else (EXIT_OK if exc.code is None else EXIT_BAD_INPUT)
    from rnnctl.budget import budget_mode_set

    with budget_mode_set("offline"):  # every command runs offline: results do not depend on the load
        return args.func(args)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``rnnctl`` command; returns the exit code (never raises)."""
    return guarded(lambda: _dispatch(argv))


if __name__ == "__main__":
    raise SystemExit(main())
