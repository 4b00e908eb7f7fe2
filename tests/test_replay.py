"""replay.html and the animations: scene contents against the run, size, offline, CLI, errors."""

from __future__ import annotations

import base64
import functools
import json
import re
import shutil
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
import reference
import umsgpack

import rnnctl.viz
from rnnctl.cli import main
from rnnctl.exceptions import InvalidInput, RunFolderError, ToolNotFound
from rnnctl.robot.loading import models_dir
from rnnctl.scenario import load_scenario
from rnnctl.sim import simulate
from rnnctl.sim.run_folder import SCENARIO_FILE, load_run, write_run
from rnnctl.viz.animation import FPS, frame_ticks, write_animation
from rnnctl.viz.replay import REPLAY_FPS, sample_ticks, write_replay
from rnnctl.viz.replay_scene import robot_geometry


@functools.cache
def run(name: str, duration: float = 1.0):
    return simulate(load_scenario(name).with_overrides(duration=duration), "rnn")


def scene(path) -> tuple[list[dict], dict]:
    """The meshcat commands of a replay page (decoded) and its animation, by node path."""
    html = path.read_text()
    encoded = json.loads(re.search(r"var commands = (\[.*?\]);", html, re.S).group(1))
    commands = [umsgpack.unpackb(base64.b64decode(c)) for c in encoded]
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    clips = {a["path"]: {t["name"]: t for t in a["clip"]["tracks"]} for a in animation["animations"]}
    return commands, clips


def values(track, width: int) -> np.ndarray:
    v = track["values"]
    return (
        np.frombuffer(v.data, np.float32).reshape(-1, width) if isinstance(v, umsgpack.Ext) else np.array(v)
    )


def objects(commands) -> dict[str, dict]:
    return {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}


@pytest.fixture(scope="module")
def iiwa_page(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "replay.html"
    return run("iiwa-cylinder"), write_replay(run("iiwa-cylinder"), path)


def test_page_is_self_contained(iiwa_page):
    _, path = iiwa_page
    html = path.read_text()
    assert "<script src" not in html and "<link" not in html
    assert set(re.findall(r"https?://[^\s\"')]+", html)) <= {"http://www.w3.org/1999/xhtml"}
    assert "MeshCat.Viewer" in html


def test_robot_follows_the_logged_joint_angles(iiwa_page):
    result, path = iiwa_page
    commands, clips = scene(path)
    traj, robot = result.trajectory, result.robot
    keys = sample_ticks(traj.t, REPLAY_FPS)
    geom, source = robot_geometry(robot)
    assert source == "collision"  # the iiwa URDF has no visual geometry
    data, gdata = robot.model.createData(), geom.createData()
    for g, obj in enumerate(geom.geometryObjects):
        track = clips[f"/meshcat/robot/visuals/{obj.name}"]
        np.testing.assert_allclose(
            np.frombuffer(track[".position"]["times"].data, np.float32), traj.t[keys], atol=1e-6
        )
        positions = values(track[".position"], 3)
        for j in (0, len(keys) // 2, len(keys) - 1):
            pin.forwardKinematics(robot.model, data, traj.q[keys[j]])
            pin.updateGeometryPlacements(robot.model, data, geom, gdata)
            np.testing.assert_allclose(positions[j], gdata.oMg[g].translation, atol=1e-6)
    for i, cp in enumerate(robot.critical_points):
        positions = values(clips[f"/meshcat/critical/{cp.name}"][".position"], 3)
        np.testing.assert_allclose(positions, robot.points_at(traj.q[keys])[:, i], atol=1e-6)
        sphere = objects(commands)[f"/meshcat/critical/{cp.name}"]["geometries"][0]
        assert sphere["radius"] == pytest.approx(robot.radii[i])


def test_nearest_pair_highlighted(iiwa_page):
    result, path = iiwa_page
    _, clips = scene(path)
    traj, robot = result.trajectory, result.robot
    keys = sample_ticks(traj.t, REPLAY_FPS)
    shown = np.array(
        [clips[f"/meshcat/critical/{cp.name}/nearest"][".visible"]["values"] for cp in robot.critical_points]
    )
    # the nearest pair of each key frame, from the tests' own distance formulas
    want_point, want_witness = [], []
    for k in keys:
        best = None
        for i, p in enumerate(robot.points_at(traj.q[k])[0]):
            for ob in result.scenario.obstacles:
                for dist, n, _ in reference.nearest(ob, p, traj.t[k]):
                    if best is None or dist - robot.radii[i] < best[0]:
                        best = (dist - robot.radii[i], i, p - dist * n)
        want_point.append(best[1])
        want_witness.append(best[2])
    np.testing.assert_array_equal(shown.argmax(axis=0), want_point)
    assert (shown.sum(axis=0) == 1).all()
    witness = values(clips["/meshcat/nearest/witness"][".position"], 3)
    np.testing.assert_allclose(witness, np.array(want_witness), atol=1e-6)


def test_cylinder_and_keep_out_at_true_size(iiwa_page):
    result, path = iiwa_page
    commands, _ = scene(path)
    ob, d = result.scenario.obstacles[0], result.scenario.parameters.safety_distance
    for node, (radius, half) in {
        "body": (ob.radius, ob.height / 2),
        "keepout": (ob.radius + d, ob.height / 2 + d),
    }.items():
        attrs = objects(commands)[f"/meshcat/obstacles/O1/{node}"]["geometries"][0]["data"]["attributes"]
        xyz = np.frombuffer(attrs["position"]["array"].data, np.float32).reshape(-1, 3)
        assert np.hypot(xyz[:, 0], xyz[:, 1]).max() == pytest.approx(radius, abs=1e-6)
        assert np.abs(xyz[:, 2]).max() == pytest.approx(half, abs=1e-6)
        assert "normal" in attrs
    pose = next(c for c in commands if c["type"] == "set_transform" and c["path"] == "/meshcat/obstacles/O1")
    np.testing.assert_allclose(np.array(pose["matrix"]).reshape(4, 4).T[:3, 3], ob.center)


def test_planar_arm_as_links_and_moving_obstacle(tmp_path):
    result = run("moving-obstacle", 2.0)
    commands, clips = scene(write_replay(result, tmp_path / "replay.html"))
    links = [p for p in objects(commands) if p.startswith("/meshcat/robot/visuals/link")]
    assert len(links) == result.robot.n  # one cylinder per link, the last to the task point
    traj, d = result.trajectory, result.scenario.parameters.safety_distance
    keys = sample_ticks(traj.t, REPLAY_FPS)
    disk = objects(commands)["/meshcat/obstacles/O1/keepout"]["geometries"][0]
    assert disk["radiusTop"] == pytest.approx(d)
    moved = values(clips["/meshcat/obstacles/O1"][".position"], 3)
    np.testing.assert_allclose(moved[:, :2], traj.obstacle_points[keys, 0], atol=1e-6)
    assert np.ptp(moved[:, 0]) > 0.01  # it moves


def test_size_of_a_20_s_run_is_below_20_mb(tmp_path):
    """The page is the viewer bundle plus a scene plus tracks growing linearly with the duration."""
    sizes = [write_replay(run("iiwa-cylinder", t), tmp_path / f"{t}.html").stat().st_size for t in (1.0, 3.0)]
    per_second = (sizes[1] - sizes[0]) / 2.0
    assert 0 < per_second and sizes[0] + 19.0 * per_second < 20e6


def test_api_and_lazy_imports():
    assert rnnctl.viz.write_replay is write_replay
    code = (
        "import sys, rnnctl.viz, rnnctl.cli; rnnctl.cli.build_parser(); "
        "print(sorted(m for m in ('meshcat', 'matplotlib', 'matplotlib.animation') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_simulate_without_flags_loads_no_viewer(tmp_path):
    argv = ["simulate", "single-obstacle", "--duration", "0.05", "--no-figures", "--out", str(tmp_path)]
    watched = ("meshcat", "matplotlib.animation", "rnnctl.viz.replay")
    code = (
        f"import sys; from rnnctl.cli import main; main({argv!r}); "
        f"print(sorted(m for m in {watched!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"
    assert (tmp_path / SCENARIO_FILE).is_file()


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error:" in err[0], err
    return err[0]


def test_cli_html_gif_and_replay(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(
            [
                "simulate",
                "single-obstacle",
                "--duration",
                "1",
                "--out",
                str(out),
                "--html",
                "--gif",
                "--speed",
                "2",
            ]
        )
        == 0
    )
    assert (out / "replay.html").stat().st_size > 500_000 and (out / SCENARIO_FILE).is_file()
    from PIL import Image

    with Image.open(out / "animation.gif") as gif:
        assert gif.n_frames == len(frame_ticks(run("single-obstacle").trajectory.t, 2.0, FPS["gif"]))
        assert gif.info["duration"] == 1000 // FPS["gif"]
    (out / "replay.html").unlink()
    assert main(["replay", str(out)]) == 0
    assert (out / "replay.html").is_file()
    assert str(out / "replay.html") in capsys.readouterr().out


def test_frame_ticks_follow_speed():
    t = np.arange(20001) * 1e-3
    np.testing.assert_allclose(t[frame_ticks(t, 1.0, 10)], np.arange(201) * 0.1, atol=1e-12)
    np.testing.assert_allclose(t[frame_ticks(t, 4.0, 10)], np.arange(51) * 0.4, atol=1e-12)


@pytest.mark.parametrize(
    "argv, words",
    [
        (["simulate", "single-obstacle", "--speed", "0"], "positive"),
        (["simulate", "single-obstacle", "--speed", "fast"], "positive"),
        (["replay", "/nonexistent/run"], "no such folder"),
    ],
)
def test_cli_errors(argv, words, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    assert words in one_error_line(capsys)


def test_mp4_without_ffmpeg_is_one_line(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    try:
        code = main(["simulate", "single-obstacle", "--mp4", "--out", str(tmp_path)])
    except SystemExit as exc:
        code = exc.code
    assert code == 2 and "ffmpeg" in one_error_line(capsys)
    assert not any(tmp_path.iterdir())  # refused before the run
    with pytest.raises(ToolNotFound, match="ffmpeg"):
        write_animation(run("single-obstacle"), tmp_path / "a.mp4")


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not on PATH")
def test_mp4(tmp_path):
    path = write_animation(run("single-obstacle"), tmp_path / "a.mp4", speed=2.0)
    assert path.read_bytes()[4:8] == b"ftyp"


def test_bad_animation_arguments(tmp_path):
    with pytest.raises(InvalidInput, match=".gif or .mp4"):
        write_animation(run("single-obstacle"), tmp_path / "a.avi")
    with pytest.raises(InvalidInput, match="positive"):
        write_animation(run("single-obstacle"), tmp_path / "a.gif", speed=-1)


def test_replay_of_a_bad_folder(tmp_path, capsys):
    write_run(run("single-obstacle"), tmp_path / "ok")
    broken = tmp_path / "no-scenario"
    shutil.copytree(tmp_path / "ok", broken)
    (broken / SCENARIO_FILE).unlink()
    assert main(["replay", str(broken)]) == 2
    assert SCENARIO_FILE in one_error_line(capsys)
    (broken / "metrics.json").unlink()
    with pytest.raises(RunFolderError, match="no metrics.json"):
        load_run(broken)
    (tmp_path / "ok" / "trajectory.npz").write_bytes(b"not a zip")
    with pytest.raises(RunFolderError, match="trajectory.npz"):
        load_run(tmp_path / "ok")


def test_scenario_copy_with_a_robot_beside_it(tmp_path):
    """A robot given relative to the scenario file still loads from the run folder's copy."""
    own = tmp_path / "mine"
    own.mkdir()
    for f in ("planar4.toml", "planar4.urdf"):
        shutil.copy(models_dir() / f, own / f)
    text = load_scenario("single-obstacle").source
    scenario_text = open(text).read().replace('robot = "planar4"', 'robot = "planar4.toml"')
    (own / "scenario.toml").write_text(scenario_text)
    result = simulate(load_scenario(own / "scenario.toml").with_overrides(duration=0.05), "rnn")
    write_run(result, tmp_path / "run")
    back = load_run(tmp_path / "run")
    assert back.scenario.robot == str((own / "planar4.toml").resolve())
    assert back.robot.n == 4 and back.scenario.duration == 0.05


def test_a_run_without_obstacles(tmp_path):
    from helpers import scenario_dict

    from rnnctl.scenario import parse_scenario
    from rnnctl.viz.figures import plot_run

    data = scenario_dict("single-obstacle")
    data["obstacles"], data["duration"] = [], 0.3
    result = simulate(parse_scenario(data, "free.toml"), "rnn")
    commands, clips = scene(write_replay(result, tmp_path / "replay.html"))
    assert not any(p.startswith("/meshcat/obstacles") or p.startswith("/meshcat/nearest") for p in clips)
    assert len(write_animation(result, tmp_path / "a.gif").read_bytes()) > 1000
    assert len(plot_run(result, tmp_path)) == 6
