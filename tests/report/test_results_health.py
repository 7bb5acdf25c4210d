"""The results' learner-health block (:mod:`pegexplore.report.results_health`): probed and
unprobed rows, the check of ours' selected learner on task A run or not."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
from test_results_later import _later_ctx

from pegexplore.report.context import ResultsContext
from pegexplore.report.results_health import results_health
from pegexplore.workbook.session import Workbook
from test_selected_learner_figures import _fig3_runs


def _probed(fig3: pd.DataFrame, probed: pd.Series, **point: object) -> pd.DataFrame:
    """``fig3`` with healthy probes on the ``probed`` rows (NaN elsewhere) and ``point``."""
    nan = np.where(probed, 0.0, np.nan)
    return fig3.assign(health_dead_heads=nan, health_ucb_range=nan + 5.0,
                       health_novelty_ratio=nan + 1.5,
                       point=json.dumps(point, sort_keys=True))


HEALTH_HEAD = ("Learner health of Fig. 3's runs that carry the probes (medians over seeds of the "
               "per-run medians after the random episodes; healthy: dead heads <= 1, UCB range "
               ">= 0.1, novelty ratio > 1, the screening's thresholds)")


TABLE_HEAD = ("| task | method (learner) | configuration | seeds | successes (mean +- s.e.) | "
              "dead heads | UCB range | novelty ratio | healthy |\n" + "|---" * 9 + "|\n")


def test_health_with_every_row_probed_and_no_check_rows(wb: Workbook) -> None:
    """Every row probed: no "run before the probes" remark; a point's keys joined by ", "
    (a key without a dot kept whole, only the learning rate in short form); no ours rows, so
    the selected learner's check is "not run yet"."""
    fig3 = _fig3_runs(selected=True)
    fig3 = fig3[fig3.method == "qnet"]
    text = results_health(_later_ctx(wb, _probed(fig3, fig3.seed >= 0, horizon=3,
                                                  **{"learner.lr": 0.001})))
    assert text == HEALTH_HEAD + ":\n\n" + TABLE_HEAD + (
        "| A | qnet (literal) | horizon=3, lr=1e-3 | 3 | 5.0 +- 0.0 | 0 | 5 | 1.5 | yes |\n"
        "| A | qnet (selected) | horizon=3, lr=1e-3 | 3 | 5.0 +- 0.0 | 0 | 5 | 1.5 | yes |\n\n"
        "Health check of ours' selected learner on task A, seeds 0-4: not run yet.\n")


def test_health_names_every_unprobed_learner_and_the_check_without_a_rate(wb: Workbook) -> None:
    """Only ours' selected rows probed: both learners listed as run before the probes; the
    check line without an "lr" prefix for a point without a learning rate."""
    fig3 = _fig3_runs(selected=True)
    probed = (fig3.method == "ours") & (fig3.learner_preset == "selected")
    text = results_health(_later_ctx(wb, _probed(fig3, probed)))
    assert text.startswith(HEALTH_HEAD + "; the literal, selected rows were run before the "
                           "probes existed:\n\n")
    assert text.endswith("| A | ours (selected) | - | 3 | 8.0 +- 0.0 | 0 | 5 | 1.5 | yes |\n\n"
                         "Health check of ours' selected learner on task A, seeds 0-4: healthy "
                         "(dead heads 0, UCB range 5, novelty ratio 1.5).\n")


def test_results_health_lists_the_probed_rows_and_the_selected_learners_check() -> None:
    """Fig. 3's rows that carry health columns are judged by the screening's thresholds; the
    check line covers ours' selected learner on task A, seeds 0-4 only."""
    fig3 = _fig3_runs(selected=True)
    probed = fig3.learner_preset == "selected"
    ours = probed & (fig3.method == "ours")
    fig3 = fig3.assign(health_dead_heads=np.where(probed, 0.0, np.nan),
                       health_ucb_range=np.where(ours, 5.0, np.where(probed, 0.01, np.nan)),
                       health_novelty_ratio=np.where(probed, 1.5, np.nan))
    ctx = ResultsContext(wb=None, fig3=fig3, verdicts={})  # type: ignore[arg-type]
    text = results_health(ctx)
    assert "| A | ours (selected) | - | 3 | 8.0 +- 0.0 | 0 | 5 | 1.5 | yes |" in text
    assert "| A | qnet (selected) | - | 3 | 5.0 +- 0.0 | 0 | 0.01 | 1.5 | no |" in text
    assert "the literal rows were run before the probes existed" in text
    assert "seeds 0-4: lr -" not in text and "healthy (dead heads 0, UCB range 5" in text
    assert results_health(ResultsContext(
        wb=None, fig3=_fig3_runs(selected=False), verdicts={})) == ""  # type: ignore[arg-type]
