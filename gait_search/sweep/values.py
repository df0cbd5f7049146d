"""Values of sweeps and comparisons as text: lists and ranges, seeds, ``NAME=VALUE``, CSV cells."""

from __future__ import annotations

from walker.errors import WalkerInputError

MAX_VALUES = 100_000  # a range longer than this is a typo (no sweep runs a hundred thousand values)


def parse_list(text: str, what: str) -> list[str]:
    """``"a,b, c"`` -> ``["a", "b", "c"]``; integer ranges ``"1-10"`` expand (``"1-4,8"`` too)."""
    out = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        lo, sep, hi = part.partition("-")
        if sep and lo.strip().isdigit() and hi.strip().isdigit():
            a, b = int(lo), int(hi)
            if b < a:
                raise WalkerInputError(f"{what}: range {part!r} runs backwards")
            if b - a + 1 + len(out) > MAX_VALUES:
                raise WalkerInputError(f"{what}: range {part!r} has {b - a + 1} values; at most {MAX_VALUES} are "
                                       "allowed")
            out += [str(v) for v in range(a, b + 1)]
        else:
            out.append(part)
    if not out:
        raise WalkerInputError(f"{what}: no values given")
    return out


def parse_seeds(text) -> list[int]:
    """``"10"`` -> seeds 0..9; ``"3-7"`` or ``"1,5,9"`` -> exactly those seeds."""
    text = str(text).strip()
    if text.isdigit():
        n = int(text)
        if n < 1:
            raise WalkerInputError("--seeds: at least one seed is needed")
        if n > MAX_VALUES:
            raise WalkerInputError(f"--seeds: {n} seeds; at most {MAX_VALUES} are allowed")
        return list(range(n))
    seeds = []
    for v in parse_list(text, "--seeds"):
        try:
            seeds.append(int(v))
        except ValueError:
            raise WalkerInputError(f"--seeds: {v!r} is not an integer") from None
    if any(not 0 <= s <= 2**63 - 1 for s in seeds):
        raise WalkerInputError("--seeds: seeds must be integers 0..2^63-1")
    return sorted(set(seeds))


def parse_assignment(text: str, what: str) -> tuple[str, str]:
    """``"name=value"`` -> ``(name, value)`` (names may use ``-`` for ``_``)."""
    name, sep, value = str(text).partition("=")
    if not sep or not name.strip():
        raise WalkerInputError(f"{what}: expected NAME=VALUE, not {text!r}")
    return name.strip().replace("-", "_"), value.strip()


def format_value(value) -> str:
    """How a setting is written in the CSV (and compared on resume)."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _sort_key(value):
    if value is None:
        return (1, 0.0, "")
    if isinstance(value, (bool, int, float)):
        return (0, float(value), "")
    return (2, 0.0, str(value))
