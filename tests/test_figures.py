"""Figures of a run: shapes at their true size, limit lines, infeasible ticks, units; solver comparison."""

from __future__ import annotations

import functools
import json
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from helpers import scenario_dict  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402

from rnnctl.exceptions import RunFolderError  # noqa: E402
from rnnctl.scenario import load_scenario, parse_scenario  # noqa: E402
from rnnctl.sim import simulate  # noqa: E402
from rnnctl.sim.run_folder import write_run  # noqa: E402
from rnnctl.viz.compare import compare_runs  # noqa: E402
from rnnctl.viz.compare import main as compare_main  # noqa: E402
from rnnctl.viz.figures import FIGURES, LAMBDA2_LABEL, build_figures, infeasible_spans  # noqa: E402
from rnnctl.viz.figures3d import build_figures_3d  # noqa: E402
from rnnctl.viz.geometry import cylinder_profile, outlines  # noqa: E402
from rnnctl.viz.snapshots import plot_snapshots, worst_tick  # noqa: E402


@functools.cache
def run(name: str, duration: float = 1.0, solver: str = "rnn"):
    return simulate(load_scenario(name).with_overrides(duration=duration), solver)


@functools.cache
def tilted_cylinder_run():
    """iiwa-cylinder with the cylinder lying along x, well away from the arm (0.2 s)."""
    data = scenario_dict("iiwa-cylinder")
    data["duration"] = 0.2
    data["obstacles"] = [
        {"kind": "cylinder", "center": [0.3, 0.5, 0.8], "radius": 0.1, "height": 0.6, "axis": [1.0, 0.0, 0.0]}
    ]
    return simulate(parse_scenario(data, "tilted.toml"), "rnn")


def patches(ax) -> dict:
    return {p.get_gid(): p for p in ax.patches if p.get_gid()}


def test_snapshot_cylinder_at_true_size():
    result = run("iiwa-cylinder")
    ob = result.scenario.obstacles[0]
    d = result.scenario.parameters.safety_distance
    fig = plot_snapshots(result, "t")
    found = patches(fig.axes[0])
    body, keep = found["obstacle-body-0"], found["obstacle-keepout-0"]
    assert isinstance(body, Circle) and isinstance(keep, Circle)
    assert body.get_radius() == pytest.approx(ob.radius)  # R = 0.15 m, not d
    assert keep.get_radius() == pytest.approx(ob.radius + d)  # R + d = 0.20 m
    np.testing.assert_allclose(body.center, ob.center[:2])
    plt.close(fig)


def test_snapshot_sphere_and_point_at_true_size():
    result = run("panda-sphere")
    ob, d = result.scenario.obstacles[0], result.scenario.parameters.safety_distance
    fig = plot_snapshots(result, "t")
    found = patches(fig.axes[0])
    assert found["obstacle-body-0"].get_radius() == pytest.approx(ob.radius)
    assert found["obstacle-keepout-0"].get_radius() == pytest.approx(ob.radius + d)
    plt.close(fig)

    result = run("multi-obstacle")
    d = result.scenario.parameters.safety_distance
    fig = plot_snapshots(result, "t")
    found = patches(fig.axes[0])
    refs = result.trajectory.obstacle_points[worst_tick(result.trajectory)]
    for c, ref in enumerate(refs):
        assert f"obstacle-body-{c}" not in found  # a point has no body
        assert found[f"obstacle-keepout-{c}"].get_radius() == pytest.approx(d)
        np.testing.assert_allclose(found[f"obstacle-keepout-{c}"].center, ref)
    plt.close(fig)


def test_snapshot_tilted_cylinder_projection():
    """Seen across its axis a cylinder is a rectangle: H × 2R, and its keep-out (H + 2d) × 2(R + d)."""
    result = tilted_cylinder_run()
    ob, d = result.scenario.obstacles[0], result.scenario.parameters.safety_distance
    fig = plot_snapshots(result, "t")
    found = patches(fig.axes[0])
    for gid, (length, width) in {
        "obstacle-body-0": (ob.height, 2 * ob.radius),
        "obstacle-keepout-0": (ob.height + 2 * d, 2 * (ob.radius + d)),
    }.items():
        assert isinstance(found[gid], Polygon)
        xy = found[gid].get_xy()
        np.testing.assert_allclose(np.ptp(xy, axis=0), [length, width], atol=1e-3)
        np.testing.assert_allclose((xy.max(axis=0) + xy.min(axis=0)) / 2, ob.center[:2], atol=1e-3)
    plt.close(fig)


def test_cylinder_keep_out_profile_is_at_distance_d():
    """Every vertex of the offset profile is at distance d from the solid cylinder (exact rims)."""
    radius, height, d = 0.15, 2.0, 0.05
    profile = cylinder_profile(radius, height, d, arc=16)
    r, h = profile[:, 0], profile[:, 1]
    dr, dz = r - radius, np.abs(h) - height / 2
    dist = np.where((dr > 0) & (dz > 0), np.hypot(np.maximum(dr, 0), np.maximum(dz, 0)), np.maximum(dr, dz))
    np.testing.assert_allclose(dist, d, atol=1e-12)
    body, keep = outlines(load_scenario("iiwa-cylinder").obstacles[0], d, (0, 1))
    assert (body.radius, keep.radius) == (pytest.approx(radius), pytest.approx(radius + d))


def test_critical_point_radii_drawn():
    result = run("iiwa-cylinder")
    k = worst_tick(result.trajectory)
    fig = plot_snapshots(result, "t")
    circles = [p for p in fig.axes[0].patches if isinstance(p, Circle) and not p.get_gid()]
    for point, r in zip(result.robot.points_at(result.trajectory.q[k])[0], result.robot.radii, strict=True):
        assert any(
            c.get_radius() == pytest.approx(r) and np.allclose(c.center, point[:2]) for c in circles
        ), f"no circle of radius {r} at {point[:2]}"
    plt.close(fig)


def _horizontal_lines(ax) -> set[float]:
    return {
        round(float(line.get_ydata()[0]), 9)
        for line in ax.lines
        if len(set(np.atleast_1d(line.get_ydata()))) == 1 and line.get_linestyle() == "--"
    }


def test_limit_lines_and_infeasible_shading():
    result = run("single-obstacle")
    figs = build_figures(result)
    robot, traj = result.robot, result.trajectory
    assert _horizontal_lines(figs["joint_velocities.png"].axes[0]) == {-1.0, 1.0}  # ±θ̇⁺ of planar4
    assert _horizontal_lines(figs["joint_angles.png"].axes[0]) == {-3.0, 3.0}
    np.testing.assert_array_equal(robot.v_max, 1.0)
    spans = infeasible_spans(traj.t, traj.infeasible)
    assert traj.infeasible.sum() > 100 and spans  # the start-up ticks of single-obstacle
    dt = traj.t[1] - traj.t[0]
    assert sum(b - a for a, b in spans) == pytest.approx(traj.infeasible.sum() * dt)
    for name in FIGURES[:5]:
        shaded = [p for p in figs[name].axes[0].patches if isinstance(p, Rectangle)]
        extents = sorted((p.get_x(), p.get_x() + p.get_width()) for p in shaded)
        np.testing.assert_allclose(extents, spans, err_msg=name)
    for fig in figs.values():
        plt.close(fig)


def test_joint_limits_per_joint_and_unbounded_not_drawn():
    result = run("iiwa-cylinder")
    figs = build_figures(result)
    robot = result.robot
    expected = {round(float(v), 9) for v in np.concatenate([robot.q_min, robot.q_max])}
    assert _horizontal_lines(figs["joint_angles.png"].axes[0]) == expected
    for fig in figs.values():
        plt.close(fig)


def test_every_axis_has_units():
    """Every labelled axis of every figure says its unit in brackets; the main axes label all of theirs."""
    for name in ("single-obstacle", "iiwa-cylinder"):
        result = run(name)
        figs = build_figures(result)
        if result.robot.m == 3:
            figs.update(build_figures_3d(result))
        for fname, fig in figs.items():
            for ax in fig.axes:
                names = ["x", "y"] + (["z"] if ax.name == "3d" else [])
                labels = {n: getattr(ax, f"get_{n}label")() for n in names}
                if ax is fig.axes[0]:
                    assert all(labels.values()), (fname, labels)
                for axis, label in labels.items():
                    assert not label or re.search(r"\[[^\]]+\]", label), (fname, axis, label)
            plt.close(fig)


def test_lambda2_unit():
    figs = build_figures(run("single-obstacle"))
    assert figs["lambda2.png"].axes[0].get_ylabel() == LAMBDA2_LABEL == "λ2 [rad²·s⁻¹·m⁻¹]"
    for fig in figs.values():
        plt.close(fig)


def test_compare_runs(tmp_path):
    dirs = []
    for solver in ("rnn", "osqp"):
        dirs.append(tmp_path / solver)
        write_run(run("single-obstacle", 0.5, solver), dirs[-1])
    out = compare_runs(dirs, tmp_path / "compare.png")
    assert out.stat().st_size > 10_000
    other = tmp_path / "multi"
    write_run(run("multi-obstacle", 1.0), other)
    with pytest.raises(RunFolderError, match="different scenarios"):
        compare_runs([dirs[0], other], tmp_path / "x.png")
    assert compare_main([str(dirs[0]), str(tmp_path / "nothing"), "--out", str(tmp_path / "y.png")]) == 2


def test_compare_rejects_a_folder_without_metrics(tmp_path, capsys):
    (tmp_path / "metrics.json").write_text(json.dumps([1, 2]))
    assert compare_main([str(tmp_path), "--out", str(tmp_path / "y.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rnnctl: error: ") and "metrics" in err[0]
