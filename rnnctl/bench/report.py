"""Markdown report and time-vs-accuracy plot generated from the benchmark CSV alone."""

from __future__ import annotations

import csv
import json
import math
import os
import platform
import tempfile
from collections import defaultdict
from importlib import metadata
from pathlib import Path

import numpy as np

#: Shift of the shifted geometric mean, in the unit of the averaged numbers ([µs] for times).
SHIFT = 10.0

_LIBRARIES = (
    "rnnctl",
    "numpy",
    "numba",
    "pin",
    "qpsolvers",
    "osqp",
    "proxsuite",
    "daqp",
    "quadprog",
    "clarabel",
    "matplotlib",
)


def shifted_geometric_mean(values, shift: float = SHIFT) -> float:
    """exp(mean(log(v + shift))) − shift; inf if any value is inf (a failed run)."""
    v = np.asarray([float(x) for x in values], dtype=float)
    if not v.size:
        return math.nan
    if not np.all(np.isfinite(v)):
        return math.inf
    return float(np.exp(np.mean(np.log(v + shift))) - shift)


def read_rows(csv_path: Path) -> list[dict]:
    """The CSV rows with numbers parsed (empty cells stay empty strings)."""
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k, v in r.items():
            if k in ("kind", "scenario", "robot", "solver", "settings", "mode", "error", "solver_settings"):
                continue
            if k == "found":
                r[k] = v == "True"
            elif v != "":
                r[k] = float(v)
    return rows


def machine() -> dict:
    """Platform, CPU model (from /proc/cpuinfo) and core count."""
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu,
        "cores": os.cpu_count(),
    }


def versions() -> dict:
    """Installed versions of the libraries involved."""
    out = {}
    for name in _LIBRARIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _f(x, digits=3) -> str:
    if x == "" or x is None:
        return ""
    if isinstance(x, bool):
        return str(x)
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf"
    if x != 0 and (abs(x) < 1e-3 or abs(x) >= 1e5):
        return f"{x:.{digits - 1}e}"
    return f"{x:.{digits}g}"


def _table(header: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(_f(c) if not isinstance(c, str) else c for c in r) + " |" for r in rows]
    return out + [""]


def _num(x) -> float:
    return math.nan if x == "" else float(x)


def _label(r: dict) -> str:
    return r["solver"] if r["mode"] in ("step", "closed-loop") else f"{r['solver']} ({r['mode']})"


def plot(rows: list[dict], path: Path) -> Path | None:
    """Per-tick time p50 vs median |θ̇ − θ̇*|∞, one marker per solver and scenario."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    same = [
        r
        for r in rows
        if r["kind"] in ("same-qp", "fast-tick")
        and r["found"]
        and r["mode"] != "closed-loop"
        and isinstance(r.get("error_median"), float)
        and np.isfinite(r["time_p50_us"])
    ]
    if not same:
        return None
    groups = defaultdict(list)
    for r in same:
        groups[_label(r)].append(r)
    fig, ax = plt.subplots(figsize=(8, 5))
    colors = plt.get_cmap("tab20").colors
    for i, (label, rs) in enumerate(sorted(groups.items())):
        err = np.array([max(r["error_median"], 1e-17) for r in rs])
        t = np.array([r["time_p50_us"] for r in rs])
        ax.scatter(
            t, err, label=label, marker="os^vD<>ph*XP8"[i % 13], s=30, color=colors[(2 * i) % 20 + (i >= 10)]
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("per-tick time, median [µs]")
    ax.set_ylabel("median |θ̇ − θ̇*|∞ [rad/s]")
    ax.set_title("Same QPs: time vs accuracy (one marker per scenario)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def render(rows: list[dict], plot_name: str | None, command: str = "") -> str:
    """The Markdown report of the benchmark rows."""
    lines = ["# rnnctl benchmark: RNN vs QP solvers on identical QPs (11), and the fast tick", ""]
    if command:
        lines += ["Regenerate with:", "", "```", command, "```", ""]
    m = machine()
    lines += [
        "## Machine and libraries",
        "",
        f"- platform: {m['platform']}, Python {m['python']}",
        f"- CPU: {m['cpu']} ({m['cores']} cores)",
        "- libraries: " + ", ".join(f"{k} {v}" for k, v in versions().items()),
        "",
        "Timings on a shared, noisy machine: compare rows of the same run, not across runs.",
        "",
    ]
    same = [r for r in rows if r["kind"] == "same-qp"]
    scen = sorted({r["scenario"] for r in same})
    lines += [
        "## Same-QP comparison",
        "",
        "Each solver gets the identical QP sequence (contiguous windows of a DAQP closed-loop run, a few "
        "warm-up ticks excluded). Time: per-tick `perf_counter_ns` around the solve (QP assembly outside). "
        "For QP solvers it is the whole `solver.step` (qpsolvers interface + hard QP, softened QP on "
        "infeasible ticks); `daqp (raw)` is `daqp.solve` alone on prebuilt arrays; for the RNN it is the "
        "compiled kernels (`call p50` is the public `RNN.step`/`RNN.solve`). Error: |θ̇ − θ̇*|∞ against "
        "DAQP (softened problem on infeasible ticks). Residuals (qpsolvers' `primal_residual`, "
        "`dual_residual`, `duality_gap`) on feasible ticks only. Success: the solver reported a finite "
        "solution; accurate: error ≤ 1e-6.",
        "",
    ]
    by_solver = defaultdict(list)
    for r in same:
        by_solver[_label(r)].append(r)
    summary = []
    for label, rs in sorted(
        by_solver.items(), key=lambda kv: shifted_geometric_mean([r["time_p50_us"] for r in kv[1]])
    ):
        summary.append(
            [
                label,
                len(rs),
                shifted_geometric_mean([r["time_p50_us"] for r in rs]),
                shifted_geometric_mean([r["time_p99_us"] for r in rs]),
                shifted_geometric_mean([r["call_p50_us"] for r in rs]),
                float(np.mean([r["success_rate"] for r in rs])),
                float(np.mean([r["accurate_rate"] for r in rs])),
                float(np.median([r["error_median"] for r in rs])),
                float(np.nanmedian([_num(r["error_median_feasible"]) for r in rs])),
                float(np.nanmedian([_num(r["error_median_infeasible"]) for r in rs])),
                float(np.max([r["error_max"] for r in rs])),
            ]
        )
    lines += [f"### Summary over {len(scen)} scenarios (shifted geometric mean, shift {SHIFT:g} µs)", ""]
    lines += _table(
        [
            "solver (mode)",
            "scenarios",
            "sgm p50 [µs]",
            "sgm p99 [µs]",
            "sgm call p50 [µs]",
            "success",
            "accurate",
            "median error",
            "median error (feasible ticks)",
            "median error (infeasible ticks)",
            "max error",
        ],
        summary,
    )
    exact = [s for s in summary if s[0].split()[0] in ("daqp", "quadprog", "osqp", "proxqp", "clarabel")]
    if exact:
        fastest = min(exact, key=lambda s: s[2])
        lines += [
            f"Fastest exact solver: **{fastest[0]}** ({_f(fastest[2])} µs sgm p50). RNN ratios to it:",
            "",
        ]
        lines += _table(
            ["RNN mode", "time ratio (sgm p50)", "median error", "median error (feasible ticks)"],
            [[s[0], s[2] / fastest[2], s[7], s[8]] for s in summary if s[0].startswith("rnn")],
        )
    lines += ["### Per scenario", ""]
    lines += _table(
        [
            "scenario",
            "solver (mode)",
            "found",
            "p50 [µs]",
            "p95",
            "p99",
            "max",
            "call p50",
            "success",
            "infeasible",
            "primal res",
            "dual res",
            "gap",
            "err median",
            "err med. feasible",
            "err med. infeasible",
            "err p95",
            "err max",
            "note",
        ],
        [
            [
                r["scenario"],
                _label(r),
                r["found"],
                r["time_p50_us"],
                r["time_p95_us"],
                r["time_p99_us"],
                r["time_max_us"],
                r["call_p50_us"],
                r["success_rate"],
                r["infeasible_ticks"],
                r["primal_residual_max"],
                r["dual_residual_max"],
                r["duality_gap_max"],
                r["error_median"],
                r["error_median_feasible"],
                r["error_median_infeasible"],
                r["error_p95"],
                r["error_max"],
                r["error"],
            ]
            for r in same
        ],
    )
    if plot_name:
        lines += [f"![time vs accuracy]({plot_name})", ""]
    closed = [r for r in rows if r["kind"] == "closed-loop"]
    if closed:
        lines += [
            "## Closed loop",
            "",
            "Each solver drives the scenario through `rnnctl.sim.simulate` "
            "(RNN: the scenario's settings). Wall time per tick includes kinematics, QP assembly, solver "
            "and logging.",
            "",
        ]
        cs = defaultdict(list)
        for r in closed:
            cs[r["solver"]].append(r)
        lines += _table(
            [
                "solver",
                "scenarios",
                "sgm tick p50 [µs]",
                "sgm wall/tick [µs]",
                "min clearance [m]",
                "max steady error [m]",
                "infeasible ticks",
            ],
            [
                [
                    k,
                    len(v),
                    shifted_geometric_mean([r["time_p50_us"] for r in v]),
                    shifted_geometric_mean([r["wall_per_tick_us"] for r in v]),
                    min(r["min_clearance_m"] if r["min_clearance_m"] != "" else math.inf for r in v),
                    max(
                        r["tracking_error_steady_max_m"]
                        if r["tracking_error_steady_max_m"] != ""
                        else math.inf
                        for r in v
                    ),
                    sum(r["infeasible_ticks"] if r["infeasible_ticks"] != "" else 0 for r in v),
                ]
                for k, v in sorted(cs.items())
            ],
        )
        lines += _table(
            [
                "scenario",
                "solver",
                "found",
                "ticks",
                "tick p50 [µs]",
                "tick p99",
                "wall/tick [µs]",
                "min clearance [m]",
                "steady error [m]",
                "infeasible",
                "note",
            ],
            [
                [
                    r["scenario"],
                    r["solver"],
                    r["found"],
                    r["ticks"],
                    r["time_p50_us"],
                    r["time_p99_us"],
                    r["wall_per_tick_us"],
                    r["min_clearance_m"],
                    r["tracking_error_steady_max_m"],
                    r["infeasible_ticks"],
                    r["error"],
                ]
                for r in closed
            ],
        )
    fast = [r for r in rows if r["kind"] == "fast-tick" and r["mode"] != "closed-loop"]
    if fast:
        lines += [
            "## Fast tick (`rnnctl.fast.FastController`)",
            "",
            "Same recorded states as above. `tick`: Pinocchio kinematics + compiled assembly of (11b)–(11d) "
            "+ RNN update. `kernel`: the compiled part alone. `Controller('rnn')`: the reference tick on the "
            "same states. Ratio: tick p50 / the fastest exact solver's same-QP p50 (which excludes "
            "kinematics and assembly; for iiwa-points: DAQP `step` p50 on the same QPs). Targets: tick "
            "median ≤ 20 µs planar, "
            "≤ 40 µs iiwa; ratio ≤ 0.5 at median error ≤ 1e-4.",
            "",
        ]
        lines += _table(
            [
                "scenario",
                "robot",
                "mode",
                "tick p50 [µs]",
                "tick p99",
                "kernel p50",
                "Controller('rnn') p50",
                "ratio",
                "err median",
                "err med. feasible",
                "err max",
            ],
            [
                [
                    r["scenario"],
                    r["robot"],
                    r["mode"],
                    r["time_p50_us"],
                    r["time_p99_us"],
                    r["wall_time_s"],
                    r["call_p50_us"],
                    r["ratio"],
                    r["error_median"],
                    r["error_median_feasible"],
                    r["error_max"],
                ]
                for r in fast
            ],
        )
    sims = [r for r in rows if r["kind"] == "fast-tick" and r["mode"] == "closed-loop"]
    if sims:
        lines += [
            "### Fast closed loop (whole scenario, `simulate_fast`; target ≤ 0.5 s for 20 s planar)",
            "",
        ]
        lines += _table(
            ["scenario", "ticks", "wall [s]", "wall/tick [µs]", "min clearance [m]", "note"],
            [
                [
                    r["scenario"],
                    r["ticks"],
                    r["wall_time_s"],
                    r["wall_per_tick_us"],
                    r["min_clearance_m"],
                    r["error"],
                ]
                for r in sims
            ],
        )
    batched = [r for r in rows if r["kind"] == "batched"]
    if batched:
        lines += ["### Batched mode (`BatchedFastController`)", ""]
        lines += _table(
            [
                "scenario",
                "arms",
                "mode",
                "µs/arm/step p50 (kinematics + kernel)",
                "p99",
                "kernel only µs/arm/step",
                "note",
            ],
            [
                [
                    r["scenario"],
                    r["ratio"],
                    r["mode"],
                    r["time_p50_us"],
                    r["time_p99_us"],
                    r["wall_time_s"],
                    r["error"],
                ]
                for r in batched
            ],
        )
    lines += ["## Solver settings", ""]
    seen = {}
    for r in rows:
        key = (r["solver"], r["mode"], r["settings"])
        if key not in seen and r["solver_settings"]:
            seen[key] = r["solver_settings"]
    for (solver, mode, settings), s in sorted(seen.items()):
        try:
            s = json.dumps(json.loads(s), sort_keys=True)
        except json.JSONDecodeError:
            pass
        lines.append(f"- `{solver}` {mode} [{settings}]: `{s}`")
    lines.append("")
    return "\n".join(lines)


def write_report(csv_path: Path, md_path: Path, command: str = "") -> Path:
    """Generate ``md_path`` (and ``<stem>-time-accuracy.png`` next to it) from ``csv_path``."""
    rows = read_rows(csv_path)
    md_path = Path(md_path)
    md_path.parent.mkdir(parents=True, exist_ok=True)
    png = md_path.with_name(md_path.stem + "-time-accuracy.png")
    made = plot(rows, png)
    text = render(rows, png.name if made else None, command)
    fd, tmp = tempfile.mkstemp(prefix=f".{md_path.name}.", dir=md_path.parent)
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, md_path)
    return md_path


if __name__ == "__main__":
    import sys

    # python -m rnnctl.bench.report RESULTS.csv [REPORT.md [COMMAND]]
    csv_arg = Path(sys.argv[1])
    md_arg = Path(sys.argv[2]) if len(sys.argv) > 2 else csv_arg.with_name("report.md")
    write_report(csv_arg, md_arg, command=sys.argv[3] if len(sys.argv) > 3 else "")
