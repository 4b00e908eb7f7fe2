"""A small benchmark run: the CSV has the expected rows, sane numbers, and the report is generated."""

from __future__ import annotations

import argparse
import csv
import math

import pytest

from rnnctl.bench import cli
from rnnctl.bench.report import read_rows, shifted_geometric_mean, write_report
from rnnctl.bench.runner import COLUMNS, BenchConfig, run_benchmark, write_csv


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    config = BenchConfig(
        scenarios=["single-obstacle"],
        solvers=["rnn", "daqp"],
        duration=1.2,
        window=150,
        windows=2,
        warmup=10,
        batch=4,
        iiwa_duration=0.1,
        timeout=120.0,
    )
    rows = run_benchmark(config, out / "results.csv")
    return out, rows


def test_csv_has_expected_rows(small_run):
    out, rows = small_run
    with open(out / "results.csv", newline="") as f:
        reader = csv.DictReader(f)
        assert reader.fieldnames == COLUMNS
        on_disk = list(reader)
    assert len(on_disk) == len(rows)
    keys = {(r["kind"], r["solver"], r["mode"]) for r in on_disk}
    for expected in [
        ("same-qp", "rnn", "tracking-1"),
        ("same-qp", "rnn", "tracking-2"),
        ("same-qp", "rnn", "solve"),
        ("same-qp", "daqp", "step"),
        ("same-qp", "daqp", "raw"),
        ("closed-loop", "rnn", "closed-loop"),
        ("closed-loop", "daqp", "closed-loop"),
        ("fast-tick", "rnn-fast", "tracking-1"),
        ("fast-tick", "rnn-fast", "closed-loop"),
        ("batched", "rnn-fast", "tracking-1"),
    ]:
        assert expected in keys, expected
    assert not (out / "results.csv.tmp").exists()


def test_numbers_are_well_formed(small_run):
    out, _ = small_run
    rows = read_rows(out / "results.csv")
    same = [r for r in rows if r["kind"] == "same-qp"]
    for r in same:
        assert r["ticks"] == 2 * 150
        assert 0.0 <= r["success_rate"] <= 1.0
        assert 0 < r["time_p50_us"] <= r["time_p95_us"] <= r["time_p99_us"] <= r["time_max_us"] < math.inf
    exact = next(r for r in same if r["solver"] == "daqp" and r["mode"] == "step")
    assert exact["found"] and exact["success_rate"] == 1.0 and exact["error_max"] == 0.0
    for r in same:
        if r["mode"] != "solve":  # solve mode has no leak and fails on infeasible ticks, by design
            for k in ("primal_residual_max", "dual_residual_max", "duality_gap_max"):
                assert math.isfinite(r[k]) and r[k] >= 0, (r["mode"], k, r[k])
    tracking = next(r for r in same if r["mode"] == "tracking-2")
    assert math.isfinite(tracking["error_median"]) and tracking["error_median_feasible"] < 1e-4
    fast_loop = next(r for r in rows if r["kind"] == "fast-tick" and r["mode"] == "closed-loop")
    assert fast_loop["found"] and fast_loop["ticks"] == 20001 and fast_loop["min_clearance_m"] > 0
    closed = [r for r in rows if r["kind"] == "closed-loop"]
    assert all(r["found"] and r["ticks"] == 1201 and r["min_clearance_m"] > 0 for r in closed)


def test_report_generated(small_run):
    out, _ = small_run
    md = write_report(out / "results.csv", out / "report.md", command="rnnctl bench ...")
    text = md.read_text()
    assert "## Same-QP comparison" in text and "shifted geometric mean" in text and "CPU:" in text
    assert "qpsolvers" in text and (out / "report-time-accuracy.png").stat().st_size > 1000


def test_failed_solver_is_a_row(tmp_path):
    config = BenchConfig(scenarios=["no-such-scenario"], solvers=["rnn"], closed_loop=False, fast=False)
    rows = run_benchmark(config, tmp_path / "r.csv")
    assert len(rows) == 1 and rows[0]["found"] is False and rows[0]["time_p50_us"] == math.inf
    assert read_rows(tmp_path / "r.csv")[0]["error"].startswith("UnknownScenario")


def test_shifted_geometric_mean():
    assert shifted_geometric_mean([10.0, 10.0]) == pytest.approx(10.0)
    assert shifted_geometric_mean([0.0, 30.0]) == pytest.approx(10.0)
    assert shifted_geometric_mean([1.0, math.inf]) == math.inf


def test_cli_rejects_unknown_solver(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    args = parser.parse_args(["--solvers", "nope", "--out", str(tmp_path)])
    assert cli.run(args) == 2
    assert "unknown solver" in capsys.readouterr().err


def test_write_csv_atomic(tmp_path):
    path = write_csv([{"kind": "same-qp", "found": True}], tmp_path / "x.csv")
    assert path.read_text().splitlines()[0].split(",") == COLUMNS
    assert [p.name for p in tmp_path.iterdir()] == ["x.csv"]
