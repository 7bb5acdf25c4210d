"""The notebooks' tables for people (pegexplore.workbook.view): formatted cells, readable labels,
whole text, no index, no raw dicts."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from pegexplore.workbook import view


@pytest.mark.parametrize("value, text", [
    (0.11416666666666667, "0.114"), (3546.673, "3,550"), (1.754043, "1.75"), (0.0, "0"),
    (-0.0196999, "-0.0197"), (np.float32(2.5), "2.5"), (857604, "857,604"),
    (np.int64(12), "12"), (True, "yes"), (np.bool_(False), "no"), (None, ""),
    (math.nan, ""), (math.inf, "infinite"),
    ('{"learner.lr": 0.001}', "learner.lr = 0.001"), ("{}", "(none)"),
    ({"A": 100, "B": 160}, "A = 100, B = 160"), ([11, 40, 100], "11, 40, 100"),
    ("[-11.6, 7.1]", "[-11.6, 7.1]"), ("{not json}", "{not json}"),
])
def test_cells_are_formatted_to_three_significant_digits_and_words(value, text) -> None:
    assert view.cell(value) == text


@pytest.mark.parametrize("name, text", [
    ("force_peak_n", "force peak (N)"), ("torque_threshold_nm", "torque threshold (N m)"),
    ("closest_mm", "closest (mm)"), ("weights_bytes", "weights (bytes)"), ("sem", "s.e."),
    ("mean_successes", "mean successful episodes"), ("dead_heads", "dead heads"),
])
def test_labels_name_their_unit(name, text) -> None:
    assert view.label(name) == text


def test_a_table_shows_whole_long_cells_without_index_or_dtype() -> None:
    claim = "C1 task A (literal equations): ours > ucb-greedy (successful episodes) " * 2
    df = pd.DataFrame({"claim": [claim], "effect": [30.61234], "hole_focus": [0.29339]})
    html = view.table(df).to_html()
    assert claim.strip() in html and "..." not in html
    assert ">30.6<" in html and ">0.293<" in html and ">hole focus (share of visits)<" in html
    assert "white-space: normal" in html and "level0_row0" not in html  # index hidden


def test_counts_and_summaries_are_tables_not_series_or_dicts() -> None:
    runs = pd.DataFrame({"task": ["A", "A", "B"], "method": ["ours", "ours", "qnet"]})
    html = view.counts(runs.groupby(["task", "method"]).size()).to_html()
    assert "dtype" not in html and ">runs<" in html and ">task<" in html
    s = view.summary({"abort_abort_rate": 0.11416666666666667, "source": "emulated"})
    out = s.to_html()
    assert ">0.114<" in out and ">abort abort rate<" in out and "{" not in out.split("</style>")[-1]
