"""Run folders (rnnctl.sim.run_folder): written whole through rnnctl.atomic (swaps, fault
injection, Ctrl-C), replaced only if they are runs, strict metrics.json; the CLI's runs."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest
from cli_runs import PLANAR, rnnctl, write

import rnnctl.atomic as atomic
import rnnctl.sim.run_folder as output
from rnnctl.atomic import StagedFolder
from rnnctl.cli import main
from rnnctl.exceptions import OutputError
from rnnctl.scenario import load_scenario
from rnnctl.sim import simulate
from rnnctl.sim.run_folder import is_run_folder, metrics_json, write_run
from rnnctl.viz.figures import write_figures


@pytest.fixture(scope="module")
def result():
    return simulate(load_scenario("single-obstacle").with_overrides(duration=0.05))


def side_entries(folder) -> list[str]:
    """Staging and trash entries of rnnctl in ``folder``."""
    return sorted(p.name for p in folder.iterdir() if ".rnnctl-" in p.name)


def snapshot(folder) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_write_run_replaces_the_folder_whole(result, tmp_path):
    out = tmp_path / "D"
    first = write_run(result, out, write_figures)
    assert {p.name for p in first} >= {"metrics.json", "trajectory.npz", "clearance.png"}
    (out / "stray.txt").write_text("left by someone")
    write_run(result, out)
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "scenario.toml", "trajectory.npz"]
    assert side_entries(tmp_path) == []


def test_refuses_to_replace_a_folder_that_is_not_a_run(result, tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    (home / "notes.txt").write_text("precious")
    (home / "metrics.json").write_text('{"not": "a run"}')  # a metrics.json of something else
    with pytest.raises(OutputError, match="not an rnnctl run folder"):
        write_run(result, home)
    assert snapshot(home) == {"metrics.json": b'{"not": "a run"}', "notes.txt": b"precious"}
    assert side_entries(tmp_path) == []


def test_empty_folder_and_file_targets(result, tmp_path):
    (tmp_path / "empty").mkdir()
    write_run(result, tmp_path / "empty")
    assert is_run_folder(tmp_path / "empty")
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="not a folder"):
        write_run(result, tmp_path / "file")
    with pytest.raises(OutputError, match="not a folder"):
        write_run(result, tmp_path / "file" / "below")
    with pytest.raises(OutputError, match="root"):
        StagedFolder("/")
    with pytest.raises(OutputError, match="empty string"):
        StagedFolder("")


@pytest.mark.parametrize("fail_at", [1, 2])
def test_commit_fault_keeps_the_previous_folder(result, tmp_path, monkeypatch, fail_at):
    """A rename failing at either step of the swap (D → trash, staging → D) leaves D as it was."""
    out = tmp_path / "D"
    write_run(result, out)
    before = snapshot(out)
    real_rename, calls = os.rename, []

    def faulty(src, dst):
        calls.append((src, dst))
        if len(calls) == fail_at:
            raise OSError(28, "No space left on device")
        return real_rename(src, dst)

    monkeypatch.setattr(atomic.os, "rename", faulty)
    with pytest.raises(OutputError, match="No space left"):
        write_run(result, out)
    monkeypatch.undo()
    assert snapshot(out) == before
    assert side_entries(tmp_path) == []


def test_ctrl_c_during_the_swap_is_held_until_the_swap_is_done(result, tmp_path, monkeypatch):
    out = tmp_path / "D"
    write_run(result, out)
    real_rename = os.rename

    def rename_then_ctrl_c(src, dst):
        real_rename(src, dst)
        os.kill(os.getpid(), signal.SIGINT)  # arrives between the two renames
        time.sleep(0.05)  # the handler runs here (the signal may reach another thread first)

    monkeypatch.setattr(atomic.os, "rename", rename_then_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        write_run(result, out)
    monkeypatch.undo()
    assert sorted(p.name for p in out.iterdir()) == [
        "metrics.json",
        "scenario.toml",
        "trajectory.npz",
    ]  # the new run
    assert side_entries(tmp_path) == []  # the old one's trash removed too


def test_writer_fault_midway_keeps_the_previous_folder(result, tmp_path, monkeypatch):
    out = tmp_path / "D"
    write_run(result, out)
    before = snapshot(out)

    def broken_figures(result, folder):
        (folder / "tracking_error.png").write_bytes(b"half a figure")
        raise RuntimeError("matplotlib failed")

    with pytest.raises(RuntimeError, match="matplotlib failed"):
        write_run(result, out, broken_figures)
    assert snapshot(out) == before
    assert side_entries(tmp_path) == []


def test_interrupt_while_writing_leaves_nothing(result, tmp_path, monkeypatch):
    out = tmp_path / "D"

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(output.np, "savez_compressed", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_run(result, out)
    assert not out.exists() and side_entries(tmp_path) == []


def test_metrics_json_is_strict():
    text = metrics_json({"a": float("inf"), "b": float("nan"), "c": -float("inf"), "d": 1.5, "e": [1, 2]})

    def refuse(token):
        raise AssertionError(f"non-standard JSON token {token}")

    assert json.loads(text, parse_constant=refuse) == {"a": None, "b": None, "c": None, "d": 1.5, "e": [1, 2]}


# -- run folders written by `rnnctl simulate` (issue 7) -------------------------------------


def test_no_figures_run_replaces_the_previous_run_whole(tmp_path):
    first = rnnctl("simulate", "single-obstacle", "--duration", "0.05", "--out", "D", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert (tmp_path / "D" / "clearance.png").is_file()
    proc = rnnctl(
        "simulate", "multi-obstacle", "--duration", "0.05", "--no-figures", "--out", "D", cwd=tmp_path
    )
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert sorted(p.name for p in (tmp_path / "D").iterdir()) == [
        "metrics.json",
        "scenario.toml",
        "trajectory.npz",
    ]
    assert json.loads((tmp_path / "D" / "metrics.json").read_text())["scenario"] == "multi-obstacle"
    assert side_entries(tmp_path) == []


def test_os_error_while_writing_keeps_the_previous_run(tmp_path, monkeypatch, capsys):
    out = tmp_path / "D"
    assert main(["simulate", "single-obstacle", "--duration", "0.01", "--no-figures", "--out", str(out)]) == 0
    before = snapshot(out)

    def disk_full(result, folder, figures=True):
        (Path(folder) / "trajectory.npz").write_bytes(b"half")
        raise OSError(28, "No space left on device", str(Path(folder) / "trajectory.npz"))

    monkeypatch.setattr("rnnctl.sim.run_folder.write_run_files", disk_full)
    capsys.readouterr()
    assert main(["simulate", "multi-obstacle", "--duration", "0.01", "--out", str(out)]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert snapshot(out) == before and side_entries(tmp_path) == []


def test_no_obstacles_metrics_are_strict_json(tmp_path):
    text = PLANAR.split("[[obstacles]]")[0]
    path = write(tmp_path, "free.toml", text)
    proc = rnnctl("simulate", path, "--duration", "0.01", "--no-figures", "--out", "o", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr

    def refuse(token):
        raise AssertionError(f"metrics.json holds {token}")

    m = json.loads((tmp_path / "o" / "metrics.json").read_text(), parse_constant=refuse)
    assert m["min_clearance_m"] is None
    assert (
        rnnctl(
            "simulate",
            path,
            "--duration",
            "0.01",
            "--no-figures",
            "--out",
            "o",
            "--fail-on-violation",
            cwd=tmp_path,
        ).returncode
        == 0
    )
