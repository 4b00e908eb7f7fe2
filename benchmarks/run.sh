#!/usr/bin/env sh
# Regenerate benchmarks/results.csv, benchmarks/report.md and benchmarks/report-time-accuracy.png.
# All shipped scenarios, solvers rnn, osqp, proxqp and every other installed qpsolvers backend.
# Closed loops are shortened to 3 s (ProxSuite and Clarabel take 5-20 ms per infeasible tick);
# the fast controller's closed loop always runs the full 20 s. About 5-15 min on 2 cores.
set -e
cd "$(dirname "$0")/.."
exec python -m rnnctl.bench.cli --duration 3 --window 500 --timeout 120 --out benchmarks "$@"
