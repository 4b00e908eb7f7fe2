"""The Markdown report, generated from the benchmark CSV alone: one function per section.

``python -m rnnctl.bench.report RESULTS.csv [REPORT.md]`` rebuilds it (and its figure)
from an existing CSV. Machine, versions and settings come from the CSV's ``meta`` rows,
written when the benchmark ran.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rnnctl.atomic import atomic_write
from rnnctl.bench import tables
from rnnctl.bench.format import fmt, meta, of_kind, table
from rnnctl.bench.results import read_csv
from rnnctl.bench.rows import BatchedRow, ClosedLoopRow, Row, SequenceRow, TestSetRow, TickRow
from rnnctl.bench.stats import shifted_geometric_mean, worst

#: Targets of issue 8 (Done means).
RATIO_TARGET = 0.5  # RNN / DAQP raw time per tick
ACCURACY_TARGET = 1e-6  # p95 |θ̇ − θ̇*|∞ over all ticks [rad/s]
BATCHED_TARGET = 1.0  # µs per arm-step, compiled part


def environment_section(rows: list[Row]) -> list[str]:
    """Command, machine, library versions and the reference solver of the run."""
    m = meta(rows)
    versions = ", ".join(f"{k.split(':', 1)[1]} {v}" for k, v in m.items() if k.startswith("version:"))
    return [
        "## Run",
        "",
        f"- command: `{m.get('command', '?')}` (started {m.get('started', '?')}, finished "
        f"{m.get('finished', '?')})",
        f"- machine: {m.get('cpu', '?')}, {m.get('cores', '?')} cores, numba threads "
        f"{m.get('numba_threads', '?')}; {m.get('platform', '?')}, Python {m.get('python', '?')}",
        f"- load average (1, 5, 15 min) at the start: {m.get('loadavg:start', '?')}, at the end: "
        f"{m.get('loadavg:end', '?')}",
        f"- libraries: {versions}",
        f"- reference θ̇*: {m.get('reference', '?')} on QP (11) when feasible, on the softened QP when not",
        "",
        "The machine is shared and noisy (other jobs run beside the benchmark): compare numbers within this "
        "run (every table puts its rows side by side in one process), not across runs.",
        "",
    ]


def softening_section(rows: list[Row]) -> list[str]:
    """Whether the QP solvers' softened QP and the RNN's leaks are the same problem (w = 1/μ)."""
    m = meta(rows)
    try:
        w1, w2 = float(m["softening:tracking_weight"]), float(m["softening:safety_weight"])
        mu1, mu2 = float(m["rnn:tracking_leak"]), float(m["rnn:safety_leak"])
    except (KeyError, ValueError):
        return ["The softening weights and RNN leaks were not recorded in this CSV.", ""]
    same = abs(w1 * mu1 - 1) < 1e-12 and abs(w2 * mu2 - 1) < 1e-12
    verdict = (
        "agree: on infeasible ticks every solver and the RNN solve one and the same softened QP"
        if same
        else ("DISAGREE: the RNN and the QP solvers solve different softened problems on infeasible ticks")
    )
    return [
        "## One softened problem",
        "",
        "QP solvers fall back to min ½|θ̇|² + w1/2 |δ|² + w2/2 |s|² (`rnnctl/solvers/softening.py`: w1 = "
        f"{w1:g}, w2 = {w2:g}); the RNN's leaks are μ1 = {mu1:g}, μ2 = {mu2:g} (`RNNSettings`). w1·μ1 = "
        f"{w1 * mu1:g}, w2·μ2 = {w2 * mu2:g}: the two {verdict}. The default RNN runs its leak-free "
        "(exact) phase first and the leaks only where (11) has no solution, so on *feasible* ticks it "
        "aims at (11)'s optimum; the `leak` columns measure, with DAQP alone, how far the softened "
        "optimum lies from it (~μ1·|λ1|): the error a network with the leaks always on "
        "(`exact_steps = 0`) would have there.",
        "",
    ]


def _pair(rows: list[Row], scenario: str) -> tuple[SequenceRow | None, SequenceRow | None]:
    seq = [r for r in of_kind(rows, SequenceRow) if r.scenario == scenario]
    rnn = next((r for r in seq if r.solver == "rnn" and r.mode == "update"), None)
    raw = next((r for r in seq if r.solver == "daqp" and r.mode == "raw"), None)
    return rnn, raw


def _leak_p95(rows: list[Row], scenario: str) -> float:
    return worst(r.leak_p95 for r in of_kind(rows, TestSetRow) if r.scenario == scenario and r.feasible_ticks)


def headline_table(rows: list[Row]) -> list[str]:
    """The RNN in its closed-loop mode against DAQP raw, per tick, on the same QPs."""
    scenarios = list(dict.fromkeys(r.scenario for r in of_kind(rows, SequenceRow)))
    body, pairs = [], []
    for sc in scenarios:
        rnn, raw = _pair(rows, sc)
        if rnn is None or raw is None:
            continue
        pairs.append((rnn, raw))
        body.append(
            [
                sc,
                f"{rnn.feasible_ticks}/{rnn.infeasible_ticks}",
                rnn.time_p50_us,
                raw.time_p50_us,
                rnn.time_p50_us / raw.time_p50_us,
                rnn.time_p95_us / raw.time_p95_us,
                rnn.time_feasible_p50_us / raw.time_feasible_p50_us,
                rnn.time_infeasible_p50_us / raw.time_infeasible_p50_us,
                rnn.error_p50,
                rnn.error_p95,
                rnn.error_max,
                rnn.error_feasible_p95,
                rnn.error_feasible_max,
                rnn.error_infeasible_p95,
                rnn.error_infeasible_max,
                _leak_p95(rows, sc),
            ]
        )
    if not pairs:
        return ["## Headline", "", "No RNN / DAQP raw pair in this CSV.", ""]
    t_rnn = shifted_geometric_mean(r.time_p50_us for r, _ in pairs)
    t_raw = shifted_geometric_mean(d.time_p50_us for _, d in pairs)
    body.append(
        ["**all** (sgm / worst)", "", t_rnn, t_raw, t_rnn / t_raw, "", "", ""]
        + [worst(getattr(r, k) for r, _ in pairs) for k in ("error_p50", "error_p95", "error_max")]
        + [worst(getattr(r, k) for r, _ in pairs) for k in ("error_feasible_p95", "error_feasible_max")]
        + [worst(getattr(r, k) for r, _ in pairs) for k in ("error_infeasible_p95", "error_infeasible_max")]
        + [worst(_leak_p95(rows, r.scenario) for r, _ in pairs)]
    )
    return [
        "## Headline: the RNN as the closed loop runs it, against DAQP raw",
        "",
        "Same recorded QPs for both. RNN: `rnnctl.tick.rnn_step` (the update of the closed-loop tick: "
        "state carried over, ≤ `substeps` implicit steps, stop at `tolerance`, leaks μ1, μ2; `RNNSettings` "
        "defaults) on prebuilt arrays. DAQP raw: `daqp.solve` on prebuilt arrays, then the softened QP "
        "when DAQP reports (11) infeasible. Errors |θ̇ − θ̇*|∞ [rad/s] over **all** counted ticks, then "
        f"feasible and infeasible ticks apart. Targets: time ratio ≤ {RATIO_TARGET:g}; p95 error ≤ "
        f"{ACCURACY_TARGET:g} over all ticks. `leak`: p95 of |θ̇_soft* − θ̇*|∞ on feasible ticks, the error "
        "the leaks alone imply. Ratios: RNN / DAQP raw of the per-tick p50 (and p95) over all ticks, then "
        "of the p50 on feasible and on infeasible ticks: the planar windows are half infeasible (start-up) "
        "and half feasible (steady), so the all-tick p50 falls between the two modes and the split ratios "
        "are the ones to read. Times [µs]; the summary row takes the shifted geometric mean (shift 10 µs) "
        "of the per-scenario p50s and the worst error.",
        "",
        *table(
            [
                "scenario",
                "ticks feas./infeas.",
                "RNN p50",
                "DAQP raw p50",
                "ratio p50",
                "ratio p95",
                "ratio p50 feas.",
                "ratio p50 infeas.",
                "err p50",
                "err p95",
                "err max",
                "feas. p95",
                "feas. max",
                "infeas. p95",
                "infeas. max",
                "leak p95",
            ],
            body,
        ),
    ]


def misses_section(rows: list[Row]) -> list[str]:
    """Every target this run missed, by how much, with the numbers that say why."""
    out = []
    for sc in dict.fromkeys(r.scenario for r in of_kind(rows, SequenceRow)):
        rnn, raw = _pair(rows, sc)
        if rnn is None or raw is None:
            continue
        ratio = rnn.time_p50_us / raw.time_p50_us
        if not ratio <= RATIO_TARGET:
            out.append(
                f"- {sc}: time ratio {fmt(ratio)} > {RATIO_TARGET:g} (×{fmt(ratio / RATIO_TARGET)}); RNN "
                f"steps per tick p50 {fmt(rnn.iterations_p50)}, max {fmt(rnn.iterations_max)}."
            )
        if not rnn.error_p95 <= ACCURACY_TARGET:
            out.append(
                f"- {sc}: error p95 {fmt(rnn.error_p95)} > {ACCURACY_TARGET:g} rad/s "
                f"(×{fmt(rnn.error_p95 / ACCURACY_TARGET)}). Feasible ticks: p95 "
                f"{fmt(rnn.error_feasible_p95)}, where the softened optimum itself is "
                f"{fmt(_leak_p95(rows, sc))} from θ̇* (leak p95); the RNN is {fmt(rnn.soft_error_p95)} from "
                "the softened optimum (p95, all ticks). Infeasible ticks: p95 "
                f"{fmt(rnn.error_infeasible_p95)}, max {fmt(rnn.error_infeasible_max)}."
            )
    for r in of_kind(rows, TickRow):
        if not r.ratio <= 1.0:
            if r.solver == "rnn":
                parts = f"RNN update {fmt(r.solve_p50_us)}"
            else:
                parts = f"solve_assembly {fmt(r.step_p50_us)} (of which DAQP raw {fmt(r.solve_p50_us)})"
            out.append(
                f"- tick {r.scenario} {r.solver}: p50 {fmt(r.tick_p50_us)} µs > bar {fmt(r.bar_us)} µs "
                f"(×{fmt(r.ratio)}); floor {fmt(r.floor_p50_us)} µs. Parts: computeJointJacobians "
                f"{fmt(r.kinematics_p50_us)}, Assembly.fill {fmt(r.assembly_p50_us)}, {parts}, rest (Python, "
                f"dispatch) {fmt(tables.rest(r))} µs."
            )
    for r in of_kind(rows, BatchedRow):
        if not r.arm_step_p50_us <= BATCHED_TARGET:
            out.append(
                f"- batched ({r.window}, {r.arms} arms, {r.threads} threads): {fmt(r.arm_step_p50_us)} µs "
                f"per arm-step > {BATCHED_TARGET:g} µs (×{fmt(r.arm_step_p50_us / BATCHED_TARGET)}); CPU "
                f"time {fmt(r.arm_step_cpu_p50_us)} µs per arm-step, "
                f"{fmt(r.arm_step_cpu_p50_us / r.arm_step_p50_us)} cores busy."
            )
    for r in of_kind(rows, ClosedLoopRow):
        if r.found and (r.clearance_ok == "missed" or r.steady_ok == "missed"):
            out.append(
                f"- closed loop {r.scenario} {r.solver}: clearance {r.clearance_ok} (min "
                f"{fmt(r.min_clearance_m)} m, d = {fmt(r.safety_distance_m)} m), steady error {r.steady_ok} "
                f"({fmt(r.steady_error_m)} m) "
                f"{r.message}".rstrip()
            )
    failed = [r for r in rows if not r.found]
    out += [f"- failed: {r.kind} {r.scenario} {r.solver} {r.mode}: {r.message}" for r in failed]
    return ["## Targets missed in this run", "", *(out or ["None."]), ""]


def render(rows: list[Row], figure: str | None = None) -> str:
    """The whole report."""
    lines = ["# rnnctl benchmark: the RNN against QP solvers on identical QPs (11), and the control tick", ""]
    lines += environment_section(rows)
    lines += headline_table(rows)
    lines += misses_section(rows)
    lines += softening_section(rows)
    if figure:
        lines += [f"![time vs accuracy, tick vs floor]({figure})", ""]
    for section in tables.SECTIONS:
        lines += section(rows)
    return "\n".join(lines)


def write_report(csv_path: Path, md_path: Path) -> Path:
    """Generate ``md_path`` (and ``<stem>-time-accuracy.png`` beside it) from ``csv_path``, atomically."""
    from rnnctl.bench.plot import plot

    rows = read_csv(csv_path)
    md_path = Path(md_path)
    md_path.parent.mkdir(parents=True, exist_ok=True)
    png = plot(rows, md_path.with_name(md_path.stem + "-time-accuracy.png"))
    text = render(rows, png.name if png else None)
    atomic_write(md_path, text)  # normal file modes (umask), not mkstemp's 0600
    return md_path


if __name__ == "__main__":
    csv_arg = Path(sys.argv[1])
    write_report(csv_arg, Path(sys.argv[2]) if len(sys.argv) > 2 else csv_arg.with_name("report.md"))
