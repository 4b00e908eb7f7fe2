"""Benchmark of the RNN against the QP solvers on identical QPs, and of the fast tick (issue 4)."""

from rnnctl.bench.runner import COLUMNS, BenchConfig, run_benchmark, write_csv

__all__ = ["COLUMNS", "BenchConfig", "run_benchmark", "write_csv"]
