"""The ``rnnctl`` command line: outputs of ``simulate``, ``list``, and one-line errors (exit 2)."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rnnctl.cli import main
from rnnctl.scenario import shipped_scenarios
from rnnctl.sim.plots import FIGURES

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
