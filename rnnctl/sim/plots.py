"""Figures of a run: the panels of the paper's Figures 3 and 5 (matplotlib, PNG)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

#: File names written by :func:`plot_run` for every run (3-D runs add path3d/snapshots3d).
FIGURES = (
    "tracking_error.png",
    "clearance.png",
    "joint_velocities.png",
    "joint_angles.png",
    "lambda2.png",
    "snapshots.png",
)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _pair_names(result) -> list[str]:
    names = [cp.name for cp in result.robot.critical_points]
    b = result.trajectory.obstacle_points.shape[1]
    return [f"{a}–O{j + 1}" for a in names for j in range(b)]


def plot_run(result, out_dir: Path) -> list[Path]:
    """Write the figures of ``result`` (a SimulationResult) into ``out_dir``; return their paths."""
    out_dir = Path(out_dir)
    log, sc = result.trajectory, result.scenario
    t = log.t
    d = sc.parameters.safety_distance
    title = f"{sc.name} — {result.metrics['solver']}" + ("" if sc.parameters.avoidance else " (no avoidance)")
    paths = []

    fig, ax = plt.subplots(figsize=(6, 3.5))
    err = np.abs(log.xd - log.x)
    for i, lab in enumerate("xyz"[: err.shape[1]]):
        ax.semilogy(t, np.maximum(err[:, i], 1e-12), label=f"|e_{lab}|")
    ax.semilogy(t, np.maximum(np.linalg.norm(log.xd - log.x, axis=1), 1e-12), "k", lw=1, label="|e|")
    ax.set(xlabel="t [s]", ylabel="tracking error [m]", title=title)
    ax.legend(fontsize=8)
    paths.append(_save(fig, out_dir / "tracking_error.png"))

    fig, ax = plt.subplots(figsize=(6, 3.5))
    if log.clearance.size:
        names = _pair_names(result)
        mins = log.clearance.min(axis=0)
        for k in np.argsort(mins)[:6]:
            ax.plot(t, log.clearance[:, k], label=names[k] if k < len(names) else f"pair {k}")
        ax.axhline(d, color="r", ls="--", lw=1, label="d")
    ax.set(xlabel="t [s]", ylabel="clearance |O_j A_i| − r_i [m]", title=title)
    ax.legend(fontsize=8)
    paths.append(_save(fig, out_dir / "clearance.png"))

    for fname, data, ylabel in (
        ("joint_velocities.png", log.qdot, "θ̇ [rad/s]"),
        ("joint_angles.png", log.q, "θ [rad]"),
    ):
        fig, ax = plt.subplots(figsize=(6, 3.5))
        for j in range(data.shape[1]):
            ax.plot(t, data[:, j], label=f"joint {j + 1}")
        ax.set(xlabel="t [s]", ylabel=ylabel, title=title)
        ax.legend(fontsize=8, ncol=2)
        paths.append(_save(fig, out_dir / fname))

    fig, ax = plt.subplots(figsize=(6, 3.5))
    if log.lambda2.size:
        active = np.flatnonzero(np.abs(log.lambda2).max(axis=0) > 0)
        names = _pair_names(result)
        for k in active[:8]:
            ax.plot(t, log.lambda2[:, k], label=names[k] if k < len(names) else f"row {k}")
        if active.size:
            ax.legend(fontsize=8)
    ax.set(xlabel="t [s]", ylabel="λ2", title=title)
    paths.append(_save(fig, out_dir / "lambda2.png"))

    paths.append(_snapshots(result, out_dir / "snapshots.png", title))
    return paths


def _snapshots(result, path: Path, title: str) -> Path:
    """Arm configurations every 0.5 s (projected on the task plane) with the obstacles."""
    log, robot = result.trajectory, result.robot
    axes = list(robot.task_axes[:2]) if robot.m >= 2 else [0, 1]
    fig, ax = plt.subplots(figsize=(5.5, 5))
    step = max(1, int(round(0.5 / result.scenario.control_dt)))
    idx = np.arange(0, len(log.t), step)
    for k, i in enumerate(idx):
        joints, tip = robot.positions_3d(log.q[i])
        chain = np.vstack([joints, tip])[:, axes]
        ax.plot(
            chain[:, 0],
            chain[:, 1],
            "-o",
            color=plt.cm.viridis(k / max(len(idx) - 1, 1)),
            ms=2,
            lw=0.8,
            alpha=0.7,
        )
    ax.plot(log.xd[:, 0], log.xd[:, 1], "k--", lw=1, label="x_d")
    ax.plot(log.x[:, 0], log.x[:, 1], "b", lw=1, label="x")
    if log.obstacle_points.size:
        d = result.scenario.parameters.safety_distance
        first, last = log.obstacle_points[0], log.obstacle_points[-1]
        ax.plot(first[:, 0], first[:, 1], "rx", label="obstacle (t=0)")
        if not np.allclose(first, last):
            ax.plot(last[:, 0], last[:, 1], "r+", label="obstacle (end)")
        for p in last:
            ax.add_patch(plt.Circle((p[0], p[1]), d, color="r", fill=False, ls=":", lw=0.8))
    ax.set_aspect("equal")
    ax.set(xlabel="x [m]", ylabel="y [m]", title=title)
    ax.legend(fontsize=8, loc="lower right")
    return _save(fig, path)
