"""``rnnctl bench --export``: the exported problems load back, their reference solutions are
optimal by KKT residuals computed from x alone, and qpbenchmark reads the folder."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from rnnctl import cli as rnnctl_cli
from rnnctl.bench.export import load_export
from rnnctl.bench.grading import lift
from rnnctl.solvers.kkt import kkt_residuals
from rnnctl.solvers.softening import softened_problem

#: single-obstacle: its start-up window is infeasible as posed, its steady window feasible.
SCENARIO = "single-obstacle"
#: KKT tolerance of the references: DAQP's own tolerances are 1e-6 (DEVELOPERS.md).
KKT_TOL = 1e-6


@functools.cache
def _export(folder: str) -> int:
    return rnnctl_cli.main(
        [
            "bench",
            "--export",
            folder,
            "--scenarios",
            SCENARIO,
            "--duration",
            "1.2",
            "--window",
            "20",
            "--warmup",
            "5",
            "--export-every",
            "2",
        ]  # fmt: skip
    )


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("export") / "qps"
    assert _export(str(folder)) == 0
    return folder


def _kkt(q, x):
    """KKT residuals of a loaded problem at x: of QP (11) if feasible, else of the softened QP
    at (x, the slacks x implies)."""
    if q.entry.feasible:
        return kkt_residuals(q.problem, x)
    return kkt_residuals(softened_problem(q.problem), lift(q.problem, x))


def test_export_lists_every_counted_tick_with_its_metadata(exported):
    index = json.loads((exported / "testset.json").read_text())
    entries = index["problems"]
    assert len(entries) == 20  # 2 windows × 20 counted ticks, one in 2
    assert {e["window"] for e in entries} == {"startup", "steady"}
    assert all(e["scenario"] == SCENARIO and e["robot"] == "planar4" for e in entries)
    startup = [e for e in entries if e["window"] == "startup"]
    assert [e["tick"] for e in startup] == list(range(5, 25, 2))
    assert not any(e["feasible"] for e in startup) and all(e["feasible"] for e in entries if e not in startup)
    assert all(e["t"] == pytest.approx(e["tick"] * e["control_dt"]) for e in entries)


def test_exported_references_are_optimal_by_kkt_from_x_alone(exported):
    loaded = load_export(exported)
    assert len(loaded) == 20
    for q in loaded:
        assert q.problem.P.shape == (4, 4) and q.problem.A.shape == (2, 4) and q.problem.G.shape == (7, 4)
        k = _kkt(q, q.x_star)
        assert k.worst <= KKT_TOL, (q.entry.name, k.primal, k.dual, k.complementarity)
        if q.entry.feasible:
            assert k.primal <= 1e-9
        else:  # no θ̇ meets (11): θ̇* leaves the tracking equality unmet
            assert kkt_residuals(q.problem, q.x_star).primal > 1e-3
            np.testing.assert_array_equal(q.x_star, q.x_soft)


def test_a_perturbed_reference_fails_the_same_check(exported):
    """The check can fail: θ̇* moved by 1e-3 rad/s along each joint is not optimal."""
    for q in load_export(exported)[::4]:
        for j in range(q.x_star.size):
            x = q.x_star.copy()
            x[j] += 1e-3 if x[j] < q.problem.ub[j] - 1e-3 else -1e-3
            assert _kkt(q, x).worst > 1e-5, (q.entry.name, j)


def test_export_refuses_a_folder_that_is_not_an_export(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("mine")
    code = rnnctl_cli.main(["bench", "--export", str(tmp_path), "--scenarios", SCENARIO])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("rnnctl: error:") and "\n" not in err and "refusing" in err
    assert (tmp_path / "keep.txt").read_text() == "mine"


def test_qpbenchmark_reads_the_export_as_a_test_set(exported):
    pytest.importorskip("qpbenchmark")
    from rnnctl.bench.qpbenchmark_set import RnnctlTestSet

    test_set = RnnctlTestSet(exported)
    problems = list(test_set)
    loaded = load_export(exported)
    assert [p.name for p in problems] == [
        q.entry.name + ("" if q.entry.feasible else "-softened") for q in loaded
    ]
    for p, q in zip(problems, loaded, strict=True):
        if q.entry.feasible:  # QP (11) as exported
            np.testing.assert_array_equal(p.G, q.problem.G)
        else:  # its softened QP, of which θ̇* is the optimum
            assert p.P.shape == (13, 13) and kkt_residuals(p, lift(q.problem, q.x_star)).worst <= KKT_TOL
    assert "10 of them are infeasible" in test_set.description
    assert set(test_set.solver_settings) == {"default", "high_accuracy"} == set(test_set.tolerances)
    assert "daqp" in test_set.solvers and test_set.tolerances["high_accuracy"].runtime == 1.0
