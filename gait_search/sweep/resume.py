"""``sweep.csv``: its columns, reading it back (a torn last line is dropped), and the resume check.

Each finished cell is appended at once (flushed and fsync'ed), so Ctrl-C, a crash or a kill
keeps every finished cell; the file is rewritten sorted and atomically at the start and the end of
every run. A CSV of other settings is refused rather than mixed with this run's cells. The last
column, ``row_check``, is a digest of the row's other fields (but the measured ``search_seconds``):
a row edited by hand no longer matches it and is refused (naming the line) rather than taken as a
computed cell.
"""

from __future__ import annotations

import csv
import hashlib
from pathlib import Path

from walker.errors import WalkerInputError
from walker.io import csv_text

RESULT_COLUMNS = ("seed", "distance_x", "search_seconds")
ROW_CHECK = "row_check"


def row_check(header: list[str], row: dict) -> str:
    """The digest of a row's reproducible fields (all but ``search_seconds``, the measured time, and
    ``row_check``): 16 hex digits of SHA-256, so the column is as reproducible as the others."""
    text = "\x1f".join(row[c] for c in header if c not in (ROW_CHECK, "search_seconds"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def sweep_columns(planner: str, names: list[str], variable: str, params, rules) -> list[str]:
    """The CSV header: the swept variable, the results, then every fixed setting (``names``: the
    planner's settings and ``steps``), the layout, the model parameters and the gait rules. A swept
    model parameter is the first column only (not repeated among the fixed ones)."""
    fixed = ["planner"] + [n for n in names if n != variable]
    fixed += ["geometry", "geometry_digest"] + [k for k in params.to_dict() if k != variable] + list(rules.to_dict())
    return [variable, *RESULT_COLUMNS, *fixed, ROW_CHECK]


def read_rows(path: Path) -> tuple[list[str] | None, list[dict], int]:
    """``(header, rows, dropped)`` of a sweep CSV; a torn last line is dropped (and counted), a row
    edited by hand (its ``row_check`` does not match) is refused."""
    from walker.io import read_text

    if not path.exists():
        return None, [], 0
    text = read_text(path, what="sweep file")
    lines = text.splitlines(keepends=True)
    if not lines:
        return None, [], 0
    torn_tail = not lines[-1].endswith("\n")
    parsed = list(csv.reader(lines))
    if not parsed or not parsed[0]:
        return None, [], 0
    header = parsed[0]
    if torn_tail and len(parsed) == 1:  # even the header is incomplete
        return None, [], 1
    rows, dropped = [], 0
    for i, rec in enumerate(parsed[1:], start=2):
        last = i == len(parsed)
        ok = len(rec) == len(header)
        if ok:
            row = dict(zip(header, rec))
            try:
                float(row["distance_x"]), float(row["search_seconds"]), int(row["seed"])
            except (KeyError, ValueError):
                ok = False
        if not ok:
            if last:
                dropped += 1
                continue
            raise WalkerInputError(f"{path}:{i}: malformed row (expected {len(header)} fields)")
        if last and torn_tail:
            dropped += 1  # the final newline never made it: the row may be cut short
            continue
        if ROW_CHECK in row and row[ROW_CHECK] != row_check(header, row):
            raise WalkerInputError(f"{path}:{i}: this row was edited by hand (its {ROW_CHECK} does not match its "
                                   "values); restore it, or delete the line to compute that cell again")
        rows.append(row)
    return header, rows, dropped


def _fields(header: list[str], row: dict) -> list[str]:
    return [row_check(header, row) if c == ROW_CHECK else row[c] for c in header]


def _csv_text(header: list[str], rows: list[dict]) -> str:
    return csv_text([header] + [_fields(header, r) for r in rows])


def _row_line(header: list[str], row: dict) -> str:
    return csv_text([_fields(header, row)])


def _diff(old: list[str], new: list[str]) -> str:
    gone = [c for c in old if c not in new]
    added = [c for c in new if c not in old]
    parts = []
    if gone:
        parts.append("only in the file: " + ", ".join(gone))
    if added:
        parts.append("only in this run: " + ", ".join(added))
    return "; ".join(parts) or "same columns in another order"
