"""The report's figure: time vs accuracy on the same QPs, and the full tick against its bars."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import matplotlib
import numpy as np

from rnnctl.bench.format import label, of_kind
from rnnctl.bench.rows import Row, SequenceRow, TickRow

#: Errors below this are drawn at it (log axis).
ERROR_FLOOR = 1e-16


def _empty(ax, text: str) -> None:
    ax.set_axis_off()
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)


def _sequences(ax, rows: list[Row]) -> None:
    groups = defaultdict(list)
    for r in of_kind(rows, SequenceRow):
        if r.found and np.isfinite(r.time_p50_us) and np.isfinite(r.error_p95):
            groups[label(r)].append(r)
    if not groups:
        _empty(ax, "no completed sequence rows in this run")
        return
    cmap = matplotlib.colormaps["tab20"]
    for i, (name, rs) in enumerate(sorted(groups.items())):
        ax.scatter(
            [r.time_p50_us for r in rs],
            [max(r.error_p95, ERROR_FLOOR) for r in rs],
            label=name,
            marker="os^vD<>ph*XP"[i % 12],
            s=28,
            color=cmap(i % 20),
        )
    ax.axhline(1e-6, color="k", lw=0.8, ls="--", label="target p95 ≤ 1e-6")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("time per tick, p50 [µs]")
    ax.set_ylabel(f"p95 |θ̇ − θ̇*|∞ over all ticks [rad/s] (0 drawn at {ERROR_FLOOR:g})")
    ax.set_title("Same QPs (one marker per scenario)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.13))


def _ticks(ax, rows: list[Row]) -> None:
    ticks = [r for r in of_kind(rows, TickRow) if r.found]
    if not ticks:
        _empty(ax, "no tick rows in this run")
        return
    scenarios = list(dict.fromkeys(r.scenario for r in ticks))
    x = np.arange(len(scenarios))
    by = {(r.scenario, r.solver): r for r in ticks}
    width = 0.27
    for j, (what, color) in enumerate((("floor", "0.6"), ("rnn", "C0"), ("daqp", "C3"))):
        solver = "rnn" if what == "floor" else what
        vals = [
            getattr(by[(s, solver)], "floor_p50_us" if what == "floor" else "tick_p50_us")
            if (s, solver) in by
            else np.nan
            for s in scenarios
        ]
        ax.bar(
            x + (j - 1) * width,
            vals,
            width,
            color=color,
            label=f"{what} p50" if what != "floor" else "Pinocchio floor p50",
        )
        if what != "floor":
            bars = [by[(s, what)].bar_us if (s, what) in by else np.nan for s in scenarios]
            ax.scatter(
                x + (j - 1) * width,
                bars,
                marker="_",
                s=200,
                color="k",
                zorder=3,
                label="bar" if what == "rnn" else None,
            )
    ax.set_xticks(x, scenarios, rotation=45, ha="right", fontsize=7)
    ax.set_yscale("log")
    ax.set_ylabel("per tick [µs]")
    ax.set_title("Full tick vs bar (rnn: 2×floor; daqp: floor + 1.5×raw)")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")


def plot(rows: list[Row], path: Path) -> Path | None:
    """Write the figure to ``path`` (PNG); None if there is nothing to draw."""
    if not of_kind(rows, SequenceRow) and not of_kind(rows, TickRow):
        return None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(13, 6.2))
    _sequences(a, rows)
    _ticks(b, rows)
    fig.tight_layout()
    path = Path(path)
    from rnnctl.atomic import atomic_path

    with atomic_path(path) as staged:  # the figure appears whole or not at all
        fig.savefig(staged, dpi=110)
    plt.close(fig)
    return path
