"""The compact tables (``data/*.csv``) read back whole or not at all.

A committed table is validated when it is read (:func:`read_csv_table`): a damaged one stops
with an error naming its file and line, instead of being taken for missing runs.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pandas as pd

from ..paths import ROOT

__all__ = ["TEXT_COLUMNS", "TableError", "read_csv_table", "where"]


TEXT_COLUMNS = {c: str for c in ("hash", "config_hash", "point", "success", "eval_episode",
                                 "eval_success", "eval_success_rate", "eval_env_steps",
                                 "health_series", "closest_mm")}
"""Columns of the compact tables that are strings (0/1 or number lists), never numbers."""

_TEXT_FORMATS = {  # what a cell of these columns may hold (empty allowed)
    "success": re.compile(r"[01]*"),
    "eval_success": re.compile(r"[01]*"),
    "eval_episode": re.compile(r"\d+( \d+)*"),
    "eval_success_rate": re.compile(r"[-+0-9.eE]+( [-+0-9.eE]+)*"),
    "closest_mm": re.compile(r"[0-9.eE+-]+( [0-9.eE+-]+)*"),
}

class TableError(ValueError):
    """A committed table is damaged (truncated, a row with missing fields, a wrong type)."""


def where(path: Path) -> str:
    """``path`` relative to the workbook's top folder when it lies under it, else as given."""
    try:
        return str(path.resolve().relative_to(ROOT.resolve()))
    except ValueError:
        return str(path)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_csv_table(path: Path) -> pd.DataFrame:
    """Read a compact table after checking that it is whole: it ends with a line end, every
    row has the header's fields, ``hash`` values are unique config hashes, the 0/1 and
    number-list columns have their format, and a column of numbers holds only numbers.

    A damaged table raises :class:`TableError` on one line naming the file, the line and how
    to restore the committed copy (``git checkout -- FILE``).
    """
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    place = where(path)

    def fail(line: int, problem: str) -> TableError:
        return TableError(f"{place} line {line}: {problem}; the table is damaged: restore the "
                          f"committed copy with `git checkout -- {place}` (or delete the file "
                          "to recompute it)")

    lines = text.count("\n")
    if not text.strip():
        raise fail(1, "the file is empty")
    if not text.endswith("\n"):
        raise fail(lines + 1, "the last line is cut off (no line end)")
    reader = csv.reader(text.splitlines())
    header = next(reader)
    if len(set(header)) != len(header) or not all(header):
        raise fail(1, "the header has empty or repeated column names")
    numeric: dict[str, tuple[bool, int]] = {}  # column -> (numbers?, line of its first value)
    seen: dict[str, int] = {}
    for row in reader:
        n = reader.line_num
        if len(row) != len(header):
            raise fail(n, f"{len(row)} fields where the header has {len(header)}")
        for name, cell in zip(header, row, strict=True):
            if cell == "" and name == "hash":
                raise fail(n, "the config hash is empty")
            if cell == "":
                continue
            fmt = _TEXT_FORMATS.get(name)
            if fmt is not None:
                if not fmt.fullmatch(cell):
                    raise fail(n, f"column {name!r} holds {cell[:40]!r}")
            elif name not in TEXT_COLUMNS:
                is_num = _is_number(cell)
                first = numeric.setdefault(name, (is_num, n))
                if first[0] != is_num:
                    kind = "numbers" if first[0] else "text"
                    raise fail(n, f"column {name!r} holds {cell[:40]!r} where line {first[1]} "
                                  f"and the rows before hold {kind}")
        if "hash" in header:
            h = row[header.index("hash")]
            if h in seen:
                raise fail(n, f"config hash {h} repeats line {seen[h]}")
            seen[h] = n
    return pd.read_csv(path, dtype=TEXT_COLUMNS)
