"""The results' blocks of the later experiments from small hand-made tables, with exact lines:
the emulated robot's C11 paragraph (one learner and two, seeds succeeding at none, one or
several thresholds), Fig. 4's table (one learner and two), the learner-health block (probed
and unprobed rows, issue 10's check run or not), the C9/C10 verdicts and bullets (their
labels per learner, the sweeps' order) and the results section keeping the claims it is
given."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pegexplore import report
from pegexplore.experiments.fig4 import _with_condition
from pegexplore.stats import Verdict
from pegexplore.workbook.session import Workbook
from test_later_figures_selected import _design, _fig3, _robot
from test_learner_health_report import _fig3_runs, _fig4_runs
from test_report_blocks import _v

C11 = "C11 (emulated, abort at {}) most seeds have both pegs in within 1200 steps (share of seeds)"
FIG4_HEAD = ("| Fig. 4 (smoke, 3 seeds): corrupted steering on task A |\n|---|\n"
             "| ![Fig. 4](figures/fig4_steering.png) |\n\n")


@pytest.fixture(scope="module")
def wb(tmp_path_factory: pytest.TempPathFactory) -> Workbook:
    """A smoke-profile workbook in a temporary root (only its profile's name is read)."""
    return Workbook.open("smoke", root=tmp_path_factory.mktemp("later"))


def _ctx(wb: Workbook, fig3: pd.DataFrame, verdicts: list[Verdict] | tuple[Verdict, ...] = (),
         **tables: pd.DataFrame) -> report.ResultsContext:
    """A results context on ``fig3`` and ``tables`` with ``verdicts`` by name."""
    return report.ResultsContext(wb=wb, fig3=fig3, verdicts={v.claim: v for v in verdicts},
                                 **tables)


def test_blocks_of_missing_tables_are_empty(wb: Workbook) -> None:
    """Without their tables the robot, Fig. 5 and Fig. 4 blocks are empty strings."""
    ctx = _ctx(wb, _fig3_runs(selected=False))
    assert report.results_robot(ctx) == ""
    assert report.results_fig5(ctx) == ""
    assert report.results_fig4(ctx) == ""


# ---- the emulated robot ------------------------------------------------------------------------
def _robot_one_learner() -> pd.DataFrame:
    """The literal learner alone (no preset column), 4 seeds per guard: at 0.5x no seed
    inserts both pegs (the longest run 2,500 steps), at 1x seeds 0 and 1 do (after 700 and
    900 steps), at 2x only seed 3 (after 1,500 steps, later than the paper's 1,200)."""
    firsts = {0.5: (-1, -1, -1, -1), 1.0: (700, 900, -1, -1), 2.0: (-1, -1, -1, 1500)}
    rows = [{"hash": f"r{scale}{seed}", "seed": seed, "sweep": f"robot-abort-x{scale:g}",
             "abort_scale": scale, "force_threshold_n": 1.5 * scale,
             "torque_threshold_nm": 0.1 * scale, "episodes": 6 + seed,
             "successes": int(first > 0), "first_success_step": first,
             "steps": 2500 if seed == 2 else 2000, "aborted_actions": 100}
            for scale, seeds in firsts.items() for seed, first in enumerate(seeds)]
    return pd.DataFrame(rows)


ROBOT_HEAD = ("| Robot experiment, **emulated** (smoke): one run, seed 0 | C11's sensitivity to "
              "the abort threshold, 4 seeds each |\n|---|---|\n| ![robot log]"
              "(figures/robot_log.png) | ![abort sensitivity]"
              "(figures/robot_abort_sensitivity.png) |\n\n")


def test_robot_of_one_learner_counts_the_seeds_per_guard(wb: Workbook) -> None:
    """One learner: per guard "no seed of 4 inserts ... in 9 episodes (2,500 steps)", "2 of 4
    seeds insert ... 700-900", "1 of 4 seeds inserts ... 1,500"; the shares per guard; the two
    verdicts joined by " / "; no learner remark and no literal line."""
    verdicts = [_v(C11.format("0.75 N"), "not supported"),
                _v(C11.format("1.5 N = calibrated"), "inconclusive"),
                _v(C11.format("3 N"), "not supported")]
    text = report.results_robot(_ctx(wb, _fig3_runs(selected=False), verdicts,
                                     robot=_robot_one_learner()))
    assert text == ROBOT_HEAD + (
        "- C11 *inconclusive / not supported* on the emulation, per force-torque guard: "
        "at 0.75 N / 0.05 N m: no seed of 4 inserts both pegs in 9 episodes (2,500 steps) "
        "(5% of the actions aborted); at 1.5 N / 0.1 N m (our default): 2 of 4 seeds insert "
        "both pegs, first after 700-900 steps (5% of the actions aborted); at 3 N / 0.2 N m: "
        "1 of 4 seeds inserts both pegs, first after 1,500 steps (5% of the actions aborted). "
        "The share of seeds within the paper's 1,200 steps is 0% at 0.75 N, 50% at 1.5 N, "
        "0% at 3 N. The paper's threshold is not given.\n")


def test_robot_without_a_success_within_the_steps_says_zero_everywhere(wb: Workbook) -> None:
    """No seed within 1,200 steps at any guard: "0 at every threshold"."""
    runs = _robot_one_learner()
    runs = runs[runs.abort_scale != 1.0]
    text = report.results_robot(_ctx(wb, _fig3_runs(selected=False), robot=runs))
    assert "- C11 not judged yet on the emulation" in text  # no C11 verdict given
    assert "The share of seeds within the paper's 1,200 steps is 0 at every threshold." in text


def test_robot_of_two_learners_leads_with_the_selected_one(wb: Workbook) -> None:
    """Both learners: the paragraph is the selected learner's with its verdicts only (the
    literal ones are left to the literal line), says "Learner: selected." and the literal line
    follows."""
    verdicts = [_v(C11.format("0.75 N"), "not supported"),
                _v(C11.format("1.5 N = calibrated"), "supported"),
                _v(C11.format("0.75 N, literal equations"), "inconclusive"),
                _v(C11.format("1.5 N = calibrated, literal equations"), "inconclusive")]
    text = report.results_robot(_ctx(wb, _fig3_runs(selected=False), verdicts, robot=_robot()))
    assert text == ROBOT_HEAD + (
        "- C11 *not supported / supported* on the emulation, per force-torque guard: "
        "at 0.75 N / 0.05 N m: no seed of 4 inserts both pegs in 6 episodes (2,000 steps) "
        "(5% of the actions aborted); at 1.5 N / 0.1 N m (our default): 4 of 4 seeds insert "
        "both pegs, first after 500-503 steps (5% of the actions aborted). The share of seeds "
        "within the paper's 1,200 steps is 0% at 0.75 N, 100% at 1.5 N. The paper's threshold "
        "is not given. Learner: selected.\n"
        "- On the paper's literal equations (4 seeds each): 0.0 successful episodes at 0.75 N, "
        "0.0 successful episodes at 1.5 N; C11 *inconclusive*.\n")


# ---- Fig. 4 ------------------------------------------------------------------------------------
def _fig4_literal(fig3: pd.DataFrame) -> pd.DataFrame:
    """Fig. 4 of the literal learner alone (no preset column), 20 episodes a run."""
    fig4 = _fig4_runs(fig3)
    literal = fig4[fig4.learner_preset == "literal"].drop(columns="learner_preset")
    return _with_condition(literal).assign(episodes=20)


def test_fig4_of_one_learner(wb: Workbook) -> None:
    """One learner: a "successful episodes" column and "ours' best task-A configuration"."""
    fig3 = _fig3_runs(selected=True)
    text = report.results_fig4(_ctx(wb, fig3, fig4=_fig4_literal(fig3)))
    assert text == FIG4_HEAD + (
        "Successful episodes of 20 (mean +- s.e. over seeds 0-2), ours' best task-A "
        "configuration under each steering perturbation; verdicts C2-C4 in the claims table "
        "below:\n\n| condition | successful episodes |\n|---|---|\n"
        "| undisturbed | 2.0 +- 0.0 |\n| normal-0.3 | 1.0 +- 0.0 |\n| 30 deg 1D | 1.0 +- 0.0 |\n"
        "| best Fig. 3 baseline (qnet) | 5.0 +- 0.0 |\n")


def test_fig4_of_two_learners_gives_the_baseline_per_learner(wb: Workbook) -> None:
    """Both learners: a column per learner, the baseline's best runs of each learner (qnet's
    selected rows 7, its literal ones 5)."""
    fig3 = _fig3_runs(selected=True)
    fig3.loc[(fig3.method == "qnet") & (fig3.learner_preset == "selected"), "successes"] = 7
    text = report.results_fig4(_ctx(wb, fig3, fig4=_fig4_runs(fig3).assign(episodes=20)))
    assert text == FIG4_HEAD + (
        "Successful episodes of 20 (mean +- s.e. over seeds 0-2), ours' best task-A "
        "configuration with each learner (selected: the screening's choice; literal: the "
        "paper's equations) under each steering perturbation; verdicts C2-C4 in the claims "
        "table below:\n\n| condition | selected learner | literal learner |\n|---|---|---|\n"
        "| undisturbed | 8.0 +- 0.0 | 2.0 +- 0.0 |\n| normal-0.3 | 12.0 +- 0.0 | 1.0 +- 0.0 |\n"
        "| 30 deg 1D | 7.0 +- 0.0 | 1.0 +- 0.0 |\n"
        "| best Fig. 3 baseline (qnet) | 7.0 +- 0.0 | 5.0 +- 0.0 |\n")


# ---- learner health ----------------------------------------------------------------------------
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
    issue 10's check is "not run yet"."""
    fig3 = _fig3_runs(selected=True)
    fig3 = fig3[fig3.method == "qnet"]
    text = report.results_health(_ctx(wb, _probed(fig3, fig3.seed >= 0, horizon=3,
                                                  **{"learner.lr": 0.001})))
    assert text == HEALTH_HEAD + ":\n\n" + TABLE_HEAD + (
        "| A | qnet (literal) | horizon=3, lr=1e-3 | 3 | 5.0 +- 0.0 | 0 | 5 | 1.5 | yes |\n"
        "| A | qnet (selected) | horizon=3, lr=1e-3 | 3 | 5.0 +- 0.0 | 0 | 5 | 1.5 | yes |\n\n"
        "Issue 10's check, ours' selected learner on task A, seeds 0-4: not run yet.\n")


def test_health_names_every_unprobed_learner_and_the_check_without_a_rate(wb: Workbook) -> None:
    """Only ours' selected rows probed: both learners listed as run before the probes; the
    check line without an "lr" prefix for a point without a learning rate."""
    fig3 = _fig3_runs(selected=True)
    probed = (fig3.method == "ours") & (fig3.learner_preset == "selected")
    text = report.results_health(_ctx(wb, _probed(fig3, probed)))
    assert text.startswith(HEALTH_HEAD + "; the literal, selected rows were run before the "
                           "probes existed:\n\n")
    assert text.endswith("| A | ours (selected) | - | 3 | 8.0 +- 0.0 | 0 | 5 | 1.5 | yes |\n\n"
                         "Issue 10's check, ours' selected learner on task A, seeds 0-4: healthy "
                         "(dead heads 0, UCB range 5, novelty ratio 1.5).\n")


# ---- C9 and C10 ----------------------------------------------------------------------------------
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


def test_design_claims_without_a_table_are_none() -> None:
    """No design table (``None``) or an empty one: no C9/C10 verdicts."""
    assert report._design_claims(_fig3(), None) == []  # type: ignore[arg-type]
    assert report._design_claims(_fig3(), _design().iloc[:0]) == []


def test_design_claims_c10_sorted_by_sweep_with_the_margin_of_the_reference() -> None:
    """C10 per sweep in sorted name order ("c10", labelled whole, then 1000 and 300), each the
    difference to ours' best literal runs (mean 11.5; 12.5, 15.5 and 21.5) against a margin of
    10% of 11.5, "effect < 1.15"."""
    got = report._design_claims(_fig3(), _design_unsorted())
    label = "C10 {} sampled actions do not improve on 100 (task A)"
    assert [v.claim for v in got] == [label.format(n) for n in ("c10", "1000", "300")]
    assert [v.effect for v in got] == pytest.approx([1.0, 4.0, 10.0])
    assert all(v.detail.startswith("effect < 1.15;") for v in got)


def _design_ctx(wb: Workbook, fig3: pd.DataFrame, design: pd.DataFrame) -> report.ResultsContext:
    """A context on ``fig3`` and ``design`` whose C9/C10 verdicts (on every label the table
    can give) are "supported" at effect 2 (C9: -3)."""
    names = ["(task A)", "(task A, literal equations)"]
    verdicts = [_v(f"C9 bhat = b lowers performance {w}", "supported", -3.0) for w in names]
    verdicts += [_v(f"C10 {n} sampled actions do not improve on 100 {w}", "supported", 2.0)
                 for w in names for n in ("300", "1000", "c10")]
    return _ctx(wb, fig3, verdicts, design=design)


C9_LINE = ("C9 *supported*: with bhat = b ours{} finds {} successful episodes instead of {} "
           "(-3.0, [-3.0, -3.0]).")
C10_LINE = ("C10{} *supported* ({} sampled actions: {}, difference +2.0 [2.0, 2.0]; the 10% "
            "no-gain margin is {} episodes).")


def test_design_bullets_of_the_literal_table_beside_selected_fig3_rows(wb: Workbook) -> None:
    """Fig. 3 has selected rows, the design table only literal ones: C9 and C10 say "(literal
    equations, as C9 and C10 are run)" on C9 only; reference ours' literal mean 11.5."""
    lit = " (literal equations, as C9 and C10 are run)"
    design = _design(selected=False)[lambda d: d.sweep != "c10-samples-300"]
    ctx = _design_ctx(wb, _fig3(), pd.concat([design, _design_unsorted()], ignore_index=True))
    assert report._design_bullets(ctx) == [
        C9_LINE.format(lit, "6.5", "11.5"), C10_LINE.format("", "c10", "12.5", "1.2"),
        C10_LINE.format("", "1000", "15.5", "1.2"), C10_LINE.format("", "300", "21.5", "1.2")]


def test_design_bullets_without_selected_rows_anywhere(wb: Workbook) -> None:
    """Neither table has selected rows: no learner remark at all."""
    fig3 = _fig3()[lambda d: d.learner_preset == "literal"]
    ctx = _design_ctx(wb, fig3, _design(selected=False))
    assert report._design_bullets(ctx) == [C9_LINE.format("", "6.5", "11.5"),
                                           C10_LINE.format("", "300", "11.5", "1.2")]


def test_design_bullets_of_two_learners_tag_each(wb: Workbook) -> None:
    """Both learners: each line tagged "(selected learner)" / "(literal learner)", the C10
    sweeps of each in sorted name order."""
    design = _design()[lambda d: d.sweep != "c10-samples-300-selected"]
    ctx = _design_ctx(wb, _fig3(), pd.concat([_design_unsorted("selected"), design],
                                             ignore_index=True))
    got = report._design_bullets(ctx)
    sel, lit = " (selected learner)", " (literal learner)"
    assert got == [C9_LINE.format(sel, "19.5", "31.5"),
                   C10_LINE.format(sel, "c10", "12.5", "3.2"),
                   C10_LINE.format(sel, "1000", "15.5", "3.2"),
                   C10_LINE.format(sel, "300", "21.5", "3.2"),
                   C9_LINE.format(lit, "6.5", "11.5"),
                   C10_LINE.format(lit, "300", "11.5", "1.2")]


# ---- the whole section -------------------------------------------------------------------------
def test_results_section_keeps_the_given_claims(tmp_path: Path) -> None:
    """``results_section`` writes the claims it is given (a made-up C1 effect of +42 against
    UCB-greedy, a method the table does not have), not ones judged from the tables again."""
    wb = Workbook.open("smoke", root=tmp_path)
    wb.write_table("fig3_runs", _fig3_runs(selected=False).assign(
        episodes=10, first_success_episode=0))
    given = pd.DataFrame({"_verdict": [_v("C1 task A: ours > ucb-greedy (successful episodes)",
                                          "supported", 42.0)]})
    text = report.results_section(wb, given)
    assert "ours - UCB-greedy = +42.0 on A (95% BCa CI [42.0, 42.0]) successful" in text
    assert text.endswith("\nThe claims table below is written by `05_replication_report` from "
                         "the smoke profile's tables.\n")
