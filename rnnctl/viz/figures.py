r"""Figures of a run: the panels of the paper's Figures 3 and 5 (matplotlib, PNG).

Every time plot shades the ticks where QP (11) was infeasible (``trajectory.infeasible``);
the joint plots carry the limits the QP enforces: ±θ̇⁺ (``robot.v_max``) and θ⁻, θ⁺
(``robot.q_min``, ``robot.q_max``; unbounded joints have none to draw).

Unit of λ2. The multiplier of a row of (11d), J_o θ̇ ≤ B, scales that row in the
Lagrangian ½|θ̇|² + λ2ᵀ(J_o θ̇ − B): the cost is in [rad²/s²] and the row in [m/s], so
λ2 is in [rad²/s²] / [m/s] = [rad²·s⁻¹·m⁻¹] (revolute joints).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rnnctl.viz.snapshots import plot_snapshots  # noqa: E402

#: File names written by :func:`plot_run` for every run (3-D runs add path3d/snapshots3d).
FIGURES = (
    "tracking_error.png",
    "clearance.png",
    "joint_velocities.png",
    "joint_angles.png",
    "lambda2.png",
    "snapshots.png",
)

#: Axis label of the obstacle multipliers (see the module docstring for the unit).
LAMBDA2_LABEL = "λ2 [rad²·s⁻¹·m⁻¹]"
INFEASIBLE_LABEL = "QP (11) infeasible"


def save(fig, path: Path) -> Path:
    """Lay out, write (PNG, 110 dpi) and close ``fig``; return ``path``."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def title_of(result) -> str:
    """``scenario — solver``, with "(no avoidance)" when the obstacle rows were off."""
    sc = result.scenario
    avoid = result.metrics.get("avoidance", True) if sc is None else sc.parameters.avoidance
    name = result.metrics.get("scenario", "") if sc is None else sc.name
    return f"{name} — {result.metrics['solver']}" + ("" if avoid else " (no avoidance)")


def infeasible_spans(t: np.ndarray, infeasible: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) times [s] of the runs of consecutive infeasible ticks (each tick spans dt)."""
    flags = np.asarray(infeasible, bool)
    if not flags.any():
        return []
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t[s]), float(t[e]) + dt) for s, e in zip(starts, ends, strict=True)]


def shade_infeasible(ax, t: np.ndarray, infeasible: np.ndarray) -> None:
    """Shade the infeasible ticks on a time axis (one legend entry)."""
    for k, (a, b) in enumerate(infeasible_spans(t, infeasible)):
        ax.axvspan(a, b, color="0.6", alpha=0.25, lw=0, label=INFEASIBLE_LABEL if k == 0 else None)


def _limit_lines(ax, lower: np.ndarray, upper: np.ndarray, colours, symbol: str, unit: str) -> None:
    """Dashed lines at the finite limits: one black pair if all joints share them, else per joint."""
    finite = np.isfinite(lower) & np.isfinite(upper)
    if not finite.any():
        return
    if np.ptp(lower[finite]) < 1e-12 and np.ptp(upper[finite]) < 1e-12:
        lo, hi = float(lower[finite][0]), float(upper[finite][0])
        value = f"±{hi:g}" if abs(lo + hi) < 1e-12 else f"{lo:g}, {hi:g}"
        ax.axhline(hi, color="k", ls="--", lw=0.9, label=f"{symbol} = {value} {unit}")
        ax.axhline(lo, color="k", ls="--", lw=0.9)
        return
    first = True
    for j in np.flatnonzero(finite):
        for value in (lower[j], upper[j]):
            ax.axhline(
                value, color=colours[j], ls="--", lw=0.7, label=f"{symbol} (per joint)" if first else None
            )
            first = False


def _time_plot(result, ylabel: str, draw):
    fig, ax = plt.subplots(figsize=(7.8, 3.8))
    log = result.trajectory
    shade_infeasible(ax, log.t, log.infeasible)
    draw(ax)
    ax.set(xlabel="t [s]", ylabel=ylabel, title=title_of(result))
    ax.set_xlim(log.t[0], log.t[-1])
    handles, _ = ax.get_legend_handles_labels()
    if handles:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    return fig


def plot_run(result, out_dir: Path) -> list[Path]:
    """Write the figures of ``result`` into ``out_dir``; return their paths.

    Args:
        result: A :class:`rnnctl.sim.SimulationResult` or a :class:`rnnctl.viz.RunFolder`.
        out_dir: Existing folder to write into.
    """
    return [save(fig, Path(out_dir) / name) for name, fig in build_figures(result).items()]


def body_names(robot, result) -> list[str]:
    """The name of each body (the spheres one joint carries): its first sphere's link."""
    tables = result.controller.problem.bodies if getattr(result, "controller", None) else None
    if tables is None:
        from rnnctl.qp.bodies import body_tables

        tables = body_tables(robot, None)
    return [robot.point_links[tables.members[tables.start[g]]] for g in range(tables.joints.shape[0])]


def write_figures(result, out_dir: Path) -> list[Path]:
    """Every figure of a run into ``out_dir``: :func:`plot_run`'s, and the 3-D ones of a 3-D run
    (:func:`rnnctl.viz.figures3d.plot_3d`). The ``extras`` of :func:`rnnctl.sim.run_folder.write_run`."""
    paths = plot_run(result, out_dir)
    if result.robot.m == 3:
        from rnnctl.viz.figures3d import plot_3d

        paths += plot_3d(result, out_dir)
    return paths


def build_figures(result) -> dict:
    """The figures of :data:`FIGURES`, by file name (open matplotlib figures: save or close them)."""
    log, robot = result.trajectory, result.robot
    t = log.t
    d = float(result.metrics["safety_distance_m"])
    colours = [plt.cm.tab10(j % 10) for j in range(robot.n)]
    bodies = body_names(robot, result)

    def tracking(ax):
        err = np.abs(log.xd - log.x)
        for i, lab in enumerate("xyz"[: err.shape[1]]):
            ax.semilogy(t, np.maximum(err[:, i], 1e-12), lw=0.9, label=f"|e_{lab}|")
        ax.semilogy(t, np.maximum(np.linalg.norm(log.xd - log.x, axis=1), 1e-12), "k", lw=1, label="|e|")

    def clearance(ax):
        body = np.where(np.isfinite(log.body_clearance), log.body_clearance, np.nan)
        low = np.nanmin(body, axis=0) if body.size and np.isfinite(body).any() else np.array([])
        for k in np.argsort(np.where(np.isfinite(low), low, np.inf))[:6] if low.size else []:
            if np.isfinite(low[k]):
                ax.plot(t, body[:, k], lw=1, label=bodies[k])
        own = np.where(np.isfinite(log.self_clearance), log.self_clearance, np.nan)
        if np.isfinite(own).any():
            ax.plot(t, own, "k:", lw=1, label="self (nearest pair of links)")
        ax.axhline(d, color="r", ls="--", lw=1, label=f"d = {d:g} m")
        finite = log.clearance[np.isfinite(log.clearance)]
        if finite.size and finite.min() < d / 2:  # near a collision: show where 0 is
            ax.axhline(0.0, color="k", lw=0.6, label="contact (0 m)")

    def velocities(ax):
        for j in range(robot.n):
            ax.plot(t, log.qdot[:, j], color=colours[j], lw=0.9, label=f"joint {j + 1}")
        _limit_lines(ax, -robot.v_max, robot.v_max, colours, "±θ̇⁺", "rad/s")

    def angles(ax):
        theta = robot.joint_angles(log.q)
        for j in range(robot.n):
            ax.plot(t, theta[:, j], color=colours[j], lw=0.9, label=f"joint {j + 1}")
        _limit_lines(ax, robot.q_min, robot.q_max, colours, "θ⁻, θ⁺", "rad")

    def multipliers(ax):
        if log.lambda2.size:
            active = np.flatnonzero(np.abs(log.lambda2).max(axis=0) > 0)
            for k in active[:8]:
                ax.plot(t, log.lambda2[:, k], lw=1, label=f"row {k + 1}")

    return {
        "tracking_error.png": _time_plot(result, "tracking error [m]", tracking),
        "clearance.png": _time_plot(result, "clearance per body, min |O_j A_i| − r_i [m]", clearance),
        "joint_velocities.png": _time_plot(result, "θ̇ [rad/s]", velocities),
        "joint_angles.png": _time_plot(result, "θ [rad]", angles),
        "lambda2.png": _time_plot(result, LAMBDA2_LABEL, multipliers),
        "snapshots.png": plot_snapshots(result, title_of(result)),
    }
