"""rnnctl's recorded QPs (11) as a qpbenchmark ``TestSet``, and a check against rnnctl's bench.

qpbenchmark (``pip install 'rnnctl[qpbenchmark]'``) loads a test set from a Python file
whose class is named after the file; ``benchmarks/rnnctl_qps.py`` is that file
(``class RnnctlQps(RnnctlTestSet)``). The problems are an export of ``rnnctl bench
--export DIR`` (:mod:`rnnctl.bench.export`), read from ``$RNNCTL_QPS`` or the class's
:attr:`RnnctlTestSet.default_folder`::

    rnnctl bench --export benchmarks/qpbenchmark/problems --duration 3 --window 500 --export-every 10
    qpbenchmark benchmarks/rnnctl_qps.py --results-path benchmarks/qpbenchmark/results.csv run --author rnnctl

qpbenchmark then runs every installed solver it knows, cold, on every problem, at its four
settings, and writes ``benchmarks/qpbenchmark/rnnctl_qps.md``. The RNN cannot be offered
to it: qpbenchmark's solvers are qpsolvers backends called by name
(``qpsolvers.solve_problem(problem, solver=name)``), restricted to the names its
``SolverSettings`` knows, and neither list takes a solver from outside.

``python -m rnnctl.bench.qpbenchmark_set RESULTS.csv DIR`` (:func:`compare`) checks that
qpbenchmark's numbers for DAQP and OSQP agree with rnnctl's on the same problems: it
repeats qpbenchmark's own call (its settings, its timer) and grades the x it returns
against θ̇* (rnnctl's grading, multipliers from x alone), and times rnnctl's DAQP raw and
rnnctl's OSQP (cold, one fresh solver per problem) on the same files.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import qpsolvers
from qpbenchmark.problem import Problem
from qpbenchmark.test_set import TestSet

from rnnctl.bench.export import load_export
from rnnctl.solvers.softening import softened_problem

#: Environment variable naming the export folder.
ENV = "RNNCTL_QPS"
#: Time limit of one solve [s] (real-time QPs: far below qpbenchmark's default of 10 s).
RUNTIME = 1.0
#: qpbenchmark's settings kept: its default and its 1e-9 preset (rnnctl's ``default``, ``high``).
SETTINGS = ("default", "high_accuracy")
#: Suffix of the name of a problem given as its softened QP (QP (11) infeasible as posed).
SOFTENED = "-softened"


def benchmark_problem(q) -> tuple[qpsolvers.Problem, str]:
    """The problem qpbenchmark gets for an exported one, and its name: QP (11) itself where it is
    feasible, else its softened QP (:mod:`rnnctl.solvers.softening`, what the controllers solve
    there; θ̇* is its optimum), named ``NAME-softened``."""
    if q.entry.feasible:
        return q.problem, q.entry.name
    return softened_problem(q.problem), q.entry.name + SOFTENED


class RnnctlTestSet(TestSet):
    """The problems of an rnnctl export (``rnnctl bench --export DIR``), one qpbenchmark problem each.

    Args:
        folder: The export; default ``$RNNCTL_QPS``, else :attr:`default_folder`.
    """

    #: Where the problems are when neither ``folder`` nor ``$RNNCTL_QPS`` is given.
    default_folder: Path = Path("benchmarks/qpbenchmark/problems")

    def __init__(self, folder: str | Path | None = None):
        self.folder = Path(folder or os.environ.get(ENV) or self.default_folder)
        self.entries = [q.entry for q in load_export(self.folder)]  # fails early on a bad folder
        super().__init__()

    def define_tolerances(self, runtime: float = RUNTIME) -> None:
        """qpbenchmark's tolerances with a 1 s time limit (:meth:`define_solver_settings` keeps two)."""
        super().define_tolerances(runtime=runtime)

    def define_solver_settings(self) -> None:
        """qpbenchmark's ``default`` and ``high_accuracy`` solver settings (rnnctl's presets)."""
        super().define_solver_settings()  # reads every tolerance set: filter both after it
        self.solver_settings = {k: v for k, v in self.solver_settings.items() if k in SETTINGS}
        self.tolerances = {k: v for k, v in self.tolerances.items() if k in SETTINGS}

    @property
    def title(self) -> str:
        return "rnnctl: QPs (11) of real-time obstacle avoidance for redundant arms"

    @property
    def description(self) -> str:
        scen = sorted({e.scenario for e in self.entries})
        bad = sum(not e.feasible for e in self.entries)

        def span(key: str) -> str:
            values = sorted({getattr(e, key) for e in self.entries})
            return f"{values[0]}" if len(values) == 1 else f"{values[0]}–{values[-1]}"

        return (
            f"{len(self.entries)} QPs recorded from rnnctl closed loops (scenarios: {', '.join(scen)}): "
            "min ½|θ̇|² s.t. J θ̇ = ẋd + k(xd − x), joint-velocity box with joint-limit escape, "
            f"obstacle rows J_o θ̇ ≤ B (Xu, Zhou & Li 2019, QP (11)); {span('n')} variables, "
            f"{span('equalities')} equality and {span('rows')} inequality rows, dense. "
            f"{bad} of them are infeasible as posed (the task asks more than the velocity limits "
            "allow): those are given as the softened QP rnnctl's controllers solve there (names "
            f"ending in `{SOFTENED}`: the tracking and obstacle rows get slacks weighted 1e6 and 1e9, "
            "so they are ill-conditioned). Exported by `rnnctl bench --export`; the reference "
            "solutions are in the export's solutions/ folder."
        )

    @property
    def sparse_only(self) -> bool:
        return False

    def __iter__(self) -> Iterator[Problem]:
        """The problems, read from disk on every pass (no solver sees another's arrays)."""
        for q in load_export(self.folder):
            yield Problem.from_qpsolvers(*benchmark_problem(q))


def compare(results_csv: Path, folder: Path, settings: str = "high_accuracy") -> str:
    """A Markdown table: qpbenchmark's DAQP and OSQP rows against rnnctl's on the same problems.

    Per solver, on the problems as qpbenchmark gets them (:func:`benchmark_problem`), apart on
    the feasible QPs (11) and the softened QPs: qpbenchmark's success rate (its CSV, its
    tolerances) and median runtime; the same call repeated here (qpbenchmark's
    ``time_solve_problem`` with the test set's settings), its x graded against θ̇*; and
    rnnctl's own solve of the same problem: DAQP raw (``daqp.solve`` on prebuilt arrays, the
    benchmark's ``daqp (raw)``) and ``OSQPSolver("high").step`` from a fresh solver on QP (11)
    (its softened fallback where (11) is infeasible).
    """
    import pandas
    from qpbenchmark.utils import time_solve_problem

    from rnnctl.solvers import make_solver
    from rnnctl.solvers.daqp_ import DAQPArrays

    test_set = RnnctlTestSet(folder)
    tol = test_set.tolerances[settings]
    df = pandas.read_csv(results_csv)
    loaded = load_export(Path(folder))
    lines = [
        f"qpbenchmark `{settings}` (primal, dual residual and gap ≤ {tol.primal:g}; failures count at "
        f"its {tol.runtime:g} s limit in its own runtime figures) against rnnctl on the same problems "
        f"of `{folder}`; runtimes are medians over the problems the solver found, in µs; error = "
        "max |x − θ̇*|∞ over them [rad/s].",
        "",
        "| solver | problems | qpbenchmark: success | qpbenchmark: runtime | repeated call: found | "
        "repeated call: error | repeated call: runtime | rnnctl: found | rnnctl: error | "
        "rnnctl: runtime | rnnctl call |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for solver in ("daqp", "osqp"):
        kwargs = test_set.solver_settings[settings][solver]
        for kind, subset in (("QP (11)", True), ("softened", False)):
            group = [q for q in loaded if q.entry.feasible == subset]
            if not group:
                continue
            names = {benchmark_problem(q)[1] for q in group}
            rows = df[(df.solver == solver) & (df.settings == settings) & df.problem.isin(names)]
            ok = rows.found & (rows.primal_residual < tol.primal) & (rows.dual_residual < tol.dual)
            ok &= rows.duality_gap < tol.gap
            again, own = _Tally(), _Tally()
            for q in group:
                problem, name = benchmark_problem(q)
                sol, runtime = time_solve_problem(Problem.from_qpsolvers(problem, name), solver, **kwargs)
                again.add(sol.found and sol.x is not None, sol.x, q.x_star, runtime)
                if solver == "daqp":
                    arrays = DAQPArrays.of(problem)
                    t0 = time_ns()
                    x, flag = arrays.solve()
                    t1 = time_ns()
                    own.add(flag > 0, x, q.x_star, (t1 - t0) * 1e-9)
                else:
                    impl = make_solver("osqp")
                    t0 = time_ns()
                    out = impl.step(q.problem)
                    t1 = time_ns()
                    own.add(bool(out.found) and out.x is not None, out.x, q.x_star, (t1 - t0) * 1e-9)
            found_runtime = rows.runtime[rows.found]
            call = (
                "`daqp.solve`, prebuilt arrays"
                if solver == "daqp"
                else '`OSQPSolver("high").step` on (11), fresh'
            )
            lines.append(
                f"| {solver} | {len(group)} {kind} | {100 * ok.mean():.1f} % | "
                f"{1e6 * found_runtime.median():.1f} | {again.cells()} | {own.cells()} | {call} |"
            )
    return "\n".join(lines) + "\n"


class _Tally:
    """Found count, worst error against θ̇* and runtimes of one solver on a group of problems."""

    def __init__(self):
        self.found, self.total, self.errors, self.times = 0, 0, [], []

    def add(self, found: bool, x, x_star: np.ndarray, runtime: float) -> None:
        self.total += 1
        if found:
            self.found += 1
            n = x_star.size
            self.errors.append(float(np.max(np.abs(np.asarray(x)[:n] - x_star))))
            self.times.append(runtime)

    def cells(self) -> str:
        err = f"{max(self.errors):.1e}" if self.errors else "n/a"
        t = f"{1e6 * np.median(self.times):.1f}" if self.times else "n/a"
        return f"{self.found}/{self.total} | {err} | {t}"


def time_ns() -> int:
    """The benchmark's clock (``time.perf_counter_ns``)."""
    import time

    return time.perf_counter_ns()


def main(argv: list[str] | None = None) -> int:
    """``python -m rnnctl.bench.qpbenchmark_set RESULTS.csv DIR [OUT.md]``: print or write :func:`compare`."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) not in (2, 3):
        usage = "usage: python -m rnnctl.bench.qpbenchmark_set RESULTS.csv EXPORT_DIR [OUT.md]"
        print(usage, file=sys.stderr)
        return 2
    text = compare(Path(args[0]), Path(args[1]))
    if len(args) == 3:
        from rnnctl.atomic import atomic_write

        atomic_write(args[2], text)
    else:
        print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
