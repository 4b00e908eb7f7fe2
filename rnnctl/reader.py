"""Typed reading of one TOML table, with errors that name the file and the key.

One reader for every configuration file rnnctl reads (robot specifications and
scenarios). Each accessor checks type, finiteness and range where the value enters (numbers
may be Python or numpy scalars, never bools; vectors lists, tuples or numpy arrays, for API
callers) and raises the caller's error class built as
``error(source, message, key)`` (e.g. :class:`~rnnctl.exceptions.ScenarioError`), whose
text reads ``FILE: [key] expected …, got …``. :meth:`TableReader.finish` rejects keys no
accessor asked for, so a typo is an error, not a silent default.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

#: Marks a key without a default: :class:`TableReader` raises if it is missing.
REQUIRED = object()

ErrorFactory = Callable[[str, str, str | None], Exception]


def field_default(cls: type, name: str) -> Any:
    """The default of field ``name`` of the dataclass ``cls``: readers take defaults from the
    dataclass that declares them, so that a default is written once."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    raise KeyError(f"{cls.__name__}.{name} has no default")


def is_number(v: Any) -> bool:
    """A real number: a Python or numpy scalar, not a bool."""
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def is_finite(v: Any) -> bool:
    """A finite real number (an integer too large for a float is not)."""
    try:
        return is_number(v) and math.isfinite(v)
    except OverflowError:
        return False


def as_list(value: Any) -> Any:
    """Tuples and numpy arrays read as lists, as TOML arrays are."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    return list(value) if isinstance(value, tuple) else value


def _show(value: Any) -> str:
    """A value as the user wrote it (TOML-like: nan, inf, true, lists)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, list):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    return repr(value)


class TableReader:
    """Typed access to one table of a configuration file.

    Args:
        source: The file (or name) the table comes from, for messages.
        table: The parsed table.
        error: Builds the exception: ``error(source, message, key)``.
        prefix: Dotted path of this table inside the file (``"controller."``), for keys.
    """

    def __init__(self, source: str, table: Any, error: ErrorFactory, prefix: str = ""):
        self.source, self.prefix, self._error = source, prefix, error
        if not isinstance(table, Mapping):
            raise error(source, f"expected a table, got {_show(table)}", prefix.rstrip(".") or None)
        self.table = table
        self.used: set[str] = set()

    def error(self, key: str, message: str) -> Exception:
        """The caller's exception for ``key`` of this table."""
        return self._error(self.source, message, self.prefix + key)

    def has(self, key: str) -> bool:
        """Whether the table holds ``key`` (and mark it as read)."""
        self.used.add(key)
        return key in self.table

    def raw(self, key: str, default: Any = None) -> Any:
        """The value as parsed, or ``default`` (:data:`REQUIRED`: raise if missing)."""
        self.used.add(key)
        if key not in self.table:
            if default is REQUIRED:
                raise self.error(key, "missing required key")
            return default
        return self.table[key]

    def number(
        self, key: str, default: Any = None, unit: str = "", positive: bool = False, nonnegative: bool = False
    ) -> float | None:
        """A finite number (optionally > 0 or >= 0)."""
        value = self.raw(key, default)
        if value is None:
            return None
        u = f" [{unit}]" if unit else ""
        if not is_finite(value):
            raise self.error(key, f"expected a finite number{u}, got {_show(value)}")
        if positive and value <= 0:
            raise self.error(key, f"expected a positive number{u}, got {_show(value)}")
        if nonnegative and value < 0:
            raise self.error(key, f"expected a number >= 0{u}, got {_show(value)}")
        return float(value)

    def boolean(self, key: str, default: Any = None) -> bool | None:
        """``true`` or ``false``."""
        value = self.raw(key, default)
        if value is None:
            return None
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {_show(value)}")
        return value

    def string(self, key: str, default: Any = None, choices: tuple[str, ...] | None = None) -> str | None:
        """A string (optionally one of ``choices``)."""
        value = self.raw(key, default)
        if value is None:
            return None
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {_show(value)}")
        if choices is not None and value not in choices:
            raise self.error(key, f"expected one of {', '.join(choices)}, got {value!r}")
        return value

    def strings(self, key: str, default: Any = None) -> list[str] | None:
        """A list of strings."""
        value = self.raw(key, default)
        if value is None:
            return None
        if not (isinstance(value, list) and all(isinstance(v, str) for v in value)):
            raise self.error(key, f"expected a list of strings, got {_show(value)}")
        return list(value)

    def vector(
        self, key: str, default: Any = None, length: int | tuple[int, ...] | None = None, unit: str = ""
    ) -> np.ndarray | None:
        """A list of finite numbers (of one of the given lengths)."""
        value = self.raw(key, default)
        if value is None:
            return None
        lengths = (length,) if isinstance(length, int) else length
        value = as_list(value)
        ok = isinstance(value, list) and all(is_finite(v) for v in value)
        if not ok or (lengths is not None and len(value) not in lengths):
            count = "" if lengths is None else " or ".join(map(str, lengths)) + " "
            u = f" [{unit}]" if unit else ""
            raise self.error(key, f"expected {count}finite numbers{u}, got {_show(value)}")
        return np.array(value, dtype=float)

    def integer(
        self, key: str, default: Any = None, minimum: int = 1, maximum: int | None = None
    ) -> int | None:
        """An integer in [minimum, maximum] (a Python or numpy integer, not a bool)."""
        value = self.raw(key, default)
        if value is None:
            return None
        ok = isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))
        if not ok or value < minimum or (maximum is not None and value > maximum):
            upto = "" if maximum is None else f" and <= {maximum:,}"
            raise self.error(key, f"expected an integer >= {minimum}{upto}, got {_show(value)}")
        return int(value)

    def matrix(
        self, key: str, columns: tuple[int, ...], what: str = "points", count: int | None = None
    ) -> np.ndarray:
        """A required non-empty list of rows of finite numbers, each of one of ``columns`` lengths."""
        return self.rows(key, self.raw(key, REQUIRED), columns, what, count)

    def rows(
        self, key: str, value: Any, columns: tuple[int, ...], what: str, count: int | None = None
    ) -> np.ndarray:
        """``value`` (of ``key``) as an array of ``count`` (any if None) equal-length rows."""
        if isinstance(value, (list, tuple, np.ndarray)):
            value = [as_list(r) for r in as_list(value)]
        ok = (
            isinstance(value, list)
            and value
            and (count is None or len(value) == count)
            and all(isinstance(r, list) for r in value)
            and len({len(r) for r in value}) == 1
            and len(value[0]) in columns
            and all(is_finite(v) for r in value for v in r)
        )
        if not ok:
            n = "a non-empty list of" if count is None else f"a list of {count}"
            raise self.error(
                key,
                f"expected {n} {what}, each of {' or '.join(map(str, columns))} numbers, got {_show(value)}",
            )
        return np.array(value, dtype=float)

    def integers(
        self, key: str, default: Any = None, choices: tuple[int, ...] | None = None
    ) -> list[int] | None:
        """A list of integers (each one of ``choices``)."""
        value = self.raw(key, default)
        if value is None:
            return None
        ok = isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
        if not ok or (choices is not None and any(v not in choices for v in value)):
            among = f" among {', '.join(map(str, choices))}" if choices else ""
            raise self.error(key, f"expected a list of integers{among}, got {_show(value)}")
        return list(value)

    def tables(self, key: str) -> list[TableReader]:
        """An array of tables (``[[key]]``), one reader each (prefix ``key[i].``)."""
        value = self.raw(key, [])
        if not isinstance(value, list):
            raise self.error(key, f"expected an array of tables, got {_show(value)}")
        return [
            TableReader(self.source, v, self._error, f"{self.prefix}{key}[{i}].") for i, v in enumerate(value)
        ]

    def sub(self, key: str) -> TableReader:
        """A sub-table (``[key]``), empty if missing."""
        return TableReader(self.source, self.raw(key, {}), self._error, f"{self.prefix}{key}.")

    def finish(self, extra_allowed: tuple[str, ...] = ()) -> None:
        """Raise for the first key that no accessor read (a typo); ``extra_allowed`` are let through."""
        known = self.used | set(extra_allowed)
        unknown = sorted(set(self.table) - known)
        if unknown:
            raise self.error(unknown[0], f"unknown key; expected one of {', '.join(sorted(known))}")
