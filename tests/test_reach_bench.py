"""The reaching benchmark (issue 18): problems, the sweep's runner and table (resumption), the
report, the CLI's bad input, problems as scenario files."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

pytest.importorskip("dask.distributed")
pytest.importorskip("ompl")

from rnnctl.cli import main  # noqa: E402
from rnnctl.planning.validity import StateChecker, base_clearance, robot_srdf  # noqa: E402
from rnnctl.reach.bench import SCHEMA, make_problem, reach_table, run_benchmark  # noqa: E402
from rnnctl.reach.report import wilson, write_report  # noqa: E402
from rnnctl.reach.scene_file import problem_to_toml, write_problem  # noqa: E402
from rnnctl.reach.scenes import spec_for  # noqa: E402
from rnnctl.scenario import load_scenario  # noqa: E402
from rnnctl.sweep.runner import Task  # noqa: E402
from rnnctl.sweep.scenes import cached_robot  # noqa: E402
from rnnctl.sweep.table import key_of  # noqa: E402


def test_problems_are_reproducible_valid_and_scenario_files(tmp_path):
    problem = make_problem("panda", 1, 10.0)
    assert problem_to_toml(problem) == problem_to_toml(make_problem("panda", 1, 10.0))
    robot, spec = cached_robot("panda"), spec_for("panda")
    d = spec.safety_distance
    checker = StateChecker(robot, problem.obstacles, d, spec.slack, robot_srdf("panda"))
    start = robot.configuration(problem.q0)
    assert checker.valid(start) and base_clearance(robot, problem.obstacles) >= d + spec.base_clearance
    assert 12 <= len(problem.obstacles) <= 30 and "-counter-" in problem.name  # seed 1: the second kind
    goal = robot.kinematics(start)
    assert np.linalg.norm(goal.frame_position - problem.target.point) >= spec.min_travel
    back = load_scenario(write_problem(problem, tmp_path / "p.toml"))
    assert back.reach == problem.reach and back.task == "pose" and back.duration == problem.duration
    np.testing.assert_allclose(back.target.orientation, problem.target.orientation, atol=1e-15)
    assert [o.center.tolist() for o in back.obstacles] == [o.center.tolist() for o in problem.obstacles]


def test_wilson_interval():
    lo, hi = wilson(95, 100)
    assert lo == pytest.approx(0.8882, abs=1e-4) and hi == pytest.approx(0.9785, abs=1e-4)
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0 and wilson(0, 0) == (0.0, 0.0)


@pytest.fixture(scope="module")
def cluster():
    """One local Dask cluster (a worker process) for the runs of this module."""
    from dask.distributed import LocalCluster

    from rnnctl.sweep.runner import WORKER_ENV

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, env=dict(WORKER_ENV),
                      host="127.0.0.1", dashboard_address=None) as c:  # fmt: skip
        yield c.scheduler_address


def test_the_benchmark_resumes_like_the_sweep_and_reports_from_its_rows(tmp_path, cluster):
    out = tmp_path / "reach"
    tasks = [Task(m, "panda", 1, 1.0) for m in ("rnn", "apf", "neo")]  # seed 1: a counter problem
    # (neo is a skipped row where this build has no such method: a row all the same)
    first = run_benchmark(tasks, out, scheduler=cluster, chunk=1)
    table = reach_table(out)
    assert first["ran"] == 3 and len(table.files()) == 3 and table.duplicates() == 0
    rows = {key_of(r): r for r in table.rows().to_pylist()}
    assert set(rows) == {t.key for t in tasks}
    for method in ("rnn", "apf"):
        row = rows[(method, "panda", 1, 1.0)]
        assert row["status"] == "ok" and row["outcome"] in ("success", "collision", "stuck", "timeout")
        assert row["kind"] == "counter" and row["cuboids"] >= 12 and row["ended_at_s"] <= 1.0
    # A run whose chunk never reached the disk (killed): the rerun runs it, and only it.
    lost = table.files()[1]
    key = key_of(pq.read_table(lost, schema=SCHEMA).to_pylist()[0])
    lost.unlink()
    again = run_benchmark(tasks, out, scheduler=cluster, chunk=1)
    assert again["ran"] == 1 and again["skipped"] == 2
    assert table.duplicates() == 0 and {key_of(r) for r in table.rows().to_pylist()} == {t.key for t in tasks}
    assert key in table.finished()
    assert run_benchmark(tasks, out, scheduler=cluster, chunk=1)["ran"] == 0
    report = write_report(out).read_text()
    assert "| rnn | 1 |" in report and "| apf | 1 |" in report and "## panda" in report
    assert (out / "reach.csv").read_text().startswith("robot,method,runs")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--methods", "rnn,nope"], "unknown 'nope'"),
        (["--robots", "panda=0"], "--robots must be NAME=COUNT pairs"),
        (["--robots", "nosuch=2"], "robot 'nosuch'"),
        (["--time-limit", "0"], "--time-limit must be in (0, 600]"),
        (["--report"], "no reach results in"),
    ],
)
def test_bad_reach_input_is_one_line_and_exit_2(argv, message, tmp_path, capsys):
    assert main(["reach", *argv, "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
