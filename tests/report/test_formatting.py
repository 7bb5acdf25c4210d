"""The number and table formatting of the generated results text
(:mod:`pegexplore.report.formatting`) at its boundaries."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pegexplore.report.formatting import (
    lr_text,
    markdown_table,
    mean_se,
    median_text,
    num,
    seeds_text,
    signed,
)


def test_n_formats_digits_thousands_and_nan() -> None:
    """``_n``: decimals, thousands separators, "-" for NaN and infinities."""
    assert num(1234.56) == "1,234.6"
    assert num(1234.56, 0) == "1,235"
    assert num(0.125, 2) == "0.12"
    assert num(float("nan")) == "-"
    assert num(float("inf"), 0) == "-"


def test_signed_marks_only_positive_numbers() -> None:
    """``_signed``: "+" before positive numbers only (not before 0), "-" kept."""
    assert signed(2.0) == "+2.0"
    assert signed(0.0) == "0.0"
    assert signed(-1.25, 2) == "-1.25"
    assert signed(float("nan")) == "-"


def test_mean_se_digits_and_all_zero() -> None:
    """``_mean_se``: "0" when every value is 0, else mean +- s.e. with ``digits`` on both,
    computed in float64 whatever the input's dtype."""
    assert mean_se(pd.Series([0, 0, 0])) == "0"
    assert mean_se(pd.Series([0, 0, 3])) == "1.0 +- 1.0"
    assert mean_se(np.array([1, 2]), 2) == "1.50 +- 0.50"
    assert mean_se(np.array([0.1, 0.2, 0.4], np.float16), 4) == "0.2333 +- 0.0882"


def test_rate_short_form() -> None:
    """``_rate``: one significant digit, exponent without sign padding or "+"."""
    assert lr_text(0.001) == "1e-3"
    assert lr_text(3e-4) == "3e-4"
    assert lr_text(10.0) == "1e1"
    assert lr_text(2e12) == "2e12"


def test_median_and_nan() -> None:
    """``_median``: the shortest form, "-" for NaN."""
    assert median_text(12.5) == "12.5"
    assert median_text(30.0) == "30"
    assert median_text(float("nan")) == "-"


@pytest.mark.parametrize(("seeds", "text"), [
    ([0, 1, 2], "seeds 0-2"), ([4, 2, 3, 3], "seeds 2-4"), ([0, 2, 5], "seeds 0, 2, 5"),
    ([7], "seed 7")])
def test_seeds_of_a_table(seeds: list[int], text: str) -> None:
    """``_seeds``: a contiguous range as "a-b" (wherever it starts), else the list."""
    assert seeds_text(pd.DataFrame({"seed": seeds})) == text


def test_md_cells() -> None:
    """``_md``: floats to 3 significant digits, "NaN" for non-finite floats, pipes escaped,
    no index column."""
    df = pd.DataFrame({"a|b": ["x|y", "z"], "v": [1.23456, float("nan")], "n": [3, 4]},
                      index=[10, 11])
    assert markdown_table(df) == ("| a|b | v | n |\n|---|---|---|\n| x\\|y | 1.23 | 3 |\n"
                              "| z | NaN | 4 |\n")
