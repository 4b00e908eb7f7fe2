"""The pair set: :class:`CollisionPairs` (immutable), its reasons and its TOML form."""

from __future__ import annotations

import functools
import json
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from rnnctl.exceptions import InvalidInput, PairsFileError, UnknownLink

#: Why a pair is not checked, in the order of precedence (a pair keeps the first that applies).
REASONS = ("adjacent", "srdf", "default", "always", "never", "user")


def pair_key(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)


@dataclass(frozen=True)
class Generation:
    """How a generated pair set was made.

    Attributes:
        samples: Random configurations drawn [count].
        seed: Seed of ``numpy.random.default_rng``.
        seconds: Wall time of the generation on the machine that made it [s].
    """

    samples: int
    seed: int
    seconds: float


@dataclass(frozen=True)
class CollisionPairs:
    """The link pairs of a robot that are not checked for self-collision, with their reasons.

    Immutable: :meth:`add` and :meth:`remove` return new objects.

    Attributes:
        robot: Robot name (for messages and files).
        links: Every link of the robot (BODY frame names).
        bodies: The links with collision geometry (the pairs :attr:`checked` lists).
        reasons: ``(link_a, link_b, reason)`` per disabled pair, ``link_a < link_b``, sorted.
        source: ``"srdf"``, ``"generated"`` or ``"structure"`` (adjacent pairs only: no geometry).
        key: :func:`robot_key` of the robot the pairs were made for (``""``: unknown).
        srdf: The SRDF file the pairs came from, or ``""``.
        generation: How they were generated, or ``None``.

    Raises:
        InvalidInput: Unknown link names, a pair of one link, a duplicate pair or an unknown reason.
    """

    robot: str
    links: tuple[str, ...]
    bodies: tuple[str, ...]
    reasons: tuple[tuple[str, str, str], ...]
    source: str = "generated"
    key: str = ""
    srdf: str = ""
    generation: Generation | None = None
    _reason: dict = field(init=False, repr=False, compare=False, hash=False, default_factory=dict)

    def __post_init__(self) -> None:
        if len(set(self.links)) != len(self.links) or not all(isinstance(n, str) and n for n in self.links):
            raise InvalidInput(
                f"{self.robot}: link names must be distinct non-empty strings, got {self.links}"
            )
        for b in self.bodies:
            self._check(b)
        table: dict[tuple[str, str], str] = {}
        for a, b, why in self.reasons:
            self._check(a), self._check(b)
            if a == b:
                raise InvalidInput(f"{self.robot}: a pair needs two links, got ({a!r}, {b!r})")
            if why not in REASONS:
                raise InvalidInput(
                    f"{self.robot}: reason {why!r} of ({a}, {b}) is not one of {', '.join(REASONS)}"
                )
            p = pair_key(a, b)
            if p in table:
                raise InvalidInput(f"{self.robot}: pair ({p[0]}, {p[1]}) is listed twice")
            table[p] = why
        object.__setattr__(self, "reasons", tuple(sorted((a, b, r) for (a, b), r in table.items())))
        object.__setattr__(self, "_reason", table)

    @functools.cached_property
    def _links(self) -> frozenset[str]:
        return frozenset(self.links)

    def _check(self, link: str) -> None:
        if link not in self._links:
            raise UnknownLink(link, self.links, f"{self.robot} collision pairs")

    def allowed(self, link_a: str, link_b: str) -> bool:
        """Whether the pair is checked: False for one link, adjacent links and disabled pairs.

        Raises:
            UnknownLink: A name that is not a link of the robot (the message lists them).
        """
        self._check(link_a), self._check(link_b)
        return link_a != link_b and pair_key(link_a, link_b) not in self._reason

    def reason(self, link_a: str, link_b: str) -> str | None:
        """Why the pair is not checked (one of :data:`REASONS`, ``"same link"``), or None if it is."""
        self._check(link_a), self._check(link_b)
        if link_a == link_b:
            return "same link"
        return self._reason.get(pair_key(link_a, link_b))

    @property
    def disabled(self) -> frozenset[frozenset[str]]:
        """Every pair that is not checked (adjacent ones included), as ``frozenset({a, b})``."""
        return frozenset(frozenset(p) for p in self._reason)

    @property
    def checked(self) -> tuple[tuple[str, str], ...]:
        """The checked pairs among the links with collision geometry (all links if none has any), sorted."""
        b = sorted(self.bodies or self.links)
        return tuple((x, y) for i, x in enumerate(b) for y in b[i + 1 :] if (x, y) not in self._reason)

    def counts(self) -> dict[str, int]:
        """Disabled pairs per reason (every reason, 0 included)."""
        out = dict.fromkeys(REASONS, 0)
        for why in self._reason.values():
            out[why] += 1
        return out

    def _with(self, table: Mapping[tuple[str, str], str]) -> CollisionPairs:
        return CollisionPairs(
            self.robot,
            self.links,
            self.bodies,
            tuple((a, b, r) for (a, b), r in table.items()),
            self.source,
            self.key,
            self.srdf,
            self.generation,
        )

    def add(self, link_a: str, link_b: str) -> CollisionPairs:
        """A copy that checks this pair (takes it out of the disabled set); the same if it is checked.

        Raises:
            UnknownLink: A name that is not a link.
            InvalidInput: One link, or adjacent links (they touch at their joint: never checked).
        """
        why = self.reason(link_a, link_b)
        if why in ("same link", "adjacent"):
            raise InvalidInput(
                f"{self.robot}: ({link_a}, {link_b}) cannot be checked for self-collision: {why} links"
            )
        table = dict(self._reason)
        table.pop(pair_key(link_a, link_b), None)
        return self._with(table)

    def remove(self, link_a: str, link_b: str) -> CollisionPairs:
        """A copy that no longer checks this pair (reason ``user``); the same if it is not checked.

        Raises:
            UnknownLink: A name that is not a link.
            InvalidInput: One link.
        """
        if link_a == link_b:
            self._check(link_a)
            raise InvalidInput(f"{self.robot}: a pair needs two links, got ({link_a!r}, {link_b!r})")
        if not self.allowed(link_a, link_b):
            return self
        return self._with({**self._reason, pair_key(link_a, link_b): "user"})

    # -- files ---------------------------------------------------------------------------

    def to_toml(self) -> str:
        """The pair set as TOML (read back by :meth:`from_toml`)."""
        s = json.dumps  # a JSON string is a TOML basic string
        counts = ", ".join(f"{r} {n}" for r, n in self.counts().items() if n)
        lines = [
            f"# Self-collision pairs of {self.robot} (rnnctl.robot.pairs): the link pairs NOT checked,",
            "# with the reason; every other pair of links is checked.",
            f"# {len(self.checked)} checked pairs among the {len(self.bodies)} links with geometry;",
            f"# disabled: {counts or 'none'}.",
            f"robot = {s(self.robot)}",
            f"source = {s(self.source)}",
            f"key = {s(self.key)}",
        ]
        if self.srdf:
            lines.append(f"srdf = {s(self.srdf)}")
        lines.append("links = [" + ", ".join(s(n) for n in self.links) + "]")
        lines.append("bodies = [" + ", ".join(s(n) for n in self.bodies) + "]")
        lines.append("disabled = [")
        lines += [f"    [{s(a)}, {s(b)}, {s(r)}]," for a, b, r in self.reasons]
        lines.append("]")
        if self.generation is not None:
            g = self.generation
            lines += [
                "",
                "[generation]",
                f"samples = {g.samples}",
                f"seed = {g.seed}",
                f"seconds = {g.seconds!r}",
            ]
        return "\n".join(lines) + "\n"

    @classmethod
    def from_toml(cls, text: str, source: str = "<pairs>") -> CollisionPairs:
        """Read a pair set written by :meth:`to_toml`.

        Raises:
            PairsFileError: Not TOML, a missing or malformed key, an unknown link or reason.
        """
        from rnnctl.reader import REQUIRED, TableReader

        try:
            table = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise PairsFileError(source, f"not valid TOML: {exc}") from exc
        r = TableReader(source, table, PairsFileError)
        links = tuple(r.strings("links", REQUIRED))
        bodies = tuple(r.strings("bodies", []))
        raw = r.raw("disabled", [])
        if not isinstance(raw, list) or not all(
            isinstance(e, list) and len(e) == 3 and all(isinstance(v, str) for v in e) for e in raw
        ):
            raise r.error(
                "disabled", 'expected a list of ["link_a", "link_b", "reason"], got ' + repr(raw)[:200]
            )
        generation = None
        if r.has("generation"):
            g = r.sub("generation")
            generation = Generation(
                g.integer("samples", REQUIRED), g.integer("seed", REQUIRED, 0), g.number("seconds", 0.0, "s")
            )
            g.finish()
        fields = (r.string("robot", REQUIRED), r.string("source", "generated"), r.string("key", ""))
        srdf = r.string("srdf", "")
        r.finish()
        try:
            return cls(
                fields[0], links, bodies, tuple(tuple(e) for e in raw), fields[1], fields[2], srdf, generation
            )
        except InvalidInput as exc:
            raise PairsFileError(source, str(exc)) from exc

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_toml` to ``path`` (atomically: complete or not at all)."""
        from rnnctl.atomic import atomic_write

        return atomic_write(path, self.to_toml())

    @classmethod
    def load(cls, path: str | Path) -> CollisionPairs:
        """Read a file written by :meth:`save`.

        Raises:
            PairsFileError: The file is missing, unreadable or malformed.
        """
        try:
            text = Path(path).read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise PairsFileError(str(path), f"cannot read the file: {exc}") from exc
        return cls.from_toml(text, str(path))
