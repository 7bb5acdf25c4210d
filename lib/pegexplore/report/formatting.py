"""Number and table formatting of the generated results text (``RESULTS.md``, the figure
index, ``data/screening.md``): the text is the product, so each helper is exact."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pandas as pd

from ..stats.verdicts import Verdict


def num(x: float, digits: int = 1) -> str:
    """A number with ``digits`` decimals and thousands separators ("-" for NaN)."""
    return "-" if not np.isfinite(x) else f"{x:,.{digits}f}"


def signed(x: float, digits: int = 1) -> str:
    return ("+" if x > 0 else "") + num(x, digits)


def ci(v: Verdict, digits: int = 1) -> str:
    return f"[{num(v.ci_low, digits)}, {num(v.ci_high, digits)}]"


def mean_se(x: pd.Series | np.ndarray, digits: int = 1) -> str:
    x = pd.Series(np.asarray(x, np.float64))
    if (x == 0).all():
        return "0"
    return f"{num(x.mean(), digits)} +- {num(x.sem(), digits)}"


def lr_text(value: float) -> str:
    """A learning rate in the results' short form: 0.001 -> 1e-3."""
    return re.sub(r"e([+-])0*(\d)", r"e\1\2", f"{value:.0e}").replace("e+", "e")


def median_text(x: float) -> str:
    return f"{x:g}" if np.isfinite(x) else "-"


def plural(n: int, word: str) -> str:
    """``n`` and ``word``, with an "s" unless ``n`` is 1."""
    return f"{n} {word}{'' if n == 1 else 's'}"


def seeds_text(runs: pd.DataFrame) -> str:
    s = sorted(runs["seed"].unique())
    if len(s) == 1:
        return f"seed {s[0]}"
    return f"seeds {s[0]}-{s[-1]}" if s == list(range(s[0], s[-1] + 1)) else \
        "seeds " + ", ".join(map(str, s))


def ordered(values: list[str], first: tuple[str, ...]) -> list[str]:
    """``values`` with the known ones in ``first``'s order, extra ones after them."""
    return [v for v in first if v in values] + [v for v in values if v not in first]


def markdown_table(df: pd.DataFrame) -> str:
    """A DataFrame as a GitHub markdown table (strings as they are, floats to 3 digits)."""
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return "NaN" if not np.isfinite(v) else f"{v:.3g}"
        return str(v).replace("|", "\\|")
    lines = ["| " + " | ".join(map(str, df.columns)) + " |",
             "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |"
              for row in df.itertuples(index=False)]
    return "\n".join(lines) + "\n"
