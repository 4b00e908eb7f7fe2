"""``rnnctl bench --export DIR``: the recorded QPs (11) as a public test set.

The same recordings as the benchmark (:mod:`rnnctl.bench.testset`: a DAQP closed loop per
scenario, the ``startup`` and ``steady`` windows rebuilt at the recorded (q, t)), written
as one folder, swapped in whole (:class:`rnnctl.atomic.StagedFolder`)::

    DIR/problems/NAME.npz    qpsolvers.Problem.save: P, q, G, h, A, b, lb, ub of QP (11)
    DIR/solutions/NAME.npz   x_star (θ̇*), x_soft (θ̇_soft*), feasible
    DIR/testset.json         per problem: name, scenario, robot, window, tick, t [s],
                             control_dt [s], feasible, n, equalities,
                             rows; and how the set was made

``NAME`` is ``SCENARIO-WINDOW-TICK`` (tick: the closed loop's index, 5 digits). θ̇* is the
benchmark's reference (:func:`rnnctl.bench.grading.reference`): DAQP from no guess on (11)
when it is feasible, on the softened QP (:mod:`rnnctl.solvers.softening`) when it is not —
so on an infeasible problem no solver can meet (11), and θ̇* is what the controller commands.
Only the counted ticks are written (not the warm-up before each window). ``every`` keeps one
tick in that many (a smaller set for a quick run of qpbenchmark).

:mod:`rnnctl.bench.qpbenchmark_set` reads the folder as a qpbenchmark ``TestSet``.
"""

from __future__ import annotations

import datetime
import json
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import qpsolvers

from rnnctl.atomic import StagedFolder
from rnnctl.bench.config import REFERENCE_SOLVER, BenchConfig
from rnnctl.bench.testset import record
from rnnctl.exceptions import InvalidInput

#: File naming the folder as an export (what ``--export`` may replace).
INDEX = "testset.json"


@dataclass(frozen=True)
class ExportedQP:
    """One exported problem, as listed in ``testset.json``.

    Attributes:
        name: ``SCENARIO-WINDOW-TICK``. scenario, robot, window: Where it was recorded.
        tick: Index in the reference closed loop. t: Its time [s]. control_dt: Period [s].
        feasible: Whether QP (11) has a solution (else θ̇* solves the softened QP).
        n: Variables (joints). equalities: Equality rows (tracking (11b)).
        rows: Inequality rows (obstacle rows (11d)).
    """

    name: str
    scenario: str
    robot: str
    window: str
    tick: int
    t: float
    control_dt: float
    feasible: bool
    n: int
    equalities: int
    rows: int


def is_export(folder: Path) -> bool:
    """Whether ``folder`` holds an export (so that ``--export`` may replace it)."""
    return (folder / INDEX).is_file()


def check_export_target(out: Path) -> None:
    """Raise :class:`~rnnctl.exceptions.OutputError` unless ``out`` can receive an export
    (missing, empty or an earlier export, in a writable folder)."""
    StagedFolder(out, replaceable=is_export, what="an rnnctl test-set export").abort()


def export_testset(
    config: BenchConfig, out: Path, every: int = 1, progress: Callable[[str], None] | None = None
) -> list[ExportedQP]:
    """Record ``config``'s scenarios and write their QPs into ``out`` (module docstring).

    Raises:
        InvalidInput: ``every`` < 1. BenchmarkError, UnknownScenario, ScenarioError: bad options.
        OutputError: ``out`` is a file or a non-empty folder that is not an export.
    """
    if not (isinstance(every, int) and not isinstance(every, bool) and every >= 1):
        raise InvalidInput(f"every must be an integer >= 1, got {every!r}")
    pairs = config.check()
    say = progress or (lambda _msg: None)
    listed: list[ExportedQP] = []
    with StagedFolder(out, replaceable=is_export, what="an rnnctl test-set export") as stage:
        problems, solutions = stage.path / "problems", stage.path / "solutions"
        problems.mkdir()
        solutions.mkdir()
        for _, scenario in pairs:
            say(f"{scenario.name}: recording")
            rec = record(scenario, config.window, config.warmup)
            for seq in rec.sequences:
                for k, r in enumerate(seq.counted):
                    if k % every:
                        continue
                    name = f"{scenario.name}-{seq.window}-{r.tick:05d}"
                    r.problem.save(str(problems / f"{name}.npz"))
                    np.savez(
                        solutions / f"{name}.npz",
                        x_star=r.reference.x_star,
                        x_soft=r.reference.x_soft,
                        feasible=np.array(r.reference.feasible),
                    )
                    G = r.problem.G
                    listed.append(
                        ExportedQP(
                            name,
                            seq.scenario,
                            seq.robot,
                            seq.window,
                            int(r.tick),
                            float(r.t),
                            float(seq.control_dt),
                            bool(r.reference.feasible),
                            int(r.problem.q.shape[0]),
                            int(r.problem.A.shape[0]),
                            0 if G is None else int(G.shape[0]),
                        )  # fmt: skip
                    )
        index = {
            "what": "QPs (11) recorded from rnnctl closed loops (rnnctl bench --export)",
            "made": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "rnnctl": metadata.version("rnnctl"),
            "reference": f"{REFERENCE_SOLVER} from no guess: QP (11) if feasible, else the softened QP",
            "config": {
                "scenarios": [s.name for _, s in pairs],
                "duration": config.duration,
                "window": config.window,
                "warmup": config.warmup,
                "every": every,
            },  # fmt: skip
            "problems": [vars(e) for e in listed],
        }
        (stage.path / INDEX).write_text(json.dumps(index, indent=1) + "\n")
    return listed


@dataclass(frozen=True)
class LoadedQP:
    """An exported problem read back: its entry, QP (11) and reference solutions."""

    entry: ExportedQP
    problem: qpsolvers.Problem
    x_star: np.ndarray
    x_soft: np.ndarray


def load_export(folder: Path) -> list[LoadedQP]:
    """Every problem of an export, in its listed order.

    Raises:
        InvalidInput: ``folder`` is not an export, or a listed file is missing.
    """
    folder = Path(folder)
    if not is_export(folder):
        raise InvalidInput(f"{folder}: not an rnnctl test-set export (no {INDEX}); run rnnctl bench --export")
    entries = json.loads((folder / INDEX).read_text())["problems"]
    out = []
    for e in entries:
        entry = ExportedQP(**e)
        p, s = folder / "problems" / f"{entry.name}.npz", folder / "solutions" / f"{entry.name}.npz"
        if not (p.is_file() and s.is_file()):
            raise InvalidInput(f"{folder}: {entry.name} is listed but its files are missing")
        with np.load(s) as sol:
            x_star, x_soft = sol["x_star"].copy(), sol["x_soft"].copy()
        out.append(LoadedQP(entry, qpsolvers.Problem.load(str(p)), x_star, x_soft))
    return out
