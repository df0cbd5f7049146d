"""``sweep.csv``: its columns, reading it back (a torn last line is dropped), and the resume check.

Each finished cell is appended at once (flushed and fsync'ed), so Ctrl-C, a crash or a kill
keeps every finished cell; the file is rewritten sorted and atomically at the start and the end of
every run. A CSV of other settings is refused rather than mixed with this run's cells.
"""

from __future__ import annotations

import csv
import io as _io
from pathlib import Path

from walker.errors import WalkerInputError

RESULT_COLUMNS = ("seed", "distance_x", "search_seconds")


def sweep_columns(planner: str, names: list[str], variable: str, params, rules) -> list[str]:
    """The CSV header: the swept variable, the results, then every fixed setting (``names``: the
    planner's settings and ``steps``), the layout, the model parameters and the gait rules. A swept
    model parameter is the first column only (not repeated among the fixed ones)."""
    fixed = ["planner"] + [n for n in names if n != variable]
    fixed += ["geometry", "geometry_digest"] + [k for k in params.to_dict() if k != variable] + list(rules.to_dict())
    return [variable, *RESULT_COLUMNS, *fixed]


def read_rows(path: Path) -> tuple[list[str] | None, list[dict], int]:
    """``(header, rows, dropped)`` of a sweep CSV; a torn last line is dropped (and counted)."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None, [], 0
    except (OSError, UnicodeDecodeError) as exc:
        raise WalkerInputError(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None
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
        rows.append(row)
    return header, rows, dropped


def _csv_text(header: list[str], rows: list[dict]) -> str:
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([r[c] for c in header])
    return buf.getvalue()


def _row_line(header: list[str], row: dict) -> str:
    buf = _io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([row[c] for c in header])
    return buf.getvalue()


def _diff(old: list[str], new: list[str]) -> str:
    gone = [c for c in old if c not in new]
    added = [c for c in new if c not in old]
    parts = []
    if gone:
        parts.append("only in the file: " + ", ".join(gone))
    if added:
        parts.append("only in this run: " + ", ".join(added))
    return "; ".join(parts) or "same columns in another order"
