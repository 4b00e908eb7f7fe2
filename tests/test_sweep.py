"""The Table-1 sweep: scene generator, results table, Dask runner, resume after SIGKILL, CLI."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dask.distributed")
pytest.importorskip("pyarrow")

from rnnctl.cli import main  # noqa: E402
from rnnctl.scenario import load_scenario  # noqa: E402
from rnnctl.sim.simulator import simulate  # noqa: E402
from rnnctl.sweep import Task, plan, run_method, run_sweep, scenario_to_toml, write_scene  # noqa: E402
from rnnctl.sweep.runner import SweepError, error_row, make_scene  # noqa: E402
from rnnctl.sweep.scenes import (  # noqa: E402
    SceneGenerationError,  # noqa: E402
    cached_robot,
    spec_for,
)
from rnnctl.sweep.table import SCHEMA, TIMING, ResultsTable, key_of  # noqa: E402

BIN = Path(sys.executable).parent / "rnnctl"


@pytest.mark.parametrize("robot", ["planar4", "iiwa14", "panda"])
def test_scenes_are_reproducible_collide_without_avoidance_and_are_scenario_files(robot, tmp_path, capsys):
    scene = make_scene(robot, 3, 5.0)  # the whole horizon: the free run collides within it
    assert scenario_to_toml(scene) == scenario_to_toml(make_scene(robot, 3, 5.0))
    assert scenario_to_toml(scene) != scenario_to_toml(make_scene(robot, 4, 5.0))
    spec, rob = spec_for(robot), cached_robot(robot)
    kin = rob.kinematics(rob.configuration(scene.q0))
    np.testing.assert_allclose(kin.x, scene.target.position(0.0), atol=1e-12)  # q0 is IK at the path start
    start = min(
        float(np.min(o.proximity(kin.points, 0.0).distance - rob.radii[:, None])) for o in scene.obstacles
    )
    assert start >= spec.safety_distance + spec.start_margin
    path = write_scene(scene, tmp_path / "scene.toml")
    back = load_scenario(path)
    assert scenario_to_toml(back).replace(str(path), "") == scenario_to_toml(scene)
    free = main(["simulate", str(path), "--no-avoidance", "--no-figures", "--out", str(tmp_path / "free")])
    assert free == 0
    import json

    metrics = json.loads((tmp_path / "free" / "metrics.json").read_text())
    assert metrics["min_clearance_m"] < spec.contact  # the path without avoidance collides
    assert (
        main(["simulate", str(path), "--solver", "daqp", "--no-figures", "--out", str(tmp_path / "qp")]) == 0
    )
    assert json.loads((tmp_path / "qp" / "metrics.json").read_text())["min_clearance_m"] > 0
    capsys.readouterr()


def test_plan_orders_seed_by_seed_and_spreads_subsets():
    tasks = plan({"planar4": 4, "iiwa14": 2}, ["rnn", "pink"], 5.0, {"pink": 2})
    assert [(t.robot, t.seed, t.method) for t in tasks[:5]] == [
        ("planar4", 0, "rnn"),
        ("planar4", 0, "pink"),
        ("iiwa14", 0, "rnn"),
        ("iiwa14", 0, "pink"),
        ("planar4", 1, "rnn"),
    ]
    pink = [(t.robot, t.seed) for t in tasks if t.method == "pink"]
    assert sorted(pink) == [("iiwa14", 0), ("iiwa14", 1), ("planar4", 0), ("planar4", 1)]
    assert tasks.index(Task("pink", "planar4", 1, 5.0)) > tasks.index(Task("rnn", "planar4", 2, 5.0))
    assert len(tasks) == len(set(tasks)) == 6 + 4


def test_results_table_appends_chunks_and_knows_finished_keys(tmp_path):
    table = ResultsTable(tmp_path)
    assert table.finished() == set() and table.rows().num_rows == 0
    rows = [
        {"method": "rnn", "robot": "planar4", "seed": s, "duration": 5.0, "status": "ok"} for s in range(3)
    ]
    table.append(rows[:2])
    table.append(rows[2:])
    assert len(table.files()) == 2 and not list((tmp_path / "chunks").glob(".*tmp"))
    assert table.finished() == {key_of(r) for r in rows} and table.duplicates() == 0
    table.append(rows[:1])
    assert table.duplicates() == 1


def _comparable(row: dict) -> dict:
    return {k: row.get(k) for k in SCHEMA.names if k not in TIMING}


def test_a_20_scene_sweep_on_two_workers_matches_single_process_runs(tmp_path):
    robots = {"planar4": 10, "iiwa14": 10}
    tasks = plan(robots, ["rnn", "daqp"], 2.0, {})
    stats = run_sweep(tasks, tmp_path, workers=2, chunk=7)
    assert stats["ran"] == len(tasks) == 40
    rows = ResultsTable(tmp_path).rows().to_pylist()
    assert {key_of(r) for r in rows} == {t.key for t in tasks} and len(rows) == 40
    ran = [r for r in rows if r["worker"] != "driver"]  # rows of runs (not of a scene that failed)
    assert (
        len(ran) >= 30 and {r["numba_threads"] for r in ran} == {1} and len({r["worker"] for r in ran}) == 2
    )
    by_key = {key_of(r): r for r in rows}
    for robot, count in robots.items():
        for seed in range(count):
            try:
                scene, failure = make_scene(robot, seed, 2.0), None
            except SceneGenerationError as exc:
                scene, failure = None, exc
            for method in ("rnn", "daqp"):
                task = Task(method, robot, seed, 2.0)
                local = _comparable(run_method(task, scene) if scene else error_row(task, failure))
                swept = _comparable(by_key[task.key])
                assert swept == local, (task, local, swept)
    assert run_sweep(tasks, tmp_path, workers=1)["ran"] == 0  # a rerun has nothing left to do
    import fcntl

    with open(tmp_path / ".lock", "w") as held:  # another sweep writing to the same folder
        fcntl.flock(held, fcntl.LOCK_EX)
        with pytest.raises(SweepError, match="another sweep is writing"):
            run_sweep(tasks, tmp_path, workers=1)


def test_a_killed_sweep_resumes_with_no_duplicate_and_no_lost_row(tmp_path):
    out = tmp_path / "sweep"
    args = [
        str(BIN),
        "sweep",
        "--robots",
        "planar4=8",
        "--methods",
        "rnn,apf",
        "--duration",
        "2",
        "--workers",
        "1",
        "--chunk",
        "1",
        "--no-report",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(
        args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    table = ResultsTable(out)
    deadline = time.monotonic() + 90
    while len(table.files()) < 3 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)  # the CLI, its cluster and its worker: no chance to flush
    proc.wait()
    before = table.rows().num_rows
    assert 3 <= before < 16
    done = subprocess.run(args, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    rows = table.rows().to_pylist()
    assert table.duplicates() == 0 and len(rows) == 16
    assert {key_of(r) for r in rows} == {t.key for t in plan({"planar4": 8}, ["rnn", "apf"], 2.0, {})}
    assert all(r["status"] == "ok" for r in rows)
    assert f"{16 - before} runs" in done.stdout and f"({before} already done)" in done.stdout


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--methods", "rnn,nope"], "unknown method 'nope'"),
        (["--robots", "planar4=0"], "--robots must be NAME=COUNT pairs"),
        (["--robots", "planar4"], "--robots must be NAME=COUNT pairs"),
        (["--robots", "nosuch=2"], "robot 'nosuch'"),
        (["--workers", "0"], "--workers and --chunk must be >= 1"),
        (["--report"], "no results in"),
        (["--robots", "planar4=1", "--scheduler", "notanaddress"], "--scheduler 'notanaddress'"),
        (["--duration", "6"], "--duration must be in (0, 5] s"),
    ],
)
def test_bad_sweep_input_is_one_line_and_exit_2(argv, message, tmp_path, capsys):
    assert main(["sweep", "--out", str(tmp_path / "none"), "--methods", "rnn", "--no-report", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rnnctl: error: ") and message in err[0]


def test_report_writes_table_and_figures_from_the_results_alone(tmp_path):
    table = ResultsTable(tmp_path)
    rows = []
    for method, clear in (("rnn", 0.05), ("apf", -0.01), ("daqp", 0.05)):
        for seed in range(4):
            rows.append(
                {
                    "method": method,
                    "robot": "iiwa14",
                    "seed": seed,
                    "duration": 5.0,
                    "status": "ok",
                    "finite": True,
                    "dynamic": seed % 2 == 0,
                    "safety_distance_m": 0.05,
                    "min_clearance_m": clear + 1e-4 * seed,
                    "tracking_error_steady_max_m": 1e-5 * (seed + 1),
                    "max_joint_limit_violation_rad": 0.0,
                    "max_velocity_limit_violation_rad_s": 0.0,
                    "stopped_ticks": 0,
                    "infeasible_ticks": 0 if seed < 3 else 7,
                    "scene": f"iiwa14-{seed:06d}",
                    "tick_time_median_us": 20.0,
                    "tick_time_p99_us": 40.0,
                }
            )
    rows.append(
        {
            "method": "apf",
            "robot": "iiwa14",
            "seed": 9,
            "duration": 5.0,
            "status": "error",
            "error_type": "NumericalError",
            "error_message": "boom",
        }
    )
    table.append(rows)
    assert main(["sweep", "--report", "--out", str(tmp_path)]) == 0
    report = (tmp_path / "report.md").read_text()
    # clearances as clearance − d
    assert "| rnn | 4 | 100.0% | 0.0% [0.0–49.0] | 0.0% [0.0–49.0] | 0.0002 / 0.0000 |" in report
    assert "| apf | 5 | 80.0% | 100.0% [51.0–100.0] | 100.0% [51.0–100.0] |" in report
    assert "apf: 1 × `NumericalError`: boom" in report
    feasible = report.split("## Scenes where QP (11) is feasible")[1].split("## Moving")[0]
    assert "3 of 5 avoidable scenes" in feasible and "| rnn | 3 | 100.0% |" in feasible
    assert (tmp_path / "clearance.png").stat().st_size > 1000 and (tmp_path / "tracking_error.png").is_file()
    assert "moving,rnn,2," in (tmp_path / "table1.csv").read_text()


# --- issue 16: scenes a controller can pass, defects of small sweeps, reproducible rows ---


def test_the_generator_rejects_an_obstacle_that_later_passes_an_immovable_part():
    from rnnctl.obstacles.sphere import Sphere
    from rnnctl.sweep.scenes import _immovable_clearance, generate_scene, immovable_parts

    parts = immovable_parts("panda")  # the base column (coal, its hull) and joint 1's origin
    spec = spec_for("panda")
    # 0.5 m from the base at t = 0, through the base column at t = 4 s: clear at the start.
    ball = Sphere([0.5, 0.0, 0.1], 0.03, velocity=[-0.125, 0.0, 0.0])
    start = _immovable_clearance(ball, parts, np.array([0.0]))
    whole = _immovable_clearance(ball, parts, np.arange(0.0, spec.duration + 1e-9, 0.01))
    assert start > spec.safety_distance + spec.start_margin > whole
    from rnnctl.obstacles.point_set import PointSet

    base = immovable_parts("planar4")  # the planar arm's base point (joint 1's origin)
    assert base.names == ("base:joint1",) and np.allclose(base.points, 0.0)
    point = PointSet([[0.4, 0.05]], velocity=[-0.1, 0.0])  # passes 5 cm from the base at t = 4 s
    assert _immovable_clearance(point, base, np.array([0.0])) > 0.3
    later = _immovable_clearance(point, base, np.arange(0.0, 5.0 + 1e-9, 0.01))
    assert later == pytest.approx(0.05, abs=1e-9)
    # Panda seed 70's cylinder used to end inside the base column (issue 16); its scene now
    # keeps every obstacle d + 2 cm from the immovable parts over the whole horizon.
    scene = generate_scene("panda", 70)
    times = np.arange(0.0, scene.duration + 1e-9, 0.01)
    for ob in scene.obstacles:
        assert _immovable_clearance(ob, parts, times) >= spec.safety_distance + spec.immovable_margin


def test_a_scene_depends_on_robot_and_seed_alone_and_duration_only_cuts_it():
    short, full = make_scene("iiwa14", 0, 2.0), make_scene("iiwa14", 0, 5.0)
    assert short.duration == 2.0 and full.duration == 5.0
    assert scenario_to_toml(short) == scenario_to_toml(full).replace("duration = 5.0", "duration = 2.0")
    with pytest.raises(SceneGenerationError, match=r"must last \(0, 5\] s"):
        make_scene("iiwa14", 0, 6.0)


@pytest.fixture
def unplaceable_seed_1(monkeypatch):
    """Seed 1 of every robot gives no scene (in this process: use an in-process cluster)."""
    import rnnctl.sweep.runner as runner

    real = runner.generate_scene

    def generate(robot, seed, spec=None):
        if seed == 1:
            raise SceneGenerationError(f"no valid {robot} scene for seed 1 in 60 attempts")
        return real(robot, seed, spec)

    monkeypatch.setattr(runner, "generate_scene", generate)


@pytest.fixture
def threads_cluster():
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def test_an_unplaceable_seed_is_one_row_no_traceback_and_export_goes_on(
    unplaceable_seed_1, threads_cluster, tmp_path, capfd
):
    out = tmp_path / "sweep"
    argv = ["sweep", "--robots", "planar4=3", "--methods", "rnn,apf", "--duration", "0.5", "--out", str(out)]
    assert main([*argv, "--scheduler", threads_cluster]) == 0
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Compute Failed" not in err
    rows = ResultsTable(out).rows().to_pylist()
    lost = [r for r in rows if r["status"] == "unplaceable"]
    assert len(rows) == 5 and len(lost) == 1 and lost[0]["seed"] == 1 and lost[0]["method"] == "(scene)"
    assert all(r["status"] == "ok" for r in rows if r["seed"] != 1)
    assert main([*argv, "--scheduler", threads_cluster]) == 0  # a rerun has nothing left, the seed included
    assert "0 runs" in capfd.readouterr().out and ResultsTable(out).rows().num_rows == 5
    report = (out / "report.md").read_text()
    assert "1 seeds gave no valid scene" in report and "planar4-000001" in report
    assert "No run raised an exception." in report
    assert main(["sweep", "--export", str(tmp_path / "scenes"), "--robots", "planar4=3"]) == 0
    files = sorted(p.name for p in (tmp_path / "scenes").iterdir())
    assert files == ["planar4-000000.toml", "planar4-000002.toml"]
    assert "planar4-000001" in capfd.readouterr().out


def test_a_cluster_without_workers_is_a_clear_error_within_the_timeout(tmp_path):
    from dask.distributed import LocalCluster

    # A scheduler whose workers are all gone (here: none ever joined).
    with LocalCluster(n_workers=0, processes=True, host="127.0.0.1", dashboard_address=None) as cluster:
        args = [str(BIN), "sweep", "--robots", "planar4=1", "--methods", "rnn", "--duration", "0.5", "--out",
                str(tmp_path), "--scheduler", cluster.scheduler_address, "--worker-timeout", "2"]  # fmt: skip
        done = subprocess.run(args, capture_output=True, text=True, timeout=120)
    err = done.stderr.strip().splitlines()
    assert done.returncode == 2 and err[-1].startswith("rnnctl: error: no Dask worker at tcp://"), done.stderr
    assert "Traceback" not in done.stderr


def _report_rows(tmp_path, rows) -> str:
    ResultsTable(tmp_path).append(rows)
    assert main(["sweep", "--report", "--out", str(tmp_path)]) == 0
    return (tmp_path / "report.md").read_text()


def _row(method, robot, seed, **values):
    base = {"method": method, "robot": robot, "seed": seed, "duration": 5.0, "status": "ok", "finite": True,
            "dynamic": False, "scene": f"{robot}-{seed:06d}", "max_joint_limit_violation_rad": 0.0,
            "max_velocity_limit_violation_rad_s": 0.0, "stopped_ticks": 0, "infeasible_ticks": 0,
            "tracking_error_steady_max_m": 1e-5}  # fmt: skip
    return {**base, **values}


def test_report_of_a_robot_without_a_successful_run_and_no_stale_outputs(tmp_path, capsys):
    (tmp_path / "clearance.png").write_bytes(b"stale")
    (tmp_path / "table1.csv").write_text("stale\n")
    rows = [_row("rnn", "ur5", 0, status="error", error_type="NumericalError", error_message="boom")]
    report = _report_rows(tmp_path, rows)
    assert "rnn: 1 × `NumericalError`: boom" in report
    assert not (tmp_path / "clearance.png").exists() and "stale" not in (tmp_path / "table1.csv").read_text()


def test_report_without_the_exact_qp_says_so_and_pools_clearance_minus_d(tmp_path, capsys):
    rows = [_row("rnn", "planar4", s, safety_distance_m=0.1, min_clearance_m=0.1) for s in range(3)]
    rows += [_row("rnn", "iiwa14", s, safety_distance_m=0.05, min_clearance_m=0.05) for s in range(3)]
    rows += [_row("pink", "iiwa14", s, safety_distance_m=0.05, min_clearance_m=0.06) for s in range(3)]
    report = _report_rows(tmp_path, rows)
    head = report.split("(the headline)")[1].split("##")[0]
    assert "| rnn | 6 | 100.0% | 0.0% [0.0–39.0] | 0.0% [0.0–39.0] | 0.0000 / 0.0000 |" in head
    assert "| pink | 3 | 100.0% | 0.0% [0.0–56.1] | 0.0% [0.0–56.1] | 0.0100 / 0.0100 |" in head
    feasible = report.split("## Scenes where QP (11) is feasible")[1].split("##")[0]
    assert "Not available" in feasible and "0 of" not in feasible


def test_unavoidable_scenes_are_apart_from_the_headline(tmp_path, capsys):
    rows = [_row(m, "iiwa14", s, safety_distance_m=0.05, min_clearance_m=0.05 if s else -0.02,
                 unavoidable_ticks=0 if s else 12) for m in ("daqp", "rnn") for s in range(4)]  # fmt: skip
    report = _report_rows(tmp_path, rows)
    assert "4 scenes: 3 avoidable, 1 unavoidable (flagged by the `daqp` runs)" in report
    head = report.split("## Avoidable scenes")[1].split("##")[0]
    apart = report.split("## Unavoidable scenes")[1].split("##")[0]
    assert "| daqp | 3 | 100.0% | 0.0% [" in head and "| daqp | 1 | 100.0% | 100.0% [" in apart


def test_pink_and_neo_run_on_one_exported_scene(tmp_path, capsys):
    pytest.importorskip("pink")
    path = write_scene(make_scene("iiwa14", 1, 5.0), tmp_path / "scene.toml")  # a sphere scene
    for method in ("pink", "neo"):
        out = tmp_path / method
        argv = ["simulate", str(path), "--solver", method, "--duration", "0.3", "--no-figures"]
        assert main([*argv, "--out", str(out)]) == 0, capsys.readouterr().err
        assert f'"solver": "{method}"' in (out / "metrics.json").read_text()


def test_the_same_proxqp_scene_twice_under_load_gives_identical_rows(tmp_path):
    """Offline budgets are iteration caps: multi-obstacle's softened ticks (every tick of its
    first second) give the same rows however busy the machine is. (With the real-time budget
    the same two runs differed here: 1–7 ticks stopped at random beside a busy process.)"""
    from rnnctl.budget import budget_mode_set
    from rnnctl.solvers import SolverSpec

    sc = load_scenario("multi-obstacle").with_overrides(duration=1.0)
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        with budget_mode_set("offline"):
            runs = [simulate(sc, SolverSpec("proxqp"), geometry=False) for _ in range(2)]
    finally:
        busy.kill()
        busy.wait()
    a, b = (r.trajectory for r in runs)
    assert a.infeasible.all() and not a.stopped.any()  # the softened QP solved within its caps
    for name in ("q", "qdot", "clearance", "lambda1", "lambda2", "infeasible", "stopped"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert runs[0].metrics.min_clearance_m == runs[1].metrics.min_clearance_m


def test_bench_and_scene_files_have_normal_modes(tmp_path):
    from rnnctl.bench.results import write_csv

    umask = os.umask(0)
    os.umask(umask)
    expected = 0o666 & ~umask
    write_csv([], tmp_path / "results.csv")
    write_scene(make_scene("planar4", 0, 5.0), tmp_path / "scene.toml")
    for name in ("results.csv", "scene.toml"):
        assert (tmp_path / name).stat().st_mode & 0o777 == expected, name
