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
from qpbenchmark.problem import Problem
from qpbenchmark.test_set import TestSet

from rnnctl.bench.export import load_export

#: Environment variable naming the export folder.
ENV = "RNNCTL_QPS"
#: Time limit of one solve [s] (real-time QPs: far below qpbenchmark's default of 10 s).
RUNTIME = 1.0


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
        """qpbenchmark's four tolerance sets, with a 1 s time limit."""
        super().define_tolerances(runtime=runtime)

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
            f"{bad} of them are infeasible as posed (the task asks "
            "more than the velocity limits allow): no solver can succeed on those, and rnnctl's "
            "controllers solve a softened QP there. Exported by `rnnctl bench --export`."
        )

    @property
    def sparse_only(self) -> bool:
        return False

    def __iter__(self) -> Iterator[Problem]:
        """The problems, read from disk on every pass (no solver sees another's arrays)."""
        for q in load_export(self.folder):
            yield Problem.from_qpsolvers(q.problem, q.entry.name)


def compare(results_csv: Path, folder: Path, settings: str = "high_accuracy") -> str:
    """A Markdown table: qpbenchmark's DAQP and OSQP rows against rnnctl's on the same problems.

    Per solver, over the feasible problems: qpbenchmark's success rate (its CSV, its
    tolerances), its median runtime; the same call repeated here (qpbenchmark's
    ``time_solve_problem`` with the test set's settings) and its x graded against θ̇*;
    and rnnctl's own solve of the file: DAQP raw (``daqp.solve`` on prebuilt arrays, as the
    benchmark's ``daqp (raw)`` row) and ``OSQPSolver("high").step`` from a fresh solver.
    """
    import pandas
    from qpbenchmark.utils import time_solve_problem

    from rnnctl.bench.grading import primal_residual
    from rnnctl.solvers import make_solver
    from rnnctl.solvers.daqp_ import DAQPArrays

    test_set = RnnctlTestSet(folder)
    tol = test_set.tolerances[settings]
    df = pandas.read_csv(results_csv)
    loaded = load_export(Path(folder))
    feasible = [q for q in loaded if q.entry.feasible]
    names = {q.entry.name for q in feasible}
    lines = [
        f"qpbenchmark `{settings}` (primal/dual/gap ≤ {tol.primal:g}) against rnnctl on the same "
        f"{len(feasible)} feasible problems of `{folder}` (of {len(loaded)}); times in µs (median).",
        "",
        "| solver | qpbenchmark success | qpbenchmark runtime | repeated call: found | repeated call: "
        "max \\|x − θ̇*\\|∞ | repeated call: runtime | rnnctl: found | rnnctl: max \\|x − θ̇*\\|∞ | "
        "rnnctl: runtime | rnnctl call |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for solver in ("daqp", "osqp"):
        rows = df[(df.solver == solver) & (df.settings == settings) & df.problem.isin(names)]
        ok = rows.found & (rows.primal_residual < tol.primal) & (rows.dual_residual < tol.dual)
        ok &= rows.duality_gap < tol.gap
        kwargs = test_set.solver_settings[settings][solver]
        again_err, again_t, again_found, own_err, own_t, own_found = [], [], 0, [], [], 0
        for q in feasible:
            problem = Problem.from_qpsolvers(q.problem, q.entry.name)
            sol, runtime = time_solve_problem(problem, solver, **kwargs)
            if sol.found and sol.x is not None:
                again_found += 1
                again_err.append(float(np.max(np.abs(sol.x - q.x_star))))
            again_t.append(runtime)
            if solver == "daqp":
                arrays = DAQPArrays.of(q.problem)
                t0 = time_ns()
                x, flag = arrays.solve()
                own_t.append((time_ns() - t0) * 1e-9)
                found = flag > 0 and primal_residual(q.problem, x) <= 1e-6
            else:
                impl = make_solver("osqp")
                t0 = time_ns()
                s = impl.step(q.problem)
                own_t.append((time_ns() - t0) * 1e-9)
                x = s.x
                found = bool(s.found) and not (s.extras or {}).get("infeasible", False)
            if found:
                own_found += 1
                own_err.append(float(np.max(np.abs(np.asarray(x) - q.x_star))))
        call = "`daqp.solve` on prebuilt arrays" if solver == "daqp" else '`OSQPSolver("high").step`, fresh'
        lines.append(
            f"| {solver} | {100 * ok.mean():.1f} % of {len(rows)} | {1e6 * rows.runtime.median():.1f} | "
            f"{again_found}/{len(feasible)} | {max(again_err, default=np.inf):.1e} | "
            f"{1e6 * np.median(again_t):.1f} | {own_found}/{len(feasible)} | "
            f"{max(own_err, default=np.inf):.1e} | {1e6 * np.median(own_t):.1f} | {call} |"
        )
    return "\n".join(lines) + "\n"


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
