"""The claims' code of the report on small hand-made tables: C11 on one robot log and over
seeds per abort threshold, C2-C4 (the margin, the "<= 10 deg 1D is tolerated" boundary, "30 deg
3D" left out of C4, the literal-learner note, the selection labels) and C1's base methods and
selected rows. Constant seeds give degenerate CIs, so each verdict and effect is exact."""

from __future__ import annotations

from typing import Any

import pandas as pd
import pytest

from pegexplore import report
from pegexplore.experiments.screening import NO_HEALTHY
from pegexplore.stats import Verdict
from test_report import _abort_rows, _fig3, _selected

TAIL = ("; steps counted over all episodes incl. aborted actions and the 2 random episodes; "
        "{} steps logged")
NOTE = "; literal learner (ours' and the baseline's): Fig. 4 is not rerun with the selected " \
       "ones yet"


def _by_claim(verdicts: list[Verdict]) -> dict[str, Verdict]:
    """The verdicts keyed by their claim label."""
    return {v.claim: v for v in verdicts}


@pytest.mark.parametrize("summary, label, outcome, effect, detail", [
    ({"source": "emulated", "steps": 2000, "steps_to_success": 900}, "emulated", "supported",
     900.0, "one emulated run"),
    ({"source": "robot", "steps": 3000, "steps_to_success": 1500, "learner_preset": "selected"},
     "robot", "not supported", 1500.0, "one robot run (selected learner)"),
    ({"steps": 100}, "", "not supported", float("inf"), "one  run"),
])
def test_robot_claim_label_outcome_and_detail(summary: dict[str, Any], label: str, outcome: str,
                                              effect: float, detail: str) -> None:
    """C11 on one log: the source names the claim, a log without steps_to_success fails."""
    (v,) = report._robot_claims(summary)
    assert v.claim == f"C11 ({label}) both pegs in within 1200 steps"
    assert (v.verdict, v.effect, v.ci_low, v.ci_high, v.n) == (outcome, effect, effect, effect,
                                                                (1,))
    assert v.detail == detail + TAIL.format(summary["steps"])


def test_a_run_that_never_inserts_reads_in_words_not_inf() -> None:
    """C11 on one log without a success: the row says it was never measured, no ``inf``."""
    (v,) = report._robot_claims({"source": "emulated", "steps": 6000})
    row = v.to_row()
    assert row["effect"] == "never: no insertion in 6000 steps"
    assert row["95% CI"] == "none (one seed)" and row["n"] == "1"
    assert "inf" not in " ".join(row.values())
    (ok,) = report._robot_claims({"source": "emulated", "steps": 2000, "steps_to_success": 900})
    assert (ok.to_row()["effect"], ok.to_row()["95% CI"]) == ("900", "none (one seed)")


@pytest.mark.parametrize("low, high, n, effect, ci", [
    (0.1234, 0.5678, (10, 10), "0.346", "[0.123, 0.568]"),
    (float("nan"), float("nan"), (1, 10), "0.346", "none (one seed)"),
    (float("-inf"), float("inf"), (3, 3), "0.346", "none"),
])
def test_verdict_rows_format_numbers_and_say_when_there_is_no_interval(
        low: float, high: float, n: tuple[int, ...], effect: str, ci: str) -> None:
    row = Verdict("C0 x", "inconclusive", 0.34567, low, high, n, "d").to_row()
    assert (row["effect"], row["95% CI"]) == (effect, ci)
    nan = Verdict("C0 x", "inconclusive", float("nan"), low, high, n, "d").to_row()
    assert nan["effect"] == "not measurable"


def test_robot_abort_claims_count_1200_steps_as_within_and_judge_a_single_seed() -> None:
    """A seed at exactly 1200 steps is within; a threshold run on one seed is judged too."""
    runs = pd.DataFrame(_abort_rows(1.0, [1200, 1200, 5000]) + _abort_rows(2.0, [100]))
    claims = _by_claim(report._robot_abort_claims(runs))
    key = "C11 (emulated, abort at {}) most seeds have both pegs in within 1200 steps " \
          "(share of seeds)"
    assert set(claims) == {key.format("1.5 N = calibrated"), key.format("3 N")}
    cal = claims[key.format("1.5 N = calibrated")]
    assert cal.effect == pytest.approx(2 / 3) and cal.n == (3,)
    one = claims[key.format("3 N")]
    assert (one.verdict, one.effect, one.n) == ("inconclusive", 1.0, (1,))


def _fig3_table(selected_base: int | None = None, selected_task: str = "A") -> pd.DataFrame:
    """Task A: ours 10 of 30, qnet 5, ucb-greedy 15 (the best baseline), literal learner; with
    ``selected_base``: ours 20 and ucb-greedy ``selected_base`` on ``selected_task`` too."""
    rows = (_fig3("A", "ours", [10] * 5, 0.3, 30) + _fig3("A", "qnet", [5] * 5, 0.1, 30)
            + _fig3("A", "ucb-greedy", [15] * 5, 0.2, 30))
    if selected_base is not None:
        rows += _selected(_fig3(selected_task, "ours", [20] * 5, 0.3, 30)
                          + _fig3(selected_task, "ucb-greedy", [selected_base] * 5, 0.2, 30))
    return pd.DataFrame(rows)


def _fig4_table(conds: list[tuple[str, int]], presets: tuple[str, ...]) -> pd.DataFrame:
    """Fig. 4's rows (with their condition) for each of ``presets``: 5 seeds per condition."""
    rows = [{"sweep": f"fig4-{c}", "condition": c, "seed": seed, "successes": s,
             "learner_preset": p} for p in presets for c, s in conds for seed in range(5)]
    return pd.DataFrame(rows)


CONDS = [("undisturbed", 20), ("30 deg 3D", 10), ("normal-0.3", 19), ("10 deg 1D", 19),
         ("10.5 deg 1D", 19)]


def test_fig4_claims_on_the_selected_rows_with_both_labels() -> None:
    """C2-C4 on the selected rows: the 10 deg 1D boundary, 30 deg 3D left out of C4 (even
    before other conditions), C4 against the baseline's selected rows, both labels noted."""
    labels = {"ours": NO_HEALTHY, "ucb-greedy": NO_HEALTHY}
    claims = _by_claim(report._fig4_claims(_fig4_table(CONDS, ("selected",)),
                                           _fig3_table(selected_base=8), labels))
    assert set(claims) == {
        "C2 normal-0.3 does not hurt (vs undisturbed)",
        "C3 30 deg 3D lowers performance (vs undisturbed)",
        "C3 10 deg 1D is tolerated (vs undisturbed)",
        "C3 10.5 deg 1D lowers performance (vs undisturbed)",
        "C4 normal-0.3 beats the best baseline (ucb-greedy)",
        "C4 10 deg 1D beats the best baseline (ucb-greedy)",
        "C4 10.5 deg 1D beats the best baseline (ucb-greedy)"}
    c2 = claims["C2 normal-0.3 does not hurt (vs undisturbed)"]
    assert (c2.verdict, c2.effect, c2.n) == ("supported", -1.0, (5, 5))
    assert c2.detail.startswith("effect > -2;")
    c3 = claims["C3 10.5 deg 1D lowers performance (vs undisturbed)"]
    assert (c3.verdict, c3.effect) == ("supported", -1.0)
    assert c3.detail.startswith("effect < 0;")
    c4 = claims["C4 10 deg 1D beats the best baseline (ucb-greedy)"]
    assert (c4.verdict, c4.effect, c4.n) == ("supported", 11.0, (5, 5))  # 19 - selected 8
    assert c4.detail.endswith(f"; ours: {NO_HEALTHY} (literal learner); ucb-greedy: "
                              f"{NO_HEALTHY} (literal learner)")
    assert "literal learner (ours'" not in c4.detail


@pytest.mark.parametrize("selected_task, noted", [("A", True), ("B", False)])
def test_fig4_literal_note_only_with_selected_rows_on_task_a(selected_task: str,
                                                               noted: bool) -> None:
    """A literal-only Fig. 4 says it is not rerun with the selected learner only when Fig. 3
    has selected rows on task A (the task Fig. 4 is run on)."""
    fig3 = _fig3_table(selected_base=8, selected_task=selected_task)
    conds = [("undisturbed", 20), ("5 deg 1D", 19)]
    claims = _by_claim(report._fig4_claims(_fig4_table(conds, ("literal",)), fig3, {}))
    c4 = claims["C4 5 deg 1D beats the best baseline (ucb-greedy)"]
    assert c4.effect == 4.0  # 19 - the literal 15
    assert c4.detail.endswith(NOTE) is noted
    assert not claims["C3 5 deg 1D is tolerated (vs undisturbed)"].detail.endswith(NOTE)


def test_c1_skips_a_base_method_missing_on_its_own_task_only() -> None:
    """Task A without qnet still gets its ucb-greedy claims; task B has both."""
    rows = []
    for task, methods in (("A", ("ours", "ucb-greedy")), ("B", ("ours", "qnet", "ucb-greedy"))):
        rows += [r for m in methods for r in _fig3(task, m, [5] * 5, 0.1, 30)]
    claims = {v.claim for v in report._fig3_claims(pd.DataFrame(rows))
              if v.claim.startswith("C1 ")}
    assert claims == {"C1 task A: ours > ucb-greedy (successful episodes)",
                      "C1 task B: ours > qnet (successful episodes)",
                      "C1 task B: ours > ucb-greedy (successful episodes)"}


def test_c1_compares_with_the_base_method_s_selected_rows() -> None:
    """The selected view takes the baseline's selected rows, not its literal ones."""
    claims = _by_claim(report._fig3_claims(_fig3_table(selected_base=12)))
    sel = claims["C1 task A: ours > ucb-greedy (successful episodes)"]
    assert (sel.verdict, sel.effect) == ("supported", 8.0)  # 20 - 12
    lit = claims["C1 task A (literal equations): ours > ucb-greedy (successful episodes)"]
    assert (lit.verdict, lit.effect) == ("not supported", -5.0)  # 10 - 15
