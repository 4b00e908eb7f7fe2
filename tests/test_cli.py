"""The ``rnnctl`` command line: outputs of ``simulate``, ``list``, and one-line errors (exit 2)."""

from __future__ import annotations

import io
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cli_runs import ENV, PLANAR, edit, one_line, rnnctl, side_entries, snapshot, write
from conftest import sigint_default

from rnnctl.cli import main
from rnnctl.scenario import shipped_scenarios
from rnnctl.viz.figures import FIGURES

METRIC_KEYS = {
    "scenario",
    "solver",
    "duration_s",
    "control_dt_s",
    "ticks",
    "safety_distance_m",
    "min_clearance_m",
    "min_clearance_time_s",
    "tracking_error_final_m",
    "tracking_error_steady_max_m",
    "infeasible_ticks",
    "max_joint_limit_violation_rad",
    "max_velocity_limit_violation_rad_s",
    "wall_time_s",
}


def _call(argv) -> int:
    """main(argv)'s exit code; argparse errors arrive as SystemExit."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "o"
    code = main(["simulate", "single-obstacle", "--duration", "0.5", "--out", str(out)])
    return code, out


def test_simulate_writes_metrics(simulated):
    code, out = simulated
    assert code == 0
    m = json.loads((out / "metrics.json").read_text())
    assert METRIC_KEYS <= set(m), METRIC_KEYS - set(m)
    assert m["scenario"] == "single-obstacle"
    assert m["solver"] == "rnn"
    assert m["duration_s"] == 0.5
    assert m["control_dt_s"] == 0.001
    assert m["ticks"] == 501
    assert m["safety_distance_m"] == 0.1
    assert m["min_clearance_m"] >= 0.099
    assert m["max_joint_limit_violation_rad"] == 0.0
    assert m["max_velocity_limit_violation_rad_s"] == 0.0
    assert m["wall_time_s"] > 0


def test_simulate_writes_trajectory(simulated):
    _, out = simulated
    T = json.loads((out / "metrics.json").read_text())["ticks"]
    with np.load(out / "trajectory.npz") as z:
        assert z["t"].shape == (T,)
        np.testing.assert_allclose(z["t"], np.arange(T) * 1e-3)
        assert z["q"].shape == (T, 4)
        assert z["qdot"].shape == (T, 4)
        assert z["x"].shape == (T, 2)
        assert z["xd"].shape == (T, 2)
        assert z["clearance"].shape == (T,) and z["closest_points"].shape == (T, 2, 2)
        assert z["body_clearance"].shape[0] == T and z["lambda2"].shape == (T, 7)
        assert z["obstacle_points"].shape == (T, 1, 2)
        np.testing.assert_allclose(z["q"][0], [1.5707963, -1.0471976, -0.7853982, 0.0])
        np.testing.assert_allclose(z["obstacle_points"][:, 0], np.tile([-0.1, 0.2], (T, 1)))


def test_simulate_writes_figures(simulated):
    _, out = simulated
    for name in FIGURES:
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n", name
    assert not [p for p in out.iterdir() if p.name.startswith(".rnnctl-")], "temporary folder left behind"


def test_list(capsys):
    assert main(["list"]) == 0
    text = capsys.readouterr().out
    for name in shipped_scenarios():
        assert name in text
    assert "planar4" in text and "rnn" in text and "osqp" in text


SHIPPED = shipped_scenarios()["single-obstacle"].read_text()


def _edit(old: str, new: str) -> str:
    assert re.search(old, SHIPPED, flags=re.M), old
    return re.sub(old, new, SHIPPED, count=1, flags=re.M)


BAD_FILES = {
    "malformed-toml": ("name = [\n", "not valid TOML"),
    "wrong-type": (_edit(r"^duration = .*$", 'duration = "x"'), "duration"),
    "negative": (_edit(r"^safety_distance = .*$", "safety_distance = -1"), "safety_distance"),
    "unknown-key": ("bogus_key = 1\n" + SHIPPED, "bogus_key"),
    "q0-length": (_edit(r"^q0 = .*$", "q0 = [0.1, 0.2, 0.3]"), "q0"),
    "class-k-kind": (_edit(r'kind = "linear"', 'kind = "cubic"'), "cubic"),
    "obstacle-4d": (_edit(r"^points = .*$", "points = [[-0.1, 0.2, 0.0, 1.0]]"), "obstacles[0]"),
}


def _one_error_line(capsys, *needles):
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], f"{needle!r} not in {lines[0]!r}"
    return lines[0]


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_scenario_file(case, tmp_path, capsys):
    text, needle = BAD_FILES[case]
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    assert _call(["simulate", str(path), "--duration", "0.01", "--out", str(tmp_path / "o")]) == 2
    _one_error_line(capsys, needle, path.name)
    assert not (tmp_path / "o" / "metrics.json").exists()


def test_unknown_scenario_name(tmp_path, capsys):
    assert _call(["simulate", "no-such-scenario", "--out", str(tmp_path / "o")]) == 2
    line = _one_error_line(capsys, "no-such-scenario")
    assert "single-obstacle" in line  # lists the shipped ones


def test_unknown_solver(tmp_path, capsys):
    assert (
        _call(["simulate", "single-obstacle", "--solver", "nosuchsolver", "--out", str(tmp_path / "o")]) == 2
    )
    _one_error_line(capsys, "nosuchsolver")


def test_negative_duration(tmp_path, capsys):
    assert _call(["simulate", "single-obstacle", "--duration", "-1", "--out", str(tmp_path / "o")]) == 2
    _one_error_line(capsys, "duration")


def test_console_script_from_any_directory(tmp_path):
    exe = Path(sys.executable).with_name("rnnctl")
    assert exe.is_file(), exe
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run(
        [str(exe), "list"], cwd=tmp_path, capture_output=True, text=True, timeout=120, env=env
    )
    assert proc.returncode == 0, proc.stderr
    assert "single-obstacle" in proc.stdout and "planar4" in proc.stdout
    proc = subprocess.run(
        [str(exe), "simulate", "nope"], cwd=tmp_path, capture_output=True, text=True, timeout=120, env=env
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1


def test_python_m_from_the_repository_root():
    """In the source checkout's root, ``python -m rnnctl`` imports the source tree (where
    robots/ is not yet rnnctl.models) and must still find the robot models."""
    root = Path(__file__).resolve().parents[1]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    # `robot planar4 --points` reads robots/planar4.toml and its URDF without compiling the
    # kernels (a simulate here took ~19 s of numba compilation into the source tree).
    proc = subprocess.run(
        [sys.executable, "-m", "rnnctl", "robot", "planar4", "--points"],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("# planar4: 7 critical points"), proc.stdout[:200]


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_on_a_terminal_only_and_quiet_prints_nothing(tmp_path, capsys):
    from rnnctl.cli import progress_bar

    assert progress_bar("x", stream=io.StringIO()) is None  # piped: no bar
    assert progress_bar("x", quiet=True, stream=_Terminal()) is None
    term = _Terminal()
    bar = progress_bar("single-obstacle", stream=term)
    for tick in (1, 1001, 2001, 2500):
        bar(tick, 2500)
    bar.close()
    drawn = term.getvalue()
    assert "single-obstacle" in drawn and "2.50k/2.50k" in drawn, drawn
    code = main(["simulate", "single-obstacle", "--duration", "0.05", "--no-figures", "--quiet",
                 "--out", str(tmp_path / "q")])  # fmt: skip
    out = capsys.readouterr()
    assert code == 0 and out.out == "" and out.err == ""
    assert (tmp_path / "q" / "metrics.json").is_file()


def test_a_command_whose_extra_is_missing_says_what_to_install(monkeypatch, capsys):
    import importlib

    real = importlib.import_module

    def without_sweep(name, *args):
        if name == "rnnctl.sweep.cli":
            raise ImportError("No module named 'pyarrow'")
        return real(name, *args)

    monkeypatch.setattr(importlib, "import_module", without_sweep)
    assert main(["sweep", "--out", "x", "--robots", "planar4=3"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "rnnctl: error: `rnnctl sweep` needs the extra: pip install 'rnnctl[sweep]' "
        "(No module named 'pyarrow')"
    ]
    assert main(["bench", "--help"]) == 0  # the others are untouched


# -- one-line errors and exit codes of the commands, run as a user would (issue 7) ----------


@pytest.mark.parametrize(("name", "folder"), [("../../escape", "escape-rnn"), ("/tmp/abs", "tmp-abs-rnn")])
def test_default_out_is_a_slug_of_the_name(tmp_path, name, folder):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    path = write(work, "s.toml", edit(PLANAR, r"^name = .*$", f"name = {json.dumps(name)}"))
    proc = rnnctl("simulate", path, "--duration", "0.01", "--no-figures", cwd=work)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in (work / "out").iterdir()) == [folder]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["b"]
    assert not Path("/tmp/abs").exists() or not (Path("/tmp/abs") / "metrics.json").exists()


@pytest.mark.parametrize("kind", ["file", "below-a-file"])
def test_bad_out_is_one_line_before_the_simulation(tmp_path, kind):
    (tmp_path / "F").write_text("a file")
    out = "F" if kind == "file" else "F/run"
    proc = rnnctl("simulate", "single-obstacle", "--out", out, cwd=tmp_path)  # 20 s run if not refused
    one_line(proc, 2, f"rnnctl: error: --out {out}:", "not a folder")
    assert proc.stdout == "" and (tmp_path / "F").read_text() == "a file"
    assert side_entries(tmp_path) == []


@pytest.mark.skipif(not Path("/sys/kernel").is_dir(), reason="needs Linux sysfs (read-only even for root)")
def test_read_only_out_is_one_line(tmp_path):
    proc = rnnctl("simulate", "single-obstacle", "--out", "/sys/kernel/rnnctl-out", cwd=tmp_path)
    one_line(proc, 2, "rnnctl: error: --out /sys/kernel/rnnctl-out: cannot write in /sys/kernel")
    assert proc.stdout == ""


def test_bad_out_is_refused_without_simulating(tmp_path, monkeypatch, capsys):
    def must_not_run(*args, **kwargs):
        raise AssertionError("the simulation started before --out was checked")

    monkeypatch.setattr("rnnctl.sim.simulate", must_not_run)
    (tmp_path / "F").write_text("a file")
    assert main(["simulate", "single-obstacle", "--out", str(tmp_path / "F")]) == 2
    assert "--out" in capsys.readouterr().err


def test_out_home_is_never_replaced(tmp_path):
    home = tmp_path / "home"
    (home / "docs").mkdir(parents=True)
    (home / "docs" / "thesis.tex").write_text("precious")
    proc = rnnctl(
        "simulate",
        "single-obstacle",
        "--duration",
        "0.01",
        "--out",
        "~",
        cwd=tmp_path,
        env={**ENV, "HOME": str(home)},
    )
    one_line(proc, 2, "--out ~:", "not an rnnctl run folder")
    assert (home / "docs" / "thesis.tex").read_text() == "precious" and side_entries(tmp_path) == []


def test_three_number_target_on_the_planar_arm_blames_the_target(tmp_path):
    path = write(tmp_path, "t.toml", edit(PLANAR, r"^center = .*$", "center = [0.4, 0.4, 0.0]"))
    one_line(rnnctl("simulate", path, "--out", "o", cwd=tmp_path), 2, "t.toml: [target]", "task space has 2")
    assert not (tmp_path / "o").exists() and side_entries(tmp_path) == []


@pytest.mark.parametrize("value", ["nan", "inf", "0", "-1", "abc"])
def test_bad_duration_values(tmp_path, value):
    one_line(
        rnnctl("simulate", "single-obstacle", "--duration", value, "--out", "o", cwd=tmp_path),
        2,
        "rnnctl: error:",
    )
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--scenarios", "no-such-scenario"], "no-such-scenario"),
        (["--duration", "-1"], "--duration"),
        (["--duration", "0"], "--duration"),
        (["--duration", "0.0001", "--scenarios", "single-obstacle"], "shorter than control_dt"),
        (["--solvers", "nosuch"], "nosuch"),
        (["--timeout", "0"], "--timeout"),
    ],
)
def test_bench_bad_input_exits_2_before_running(tmp_path, args, needle):
    one_line(rnnctl("bench", *args, "--out", "b", cwd=tmp_path), 2, "rnnctl: error:", needle)
    assert not (tmp_path / "b" / "results.csv").exists() and not (tmp_path / "b" / "report.md").exists()


def test_bench_out_is_a_file(tmp_path):
    (tmp_path / "b").write_text("x")
    one_line(rnnctl("bench", "--out", "b", cwd=tmp_path), 2, "--out b:", "not a folder")


def test_usage_errors_are_one_line(tmp_path):
    one_line(rnnctl("simulate", cwd=tmp_path), 2, "rnnctl: error:")
    one_line(rnnctl("list", "extra", cwd=tmp_path), 2, "rnnctl: error:")
    one_line(rnnctl("frobnicate", cwd=tmp_path), 2, "rnnctl: error:")


@pytest.mark.parametrize(
    ("exc", "code", "needle"),
    [
        (TypeError("unsupported operand"), 1, "rnnctl: internal error: TypeError: unsupported operand"),
        (MemoryError("Unable to allocate 7.28 TiB"), 2, "rnnctl: error: out of memory (Unable to allocate"),
        (OSError(28, "No space left on device", "/x/trajectory.npz"), 2, "/x/trajectory.npz: No space left"),
        (
            SystemError("CPUDispatcher returned a result with an exception set"),
            1,
            "internal error: SystemError",
        ),
    ],
)
def test_unexpected_exceptions_are_one_line(tmp_path, monkeypatch, capsys, exc, code, needle):
    def fails(*args, **kwargs):
        raise exc

    monkeypatch.setattr("rnnctl.sim.simulate", fails)
    assert main(["simulate", "single-obstacle", "--duration", "0.01", "--out", str(tmp_path / "o")]) == code
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and needle in err, err
    assert list(tmp_path.iterdir()) == []


def test_systemerror_from_an_interrupt_in_compiled_code_is_an_interrupt(tmp_path, monkeypatch, capsys):
    def numba_like(*args, **kwargs):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ki:
            raise SystemError(
                "CPUDispatcher(<function rnn_tick>) returned a result with an exception set"
            ) from ki

    monkeypatch.setattr("rnnctl.sim.simulate", numba_like)
    assert main(["simulate", "single-obstacle", "--out", str(tmp_path / "o")]) == 130
    assert capsys.readouterr().err == "rnnctl: interrupted\n"
    assert list(tmp_path.iterdir()) == []


def test_fail_on_violation_exit_3_after_writing(tmp_path):
    proc = rnnctl(
        "simulate",
        "multi-obstacle",
        "--duration",
        "0.05",
        "--no-figures",
        "--out",
        "o",
        "--fail-on-violation",
        cwd=tmp_path,
    )
    one_line(proc, 3, "rnnctl: violation: clearance 0.0929 m < d - 1 mm = 0.0990 m")
    assert (tmp_path / "o" / "metrics.json").is_file()
    ok = rnnctl(
        "simulate",
        "single-obstacle",
        "--duration",
        "0.05",
        "--no-figures",
        "--out",
        "p",
        "--fail-on-violation",
        cwd=tmp_path,
    )
    assert ok.returncode == 0 and ok.stderr == "", ok.stderr


def heavy_scenario(tmp_path: Path) -> Path:
    """A planar scenario whose ticks spend ~7 ms each in numba code (10,000 RNN steps)."""
    text = edit(PLANAR, r"^epsilon = .*$", "epsilon = 0.001\nsubsteps = 10000\ntolerance = 0.0")
    return write(tmp_path, "heavy.toml", text)


def start_heavy_run(tmp_path: Path, out: str) -> subprocess.Popen:
    """Start a 5 s heavy run into ``out`` and wait until it simulates (its staging folder exists)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "rnnctl", "simulate", str(heavy_scenario(tmp_path)), "--duration", "5",
         "--no-figures", "--out", out],
        cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=sigint_default,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not any(".rnnctl-tmp-" in p.name for p in tmp_path.iterdir()):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the run never started"
        time.sleep(0.05)
    time.sleep(1.0)  # well inside the simulation: ~99% of it is compiled code
    assert proc.poll() is None, "the heavy run finished before the signal"
    return proc


@pytest.fixture
def previous_run(tmp_path):
    assert (
        main(
            [
                "simulate",
                "single-obstacle",
                "--duration",
                "0.01",
                "--no-figures",
                "--out",
                str(tmp_path / "D"),
            ]
        )
        == 0
    )
    return snapshot(tmp_path / "D")


def test_ctrl_c_in_compiled_code(tmp_path, previous_run):
    proc = start_heavy_run(tmp_path, "D")
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err == "rnnctl: interrupted\n", err  # no SystemError traceback
    assert snapshot(tmp_path / "D") == previous_run
    assert side_entries(tmp_path) == []


def test_sigkill_leaves_the_previous_run_and_the_next_run_cleans_up(tmp_path, previous_run):
    proc = start_heavy_run(tmp_path, "D")
    proc.kill()
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert snapshot(tmp_path / "D") == previous_run
    assert len(side_entries(tmp_path)) == 1  # the dead run's staging folder
    ok = rnnctl(
        "simulate", "single-obstacle", "--duration", "0.01", "--no-figures", "--out", "E", cwd=tmp_path
    )
    assert ok.returncode == 0, ok.stderr
    assert side_entries(tmp_path) == [] and snapshot(tmp_path / "D") == previous_run
