"""Reading and writing robot logs: CSV or Parquet, validated against
:mod:`~pegexplore.robot_log.schema` (Sec. V-C), never half a file."""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from ..io import atomic_write_bytes, atomic_write_csv
from .schema import EXTENSIONS, RobotLogError, validate_frame

__all__ = ["load_robot_log", "write_robot_log"]


def _read_csv(path: Path) -> tuple[pd.DataFrame, list[int]]:
    raw = path.read_bytes()
    if not raw.strip():
        raise RobotLogError("the file is empty")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise RobotLogError(f"not a UTF-8 text file (byte {e.start})") from None
    if not text.endswith(("\n", "\r")):
        raise RobotLogError("the file does not end with a newline (truncated?); if it is "
                            "complete, add a final newline")
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = [h.strip() for h in next(reader)]
        rows, lines = [], []
        for row in reader:
            if not row or (len(row) == 1 and not row[0].strip()):
                continue  # blank line
            if len(row) != len(header):
                raise RobotLogError(
                    f"line {reader.line_num} has {len(row)} fields, the header has "
                    f"{len(header)} (truncated or malformed file)")
            rows.append(row)
            lines.append(reader.line_num)
    except csv.Error as e:
        raise RobotLogError(f"malformed CSV at line {reader.line_num}: {e}") from None
    if not rows:  # validate_frame names missing columns first, then "no data rows"
        return pd.DataFrame(columns=header), lines
    cols = list(zip(*rows, strict=True))
    frame = pd.DataFrame({i: pd.Series(c, dtype=object) for i, c in enumerate(cols)})
    frame.columns = header
    return frame, lines


def _read_parquet(path: Path) -> pd.DataFrame:
    if path.stat().st_size == 0:
        raise RobotLogError("the file is empty")
    try:
        return pd.read_parquet(path)
    except Exception as e:  # pyarrow raises several types for corrupt files
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RobotLogError(f"not a readable Parquet file (truncated?): {first}") from None


def load_robot_log(path: str | Path) -> pd.DataFrame:
    """Read and validate a robot log (CSV or Parquet, see the module docstring).

    Returns the whole log with the schema's dtypes, or raises :class:`RobotLogError` whose
    one-line message starts with the path and names the problem (missing file, unknown
    extension, empty or truncated file, missing column, wrong type, NaN/inf, value out of
    range, non-monotonic episode/step/time).
    """
    p = Path(path)
    try:
        if p.suffix.lower() not in EXTENSIONS:
            raise RobotLogError(f"unknown extension {p.suffix or '(none)'!r} "
                                f"(expected {' or '.join(EXTENSIONS)})")
        if not p.is_file():
            raise RobotLogError("file not found")
        if p.suffix.lower() == ".csv":
            frame, lines = _read_csv(p)
            return validate_frame(frame, lines)
        return validate_frame(_read_parquet(p))
    except RobotLogError as e:
        raise RobotLogError(f"{p}: {e}") from None


def _as_frame(log: pd.DataFrame | Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    if isinstance(log, pd.DataFrame):
        return log
    return pd.DataFrame(list(log))


def write_robot_log(log: pd.DataFrame | Sequence[Mapping[str, Any]], path: str | Path) -> None:
    """Validate ``log`` (a frame or a list of row dicts) and write it atomically.

    ``.csv``: booleans as 0/1 and floats at full precision, so :func:`load_robot_log` reads back
    the same values; ``.parquet``: the schema's dtypes. An invalid log raises
    :class:`RobotLogError` and writes nothing.
    """
    p = Path(path)
    if p.suffix.lower() not in EXTENSIONS:
        raise RobotLogError(f"{p}: unknown extension {p.suffix or '(none)'!r} "
                            f"(expected {' or '.join(EXTENSIONS)})")
    df = validate_frame(_as_frame(log))
    if p.suffix.lower() == ".csv":
        atomic_write_csv(p, df.to_dict("records"), columns=list(df.columns))
    else:
        buf = io.BytesIO()
        df.to_parquet(buf, index=False)
        atomic_write_bytes(p, buf.getvalue())

