"""Solvers side by side: clearance and tracking error of several runs of one scenario, overlaid.

Run ``python -m rnnctl.viz.compare OUT1 OUT2 … --out FILE`` on run folders written by
``rnnctl simulate`` (e.g. ``out/single-obstacle-rnn``, ``…-osqp``, ``…-proxqp``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rnnctl.exceptions import RnnctlError, RunFolderError

#: Line styles cycled over the runs, so that curves lying on one another stay visible.
STYLES = ("-", "--", ":", "-.")


def _label(metrics: dict) -> str:
    return metrics["solver"] + ("" if metrics.get("avoidance", True) else " (no avoidance)")


def _error_note(metrics: dict) -> str:
    """Steady-state error, or the final one for a run shorter than ``steady_after`` (steady is null)."""
    steady = metrics.get("tracking_error_steady_max_m")
    if isinstance(steady, (int, float)):
        return f"steady max {steady:.1e} m"
    return f"final {metrics['tracking_error_final_m']:.1e} m"


def compare_runs(run_dirs, out_file: str | Path) -> Path:
    """Plot min clearance and tracking error against time for runs of one scenario.

    Args:
        run_dirs: Run folders (at least one) of the same scenario.
        out_file: PNG file to write.

    Returns:
        ``out_file``.

    Raises:
        RunFolderError: A folder is not a run folder, or the runs are of different scenarios.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from rnnctl.sim.run_folder import load_run
    from rnnctl.viz.figures import INFEASIBLE_LABEL, save, shade_infeasible

    runs = [load_run(p, with_scenario=False) for p in run_dirs]
    if not runs:
        raise RunFolderError(".", "no run folders to compare")
    names = {r.metrics["scenario"] for r in runs}
    if len(names) > 1:
        listing = ", ".join(f"{r.path} ({r.metrics['scenario']})" for r in runs)
        raise RunFolderError(runs[0].path, f"runs of different scenarios cannot be compared: {listing}")
    d = float(runs[0].metrics["safety_distance_m"])
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.8, 6.4), sharex=True)
    for k, run in enumerate(runs):
        traj, style = run.trajectory, STYLES[k % len(STYLES)]
        colour = plt.cm.tab10(k % 10)
        if np.isfinite(traj.clearance).any():
            top.plot(
                traj.t,
                np.where(np.isfinite(traj.clearance), traj.clearance, np.nan),
                style,
                color=colour,
                lw=1.2,
                label=f"{_label(run.metrics)}: min {run.metrics['min_clearance_m']:.4f} m",
            )
        err = np.linalg.norm(traj.x - traj.xd, axis=1)
        bottom.semilogy(
            traj.t,
            np.maximum(err, 1e-12),
            style,
            color=colour,
            lw=1.2,
            label=f"{_label(run.metrics)}: {_error_note(run.metrics)}",
        )
    first = runs[0].trajectory
    for ax in (top, bottom):
        shade_infeasible(ax, first.t, first.infeasible)
    top.axhline(d, color="r", lw=0.8, label=f"d = {d:g} m")
    top.set(ylabel="min clearance over pairs [m]", title=f"{names.pop()}: solvers compared")
    bottom.set(xlabel="t [s]", ylabel="tracking error |x_d − x| [m]")
    for ax in (top, bottom):
        handles, labels = ax.get_legend_handles_labels()
        if INFEASIBLE_LABEL in labels:  # the shading is of the first run's infeasible ticks
            labels[labels.index(INFEASIBLE_LABEL)] = f"{INFEASIBLE_LABEL} ({_label(runs[0].metrics)})"
        ax.legend(handles, labels, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    bottom.set_xlim(first.t[0], first.t[-1])
    out_file = Path(out_file)
    return save(fig, out_file)


def main(argv: list[str] | None = None) -> int:
    """``python -m rnnctl.viz.compare OUT_DIR … --out FILE``; one error line and exit 2 on bad input."""
    parser = argparse.ArgumentParser(prog="python -m rnnctl.viz.compare", description=__doc__.splitlines()[0])
    parser.add_argument("run_dirs", nargs="+", metavar="OUT_DIR", help="run folders of one scenario")
    parser.add_argument("--out", required=True, metavar="FILE", help="PNG file to write")
    args = parser.parse_args(argv)
    try:
        path = compare_runs(args.run_dirs, args.out)
    except RnnctlError as exc:
        print(f"rnnctl: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
