"""Fig. 3's claims (:mod:`pegexplore.report.claims_fig3`) on small hand-made tables: C1's base
methods per task and its selected rows. Constant seeds give degenerate CIs, so each verdict and
effect is exact."""

from __future__ import annotations

import pandas as pd
from test_claims import _fig3, _selected

from pegexplore.report.claims_fig3 import fig3_claims
from pegexplore.stats.verdicts import Verdict


def _by_claim(verdicts: list[Verdict]) -> dict[str, Verdict]:
    """The verdicts keyed by their claim label."""
    return {v.claim: v for v in verdicts}


def _fig3_table(selected_base: int | None = None, selected_task: str = "A") -> pd.DataFrame:
    """Task A: ours 10 of 30, qnet 5, ucb-greedy 15 (the best baseline), literal learner; with
    ``selected_base``: ours 20 and ucb-greedy ``selected_base`` on ``selected_task`` too."""
    rows = (_fig3("A", "ours", [10] * 5, 0.3, 30) + _fig3("A", "qnet", [5] * 5, 0.1, 30)
            + _fig3("A", "ucb-greedy", [15] * 5, 0.2, 30))
    if selected_base is not None:
        rows += _selected(_fig3(selected_task, "ours", [20] * 5, 0.3, 30)
                          + _fig3(selected_task, "ucb-greedy", [selected_base] * 5, 0.2, 30))
    return pd.DataFrame(rows)


def test_c1_skips_a_base_method_missing_on_its_own_task_only() -> None:
    """Task A without qnet still gets its ucb-greedy claims; task B has both."""
    rows = []
    for task, methods in (("A", ("ours", "ucb-greedy")), ("B", ("ours", "qnet", "ucb-greedy"))):
        rows += [r for m in methods for r in _fig3(task, m, [5] * 5, 0.1, 30)]
    claims = {v.claim for v in fig3_claims(pd.DataFrame(rows))
              if v.claim.startswith("C1 ")}
    assert claims == {"C1 task A: ours > ucb-greedy (successful episodes)",
                      "C1 task B: ours > qnet (successful episodes)",
                      "C1 task B: ours > ucb-greedy (successful episodes)"}


def test_c1_compares_with_the_base_method_s_selected_rows() -> None:
    """The selected view takes the baseline's selected rows, not its literal ones."""
    claims = _by_claim(fig3_claims(_fig3_table(selected_base=12)))
    sel = claims["C1 task A: ours > ucb-greedy (successful episodes)"]
    assert (sel.verdict, sel.effect) == ("supported", 8.0)  # 20 - 12
    lit = claims["C1 task A (literal equations): ours > ucb-greedy (successful episodes)"]
    assert (lit.verdict, lit.effect) == ("not supported", -5.0)  # 10 - 15
