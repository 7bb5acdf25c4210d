"""Tables for people: what the notebooks show instead of raw DataFrames, dicts and counts.

Every cell is text formatted once here: numbers to 3 significant digits (integers whole, with
thousands separators), booleans as yes/no, a grid point (a JSON object such as
``{"learner.lr": 0.001}``) or a dict as ``name = value`` pairs, a list as its items; column
names are made readable, with the unit their suffix names (``force_peak_n`` ->
"force peak (N)"). The result is a pandas ``Styler`` without the index, whose long text wraps
at word boundaries and is never cut (pandas' own display cuts cells at 50 characters).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["NAMES", "UNITS", "cell", "counts", "label", "summary", "table"]

UNITS: tuple[tuple[str, str], ...] = (
    ("_nm", "N m"), ("_mm", "mm"), ("_n", "N"), ("_m", "m"), ("_rad", "rad"), ("_s", "s"),
    ("_bytes", "bytes"), ("_steps", "steps"), ("_h", "h"),
)
"""Column-name suffix -> the unit shown in brackets (the first suffix that matches)."""

NAMES: dict[str, str] = {
    "sem": "s.e.", "n": "n", "95% CI": "95% CI", "hash": "config hash",
    "mean_successes": "mean successful episodes", "successes": "successful episodes",
    "hole_focus": "hole focus (share of visits)", "learner_preset": "learner",
    "point": "grid point", "seeds": "seeds", "values": "values",
}
"""Column names with a label of their own (others: underscores become spaces)."""


def label(name: Any) -> str:
    """A readable column label: :data:`NAMES`, else the name with spaces and its unit."""
    key = str(name)
    if key in NAMES:
        return NAMES[key]
    for suffix, unit in UNITS:
        if key.endswith(suffix) and len(key) > len(suffix):
            return f"{key[:-len(suffix)].replace('_', ' ')} ({unit})"
    return key.replace("_", " ")


def _number(v: float) -> str:
    if not math.isfinite(v):
        return "none" if math.isnan(v) else ("infinite" if v > 0 else "minus infinite")
    if v == 0:
        return "0"
    r = float(f"{v:.3g}")
    return f"{r:,.0f}" if abs(r) >= 1000 else f"{r:.3g}"


def cell(v: Any) -> str:
    """One value as text (module docstring)."""
    if v is None or (isinstance(v, float) and math.isnan(v)) or v is pd.NA or v is pd.NaT:
        return ""
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, int | np.integer):
        return f"{int(v):,}"
    if isinstance(v, float | np.floating):
        return _number(float(v))
    if isinstance(v, str):
        text = v.strip()
        if text[:1] == "{" and text[-1:] == "}":  # a grid point; "[a, b]" is an interval
            try:
                return cell(json.loads(text))
            except ValueError:
                return v
        return v
    if isinstance(v, Mapping):
        return ", ".join(f"{k} = {cell(x)}" for k, x in v.items()) or "(none)"
    if isinstance(v, list | tuple | np.ndarray):
        return ", ".join(cell(x) for x in v)
    return str(v)


def table(df: pd.DataFrame | pd.Series, names: Mapping[str, str] | None = None) -> Any:
    """``df`` for a notebook: every cell formatted by :func:`cell`, the columns labelled by
    :func:`label` (or ``names``), a named or multi-level index turned into columns; a
    ``Styler`` that shows whole cells (left-aligned, wrapped between words)."""
    frame = df.to_frame() if isinstance(df, pd.Series) else df
    if any(n is not None for n in frame.index.names):
        frame = frame.reset_index()
    shown = frame.map(cell)
    shown.columns = [(names or {}).get(str(c), label(c)) for c in shown.columns]
    return (shown.style.hide(axis="index")
            .set_properties(**{"text-align": "left", "white-space": "normal",
                               "word-break": "normal", "overflow-wrap": "normal"})
            .set_table_styles([{"selector": "th", "props": [("text-align", "left")]}]))


def counts(series: pd.Series, what: str = "runs") -> Any:
    """A count per group (``groupby(...).size()``) as a table with a column ``what``."""
    return table(series.rename(what))


def summary(mapping: Mapping[str, Any], names: Mapping[str, str] | None = None) -> Any:
    """A dict of named values as a two-column table (quantity, value)."""
    rows = [{"quantity": (names or {}).get(k, label(k)), "value": "none" if v is None else v}
            for k, v in mapping.items()]
    return table(pd.DataFrame(rows, columns=["quantity", "value"]))
