"""The robot log: schema, validating loader, writer, converter and analysis (Sec. V-C, Sec. VI).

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
   sensor model's low-pass, :mod:`pegexplore.envs.geometry`), its largest magnitude over the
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
newline, is treated as truncated. :func:`load_robot_log` either returns the whole validated
frame or raises :class:`RobotLogError` with one line naming the problem; never half a file.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from .cli import Command, UserError
from .config import Config, require
from .io import atomic_write_bytes, atomic_write_csv, load_npz

__all__ = [
    "COLUMNS",
    "COMMAND",
    "LOG_PHASES",
    "SOURCES",
    "ColumnSpec",
    "RobotLogConfig",
    "RobotLogError",
    "abort_summary",
    "episode_table",
    "from_exploration",
    "load_robot_log",
    "steps_to_success",
    "summary_line",
    "validate_frame",
    "write_robot_log",
]

LOG_PHASES = ("random", "steer", "waypoint-argmax", "random-step", "greedy")
"""Valid values of the ``phase`` column, in the order of Sec. IV's episode logic."""

SOURCES = ("emulated", "robot")
"""Valid values of the optional ``source`` column."""

EXTENSIONS = (".csv", ".parquet")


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


# ---------------------------------------------------------------------------------------------
# Loading and writing
# ---------------------------------------------------------------------------------------------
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


# ---------------------------------------------------------------------------------------------
# Converting an exploration run (simulation) into a log labelled "emulated"
# ---------------------------------------------------------------------------------------------
_REQUIRED_KEYS = ("episode", "step", "action", "terminated", "phase")
_EXTRA_DEFAULTS: dict[str, Any] = {"contact_force": 0.0, "contact_torque": 0.0,
                                   "ft_force_peak": 0.0, "ft_torque_peak": 0.0,
                                   "aborted": False, "waypoint": -1}
_PHASE_ALIASES = {
    "random-episode": "random", "steering": "steer", "argmax": "waypoint-argmax",
    "waypoint-ucb": "waypoint-argmax", "random-steps": "random-step",
    "ucb-greedy": "greedy", "greedy-ucb": "greedy",
}


def _phase_table(phase_names: Sequence[str] | Mapping[Any, Any] | None) -> dict[int, str]:
    """Phase code -> log phase name, from ``phase_names`` or ``exploration.PHASES``."""
    if phase_names is None:
        try:
            from .exploration import PHASES
        except ImportError:
            raise RobotLogError("pegexplore.exploration.PHASES is not available; pass "
                                "phase_names (the name of each phase code)") from None
        phase_names = PHASES
    if isinstance(phase_names, Mapping):
        items = [(v, k) if isinstance(k, str) else (k, v) for k, v in phase_names.items()]
    else:
        items = list(enumerate(phase_names))
    table = {}
    for code, name in items:
        norm = str(name).strip().lower().replace("_", "-")
        norm = _PHASE_ALIASES.get(norm, norm)
        if norm not in LOG_PHASES:
            raise RobotLogError(f"phase {name!r} (code {code}) has no robot-log name "
                                f"(valid: {', '.join(LOG_PHASES)}); pass phase_names")
        table[int(code)] = norm
    return table


def from_exploration(
    run: str | Path,
    *,
    phase_names: Sequence[str] | Mapping[Any, Any] | None = None,
    seconds_per_step: float = 1.0,
    fill_missing: bool = False,
    thresholds: tuple[float, float] | None = None,
) -> pd.DataFrame:
    """Robot-log rows (``source = "emulated"``) from an exploration run's ``transitions.npz``.

    :param run: a run directory holding ``transitions.npz`` (DESIGN.md, "Exploration"), or the
        npz file itself. Needs ``episode``, ``step``, ``action``, ``terminated`` (= both pegs in,
        the only terminal state), ``phase`` (int codes) and ``raw_state`` (T, 3) (metres,
        metres, radians: the state reached by the step); ``random_episode`` marks phase
        ``random``.
    :param phase_names: name of each phase code (a sequence indexed by code, or a mapping);
        default ``pegexplore.exploration.PHASES``. Names are mapped onto :data:`LOG_PHASES`.
    :param seconds_per_step: the ``time`` column when the npz has no ``time`` key: the end of
        step i (0-based, over the whole run) is ``(i + 1) * seconds_per_step`` — nominal.
    :param fill_missing: when the optional extras ``contact_force``, ``contact_torque``
        (-> ``force_rest_n``, ``torque_rest_nm``), ``ft_force_peak``, ``ft_torque_peak``
        (-> ``force_peak_n``, ``torque_peak_nm``), ``aborted``, ``waypoint`` are absent (or all
        NaN: a run without the force-torque sensor), fill 0, 0, 0, 0, False, -1 instead of
        failing.
    :param thresholds: the guard's (force N, torque N m), logged as ``force_threshold_n`` and
        ``torque_threshold_nm``; default: a robot run directory's ``env_kwargs`` (the
        geometry's calibrated values where it sets none); none for other runs.
    """
    p = Path(run)
    npz = p / "transitions.npz" if p.is_dir() else p
    where = str(npz)
    if not npz.is_file():
        raise RobotLogError(f"{where}: file not found")
    try:
        data = load_npz(npz)
    except (OSError, ValueError) as e:
        raise RobotLogError(f"{where}: not a readable npz file: {e}") from None
    if thresholds is None and p.is_dir() and (p / "config.json").is_file():
        thresholds = _run_thresholds(p)
    try:
        df = _rows_from_transitions(data, phase_names, seconds_per_step, fill_missing)
        if thresholds is not None:
            df = validate_frame(df.assign(force_threshold_n=float(thresholds[0]),
                                          torque_threshold_nm=float(thresholds[1])))
        return df
    except RobotLogError as e:
        raise RobotLogError(f"{where}: {e}") from None


def _run_thresholds(run: Path) -> tuple[float, float] | None:
    """The abort thresholds a robot run directory's config gave its environment."""
    from .envs import geometry as geo
    from .workbook.rundir import read_config

    cfg = read_config(run)
    if cfg.get("task") != "robot":
        return None
    kw = cfg.get("env_kwargs") or {}
    return (float(kw.get("ft_force_threshold", geo.FT_FORCE_THRESHOLD)),
            float(kw.get("ft_torque_threshold", geo.FT_TORQUE_THRESHOLD)))


def _rows_from_transitions(
    data: Mapping[str, np.ndarray],
    phase_names: Sequence[str] | Mapping[Any, Any] | None,
    seconds_per_step: float,
    fill_missing: bool,
) -> pd.DataFrame:
    missing = [k for k in (*_REQUIRED_KEYS, "raw_state") if k not in data]
    if missing:
        raise RobotLogError(f"missing key(s) {', '.join(missing)} in the exploration run")
    data = {k: v for k, v in data.items()
            if not (k in _EXTRA_DEFAULTS and np.asarray(v).dtype.kind == "f" and len(v)
                    and np.isnan(v).all())}  # e.g. the peak readings of a run without sensor
    absent = [k for k in _EXTRA_DEFAULTS if k not in data]
    if absent and not fill_missing:
        raise RobotLogError(f"missing optional key(s) {', '.join(absent)}; pass "
                            "fill_missing=True to fill forces/torques 0, aborted 0, waypoint -1")
    if not (math.isfinite(seconds_per_step) and seconds_per_step > 0):
        raise RobotLogError(f"seconds_per_step={seconds_per_step!r} must be a positive number")
    n = len(data["episode"])
    for k, v in data.items():
        if len(v) != n:
            raise RobotLogError(f"key {k!r} has {len(v)} entries, 'episode' has {n}")
    for k, width in (("action", 3), ("raw_state", 3)):
        if data[k].ndim != 2 or data[k].shape[1] != width:
            raise RobotLogError(f"key {k!r} has shape {data[k].shape}, expected ({n}, {width})")
    table = _phase_table(phase_names)
    codes = np.asarray(data["phase"]).astype(np.int64)
    unknown = sorted(set(np.unique(codes).tolist()) - set(table))
    if unknown:
        raise RobotLogError(f"phase code(s) {unknown} have no name (known: {sorted(table)})")
    phase = np.array([table[c] for c in codes], dtype=object)
    if "random_episode" in data:
        phase[np.asarray(data["random_episode"], dtype=bool)] = "random"

    def extra(key: str) -> np.ndarray:
        return np.asarray(data[key]) if key in data else np.full(n, _EXTRA_DEFAULTS[key])

    time = (np.asarray(data["time"], np.float64) if "time" in data
            else (np.arange(n, dtype=np.float64) + 1.0) * seconds_per_step)
    raw, act = np.asarray(data["raw_state"], np.float64), np.asarray(data["action"], np.float64)
    df = pd.DataFrame({
        "episode": np.asarray(data["episode"], np.int64),
        "step": np.asarray(data["step"], np.int64),
        "time": time,
        "x_m": raw[:, 0], "y_m": raw[:, 1], "theta_rad": raw[:, 2],
        "ax": act[:, 0], "ay": act[:, 1], "atheta": act[:, 2],
        "force_peak_n": extra("ft_force_peak").astype(np.float64),
        "torque_peak_nm": extra("ft_torque_peak").astype(np.float64),
        "force_rest_n": extra("contact_force").astype(np.float64),
        "torque_rest_nm": extra("contact_torque").astype(np.float64),
        "aborted": extra("aborted").astype(bool),
        "phase": phase,
        "waypoint": extra("waypoint").astype(np.int64),
        "success": np.asarray(data["terminated"], dtype=bool),
        "source": "emulated",
    })
    return validate_frame(df)


# ---------------------------------------------------------------------------------------------
# Analysis (claim C11; the C12 measure and the visitation histogram: pegexplore.visits)
# ---------------------------------------------------------------------------------------------
def steps_to_success(df: pd.DataFrame) -> int | None:
    """Environment steps (rows, counted over all episodes, aborted actions included) up to and
    including the first step after which both pegs are in; ``None`` if that never happens.

    Claim C11 (Sec. V-C): "both tangling pegs are inserted after less than 1200 steps".
    """
    hits = np.flatnonzero(df["success"].to_numpy(dtype=bool))
    return int(hits[0]) + 1 if hits.size else None


def episode_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per episode: steps, aborts, success, the largest peak force reading (N) and peak |torque|
    reading (N m) of its steps."""
    g = df.groupby("episode", sort=True)
    return pd.DataFrame({
        "steps": g.size(),
        "aborts": g["aborted"].sum().astype(np.int64),
        "success": g["success"].any(),
        "max_force_peak_n": g["force_peak_n"].max(),
        "max_torque_peak_nm": g["torque_peak_nm"].max(),
    }).reset_index()


def abort_summary(df: pd.DataFrame) -> dict[str, float | int]:
    """How often the force-torque guard aborted an action (Sec. V-C) and the readings involved.

    Keys: ``steps``, ``aborts``, ``abort_rate`` (aborts per step), ``episodes``,
    ``episodes_with_abort``; over all steps ``max_force_peak_n``, ``max_torque_peak_nm`` (the
    largest peak readings) and ``max_force_rest_n``; over the aborted steps
    ``median_force_peak_at_abort_n``, ``median_torque_peak_at_abort_nm`` and
    ``median_force_rest_at_abort_n`` (``nan`` without aborts); with the thresholds logged,
    ``force_threshold_n``, ``torque_threshold_nm`` and ``aborts_over_threshold`` (the share
    of aborted steps whose peak reading exceeds a threshold: 1 for a consistent log).
    """
    aborted = df["aborted"].to_numpy(dtype=bool)
    per_ep = df.groupby("episode")["aborted"].any()
    nan = float("nan")
    peak, tpeak = df["force_peak_n"].to_numpy(), df["torque_peak_nm"].to_numpy()
    rest = df["force_rest_n"].to_numpy()

    def largest(v: np.ndarray) -> float:
        return float(v.max()) if len(v) else nan

    def median_at_abort(v: np.ndarray) -> float:
        return float(np.median(v[aborted])) if aborted.any() else nan

    out: dict[str, float | int] = {
        "steps": len(df),
        "aborts": int(aborted.sum()),
        "abort_rate": float(aborted.mean()) if len(df) else nan,
        "episodes": int(per_ep.size),
        "episodes_with_abort": int(per_ep.sum()),
        "max_force_peak_n": largest(peak),
        "max_torque_peak_nm": largest(tpeak),
        "max_force_rest_n": largest(rest),
        "median_force_peak_at_abort_n": median_at_abort(peak),
        "median_torque_peak_at_abort_nm": median_at_abort(tpeak),
        "median_force_rest_at_abort_n": median_at_abort(rest),
    }
    if "force_threshold_n" in df and "torque_threshold_nm" in df:
        f_max, t_max = df["force_threshold_n"].to_numpy(), df["torque_threshold_nm"].to_numpy()
        over = (peak > f_max) | (tpeak > t_max)
        out["force_threshold_n"] = float(f_max[0]) if len(df) else nan
        out["torque_threshold_nm"] = float(t_max[0]) if len(df) else nan
        out["aborts_over_threshold"] = float(over[aborted].mean()) if aborted.any() else nan
    return out


def summary_line(df: pd.DataFrame) -> str:
    """One line: rows, episodes, successful episodes, steps to the first success, aborts,
    source."""
    first = steps_to_success(df)
    src = ("unlabelled" if "source" not in df.columns
           else "/".join(sorted(df["source"].unique())))
    return (f"{len(df)} rows, {df['episode'].nunique()} episodes, "
            f"{int(df.groupby('episode')['success'].any().sum())} successes "
            f"({f'first after {first} steps' if first is not None else 'none'}), "
            f"{int(df['aborted'].sum())} aborts, source {src}")


# ---------------------------------------------------------------------------------------------
# The ``pegexplore robot-log`` subcommand
# ---------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class RobotLogConfig(Config):
    """Options of ``pegexplore robot-log`` (they matter for ``convert`` only)."""

    seconds_per_step: float = 1.0
    """convert: nominal seconds per env step for the time column when the run records no time."""
    fill_missing: bool = False
    """convert: fill absent force/torque/aborted/waypoint (0, 0, 0, -1) instead of failing."""
    phase_names: tuple[str, ...] = ()
    """convert: name of each phase code (index = code); empty: pegexplore.exploration.PHASES."""

    def check(self) -> None:
        require(self.seconds_per_step > 0, "seconds_per_step", "a positive number",
                self.seconds_per_step)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("validate", "convert"),
                   help="validate FILE (a log); convert FILE (an exploration run) to --out")
    p.add_argument("file", metavar="FILE", help="robot log (.csv/.parquet) or exploration run")
    p.add_argument("--out", metavar="LOG", help="convert: the log to write (.csv or .parquet)")


def _run(cfg: RobotLogConfig, args: argparse.Namespace) -> int:
    try:
        if args.action == "validate":
            df = load_robot_log(args.file)
            print(f"OK {args.file}: {summary_line(df)}")
            return 0
        if not args.out:
            raise UserError("convert needs --out LOG.csv (or .parquet)")
        df = from_exploration(args.file, phase_names=cfg.phase_names or None,
                              seconds_per_step=cfg.seconds_per_step,
                              fill_missing=cfg.fill_missing)
        write_robot_log(df, args.out)
        print(f"wrote {args.out}: {summary_line(df)}")
        return 0
    except RobotLogError as e:
        raise UserError(str(e)) from None


COMMAND = Command(
    name="robot-log",
    help="validate a robot log (CSV/Parquet), or convert an exploration run into one",
    config_cls=RobotLogConfig,
    run=_run,
    add_arguments=_add_arguments,
    description="pegexplore robot-log validate FILE: check a robot log against the schema of "
    "pegexplore.robot_log and print a one-line summary. pegexplore robot-log convert RUN "
    "--out LOG.csv: write an exploration run as a log labelled 'emulated'.",
)
