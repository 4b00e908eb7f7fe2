"""The reaching benchmark's tables, from its results table alone (Markdown and CSV).

Per robot and reach method (and all robots pooled, and per scene kind), over the runs that
ran (``skipped`` ones — a method this build lacks, pink on cuboids — are counted apart):

- success, collision, stuck and timeout rates (:data:`~rnnctl.reach.outcome.OUTCOMES`,
  a run that raised an exception counts in none of them but in ``errors``), each with its
  95 % Wilson score interval;
- time to reach: median [s] over the successful runs (simulated time);
- planning time: median [s] of the total planning wall time per guided run;
- tick p50 / p99: medians over runs of each run's median and 99th-percentile tick [µs].
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from rnnctl.reach.outcome import OUTCOMES

#: Order of methods in the tables (others follow alphabetically).
ORDER = ("rnn+guide", "rnn", "daqp", "neo", "pink", "apf")
#: z of a two-sided 95 % interval.
Z95 = 1.959963984540054


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (0, 0 for n = 0)."""
    if n == 0:
        return 0.0, 0.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def columns(folder) -> dict[str, np.ndarray]:
    """The results table as column name → numpy array (nulls as NaN or None)."""
    from rnnctl.reach.bench import SCHEMA, reach_table

    t = reach_table(folder).rows().to_pydict()
    out = {}
    for k, v in t.items():
        kind = SCHEMA.field(k).type
        if str(kind) in ("double", "int64"):
            out[k] = np.array([np.nan if x is None else x for x in v], dtype=float)
        else:
            out[k] = np.array(v, dtype=object)
    return out


def summarise(cols: dict[str, np.ndarray], mask: np.ndarray) -> dict | None:
    """The figures of the rows in ``mask`` (None if it selects none)."""
    if not mask.any():
        return None
    status = cols["status"][mask]
    ran = status != "skipped"
    n = int(ran.sum())
    outcome = cols["outcome"][mask]
    s = {"runs": n, "skipped": int((~ran).sum()), "errors": int((status == "error").sum())}
    for o in OUTCOMES:
        k = int(np.sum(outcome == o))
        s[o] = (k, n, *wilson(k, n))
    ok = (status == "ok") & (outcome == "success")
    s["time_p50"] = _median(cols["time_to_reach_s"][mask][ok])
    plan = cols["planning_time_s"][mask][status == "ok"]
    s["planning_p50"] = _median(plan)
    s["planning_p95"] = _percentile(plan, 95)
    s["tick_p50"] = _median(cols["tick_time_median_us"][mask][status == "ok"])
    s["tick_p99"] = _median(cols["tick_time_p99_us"][mask][status == "ok"])
    return s


def _median(v: np.ndarray) -> float:
    return _percentile(v, 50)


def _percentile(v: np.ndarray, p: float) -> float:
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.percentile(v, p)) if v.size else float("nan")


def _rate(cell: tuple) -> str:
    k, n, lo, hi = cell
    if n == 0:
        return "n/a"
    return f"{100 * k / n:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"


def _num(x: float, spec: str) -> str:
    return "n/a" if not np.isfinite(x) else format(x, spec)


HEADER = (
    "| method | runs | success [95% CI] | collision | stuck | timeout | time to reach p50 [s] | "
    "planning p50 / p95 [s] | tick p50 / p99 [µs] |"
)


def methods_in(cols) -> list[str]:
    present = set(cols["method"].tolist())
    return [m for m in ORDER if m in present] + sorted(present - set(ORDER))


def _line(label: str, s: dict) -> str:
    runs = f"{s['runs']}" + (f" (+{s['skipped']} skipped)" if s["skipped"] else "")
    runs += f", {s['errors']} errors" if s["errors"] else ""
    return (
        f"| {label} | {runs} | {_rate(s['success'])} | {_rate(s['collision'])} | {_rate(s['stuck'])} | "
        f"{_rate(s['timeout'])} | {_num(s['time_p50'], '.2f')} | {_num(s['planning_p50'], '.2f')} / "
        f"{_num(s['planning_p95'], '.2f')} | {_num(s['tick_p50'], '.0f')} / {_num(s['tick_p99'], '.0f')} |"
    )


def table(cols, mask: np.ndarray) -> str:
    """One Markdown table, a line per method, of the rows in ``mask``."""
    lines = [HEADER, "|" + "---|" * HEADER.count(" | ") + "---|"]
    for method in methods_in(cols):
        s = summarise(cols, mask & (cols["method"] == method))
        if s is not None:
            lines.append(_line(method, s))
    return "\n".join(lines)


def kinds_table(cols) -> str:
    """Success rate per scene kind (rows) and method (columns), all robots pooled."""
    from rnnctl.reach.scenes import KINDS

    methods = methods_in(cols)
    lines = ["| scene | " + " | ".join(methods) + " |", "|---|" + "---|" * len(methods)]
    for kind in KINDS:
        cells = []
        for m in methods:
            s = summarise(cols, (cols["kind"] == kind) & (cols["method"] == m))
            cells.append("n/a" if s is None else _rate(s["success"]))
        lines.append(f"| {kind} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _errors(cols) -> str:
    bad = cols["status"] == "error"
    skipped = cols["status"] == "skipped"
    out = []
    for what, mask in (("error", bad), ("skipped", skipped)):
        seen: dict[tuple, int] = {}
        for m, t, msg in zip(
            cols["method"][mask], cols["error_type"][mask], cols["error_message"][mask], strict=True
        ):
            key = (m, t, str(msg)[:160])
            seen[key] = seen.get(key, 0) + 1
        out += [f"- {what}: {m}, {n} × `{t}`: {msg}" for (m, t, msg), n in sorted(seen.items())]
    return "\n".join(out) if out else "No run raised an exception; none was skipped."


def write_report(folder) -> Path:
    """Write ``report.md`` and ``reach.csv`` (one line per robot and method) into ``folder``."""
    from rnnctl.atomic import atomic_write

    folder = Path(folder)
    cols = columns(folder)
    if not cols["method"].size:
        raise FileNotFoundError(f"no reach results in {folder}/chunks/")
    robots = sorted(set(cols["robot"].tolist()))
    everything = np.ones(cols["method"].shape, dtype=bool)
    parts = [
        "# Reaching in clutter (`rnnctl reach`)",
        "",
        "Generated by `rnnctl reach --report` from the rows in `chunks/` alone. Rates over the runs "
        "that ran, with 95 % Wilson intervals; time to reach over the successful runs (simulated "
        "time); planning time = the wall time of all of a guided run's plans (IK, RRTConnect, "
        "simplification); tick = kinematics + QP (11) + method (+ the guide's target and posture), "
        "medians over runs of each run's p50 and p99.",
        "",
        f"{len(set(zip(cols['robot'], cols['seed'], strict=True)))} problems, {cols['method'].size} rows.",
        "",
        "## All robots",
        "",
        table(cols, everything),
    ]
    for robot in robots:
        parts += ["", f"## {robot}", "", table(cols, cols["robot"] == robot)]
    parts += ["", "## Success per scene kind (all robots)", "", kinds_table(cols)]
    parts += ["", "## Exceptions and skipped runs", "", _errors(cols)]
    runs = folder / "runs.jsonl"
    if runs.is_file():
        entries = [json.loads(line) for line in runs.read_text().splitlines() if line.strip()]
        parts += ["", "## Invocations", ""]
        parts += [
            f"- {e.get('when')}: `{e.get('command')}`, workers {e.get('workers')}, ran {e.get('ran')} "
            f"in {e.get('wall_s', 0):.0f} s" + (" (interrupted)" if e.get("interrupted") else "")
            for e in entries
        ]
    path = folder / "report.md"
    atomic_write(path, "\n".join(parts) + "\n")
    rows = []
    for robot in [*robots, "all"]:
        for method in methods_in(cols):
            mask = (cols["method"] == method) & (everything if robot == "all" else cols["robot"] == robot)
            s = summarise(cols, mask)
            if s is None:
                continue
            rows.append(
                {
                    "robot": robot,
                    "method": method,
                    "runs": s["runs"],
                    "skipped": s["skipped"],
                    "errors": s["errors"],
                    **{f"{o}_rate": s[o][0] / s[o][1] if s[o][1] else None for o in OUTCOMES},
                    **{f"{o}_ci95": f"{s[o][2]:.4f}-{s[o][3]:.4f}" for o in OUTCOMES},
                    "time_to_reach_p50_s": s["time_p50"],
                    "planning_time_p50_s": s["planning_p50"],
                    "tick_p50_us": s["tick_p50"],
                    "tick_p99_us": s["tick_p99"],
                }
            )
    import io

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]) if rows else ["robot"])
    writer.writeheader()
    writer.writerows(rows)
    atomic_write(folder / "reach.csv", buf.getvalue())
    return path
