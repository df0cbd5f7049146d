"""Cirrus layouts: parsing, validation and the default Larson 14-cirrus geometry.

A cirrus file lists one cirrus per ``{ NAME [x, y] }`` group, in order; lines starting with ``%``
are comments; whitespace and line breaks are free. Cirrus ``i`` (0-based) is *leg i+1* for users.

>>> g = default_geometry()
>>> g.n_cirri, g.names[0], g.bases[0].tolist()
(14, 'a', [384.0, 123.0])
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np

from walker.errors import WalkerInputError
from walker.layout import MAX_CIRRI, MIN_CIRRI  # the gait state's int64 bitmask holds at most 63 cirri

DEFAULT_GEOMETRY_NAME = "larson14"

_TOKEN = re.compile(r"\s*(?:(?P<punct>[{}\[\],])|(?P<word>[^\s{}\[\],]+))")


@dataclass(frozen=True, eq=False)
class Geometry:
    """A cirrus layout: names and base coordinates of the N cirri, in file order.

    Attributes:
        names: cirrus names, ``names[i]`` is leg ``i + 1``.
        bases: ``(N, 2)`` float64 array of base positions (read-only).
        name: a short label (file stem, or ``larson14`` for the default).
        text: the file text the layout was parsed from (kept so results can embed it).
    """

    names: tuple[str, ...]
    bases: np.ndarray
    name: str = "custom"
    text: str = field(default="", repr=False)

    def __post_init__(self) -> None:
        bases = np.array(self.bases, dtype=np.float64).reshape(-1, 2)
        bases.setflags(write=False)
        object.__setattr__(self, "bases", bases)
        # every kernel packs the modes into one int64 gait state: a layout outside this range would
        # silently get wrong masks (parse_geometry says the same, naming the file's line)
        if not MIN_CIRRI <= len(self.names) <= MAX_CIRRI:
            raise WalkerInputError(f"{self.name}: {len(self.names)} cirri; a layout has {MIN_CIRRI} to {MAX_CIRRI}")
        if bases.shape[0] != len(self.names):
            raise WalkerInputError(f"{self.name}: {len(self.names)} names but {bases.shape[0]} bases")
        if not np.all(np.abs(bases) <= MAX_COORDINATE):  # beyond, centroid and span overflow (1e308: inf)
            raise WalkerInputError(f"{self.name}: a coordinate is beyond ±{MAX_COORDINATE:g}; the model's "
                                   "arithmetic would not stay finite")

    @property
    def n_cirri(self) -> int:
        return len(self.names)

    @property
    def centroid(self) -> np.ndarray:
        """Initial cell centre: the centroid of the cirrus bases."""
        return self.bases.mean(axis=0)

    @cached_property
    def span(self) -> float:
        """``D``: the largest distance between two cirrus bases (sets the rotational friction)."""
        diff = self.bases[:, None, :] - self.bases[None, :, :]
        return float(np.sqrt((diff**2).sum(axis=-1)).max())

    @cached_property
    def digest(self) -> str:
        """Short content hash of names and coordinates (identifies a layout in result files)."""
        h = hashlib.sha256()
        h.update("\n".join(self.names).encode())
        h.update(np.ascontiguousarray(self.bases).tobytes())
        return h.hexdigest()[:16]

    def to_text(self) -> str:
        """The layout in cirrus-file syntax (round-trips through :func:`parse_geometry`)."""
        return "".join(f"{{ {n} [{x!r}, {y!r}] }}\n" for n, (x, y) in zip(self.names, self.bases.tolist()))

    def translated(self, dx: float, dy: float) -> Geometry:
        moved = Geometry(self.names, self.bases + np.array([dx, dy]), self.name)
        object.__setattr__(moved, "text", moved.to_text())
        return moved

    def to_dict(self) -> dict:
        return {"name": self.name, "n_cirri": self.n_cirri, "digest": self.digest,
                "names": list(self.names), "bases": self.bases.tolist()}


MAX_COORDINATE = 1e12  # |x|, |y| of a base: far beyond any cell, yet eta·D² stays finite
MAX_LAYOUT_BYTES = 1 << 20  # 1 MiB: a 63-cirrus layout with comments is a few kB
MAX_LAYOUT_LINES = 10_000


def _tokens(text: str):
    """Yield ``(token, line)`` pairs, comments removed."""
    for lineno, line in enumerate(text.splitlines(), start=1):
        if line.lstrip().startswith("%"):
            continue
        pos = 0
        while pos < len(line):
            m = _TOKEN.match(line, pos)
            if m is None:  # only trailing whitespace is left
                break
            pos = m.end()
            yield (m.group("punct") or m.group("word")), lineno


def _number(tok: str | None, where: str, line: int) -> float:
    if tok is None or tok in "{}[],":
        raise WalkerInputError(f"{where}:{line}: missing coordinate (found {tok or 'end of file'!r})")
    try:
        value = float(tok)
    except ValueError:
        raise WalkerInputError(f"{where}:{line}: coordinate {tok!r} is not a number") from None
    if not math.isfinite(value):
        raise WalkerInputError(f"{where}:{line}: coordinate {tok!r} is not finite")
    if abs(value) > MAX_COORDINATE:
        raise WalkerInputError(f"{where}:{line}: coordinate {tok!r} is beyond ±{MAX_COORDINATE:g} (the model's "
                               "arithmetic would overflow)")
    return value


def parse_geometry(text: str, source: str = "<text>", name: str | None = None) -> Geometry:
    """Parse cirrus-file text; errors name ``source`` and the line.

    Raises:
        WalkerInputError: empty text, no cirri, unbalanced braces or brackets, a missing or
            non-numeric or non-finite coordinate, a duplicate name, two cirri at the same point,
            fewer than 3 or more than 63 cirri.
    """
    n_lines = text.count("\n") + 1
    if n_lines > MAX_LAYOUT_LINES:
        raise WalkerInputError(f"{source}: {n_lines} lines; a layout (at most {MAX_CIRRI} cirri) has at most "
                               f"{MAX_LAYOUT_LINES}")
    toks = list(_tokens(text))
    if not toks:
        raise WalkerInputError(f"{source}: file is empty (no cirri)")
    names: list[str] = []
    coords: list[tuple[float, float]] = []
    lines: list[int] = []
    i = 0

    def peek() -> tuple[str | None, int]:
        return toks[i] if i < len(toks) else (None, toks[-1][1])

    def expect(sym: str, what: str) -> int:
        nonlocal i
        tok, line = peek()
        if tok != sym:
            raise WalkerInputError(f"{source}:{line}: expected {sym!r} {what}, found {tok or 'end of file'!r}")
        i += 1
        return line

    while i < len(toks):
        tok, line = peek()
        if tok != "{":
            if tok in ("}", "]", "["):
                raise WalkerInputError(f"{source}:{line}: unbalanced {tok!r}")
            raise WalkerInputError(f"{source}:{line}: expected '{{' to open a cirrus, found {tok!r}")
        start_line = expect("{", "")
        cname, line = peek()
        if cname is None or cname in "{}[],":
            raise WalkerInputError(f"{source}:{line}: cirrus without a name (found {cname or 'end of file'!r})")
        i += 1
        open_line = expect("[", f"before the coordinates of cirrus {cname!r}")
        tx, line = peek()
        x = _number(tx, source, line)
        i += 1
        tok, line = peek()
        if tok == ",":
            i += 1
        ty, line = peek()
        y = _number(ty, source, line)
        i += 1
        tok, line = peek()
        if tok != "]":
            if tok is None or tok == "}":
                raise WalkerInputError(f"{source}:{open_line}: unbalanced '[' in cirrus {cname!r} (missing ']')")
            raise WalkerInputError(f"{source}:{line}: cirrus {cname!r} has more than two coordinates")
        i += 1
        tok, line = peek()
        if tok != "}":
            raise WalkerInputError(f"{source}:{start_line}: unbalanced '{{' in cirrus {cname!r} (missing '}}')")
        i += 1
        if cname in names:
            first = lines[names.index(cname)]
            raise WalkerInputError(f"{source}:{start_line}: duplicate cirrus name {cname!r} (first on line {first})")
        if (x, y) in coords:
            other = names[coords.index((x, y))]
            raise WalkerInputError(f"{source}:{start_line}: cirrus {cname!r} is at the same point as {other!r}")
        names.append(cname)
        coords.append((x, y))
        lines.append(start_line)

    if len(names) < MIN_CIRRI:
        raise WalkerInputError(f"{source}: {len(names)} cirri; at least {MIN_CIRRI} are needed")
    if len(names) > MAX_CIRRI:
        raise WalkerInputError(f"{source}:{lines[MAX_CIRRI]}: {len(names)} cirri; at most {MAX_CIRRI} are supported")
    label = name if name is not None else (Path(source).stem if source != "<text>" else "custom")
    return Geometry(tuple(names), np.array(coords), label, text)


def load_geometry(path: str | Path | None = None) -> Geometry:
    """Read a cirrus file; ``None`` gives the default Larson 14-cirrus layout."""
    if path is None:
        return default_geometry()
    from walker.io import read_text

    p = Path(path)
    return parse_geometry(read_text(p, MAX_LAYOUT_BYTES, "layout file"), str(p))


_DEFAULT: Geometry | None = None


def default_geometry() -> Geometry:
    """Larson's 14-cirrus layout (cirri ``a``..``n``), shipped inside the package. Parsed once."""
    global _DEFAULT
    if _DEFAULT is None:
        text = resources.files("walker.data").joinpath("larson14.txt").read_text(encoding="utf-8")
        _DEFAULT = parse_geometry(text, "larson14.txt", DEFAULT_GEOMETRY_NAME)
    return _DEFAULT


def grid_geometry(columns: int = 7, rows: int = 9) -> Geometry:
    """A ``columns x rows`` grid of cirri scaled to larson14's span about its centroid: the large
    layout the planners are checked on at many legs per command (7 x 9 = 63 cirri, the most a gait
    state holds)."""
    xy = np.array([(i, j) for j in range(rows) for i in range(columns)], float)
    xy -= xy.mean(axis=0)
    xy *= default_geometry().span / np.sqrt(((xy[:, None] - xy[None]) ** 2).sum(-1)).max()
    return Geometry(tuple(f"c{i + 1}" for i in range(len(xy))), xy + default_geometry().centroid,
                    name=f"grid{len(xy)}")
