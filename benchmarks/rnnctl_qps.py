"""qpbenchmark test set of rnnctl's recorded QPs (11): ``qpbenchmark benchmarks/rnnctl_qps.py … run``.

qpbenchmark imports this file and instantiates the class named after it; the problems are
the export ``rnnctl bench --export`` wrote into ``benchmarks/qpbenchmark/problems`` (or the
folder ``$RNNCTL_QPS`` names). See benchmarks/README.md, "qpbenchmark".
"""

from pathlib import Path

from rnnctl.bench.qpbenchmark_set import RnnctlTestSet


class RnnctlQps(RnnctlTestSet):
    """rnnctl's QPs (11), read from ``benchmarks/qpbenchmark/problems`` beside this file."""

    default_folder = Path(__file__).resolve().parent / "qpbenchmark" / "problems"
