"""The benchmark: every row kind from a small run, grading that a wrong solver fails, the CLI.

No timing is asserted (the machine is shared): only structure, accuracy and the rules
that turn measurements into rows and bars.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import qpsolvers

from rnnctl import cli as rnnctl_cli
from rnnctl.bench import BenchConfig, BenchmarkError, read_csv, run_benchmark, write_csv
from rnnctl.bench import runner as runner_module
from rnnctl.bench.adapters import Adapter, DAQPRaw, Outcome, RNNStep, RNNUpdate
from rnnctl.bench.config import shortened
from rnnctl.bench.grading import grade, lift, residuals
from rnnctl.bench.report import render, write_report
from rnnctl.bench.rows import BatchedRow, ClosedLoopRow, MetaRow, SequenceRow, TickRow
from rnnctl.bench.sequences import sequence_row
from rnnctl.bench.stats import percentile, shifted_geometric_mean, worst
from rnnctl.bench.testset import record
from rnnctl.scenario import load_scenario
from rnnctl.solvers.base import live_rows
from rnnctl.solvers.softening import softened_problem

SCENARIO = "single-obstacle"


@pytest.fixture(scope="module")
def recording():
    """single-obstacle, 1.2 s: a start-up window (all infeasible) and a steady one (all feasible)."""
    return record(shortened(load_scenario(SCENARIO), 1.2), 120, 10)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    config = BenchConfig(
        scenarios=(SCENARIO,),
        solvers=("rnn", "daqp", "proxqp"),
        duration=1.2,
        window=120,
        warmup=10,
        fast_ticks=200,
        batch=4,
        batch_steps=5,
        batch_steady_from=0.02,
        timeout=120.0,
    )
    rows = run_benchmark(config, out / "results.csv", command="rnnctl bench (test)")
    return out, rows


def _one(rows, cls, **labels):
    found = [r for r in rows if isinstance(r, cls) and all(getattr(r, k) == v for k, v in labels.items())]
    assert len(found) == 1, (cls.__name__, labels, len(found))
    return found[0]


# -- the test set and its reference ------------------------------------------------------------


def test_sequences_are_the_closed_loop_qps(recording):
    """The QPs rebuilt at the recorded (q, t) are the closed loop's: DAQP on them gives the command."""
    log = recording.result.trajectory
    assert [s.window for s in recording.sequences] == ["startup", "steady"]
    for seq in recording.sequences:
        assert len(seq.counted) == 120 and seq.warmup == 10
        for tick in seq.ticks:
            np.testing.assert_allclose(tick.reference.x_star, log.qdot[tick.tick], atol=1e-12)
    startup, steady = recording.sequences
    assert not any(t.reference.feasible for t in startup.counted)
    assert all(t.reference.feasible for t in steady.counted)


@pytest.mark.filterwarnings("ignore")  # Clarabel: sparse conversion, "AlmostSolved" on the softened QP
def test_reference_agrees_with_another_exact_solver(recording):
    """θ̇* (DAQP) against Clarabel at tight tolerances, on (11) or the softened QP as the tick needs."""
    for seq in recording.sequences:
        errors = []
        for tick in seq.counted:
            live, _ = live_rows(tick.problem)  # an interior-point method wants no unused row slot
            p = live if tick.reference.feasible else softened_problem(live)
            sol = qpsolvers.solve_problem(p, "clarabel", tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
            errors.append(np.max(np.abs(sol.x[: tick.problem.P.shape[0]] - tick.reference.x_star)))
        assert percentile(errors, 95) <= 1e-8 and max(errors) <= 1e-6, (seq.name, max(errors))
        assert max(errors) > 0.0  # two different solvers: not a self-comparison


def test_reference_satisfies_kkt(recording):
    for tick in recording.sequences[1].counted:
        r = residuals(tick.problem, tick.reference.x_star)
        assert r.primal <= 1e-9 and r.dual <= 1e-9 and r.gap <= 1e-9, r


# -- grading fails wrong answers ---------------------------------------------------------------


def _null_space_step(problem, x, size):
    """x moved by ``size`` along a direction that keeps Aθ̇ = b (and stays inside the box)."""
    _, _, vt = np.linalg.svd(problem.A)
    v = vt[-1] / np.max(np.abs(vt[-1]))
    return np.clip(x + size * v, problem.lb, problem.ub)


def test_grading_fails_a_perturbed_output(recording):
    """A feasible but non-optimal θ̇ has a large dual residual; one that breaks (11b) a large primal one."""
    for tick in recording.sequences[1].counted[::20]:
        ref = tick.reference
        exact = grade(tick.problem, tick.soft, ref, ref.x_star)
        assert exact.error == 0.0 and exact.residuals.dual <= 1e-9
        moved = grade(tick.problem, tick.soft, ref, _null_space_step(tick.problem, ref.x_star, 1e-3))
        assert moved.error >= 1e-4 and moved.residuals.dual >= 1e-5, moved
        off = ref.x_star + np.r_[1e-3, np.zeros(ref.x_star.size - 1)]
        assert grade(tick.problem, tick.soft, ref, off).residuals.primal >= 1e-4


def test_grading_fails_a_perturbed_rnn_output(recording):
    """The RNN's own output passes; the same output moved in the null space of J does not."""
    adapter = RNNUpdate(recording.scenario.control_problem(recording.result.robot), *_rnn(recording))
    for seq in recording.sequences:
        adapter.reset()
        for i, tick in enumerate(seq.ticks):
            adapter.prepare(tick.problem)
            adapter.solve(tick.problem)
            x = adapter.outcome().x
            if i >= seq.warmup and tick.reference.feasible:
                assert residuals(tick.problem, x).dual <= 1e-9
                assert residuals(tick.problem, _null_space_step(tick.problem, x, 1e-3)).dual >= 1e-5
            if i >= seq.warmup and not tick.reference.feasible:
                lifted = lift(tick.problem, x)
                assert residuals(tick.soft, lifted).primal <= 1e-12  # slacks implied by θ̇ meet the rows


class _Perturbed(Adapter):
    """DAQP raw with 1e-3 rad/s added to the first joint: a wrong solver."""

    solver, mode = "perturbed", "raw"

    def __init__(self):
        self.inner = DAQPRaw()

    def prepare(self, problem):
        self.inner.prepare(problem)

    def solve(self, problem):
        self.inner.solve(problem)

    def outcome(self):
        o = self.inner.outcome()
        return Outcome(o.x + np.r_[1e-3, np.zeros(o.x.size - 1)], o.found, o.infeasible, 0)

    def describe(self):
        return {"name": "perturbed"}


def test_daqp_agrees_with_quadprog_and_a_wrong_solver_shows_a_large_error(recording):
    """DAQP (the bench's exact reference) against a different exact solver, quadprog's dual
    active set (Goldfarb-Idnani), on every recorded QP: the same θ̇* where (11) is feasible,
    the same verdict where it is not; then a solver 1e-3 off is graded as 1e-3 off."""
    daqp_raw, feasible, infeasible = DAQPRaw(), 0, 0
    for seq in recording.sequences:
        for tick in seq.ticks:
            daqp_raw.prepare(tick.problem)
            daqp_raw.solve(tick.problem)
            other = qpsolvers.solve_problem(tick.problem, "quadprog")
            if daqp_raw.outcome().infeasible:
                infeasible += 1
                assert not other.found, f"tick {tick.tick}: quadprog solves the QP DAQP calls infeasible"
            else:
                feasible += 1
                assert other.found, f"tick {tick.tick}: quadprog finds no solution"
                np.testing.assert_allclose(daqp_raw.outcome().x, other.x, rtol=0, atol=1e-7)
    assert feasible and infeasible  # both windows are graded
    good = sequence_row(DAQPRaw(), recording.sequences, 60.0)
    bad = sequence_row(_Perturbed(), recording.sequences, 60.0)
    assert good.primal_residual_max <= 1e-12
    assert bad.error_p50 == pytest.approx(1e-3, rel=1e-6) and bad.primal_residual_max >= 1e-4
    assert bad.soft_dual_residual_max >= 1.0  # w1 = 1e6 on a 1e-3 tracking slack


def _rnn(recording):
    sc = recording.scenario
    return sc.solver_spec("rnn").rnn_settings(), sc.control_dt


def test_rnn_update_is_rnn_step(recording):
    """The compiled update and the public RNN.step advance the same network the same way."""
    problem = recording.scenario.control_problem(recording.result.robot)
    a, b = RNNUpdate(problem, *_rnn(recording)), RNNStep(*_rnn(recording))
    for tick in recording.sequences[0].ticks:
        for adapter in (a, b):
            adapter.prepare(tick.problem)
            adapter.solve(tick.problem)
        np.testing.assert_allclose(a.outcome().x, b.outcome().x, rtol=0, atol=1e-12)
        assert a.outcome().iterations == b.outcome().iterations


# -- a small run: every row kind -----------------------------------------------------------------


def test_every_row_kind_is_written_and_read_back(small_run):
    out, rows = small_run
    on_disk = read_csv(out / "results.csv")
    assert len(on_disk) == len(rows)
    write_csv(on_disk, out / "again.csv")
    assert (out / "again.csv").read_text() == (out / "results.csv").read_text()
    kinds = {r.kind for r in on_disk}
    assert kinds == {"meta", "testset", "sequence", "tick", "batched", "closed-loop"}
    adapters = {(r.solver, r.mode) for r in on_disk if isinstance(r, SequenceRow)}
    assert adapters == {
        ("rnn", "update"),
        ("rnn", "step"),
        ("daqp", "step"),
        ("daqp", "raw"),
        ("proxqp", "step"),
    }
    assert all(r.found for r in on_disk), [r.message for r in on_disk if not r.found]
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]


def test_sequence_rows(small_run):
    _, rows = small_run
    for r in (r for r in rows if isinstance(r, SequenceRow)):
        assert (
            r.ticks == 240 and r.feasible_ticks == 120 and r.infeasible_ticks == 120 and r.success_rate == 1.0
        )
        assert 0 < r.time_p50_us <= r.time_p95_us <= r.time_p99_us <= r.time_max_us < math.inf
        assert r.box_violation_max <= 1e-9
    rnn = _one(rows, SequenceRow, solver="rnn", mode="update")
    leak = max(r.leak_p95 for r in rows if r.kind == "testset" and r.feasible_ticks)
    # The RNN solves (11) on feasible ticks (its exact phase) and the softened QP on infeasible ones
    # (its leaky phase): it meets θ̇* on both, and on feasible ticks it is the leak away from θ̇_soft*.
    assert rnn.error_infeasible_p95 <= 1e-8 and rnn.error_feasible_p95 <= 1e-8
    assert 0.5 * leak <= rnn.soft_error_p95 <= 1.05 * leak and leak > 1e-7
    assert rnn.primal_residual_max <= 1e-9 and rnn.dual_residual_max <= 1e-9  # (11b) holds on feasible ticks
    proxqp = _one(rows, SequenceRow, solver="proxqp", mode="step")
    assert proxqp.error_max <= 1e-5 and proxqp.error_max > 0.0
    assert _one(rows, SequenceRow, solver="rnn", mode="step").error_max == rnn.error_max


def test_tick_batched_and_closed_loop_rows(small_run):
    _, rows = small_run
    rnn, daqp = _one(rows, TickRow, solver="rnn"), _one(rows, TickRow, solver="daqp")
    for r in (rnn, daqp):
        assert r.ticks == 200 and r.frames == 8
        assert 0 < r.tick_p50_us <= r.tick_p95_us <= r.tick_p99_us and 0 < r.floor_p50_us <= r.floor_p95_us
        assert r.ratio == pytest.approx(r.tick_p50_us / r.bar_us)
        assert 0 < r.kinematics_p50_us < math.inf and 0 < r.assembly_p50_us < math.inf
    assert math.isnan(rnn.step_p50_us) and 0 < daqp.step_p50_us < math.inf
    assert rnn.bar_us == pytest.approx(2 * rnn.floor_p50_us)
    assert daqp.bar_us == pytest.approx(daqp.floor_p50_us + 1.5 * daqp.solve_p50_us)
    assert rnn.infeasible_ticks == daqp.infeasible_ticks == 200  # the first 0.2 s ask too much
    windows = {r.window: r for r in rows if isinstance(r, BatchedRow)}
    assert set(windows) == {"startup", "steady"} and windows["steady"].first_tick == 20
    assert all(0 < r.arm_step_p50_us <= r.arm_step_kin_p50_us for r in windows.values())
    assert all(0 < r.arm_step_cpu_p50_us < math.inf for r in windows.values())
    for solver in ("rnn", "daqp", "proxqp"):
        r = _one(rows, ClosedLoopRow, solver=solver)
        assert r.ticks == 1201 and r.clearance_ok == "met" and r.steady_ok == "n/a" and r.stopped_ticks == 0
        assert r.infeasible_ticks > 800 and r.clipped_ticks == 0


def test_report_from_the_csv_alone(small_run):
    out, _ = small_run
    md = write_report(out / "results.csv", out / "report.md").read_text()
    for text in (
        "## Headline",
        "## Targets missed",
        "## Test set",
        "## Full control tick",
        "## Batched",
        "## Closed loop",
        "w1·μ1 = 1, w2·μ2 = 1: the two agree",
        "daqp 0.",
        "cores",
    ):
        assert text in md, text
    assert (out / "report-time-accuracy.png").stat().st_size > 10_000


def test_report_says_when_softening_and_leaks_disagree(small_run):
    _, rows = small_run
    rows = [
        replace(r, value="1e-5") if isinstance(r, MetaRow) and r.key == "rnn:tracking_leak" else r
        for r in rows
    ]
    assert "DISAGREE" in render(rows)


# -- failures are rows, bad options are errors ----------------------------------------------------


class _Raising(Adapter):
    solver, mode = "broken", "raw"

    def solve(self, problem):
        raise RuntimeError("solver exploded")

    def outcome(self):
        raise AssertionError("not reached")

    def describe(self):
        return {}


def test_a_failing_adapter_is_a_row(tmp_path, monkeypatch):
    monkeypatch.setattr(runner_module, "make_adapters", lambda *a: [_Raising()])
    config = BenchConfig(
        (SCENARIO,), ("rnn",), duration=0.1, window=20, warmup=2, closed_loop=False, fast=False
    )
    rows = run_benchmark(config, tmp_path / "r.csv")
    bad = _one(read_csv(tmp_path / "r.csv"), SequenceRow, solver="broken")
    assert not bad.found and bad.time_p50_us == math.inf and bad.error_max == math.inf
    assert bad.success_rate == 0.0 and bad.message.startswith("RuntimeError: solver exploded")
    assert any(isinstance(r, MetaRow) and r.key == "finished" for r in rows)
    md = write_report(tmp_path / "r.csv", tmp_path / "report.md").read_text()  # no tick rows: still a report
    assert "failed: sequence single-obstacle broken raw: RuntimeError: solver exploded" in md


def test_the_budget_is_enforced(recording):
    with pytest.raises(BenchmarkError, match="time-out"):
        sequence_row(DAQPRaw(), recording.sequences, 1e-9)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--scenarios", "no-such-scenario"], "unknown scenario 'no-such-scenario'"),
        (["--duration", "0"], "--duration must be a positive"),
        (["--duration", "-2"], "--duration must be a positive"),
        (["--solvers", "nope"], "unknown solver(s) nope"),
        (["--window", "0"], "--window must be an integer >= 1"),
    ],
)
def test_cli_rejects_bad_options_before_running(tmp_path, capsys, argv, message):
    code = rnnctl_cli.main(["bench", "--out", str(tmp_path / "out"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("rnnctl: error: ") and message in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_read_csv_rejects_other_files(tmp_path):
    (tmp_path / "x.csv").write_text("kind,scenario\nnonsense,a\n")
    with pytest.raises(BenchmarkError, match="unknown row kind"):
        read_csv(tmp_path / "x.csv")


def test_statistics():
    assert shifted_geometric_mean([10.0, 10.0]) == pytest.approx(10.0)
    assert shifted_geometric_mean([0.0, 30.0]) == pytest.approx(10.0)
    assert shifted_geometric_mean([1.0, math.inf]) == math.inf
    x = np.random.default_rng(0).random(57)
    assert percentile(x, 95) == pytest.approx(np.percentile(x, 95))
    assert percentile([1.0, 2.0, math.inf], 50) == 2.0 and percentile([1.0, 2.0, math.inf], 95) == math.inf
    assert math.isnan(percentile([], 50))
    assert worst([1.0, math.nan, 3.0]) == 3.0 and worst([1.0, math.inf]) == math.inf and math.isnan(worst([]))
