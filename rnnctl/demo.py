"""``make demo``: every planar scenario × solver, figures and a summary table in ``out/``.

Run ``python -m rnnctl.demo [--out DIR] [--solvers rnn osqp proxqp] [--scenarios …]``.
Each run goes to ``DIR/<scenario>-<solver>/`` (as ``rnnctl simulate`` writes it);
``DIR/summary.md`` and ``DIR/summary.csv`` hold one row per run.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path

from rnnctl.atomic import atomic_write, check_writable_folder, slug
from rnnctl.exceptions import RnnctlError
from rnnctl.scenario import load_scenario, shipped_scenarios
from rnnctl.sim import simulate
from rnnctl.sim.run_folder import write_run
from rnnctl.viz.figures import write_figures

COLUMNS = (
    "scenario",
    "solver",
    "avoidance",
    "min_clearance_m",
    "min_clearance_after_0_5s_m",
    "tracking_error_steady_max_m",
    "infeasible_ticks",
    "max_joint_limit_violation_rad",
    "max_velocity_limit_violation_rad_s",
    "wall_time_s",
    "tick_time_median_us",
)


def planar_scenarios() -> list[str]:
    """Shipped scenarios whose robot is the planar arm."""
    return [n for n in shipped_scenarios() if load_scenario(n).robot.startswith("planar")]


def summary_markdown(rows: list[dict]) -> str:
    """The summary table as Markdown."""
    head = (
        "| scenario | solver | min clearance [m] | after 0.5 s [m] | steady error [m] | infeasible ticks "
        "| wall [s] | tick median [µs] |"
    )
    lines = [head, "|" + "---|" * 8]
    for r in rows:
        lines.append(
            f"| {r['scenario']}{'' if r['avoidance'] else ' (no avoidance)'} | {r['solver']} | "
            f"{r['min_clearance_m']:.4f} | {r['min_clearance_after_0_5s_m']:.4f} | "
            f"{r['tracking_error_steady_max_m']:.1e} | {r['infeasible_ticks']} | {r['wall_time_s']:.2f} | "
            f"{r['tick_time_median_us']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rnnctl.demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out")
    parser.add_argument("--solvers", nargs="+", default=["rnn", "osqp", "proxqp"])
    parser.add_argument("--scenarios", nargs="+", default=None, help="default: every planar scenario")
    parser.add_argument(
        "--no-avoidance-too",
        action="store_true",
        help="also run each scenario without the obstacle rows (rnn only)",
    )
    args = parser.parse_args(argv)
    from rnnctl.budget import set_budget_mode

    set_budget_mode("offline")  # the demo's figures do not depend on the machine's load
    out = Path(args.out)
    rows = []
    try:
        check_writable_folder(out)
        names = args.scenarios or planar_scenarios()
        runs = [(n, s, True) for n in names for s in args.solvers]
        if args.no_avoidance_too:
            runs += [(n, "rnn", False) for n in names]
        for name, solver, avoid in runs:
            sc = load_scenario(name).with_overrides(avoidance=avoid)
            result = simulate(sc, solver)
            run_name = f"{slug(sc.name)}-{result.metrics['solver']}{'' if avoid else '-noavoid'}"
            write_run(result, out / run_name, write_figures)
            rows.append({k: result.metrics[k] for k in COLUMNS})
            r = rows[-1]
            print(
                f"{name:20s} {r['solver']:9s} clearance {r['min_clearance_m']:.4f} m  steady error "
                f"{r['tracking_error_steady_max_m']:.1e} m  wall {r['wall_time_s']:.2f} s",
                flush=True,
            )
    except RnnctlError as exc:
        print(f"rnnctl.demo: error: {exc}", file=sys.stderr)
        return 2
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS)
    writer.writeheader()
    writer.writerows(rows)
    try:
        atomic_write(out / "summary.csv", buf.getvalue())
        atomic_write(out / "summary.md", summary_markdown(rows))
    except RnnctlError as exc:
        print(f"rnnctl.demo: error: {exc}", file=sys.stderr)
        return 2
    print(f"\nsummary written to {out / 'summary.md'}")
    print(summary_markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
