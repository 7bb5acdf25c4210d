"""The robot log's schema and its validation (Sec. V-C, Sec. VI).

The paper ran its exploration on a real KAWADA Nextage with a force-torque abort (Sec. V-C) and
reports that "both tangling pegs are inserted after less than 1200 steps" (claim C11) and that
exploration visits "the holes of the object rather than its contour in general" (Sec. VI,
claim C12). We have no robot, so the workbook fixes a log format a real robot run can be
written in, validates such logs strictly, and runs the same analysis on a log emulated by
``DoublePegRobot-v0`` (rows labelled ``source = "emulated"``).

Schema
------
One row per environment step (one action), as CSV (``.csv``, header line, comma separated,
UTF-8, ending with a newline) or Parquet (``.parquet``). Extra columns are kept and ignored.

=======================  =====  =======================================  ====================
column                   type   meaning                                  valid values
=======================  =====  =======================================  ====================
``episode``              int    episode index                            >= 0, non-decreasing
``step``                 int    step index within the episode            >= 0, increasing [1]_
``time``                 float  seconds at the end of the step           >= 0, non-decreasing
``x_m``                  float  state reached by the step: x, metres     finite
``y_m``                  float  state reached by the step: y, metres     finite
``theta_rad``            float  state reached by the step: rotation, rad [-pi, pi]
``ax``                   float  action (scaled offset of the state), x   [-1, 1]
``ay``                   float  action, y                                [-1, 1]
``atheta``               float  action, theta                            [-1, 1]
``force_peak_n``         float  peak force reading within the step [2]_  >= 0
``torque_peak_nm``       float  peak |torque| reading within the step    >= 0
``force_rest_n``         float  contact force after the step, at rest    >= 0
``torque_rest_nm``       float  contact torque after the step (signed)   finite
``aborted``              bool   the force-torque guard aborted the step  0 or 1
``phase``                str    exploration phase that chose the action  :data:`LOG_PHASES`
``waypoint``             int    waypoint steered to, -1 when none        >= -1
``success``              bool   both pegs inserted after this step       0 or 1
``source``               str    optional: ``emulated`` or ``robot``      :data:`SOURCES`
``force_threshold_n``    float  optional: the guard's force threshold    > 0 [3]_
``torque_threshold_nm``  float  optional: its torque threshold           > 0 [3]_
=======================  =====  =======================================  ====================

.. [1] strictly increasing within an episode.
.. [2] the force-torque reading the guard acts on (the emulation: the contact wrench through the
   sensor model's low-pass, :mod:`pegexplore.envs.sensor`), its largest magnitude over the
   step; the torque about the bar centre. The ``*_rest_*`` columns are the contact wrench once
   the step has come to rest.
.. [3] both or neither; with them, a row is ``aborted`` exactly when its peak force exceeds the
   force threshold or its peak torque the torque threshold (so every aborted row shows the
   force or torque that aborted it).

Phases (Sec. IV): ``random`` (the initial random episodes), ``steer`` (straight-line steering
toward a waypoint), ``waypoint-argmax`` (argmax_a UCB_A at a reached waypoint), ``random-step``
(the random steps after a waypoint, footnote 3), ``greedy`` (the greedy UCB policy after the
last waypoint).

Booleans are written as 0/1 (``true``/``false`` are read too). NaN, inf and empty cells are
errors. A CSV file whose last line has fewer fields than the header, or that does not end with a
newline, is treated as truncated. :func:`~.io.load_robot_log` either returns the whole validated
frame or raises :class:`RobotLogError` with one line naming the problem; never half a file.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
import pandas as pd

__all__ = [
    "COLUMNS",
    "EXTENSIONS",
    "LOG_PHASES",
    "SOURCES",
    "SOURCE_COLUMN",
    "THRESHOLD_COLUMNS",
    "ColumnSpec",
    "RobotLogError",
    "validate_frame",
]

LOG_PHASES = ("random", "steer", "waypoint-argmax", "random-step", "greedy")
"""Valid values of the ``phase`` column, in the order of Sec. IV's episode logic."""

SOURCES = ("emulated", "robot")
"""Valid values of the optional ``source`` column."""

EXTENSIONS = (".csv", ".parquet")
"""File suffixes of a robot log: CSV or Parquet."""


class RobotLogError(ValueError):
    """A robot log (or the run it is converted from) is malformed; the message is one line."""


@dataclasses.dataclass(frozen=True)
class ColumnSpec:
    """One column of the schema: its name, kind and valid range (``None`` = unbounded)."""

    name: str
    kind: Literal["int", "float", "bool", "str"]
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()


COLUMNS: tuple[ColumnSpec, ...] = (
    ColumnSpec("episode", "int", low=0),
    ColumnSpec("step", "int", low=0),
    ColumnSpec("time", "float", low=0.0),
    ColumnSpec("x_m", "float"),
    ColumnSpec("y_m", "float"),
    ColumnSpec("theta_rad", "float", low=-math.pi, high=math.pi),
    ColumnSpec("ax", "float", low=-1.0, high=1.0),
    ColumnSpec("ay", "float", low=-1.0, high=1.0),
    ColumnSpec("atheta", "float", low=-1.0, high=1.0),
    ColumnSpec("force_peak_n", "float", low=0.0),
    ColumnSpec("torque_peak_nm", "float", low=0.0),
    ColumnSpec("force_rest_n", "float", low=0.0),
    ColumnSpec("torque_rest_nm", "float"),
    ColumnSpec("aborted", "bool"),
    ColumnSpec("phase", "str", choices=LOG_PHASES),
    ColumnSpec("waypoint", "int", low=-1),
    ColumnSpec("success", "bool"),
)
"""The required columns, in file order (see the module docstring)."""

SOURCE_COLUMN = ColumnSpec("source", "str", choices=SOURCES)
"""The optional provenance column."""

THRESHOLD_COLUMNS = (ColumnSpec("force_threshold_n", "float", low=1e-300),
                     ColumnSpec("torque_threshold_nm", "float", low=1e-300))
"""The optional guard thresholds (both or neither); ``inf`` is not allowed (NaN/inf never are)."""

_NONFINITE = {"nan", "-nan", "+nan", "inf", "-inf", "+inf", "infinity", "-infinity", "+infinity"}
_TRUE, _FALSE = {"1", "true"}, {"0", "false"}


# ---------------------------------------------------------------------------------------------
# Validation
# ---------------------------------------------------------------------------------------------
def _where(i: int, lines: np.ndarray | None) -> str:
    return f"row {i}" + (f" (line {int(lines[i])})" if lines is not None else "")


def _text(series: pd.Series) -> pd.Series:
    """Cells as stripped strings; missing cells become ``""``."""
    return series.astype(object).map(lambda v: "" if v is None or v is pd.NA else str(v).strip())


def _numeric(series: pd.Series, spec: ColumnSpec, lines: np.ndarray | None) -> np.ndarray:
    """Parse a column to float64, raising on the first empty, non-numeric or non-finite cell."""
    if pd.api.types.is_bool_dtype(series.dtype) or pd.api.types.is_numeric_dtype(series.dtype):
        values = series.to_numpy(dtype=np.float64, na_value=np.nan)
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.argmax(bad))
            raise RobotLogError(
                f"column '{spec.name}' has a NaN/inf value ({values[i]}) at {_where(i, lines)}")
        return values
    text = _text(series)
    values = pd.to_numeric(text.where(text != "", "nan"), errors="coerce").to_numpy(np.float64)
    bad = ~np.isfinite(values)
    if bad.any():
        i = int(np.argmax(bad))
        cell = text.iloc[i]
        if cell == "":
            problem = "an empty value"
        elif cell.lower() in _NONFINITE:
            problem = f"a NaN/inf value ({cell!r})"
        else:
            problem = f"a non-numeric value {cell[:40]!r}"
        raise RobotLogError(f"column '{spec.name}' has {problem} at {_where(i, lines)}")
    return values


def _column(series: pd.Series, spec: ColumnSpec, lines: np.ndarray | None) -> pd.Series:
    """Parse and range-check one column; return it with its schema dtype."""
    name = spec.name
    if spec.kind == "bool":
        if pd.api.types.is_bool_dtype(series.dtype):
            values = series.to_numpy(dtype=bool, na_value=False)
            if series.isna().any():
                i = int(np.argmax(series.isna().to_numpy()))
                raise RobotLogError(f"column '{name}' has an empty value at {_where(i, lines)}")
            return pd.Series(values, name=name)
        text = _text(series).str.lower()
        truth = text.isin(_TRUE)
        ok = truth | text.isin(_FALSE)
        if not ok.all():
            i = int(np.argmax(~ok.to_numpy()))
            cell = text.iloc[i]
            numeric = pd.to_numeric(pd.Series([cell]), errors="coerce").iloc[0]
            kind = ("is not 0 or 1" if pd.notna(numeric) and np.isfinite(numeric)
                    else "is not a boolean (0/1)")
            raise RobotLogError(f"column '{name}' value {cell[:40]!r} at {_where(i, lines)} {kind}")
        return pd.Series(truth.to_numpy(dtype=bool), name=name)
    if spec.kind == "str":
        text = _text(series)
        ok = text.isin(spec.choices)
        if not ok.all():
            i = int(np.argmax(~ok.to_numpy()))
            if text.iloc[i] == "":
                raise RobotLogError(f"column '{name}' has an empty value at {_where(i, lines)}")
            raise RobotLogError(
                f"column '{name}' has unknown value {text.iloc[i][:40]!r} at {_where(i, lines)} "
                f"(valid: {', '.join(spec.choices)})")
        return pd.Series(text.to_numpy(dtype=object), name=name, dtype=object)
    values = _numeric(series, spec, lines)
    if spec.kind == "int":
        frac = values != np.round(values)
        if frac.any():
            i = int(np.argmax(frac))
            raise RobotLogError(
                f"column '{name}' has a non-integer value {_fmt(values[i])} at {_where(i, lines)}")
    lo = -np.inf if spec.low is None else spec.low
    hi = np.inf if spec.high is None else spec.high
    out = (values < lo) | (values > hi)
    if out.any():
        i = int(np.argmax(out))
        rng = f">= {_fmt(lo)}" if spec.high is None else f"in [{_fmt(lo)}, {_fmt(hi)}]"
        raise RobotLogError(
            f"column '{name}' has {_fmt(values[i])} at {_where(i, lines)}, must be {rng}")
    dtype = np.int64 if spec.kind == "int" else np.float64
    return pd.Series(values.astype(dtype), name=name)


def _fmt(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else f"{v:.6g}"


def _check_order(df: pd.DataFrame, lines: np.ndarray | None) -> None:
    """episode non-decreasing, step strictly increasing within an episode, time non-decreasing."""
    ep = df["episode"].to_numpy()
    step = df["step"].to_numpy()
    t = df["time"].to_numpy()
    if len(df) < 2:
        return
    back = np.flatnonzero(np.diff(ep) < 0)
    if back.size:
        i = int(back[0]) + 1
        raise RobotLogError(
            f"column 'episode' decreases at {_where(i, lines)}: {ep[i]} after {ep[i - 1]}")
    same = np.diff(ep) == 0
    bad = np.flatnonzero(same & (np.diff(step) <= 0))
    if bad.size:
        i = int(bad[0]) + 1
        raise RobotLogError(
            f"episode {ep[i]}: column 'step' is not strictly increasing at {_where(i, lines)}: "
            f"{step[i]} after {step[i - 1]}")
    bad = np.flatnonzero(np.diff(t) < 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise RobotLogError(
            f"episode {ep[i]}: column 'time' decreases at {_where(i, lines)}: "
            f"{_fmt(t[i])} after {_fmt(t[i - 1])}")


def validate_frame(df: pd.DataFrame, lines: Sequence[int] | None = None) -> pd.DataFrame:
    """Check a frame against the schema; return a new frame with the schema's dtypes.

    Columns come out in schema order (then ``source`` if present, then any extra columns);
    ints as int64, floats as float64, booleans as bool, strings as object. ``lines`` (the
    file line of each row) only improves the messages. Raises :class:`RobotLogError`.
    """
    if len(df.columns) != len(set(df.columns)):
        dup = sorted({c for c in df.columns if list(df.columns).count(c) > 1})
        raise RobotLogError(f"duplicate column(s) {', '.join(map(repr, dup))}")
    missing = [c.name for c in COLUMNS if c.name not in df.columns]
    if missing:
        raise RobotLogError(f"missing column(s) {', '.join(map(repr, missing))}")
    if len(df) == 0:
        raise RobotLogError("no data rows (only a header)")
    line_arr = None if lines is None else np.asarray(lines)
    df = df.reset_index(drop=True)
    thresholds = [c for c in THRESHOLD_COLUMNS if c.name in df.columns]
    if len(thresholds) == 1:
        other = ({c.name for c in THRESHOLD_COLUMNS} - {thresholds[0].name}).pop()
        raise RobotLogError(f"column '{thresholds[0].name}' needs column '{other}' too")
    specs = [*COLUMNS, *([SOURCE_COLUMN] if SOURCE_COLUMN.name in df.columns else []),
             *thresholds]
    out = {s.name: _column(df[s.name], s, line_arr) for s in specs}
    known = {s.name for s in specs}
    out.update({c: df[c] for c in df.columns if c not in known})
    result = pd.DataFrame(out)
    _check_order(result, line_arr)
    if thresholds:
        _check_aborts(result, line_arr)
    return result


def _check_aborts(df: pd.DataFrame, lines: np.ndarray | None) -> None:
    """With the thresholds logged: a row is aborted exactly when its peak reading exceeds one."""
    f, t = df["force_peak_n"].to_numpy(), df["torque_peak_nm"].to_numpy()
    f_max, t_max = df["force_threshold_n"].to_numpy(), df["torque_threshold_nm"].to_numpy()
    over = (f > f_max) | (t > t_max)
    bad = np.flatnonzero(over != df["aborted"].to_numpy(dtype=bool))
    if bad.size:
        i = int(bad[0])
        what = ("is aborted but its peak reading" if not over[i]
                else "is not aborted but its peak reading")
        rel = "is within" if not over[i] else "exceeds"
        raise RobotLogError(
            f"{_where(i, lines)} {what} ({_fmt(f[i])} N, {_fmt(t[i])} N m) {rel} the "
            f"thresholds ({_fmt(f_max[i])} N, {_fmt(t_max[i])} N m)")

