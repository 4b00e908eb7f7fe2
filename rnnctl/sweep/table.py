"""The sweep's results: one Parquet row per (method, scene) run, in append-only chunk files.

Why Parquet through pyarrow: typed columns (floats stay floats, ``None`` stays null), one
small file per finished chunk written whole or not at all (:func:`rnnctl.atomic.atomic_file`:
a temporary file beside it, then one rename), so a crash or a SIGKILL leaves either a whole
chunk or none; no pandas needed.
:meth:`ResultsTable.rows` reads every chunk back in one table; :meth:`finished` is the set of
keys (method, robot, seed, duration) a rerun skips. Failures are rows too (``status`` is
``error`` or ``skipped`` with the exception's type and message).
"""

from __future__ import annotations

import uuid
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from rnnctl.atomic import atomic_file

#: The key of a run: a rerun skips the keys already in the table.
KEY = ("method", "robot", "seed", "duration")

#: Column name → Arrow type (every row has every column; undefined values are null).
SCHEMA = pa.schema(
    [
        ("method", pa.string()),
        ("robot", pa.string()),
        ("seed", pa.int64()),
        ("duration", pa.float64()),
        ("scene", pa.string()),
        ("dynamic", pa.bool_()),
        ("obstacles", pa.string()),
        ("status", pa.string()),  # ok | error | skipped | unplaceable (method "(scene)": no scene)
        ("error_type", pa.string()),
        ("error_message", pa.string()),
        ("finite", pa.bool_()),  # every logged q, θ̇ and clearance finite
        ("safety_distance_m", pa.float64()),
        ("min_clearance_m", pa.float64()),
        ("min_clearance_time_s", pa.float64()),
        ("tracking_error_steady_max_m", pa.float64()),
        ("tracking_error_final_m", pa.float64()),
        ("steady_after_s", pa.float64()),
        ("infeasible_ticks", pa.int64()),
        ("stopped_ticks", pa.int64()),
        ("clipped_ticks", pa.int64()),
        ("max_joint_limit_violation_rad", pa.float64()),
        ("max_velocity_limit_violation_rad_s", pa.float64()),
        ("ticks", pa.int64()),
        ("control_dt_s", pa.float64()),
        ("tick_time_median_us", pa.float64()),
        ("tick_time_p99_us", pa.float64()),
        ("wall_time_s", pa.float64()),
        ("unavoidable_ticks", pa.int64()),  # ticks with a row no θ̇ in the box meets (whole-body core)
        ("min_self_clearance_m", pa.float64()),  # self-collision column (whole-body core)
        ("over_budget_ticks", pa.int64()),  # ticks whose wall time exceeded the real-time budget
        ("numba_threads", pa.int64()),
        ("worker", pa.string()),
    ]
)
#: Columns that measure the machine, not the controller (they differ run to run).
TIMING = (
    "tick_time_median_us", "tick_time_p99_us", "wall_time_s", "over_budget_ticks", "worker", "numba_threads",
)  # fmt: skip


def key_of(row) -> tuple:
    """The :data:`KEY` of a row (a mapping)."""
    return (str(row["method"]), str(row["robot"]), int(row["seed"]), float(row["duration"]))


class ResultsTable:
    """The chunk files of one sweep under ``folder/chunks/``.

    Args:
        folder: The sweep's folder (created on the first append).
        schema: The columns (default :data:`SCHEMA`; the reaching benchmark has its own).
    """

    def __init__(self, folder: str | Path, schema: pa.Schema = SCHEMA):
        self.folder = Path(folder)
        self.chunks = self.folder / "chunks"
        self.schema = schema

    def files(self) -> list[Path]:
        """The finished chunk files, in name order."""
        return sorted(self.chunks.glob("part-*.parquet")) if self.chunks.is_dir() else []

    def append(self, rows: list[dict]) -> Path | None:
        """Write ``rows`` as one new chunk file, atomically; None if there are no rows."""
        if not rows:
            return None
        self.chunks.mkdir(parents=True, exist_ok=True)
        table = pa.Table.from_pylist(
            [{k: r.get(k) for k in self.schema.names} for r in rows], schema=self.schema
        )
        name = f"part-{uuid.uuid4().hex}.parquet"
        with atomic_file(self.chunks / name, "wb") as f:
            pq.write_table(table, f)
        return self.chunks / name

    def rows(self) -> pa.Table:
        """Every row of every chunk (an empty table with the schema if there is none)."""
        files = self.files()
        if not files:
            return self.schema.empty_table()
        return pa.concat_tables([pq.read_table(f, schema=self.schema) for f in files])

    def finished(self) -> set[tuple]:
        """The keys of the runs already in the table."""
        t = self.rows().select(list(KEY)).to_pydict()
        return {key_of(dict(zip(KEY, values, strict=True))) for values in zip(*t.values(), strict=True)}

    def duplicates(self) -> int:
        """Rows whose key appears more than once (0 for a sound table)."""
        t = self.rows().select(list(KEY)).to_pylist()
        return len(t) - len({key_of(r) for r in t})
