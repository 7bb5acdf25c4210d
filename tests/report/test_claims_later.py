"""The later figures' claims (:mod:`pegexplore.report.claims_later`) on small hand-made tables:
C11 on one robot log and over seeds per abort threshold, C2-C4 (the margin, the "<= 10 deg 1D is
tolerated" boundary, "30 deg 3D" left out of C4, the literal-learner note, the selection
labels), C9/C10 per learner and C5-C8 per learner's exploration data. Constant seeds give
degenerate CIs, so each verdict and effect is exact."""

from __future__ import annotations

from typing import Any

import pandas as pd
import pytest
from test_claims import _abort_rows
from test_claims_fig3 import _by_claim, _fig3_table

from pegexplore import experiments as ex
from pegexplore.experiments.screening import NO_HEALTHY
from pegexplore.report.claims_later import (
    design_claims,
    fig4_claims,
    fig5_claims,
    robot_abort_claims,
    robot_claims,
)
from pegexplore.stats.verdicts import Verdict
from test_later_figures_per_learner import _design, _sel_fig3, _sel_fig5

TAIL = ("; steps counted over all episodes incl. aborted actions and the 2 random episodes; "
        "{} steps logged")


NOTE = "; literal learner (ours' and the baseline's): Fig. 4 is not rerun with the selected " \
       "ones yet"


def _fig4_table(conds: list[tuple[str, int]], presets: tuple[str, ...]) -> pd.DataFrame:
    """Fig. 4's rows (with their condition) for each of ``presets``: 5 seeds per condition."""
    rows = [{"sweep": f"fig4-{c}", "condition": c, "seed": seed, "successes": s,
             "learner_preset": p} for p in presets for c, s in conds for seed in range(5)]
    return pd.DataFrame(rows)


CONDS = [("undisturbed", 20), ("30 deg 3D", 10), ("normal-0.3", 19), ("10 deg 1D", 19),
         ("10.5 deg 1D", 19)]


def _design_unsorted(preset: str = "literal") -> pd.DataFrame:
    """C10 sweeps in the table's order 300, 1000 and a dashless "c10" (1000 sorts first), 4
    seeds each of successes 20 + seed, 14 + seed and 11 + seed, on ``preset``'s learner."""
    sfx = "-selected" if preset == "selected" else ""
    return pd.DataFrame([{"hash": f"{name}{sfx}{seed}", "sweep": f"{name}{sfx}", "seed": seed,
                          "task": "A", "method": "ours", "successes": base + seed,
                          "learner_preset": preset}
                         for name, base in (("c10-samples-300", 20), ("c10-samples-1000", 14),
                                            ("c10", 11))
                         for seed in range(4)])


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
    (v,) = robot_claims(summary)
    assert v.claim == f"C11 ({label}) both pegs in within 1200 steps"
    assert (v.verdict, v.effect, v.ci_low, v.ci_high, v.n) == (outcome, effect, effect, effect,
                                                                (1,))
    assert v.detail == detail + TAIL.format(summary["steps"])


def test_a_run_that_never_inserts_reads_in_words_not_inf() -> None:
    """C11 on one log without a success: the row says it was never measured, no ``inf``."""
    (v,) = robot_claims({"source": "emulated", "steps": 6000})
    row = v.to_row()
    assert row["effect"] == "never: no insertion in 6000 steps"
    assert row["95% CI"] == "none (one seed)" and row["n"] == "1"
    assert "inf" not in " ".join(row.values())
    (ok,) = robot_claims({"source": "emulated", "steps": 2000, "steps_to_success": 900})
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
    claims = _by_claim(robot_abort_claims(runs))
    key = "C11 (emulated, abort at {}) most seeds have both pegs in within 1200 steps " \
          "(share of seeds)"
    assert set(claims) == {key.format("1.5 N = calibrated"), key.format("3 N")}
    cal = claims[key.format("1.5 N = calibrated")]
    assert cal.effect == pytest.approx(2 / 3) and cal.n == (3,)
    one = claims[key.format("3 N")]
    assert (one.verdict, one.effect, one.n) == ("inconclusive", 1.0, (1,))


def test_fig4_claims_on_the_selected_rows_with_both_labels() -> None:
    """C2-C4 on the selected rows: the 10 deg 1D boundary, 30 deg 3D left out of C4 (even
    before other conditions), C4 against the baseline's selected rows, both labels noted."""
    labels = {"ours": NO_HEALTHY, "ucb-greedy": NO_HEALTHY}
    claims = _by_claim(fig4_claims(_fig4_table(CONDS, ("selected",)),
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
    claims = _by_claim(fig4_claims(_fig4_table(conds, ("literal",)), fig3, {}))
    c4 = claims["C4 5 deg 1D beats the best baseline (ucb-greedy)"]
    assert c4.effect == 4.0  # 19 - the literal 15
    assert c4.detail.endswith(NOTE) is noted
    assert not claims["C3 5 deg 1D is tolerated (vs undisturbed)"].detail.endswith(NOTE)


def test_design_claims_without_a_table_are_none() -> None:
    """No design table (``None``) or an empty one: no C9/C10 verdicts."""
    assert design_claims(_sel_fig3(), None) == []  # type: ignore[arg-type]
    assert design_claims(_sel_fig3(), _design().iloc[:0]) == []


def test_design_claims_c10_sorted_by_sweep_with_the_margin_of_the_reference() -> None:
    """C10 per sweep in sorted name order ("c10", labelled whole, then 1000 and 300), each the
    difference to ours' best literal runs (mean 11.5; 12.5, 15.5 and 21.5) against a margin of
    10% of 11.5, "effect < 1.15"."""
    got = design_claims(_sel_fig3(), _design_unsorted())
    label = "C10 {} sampled actions do not improve on 100 (task A)"
    assert [v.claim for v in got] == [label.format(n) for n in ("c10", "1000", "300")]
    assert [v.effect for v in got] == pytest.approx([1.0, 4.0, 10.0])
    assert all(v.detail.startswith("effect < 1.15;") for v in got)


def test_design_claims_are_judged_per_learner_and_keep_their_labels_without_selected() -> None:
    claims = {v.claim: v for v in design_claims(_sel_fig3(), _design())}
    assert claims["C9 bhat = b lowers performance (task A)"].effect == pytest.approx(-12)
    lit = claims["C9 bhat = b lowers performance (task A, literal equations)"]
    assert lit.effect == pytest.approx(-5)
    assert claims["C10 300 sampled actions do not improve on 100 (task A)"].effect == \
        pytest.approx(1)
    assert claims["C10 300 sampled actions do not improve on 100 (task A, literal equations)"
                  ].effect == pytest.approx(0)
    only = [v.claim for v in design_claims(_sel_fig3(), _design(selected=False))]
    assert only == ["C9 bhat = b lowers performance (task A)",
                    "C10 300 sampled actions do not improve on 100 (task A)"]
    table = ex.design_ablation_table(_sel_fig3(), _design(), "selected")
    assert table.loc["c9-bhat-same", "mean"] == pytest.approx(19.5)
    assert table.loc["ours (bhat != b, 100 actions)", "mean"] == pytest.approx(31.5)


def test_fig5_views_share_ddpg_from_scratch_and_judge_each_learners_data() -> None:
    fig5 = _sel_fig5()
    assert ex.fig5_presets(fig5) == ["selected", "literal"]
    view = ex.fig5_view(fig5, "selected")
    assert set(view[view.variant == "ddpgfd"].learner_preset) == {"selected"}
    assert (view.variant == "scratch normal_0.2").sum() == 10  # the same runs in both views
    assert (ex.fig5_view(fig5, "literal").variant == "scratch normal_0.2").sum() == 10
    claims = {v.claim: v for v in fig5_claims(fig5)}
    sel = claims["C5 task A: DDPGfD learns faster than DDPG normal_0.2 (success AUC over "
                 "100 episodes)"]
    lit = claims["C5 task A (literal equations): DDPGfD learns faster than DDPG normal_0.2 "
                 "(success AUC over 100 episodes)"]
    assert sel.effect > lit.effect > 0
    assert "C6 the gain of DDPGfD over the best DDPG is larger on B than A" in claims
    assert "C6 (literal equations) the gain of DDPGfD over the best DDPG is larger on B than A" \
        in claims
    assert "C8 task B (literal equations): behaviour cloning fails (final success rate < 0.1)" \
        in claims
    # without the selected rows: the labels of before, no tag
    literal = fig5[fig5.learner_preset == "literal"].drop(columns="learner_preset")
    names = [v.claim for v in fig5_claims(literal)]
    assert not any("literal equations" in c for c in names)
    assert next(v.effect for v in fig5_claims(literal)) == pytest.approx(lit.effect)
