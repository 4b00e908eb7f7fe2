"""The benchmark's one CSV: typed rows (:mod:`rnnctl.bench.rows`) in, typed rows out.

The header is ``kind`` and then every field of every row kind, each once; a row leaves
the columns of other kinds empty. The file is written atomically (a temporary file beside
it, then ``os.replace``), so a crash never leaves half a table.
"""

from __future__ import annotations

import csv
import io
import typing
from dataclasses import fields
from pathlib import Path

from rnnctl.atomic import atomic_write
from rnnctl.bench.config import BenchmarkError
from rnnctl.bench.rows import ROW_KINDS, Row, field_type


def columns() -> list[str]:
    """The CSV header: ``kind``, then every field of every kind, each once, in kind order."""
    out = ["kind"]
    for cls in ROW_KINDS.values():
        out += [f.name for f in fields(cls) if f.name not in out]
    return out


def _cell(value) -> str:
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    return str(value)


def write_csv(rows: typing.Iterable[Row], path: Path) -> Path:
    """Write ``rows`` to ``path`` atomically (temporary file beside it, then ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = columns()
    text = io.StringIO(newline="")
    w = csv.writer(text)
    w.writerow(header)
    for row in rows:
        values = {"kind": row.kind, **{f.name: _cell(getattr(row, f.name)) for f in fields(row)}}
        w.writerow([values.get(c, "") for c in header])
    atomic_write(path, text.getvalue())  # normal file modes (umask), not mkstemp's 0600
    return path


def _parse(kind: type, value: str):
    if kind is bool:
        if value not in ("True", "False"):
            raise ValueError(f"expected True or False, got {value!r}")
        return value == "True"
    if kind is int:
        return int(value)
    if kind is float:
        return float(value)
    return value


def read_csv(path: Path) -> list[Row]:
    """The typed rows of a benchmark CSV.

    Raises:
        BenchmarkError: The file is not a benchmark CSV (unknown kind, bad cell).
    """
    rows: list[Row] = []
    with open(path, newline="") as f:
        for line, record in enumerate(csv.DictReader(f), start=2):
            cls = ROW_KINDS.get(record.get("kind", ""))
            if cls is None:
                raise BenchmarkError(f"{path}:{line}: unknown row kind {record.get('kind')!r}")
            values = {}
            for fld in fields(cls):
                raw = record.get(fld.name)
                if raw is None:
                    raise BenchmarkError(f"{path}: column {fld.name!r} is missing")
                try:
                    values[fld.name] = _parse(field_type(cls, fld.name), raw)
                except ValueError as exc:
                    raise BenchmarkError(f"{path}:{line}: [{fld.name}] {exc}") from exc
            rows.append(cls(**values))
    return rows
