r"""Class-K functions g of the obstacle inequality (5): Ḋ ≥ −sgn(D) g(|D|).

A class-K function is continuous, strictly increasing on [0, ∞) and zero at 0. The
paper's choices (§4.2–4.4) are shipped; any callable can be wrapped and is checked.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rnnctl.exceptions import InvalidClassK

#: Kinds accepted in scenario files, with the parameters each takes.
KINDS = {
    "linear": ("gain",),  # K |D|
    "quadratic": ("gain",),  # K |D|^2
    "tanh": ("gain", "slope"),  # K tanh(a |D|)
    "sigmoid": ("gain",),  # K / (1 + exp(-|D|)) - K / 2
}

_CHECK_GRID = np.concatenate([[0.0], np.geomspace(1e-6, 10.0, 200)])


@dataclass(frozen=True)
class ClassK:
    """A class-K function g, applied elementwise to |D| in [m], returning [m/s].

    Use :meth:`of_kind` for the paper's functions or :meth:`from_callable` for your own.

    Attributes:
        kind: ``linear``, ``quadratic``, ``tanh``, ``sigmoid`` or ``custom``.
        gain: K in [1/s] for linear (units vary for the others).
        slope: a of ``tanh`` in [1/m]; unused otherwise.
    """

    kind: str
    gain: float = 1.0
    slope: float = 1.0
    function: Callable[[np.ndarray], np.ndarray] | None = None

    @classmethod
    def of_kind(cls, kind: str, gain: float, slope: float = 1.0) -> ClassK:
        """One of the paper's functions; raises InvalidClassK on a bad kind or parameter."""
        if kind not in KINDS:
            raise InvalidClassK(f"unknown class-K kind {kind!r}; expected one of {', '.join(KINDS)}")
        for pname, value in (("gain", gain), ("slope", slope)):
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise InvalidClassK(f"class-K {kind}: {pname} must be a positive number, got {value!r}")
        return cls(kind, float(gain), float(slope))

    @classmethod
    def from_callable(cls, function: Callable[[np.ndarray], np.ndarray]) -> ClassK:
        """Wrap a user function after checking g(0) = 0 and that g increases on [0, 10]."""
        try:
            values = np.asarray(function(_CHECK_GRID.copy()), dtype=float)
        except Exception as exc:  # a user callable may raise anything
            raise InvalidClassK(f"class-K callable failed on an array of distances: {exc}") from exc
        if values.shape != _CHECK_GRID.shape or not np.all(np.isfinite(values)):
            raise InvalidClassK(
                "class-K callable must map an array of |D| to finite values of the same shape"
            )
        if abs(values[0]) > 1e-12:
            raise InvalidClassK(f"class-K function must satisfy g(0) = 0, got g(0) = {values[0]!r}")
        if not np.all(np.diff(values) > 0):
            bad = int(np.argmin(np.diff(values)))
            raise InvalidClassK(
                "class-K function must be strictly increasing on [0, 10]: "
                f"g({_CHECK_GRID[bad]:.3g}) = {values[bad]:.6g} >= g({_CHECK_GRID[bad + 1]:.3g}) = "
                f"{values[bad + 1]:.6g}"
            )
        return cls("custom", function=function)

    def __call__(self, distance: np.ndarray) -> np.ndarray:
        """g(|D|) for an array of |D| >= 0."""
        x = np.asarray(distance, dtype=float)
        if self.kind == "linear":
            return self.gain * x
        if self.kind == "quadratic":
            return self.gain * x * x
        if self.kind == "tanh":
            return self.gain * np.tanh(self.slope * x)
        if self.kind == "sigmoid":
            return self.gain / (1.0 + np.exp(-x)) - 0.5 * self.gain
        assert self.function is not None
        return np.asarray(self.function(x), dtype=float)

    def signed(self, D: np.ndarray) -> np.ndarray:
        """sgn(D) g(|D|), the right-hand side of (5) and the first term of B in (8)."""
        D = np.asarray(D, dtype=float)
        return np.sign(D) * self(np.abs(D))
