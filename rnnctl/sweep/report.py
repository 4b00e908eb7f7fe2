"""The quantitative Table 1, from the results table alone: Markdown, CSV and box plots.

Per method, over the runs that finished (``status == "ok"``; ``skipped`` runs are counted
and left out; a seed that gave no scene is one ``unplaceable`` row, counted apart):

- success: no exception and every logged value finite (over all runs but the skipped);
- collision: min clearance < 0 (|O A_i| − r_i, the critical point's sphere touches);
  violation: min clearance < d − 1 mm (the bar of :mod:`rnnctl.sim.metrics`);
- each rate with its 95 % Wilson score interval (:func:`wilson`), in brackets;
- min clearance − d, p50 and p5 (95 % of runs keep at least the p5: the low tail is the one
  that matters for a minimum), so that robots with different d pool;
- tracking error p50 / p95 of each run's max |x − x_d| after the transient (t ≥ 0.5 s);
- joint / velocity limit: share of runs exceeding a limit by more than 1e-9;
- stopped: share of runs with a tick where the method gave nothing usable;
- tick time p50 / p99: medians over runs of each run's median and 99th-percentile tick
  (kinematics + assembly + method) [µs]; it measures the machine (shared, loaded), not the
  method's result.

Subsets, by facts of the scene that the reference runs give: *avoidable* scenes (the
headline: every scene but the unavoidable ones), *feasible throughout* (the exact QP,
``daqp``, never softened: 0 infeasible ticks), *moving* and *static* obstacles, each robot;
and apart, never in the headline, the *unavoidable* scenes: those where the exact QP's run
(``daqp``, else ``rnn``) met a tick with an unavoidable row (``unavoidable_ticks`` > 0, a
row that no θ̇ in the box (11c) meets, flagged by the controller).
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np

from rnnctl.atomic import atomic_write
from rnnctl.sim.metrics import SAFETY_TOLERANCE
from rnnctl.sweep.table import ResultsTable

#: Order of methods in the tables (others follow alphabetically).
ORDER = ("rnn", "daqp", "rnn-paper", "zhang-wang", "damper", "neo", "apf", "null-space", "pink")
#: The method whose runs say whether a scene is feasible throughout (the exact QP).
EXACT = "daqp"
#: Methods whose runs carry the per-scene unavoidable flag, in order of preference.
REFERENCE = ("daqp", "rnn")
#: z of a two-sided 95 % interval.
Z95 = 1.959963984540054
#: Figures the report writes (a stale one is removed when it is not drawn again).
FIGURES = ("clearance.png", "tracking_error.png")
# The self-collision column (min self clearance, self-collision rate; issue 16 item 4) goes
# after "violation" in HEADER, _line and CSV_KEYS once the rows carry min_self_clearance_m.
HEADER = (
    "| method | runs | success | collision [95% CI] | violation [95% CI] | min clearance − d p50 / p5 [m] | "
    "tracking error p50 / p95 [m] | joint limit | velocity limit | stopped | tick p50 / p99 [µs] |"
)
CSV_KEYS = (
    "runs", "skipped", "errors", "success", "success_lo", "success_hi", "collision", "collision_lo",
    "collision_hi", "violation", "violation_lo", "violation_hi", "clearance_minus_d_p50",
    "clearance_minus_d_p5", "err_p50", "err_p95", "joint", "velocity", "stopped", "tick_p50", "tick_p99",
)  # fmt: skip


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a rate of ``k`` successes in ``n`` trials ((0, 1) if n = 0)."""
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%" if x >= 0.001 or x == 0 else f"{100 * x:.2f}%"


def _rate(s: dict, key: str, n: int) -> str:
    if not n:
        return "n/a"
    return f"{_pct(s[key])} [{100 * s[key + '_lo']:.1f}–{100 * s[key + '_hi']:.1f}]"


def _q(values: np.ndarray, p: float, spec: str) -> str:
    v = values[np.isfinite(values)]
    if not v.size:
        return "n/a"
    text = format(float(np.percentile(v, p)), spec)
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text  # no "-0.0000"


def _share(flags: np.ndarray, n: int) -> float:
    return float(np.sum(flags) / n) if n else 0.0


def summarise(cols: dict[str, np.ndarray], mask: np.ndarray) -> dict | None:
    """The Table-1 figures of the method rows selected by ``mask`` (None if it selects none)."""
    mask = mask & (cols["status"] != "unplaceable")
    if not mask.any():
        return None
    status = cols["status"][mask]
    ran = status != "skipped"
    ok = status == "ok"
    finite = np.array([f is True for f in cols["finite"][mask]])
    clear = cols["min_clearance_m"][mask][ok].astype(float)
    d = cols["safety_distance_m"][mask][ok].astype(float)
    err = cols["tracking_error_steady_max_m"][mask][ok].astype(float)
    n_ran, n_ok = int(ran.sum()), int(ok.sum())
    out = {"runs": n_ran, "ok": n_ok, "skipped": int((~ran).sum()), "errors": int((status == "error").sum())}
    for key, k, n in (
        ("success", int((ok & finite).sum()), n_ran),
        ("collision", int(np.sum(clear < 0)), n_ok),
        ("violation", int(np.sum(clear < d - SAFETY_TOLERANCE)), n_ok),
    ):
        out[key] = k / n if n else 0.0
        out[key + "_lo"], out[key + "_hi"] = wilson(k, n)
    sel = {k: cols[k][mask][ok].astype(float) for k in (
        "max_joint_limit_violation_rad", "max_velocity_limit_violation_rad_s", "stopped_ticks",
        "tick_time_median_us", "tick_time_p99_us")}  # fmt: skip
    out |= {
        "clearance_minus_d_p50": _q(clear - d, 50, ".4f"),
        "clearance_minus_d_p5": _q(clear - d, 5, ".4f"),
        "err_p50": _q(err, 50, ".1e"),
        "err_p95": _q(err, 95, ".1e"),
        "joint": _share(sel["max_joint_limit_violation_rad"] > 1e-9, n_ok),
        "velocity": _share(sel["max_velocity_limit_violation_rad_s"] > 1e-9, n_ok),
        "stopped": _share(sel["stopped_ticks"] > 0, n_ok),
        "tick_p50": _q(sel["tick_time_median_us"], 50, ".0f"),
        "tick_p99": _q(sel["tick_time_p99_us"], 50, ".0f"),
    }
    return out


def _scene_keys(cols) -> list[str]:
    return [f"{r}/{s}/{d}" for r, s, d in zip(cols["robot"], cols["seed"], cols["duration"], strict=True)]


def _scenes_where(cols, method: str, flag: np.ndarray) -> np.ndarray:
    """Rows whose scene has a ``method`` row (status ok) with ``flag`` set."""
    scene = _scene_keys(cols)
    hit = (cols["method"] == method) & (cols["status"] == "ok") & flag
    good = {k for k, h in zip(scene, hit, strict=True) if h}
    return np.array([k in good for k in scene], dtype=bool)


def has_exact(cols) -> bool:
    """Whether the exact QP (``daqp``) ran: the feasible-throughout subset needs its rows."""
    return bool(np.any((cols["method"] == EXACT) & (cols["status"] == "ok")))


def feasible(cols) -> np.ndarray:
    """Rows whose scene keeps QP (11) feasible at every tick: the exact QP (``daqp``) ran
    on it without softening once (0 infeasible ticks). False where daqp did not run."""
    return _scenes_where(cols, EXACT, cols["infeasible_ticks"] == 0)


def reference_method(cols) -> str | None:
    """The method whose runs carry the scenes' unavoidable flag (:data:`REFERENCE`), or None."""
    flagged = np.isfinite(cols["unavoidable_ticks"]) & (cols["status"] == "ok")
    return next((m for m in REFERENCE if np.any(flagged & (cols["method"] == m))), None)


def unavoidable(cols) -> np.ndarray:
    """Rows whose scene is unavoidable: the reference run flagged an unavoidable row."""
    method = reference_method(cols)
    if method is None:
        return np.zeros(cols["method"].shape[0], dtype=bool)
    return _scenes_where(cols, method, np.nan_to_num(cols["unavoidable_ticks"]) > 0)


def _line(method: str, s: dict) -> str:
    runs = f"{s['runs']}" + (f" (+{s['skipped']} skipped)" if s["skipped"] else "")
    return (
        f"| {method} | {runs} | {_rate(s, 'success', s['runs']).split(' ')[0]} | "
        f"{_rate(s, 'collision', s['ok'])} | {_rate(s, 'violation', s['ok'])} | "
        f"{s['clearance_minus_d_p50']} / {s['clearance_minus_d_p5']} | {s['err_p50']} / {s['err_p95']} | "
        f"{_pct(s['joint'])} | {_pct(s['velocity'])} | {_pct(s['stopped'])} | "
        f"{s['tick_p50']} / {s['tick_p99']} |"
    )


#: Columns read as text (the others as floats, nulls as NaN).
TEXT = ("status", "finite", "dynamic", "method", "robot", "error_type", "error_message", "scene", "obstacles",
        "worker")  # fmt: skip


def columns(folder) -> dict[str, np.ndarray]:
    """The results table as column name → numpy array (nulls as NaN / None)."""
    t = ResultsTable(folder).rows().to_pydict()
    out = {}
    for k, v in t.items():
        arr = np.array(v, dtype=object)
        if k not in TEXT:
            try:
                arr = np.array([np.nan if x is None else x for x in v], dtype=float)
            except (TypeError, ValueError):
                pass
        out[k] = arr
    return out


def methods_in(cols) -> list[str]:
    present = set(cols["method"][cols["status"] != "unplaceable"].tolist())
    return [m for m in ORDER if m in present] + sorted(present - set(ORDER))


def table(cols, mask: np.ndarray) -> str:
    """The Markdown Table 1 of the rows in ``mask``, one line per method ("no runs" if none)."""
    lines = [HEADER, "|" + "---|" * HEADER.count(" | ") + "---|"]
    for method in methods_in(cols):
        s = summarise(cols, mask & (cols["method"] == method))
        if s is not None:
            lines.append(_line(method, s))
    return "\n".join(lines) if len(lines) > 2 else "No runs in this subset."


def _scene_count(cols, mask: np.ndarray) -> int:
    sel = mask & (cols["status"] != "unplaceable")
    return len({k for k, m in zip(_scene_keys(cols), sel, strict=True) if m})


def _errors(cols) -> str:
    bad = cols["status"] == "error"
    if not bad.any():
        return "No run raised an exception."
    seen: dict[tuple, int] = {}
    for m, t, msg in zip(
        cols["method"][bad], cols["error_type"][bad], cols["error_message"][bad], strict=True
    ):
        seen[(m, t, str(msg)[:160])] = seen.get((m, t, str(msg)[:160]), 0) + 1
    return "\n".join(f"- {m}: {n} × `{t}`: {msg}" for (m, t, msg), n in sorted(seen.items()))


def _unplaceable(cols) -> str:
    lost = cols["status"] == "unplaceable"
    if not lost.any():
        return "Every seed gave a scene."
    names = sorted(str(s) for s in cols["scene"][lost])
    head = f"{len(names)} seeds gave no valid scene (one `unplaceable` row each, no method run): "
    return head + ", ".join(names)


def subsets(cols) -> dict[str, np.ndarray]:
    """Subset name → row mask; ``avoidable`` is the headline, ``unavoidable`` the scenes apart."""
    n = cols["method"].shape[0]
    bad = unavoidable(cols)
    fine = ~bad
    dyn = np.array([x is True for x in cols["dynamic"]], dtype=bool)
    static = np.array([x is False for x in cols["dynamic"]], dtype=bool)
    out = {"avoidable": fine}
    if has_exact(cols):
        out["feasible"] = fine & feasible(cols)
    out |= {"moving": fine & dyn, "static": fine & static}
    out |= {str(r): fine & (cols["robot"] == r) for r in sorted(set(cols["robot"].tolist()))}
    out["unavoidable"] = bad if bad.any() else np.zeros(n, dtype=bool)
    return out


def boxplots(cols) -> dict[str, bytes]:
    """Box plots (PNG bytes) of min clearance − d and of the tracking error, per method and
    robot, over the avoidable scenes; none if no run finished."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = (cols["status"] == "ok") & ~unavoidable(cols)
    robots = sorted(set(cols["robot"][ok].tolist()))
    if not robots:
        return {}
    methods = methods_in(cols)
    out = {}
    for what, label, log in (
        ("clearance", "min clearance − d [m]", False),
        ("tracking_error", "tracking error after 0.5 s, max [m]", True),
    ):
        fig, axes = plt.subplots(1, len(robots), figsize=(4.2 * len(robots), 4.2), squeeze=False)
        for ax, robot in zip(axes[0], robots, strict=True):
            data, names = [], []
            for m in methods:
                sel = ok & (cols["robot"] == robot) & (cols["method"] == m)
                if what == "clearance":
                    v = cols["min_clearance_m"][sel] - cols["safety_distance_m"][sel]
                else:
                    v = cols["tracking_error_steady_max_m"][sel]
                v = v[np.isfinite(v) & (v > 0 if log else True)]
                if v.size:
                    data.append(v)
                    names.append(m)
            if data:
                ax.boxplot(data, whis=(5, 95), sym=".", flierprops={"markersize": 2})
            ax.set_xticks(range(1, len(names) + 1), names, rotation=45, ha="right")
            ax.set_title(robot)
            ax.set_ylabel(label)
            if log and data:
                ax.set_yscale("log")
            elif not log:
                ax.axhline(0.0, color="tab:green", lw=0.8, label="d")
                d = cols["safety_distance_m"][ok & (cols["robot"] == robot)]
                ax.axhline(-float(d[0]), color="tab:red", lw=0.8)
            ax.grid(alpha=0.3)
        fig.suptitle(
            f"{label} per method, avoidable scenes (whiskers 5–95 %); red line: contact (clearance 0)"
            if not log
            else f"{label} per method, avoidable scenes (whiskers 5–95 %)",
            fontsize=10,
        )
        fig.tight_layout()
        buffer = io.BytesIO()
        fig.savefig(buffer, dpi=110, format="png")
        plt.close(fig)
        out[f"{what}.png"] = buffer.getvalue()
    return out


def _scenes_line(cols, masks) -> str:
    planned = len(set(_scene_keys(cols)))
    lost = _scene_count(cols, np.ones_like(masks["avoidable"])) - _scene_count(cols, masks["avoidable"])
    unplaced = int(np.sum(cols["status"] == "unplaceable"))
    ref = reference_method(cols)
    flag = (
        f"{lost} unavoidable (flagged by the `{ref}` runs)"
        if ref is not None
        else "unavoidable ones not known (no row carries `unavoidable_ticks`: the controller that ran "
        "them does not flag unavoidable rows)"
    )
    if ref is None:
        return f"{planned} scenes: {flag}, {unplaced} unplaceable."
    avoidable = _scene_count(cols, masks["avoidable"])
    return f"{planned} scenes: {avoidable} avoidable, {flag}, {unplaced} unplaceable."


def render(cols, figures: list[str]) -> tuple[str, str]:
    """(report.md, table1.csv) of the rows in ``cols``; ``figures`` are the PNGs beside it."""
    masks = subsets(cols)
    parts = ["# Table 1, measured (`rnnctl sweep --report`)", "", __doc__.split("\n\n", 1)[1], ""]
    parts += [_scenes_line(cols, masks), ""]
    known = reference_method(cols) is not None
    title = "Avoidable scenes" if known else "All scenes (no row flags unavoidable ones)"
    parts += [f"## {title} (the headline)", "", table(cols, masks["avoidable"]), ""]
    parts += ["## Scenes where QP (11) is feasible at every tick", ""]
    if "feasible" in masks:
        parts += [
            "The exact QP never had to soften (daqp: 0 infeasible ticks); on the other scenes the",
            "tracking and the obstacle rows conflict within the joint and velocity limits at some",
            f"tick, and every method has to give something up. {_scene_count(cols, masks['feasible'])} of "
            f"{_scene_count(cols, masks['avoidable'])} avoidable scenes.",
            "",
            table(cols, masks["feasible"]),
            "",
        ]
    else:
        parts += [
            "Not available: this subset is defined by the exact QP's runs (method `daqp`, 0 "
            "infeasible ticks), and this sweep has none.",
            "",
        ]
    parts += ["## Moving obstacles", "", table(cols, masks["moving"]), ""]
    parts += ["## Static obstacles", "", table(cols, masks["static"]), ""]
    for robot in sorted(set(cols["robot"].tolist())):
        parts += [f"## {robot} (avoidable scenes)", "", table(cols, masks[robot]), ""]
    parts += ["## Unavoidable scenes (apart, never in the headline)", ""]
    if masks["unavoidable"].any():
        parts += [table(cols, masks["unavoidable"]), ""]
    else:
        parts += [
            "None." if reference_method(cols) is not None else "Not known: no row carries the flag.",
            "",
        ]
    parts += ["## Seeds without a scene", "", _unplaceable(cols), ""]
    parts += ["## Exceptions", "", _errors(cols), ""]
    parts += [f"![{Path(name).stem}]({name})" for name in figures]
    lines = ["subset,method," + ",".join(CSV_KEYS)]
    for name, mask in masks.items():
        for m in methods_in(cols):
            s = summarise(cols, mask & (cols["method"] == m))
            if s is not None:
                lines.append(f"{name},{m}," + ",".join(json.dumps(s[k]).strip('"') for k in CSV_KEYS))
    return "\n".join(parts) + "\n", "\n".join(lines) + "\n"


def write_report(folder, figures: bool = True) -> Path:
    """Write ``report.md``, ``table1.csv`` and the box plots into ``folder``; return report.md.

    Everything is computed before the first file is written; each file is replaced
    atomically, and a figure that is not drawn this time (no finished run) is removed, so no
    output of an earlier report is left beside this one.

    Raises:
        FileNotFoundError: ``folder`` holds no results.
    """
    folder = Path(folder)
    cols = columns(folder)
    if not cols["method"].shape[0]:
        raise FileNotFoundError(f"no results in {folder}/chunks")
    pictures = boxplots(cols) if figures else {}
    report, csv = render(cols, list(pictures))
    log = folder / "runs.jsonl"
    if log.is_file():
        invocations = [line for line in log.read_text().splitlines() if line.strip()]
        report += "\n## Sweep invocations (runs.jsonl)\n\n```\n" + "\n".join(invocations) + "\n```\n"
    for name, data in pictures.items():
        atomic_write(folder / name, data)
    for name in FIGURES:
        if name not in pictures and (folder / name).exists():
            (folder / name).unlink()
    atomic_write(folder / "table1.csv", csv)
    return atomic_write(folder / "report.md", report)
