"""The results' blocks of the emulated robot and of Fig. 4
(:mod:`pegexplore.report.results_later`) from small hand-made tables, with exact lines: C11 per
guard (one learner and two, seeds succeeding at none, one or several thresholds), Fig. 4's table
(one learner and two), and empty blocks without their tables."""

from __future__ import annotations

import pandas as pd
from test_claims import _abort_rows
from test_context import _ctx, _v

from pegexplore.experiments.fig4 import with_condition
from pegexplore.report.context import ResultsContext
from pegexplore.report.results_fig5 import results_fig5
from pegexplore.report.results_later import results_fig4, results_robot, robot_literal_bullet
from pegexplore.stats.verdicts import Verdict
from pegexplore.workbook.session import Workbook
from test_later_figures_per_learner import _robot
from test_selected_learner_figures import _fig3_runs, _fig4_runs

C11 = "C11 (emulated, abort at {}) most seeds have both pegs in within 1200 steps (share of seeds)"


FIG4_HEAD = ("| Fig. 4 (smoke, 3 seeds): corrupted steering on task A |\n|---|\n"
             "| ![Fig. 4](figures/fig4_steering.png) |\n\n")


def _later_ctx(wb: Workbook, fig3: pd.DataFrame, verdicts: list[Verdict] | tuple[Verdict, ...] = (),
         **tables: pd.DataFrame) -> ResultsContext:
    """A results context on ``fig3`` and ``tables`` with ``verdicts`` by name."""
    return ResultsContext(wb=wb, fig3=fig3, verdicts={v.claim: v for v in verdicts},
                                 **tables)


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


def _fig4_literal(fig3: pd.DataFrame) -> pd.DataFrame:
    """Fig. 4 of the literal learner alone (no preset column), 20 episodes a run."""
    fig4 = _fig4_runs(fig3)
    literal = fig4[fig4.learner_preset == "literal"].drop(columns="learner_preset")
    return with_condition(literal).assign(episodes=20)


def test_blocks_of_missing_tables_are_empty(wb: Workbook) -> None:
    """Without their tables the robot, Fig. 5 and Fig. 4 blocks are empty strings."""
    ctx = _later_ctx(wb, _fig3_runs(selected=False))
    assert results_robot(ctx) == ""
    assert results_fig5(ctx) == ""
    assert results_fig4(ctx) == ""


def test_robot_of_one_learner_counts_the_seeds_per_guard(wb: Workbook) -> None:
    """One learner: per guard "no seed of 4 inserts ... in 9 episodes (2,500 steps)", "2 of 4
    seeds insert ... 700-900", "1 of 4 seeds inserts ... 1,500"; the shares per guard; the two
    verdicts joined by " / "; no learner remark and no literal line."""
    verdicts = [_v(C11.format("0.75 N"), "not supported"),
                _v(C11.format("1.5 N = calibrated"), "inconclusive"),
                _v(C11.format("3 N"), "not supported")]
    text = results_robot(_later_ctx(wb, _fig3_runs(selected=False), verdicts,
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
    text = results_robot(_later_ctx(wb, _fig3_runs(selected=False), robot=runs))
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
    text = results_robot(_later_ctx(wb, _fig3_runs(selected=False), verdicts, robot=_robot()))
    assert text == ROBOT_HEAD + (
        "- C11 *not supported / supported* on the emulation, per force-torque guard: "
        "at 0.75 N / 0.05 N m: no seed of 4 inserts both pegs in 6 episodes (2,000 steps) "
        "(5% of the actions aborted); at 1.5 N / 0.1 N m (our default): 4 of 4 seeds insert "
        "both pegs, first after 500-503 steps (5% of the actions aborted). The share of seeds "
        "within the paper's 1,200 steps is 0% at 0.75 N, 100% at 1.5 N. The paper's threshold "
        "is not given. Learner: selected.\n"
        "- On the paper's literal equations (4 seeds each): 0.0 successful episodes at 0.75 N, "
        "0.0 successful episodes at 1.5 N; C11 *inconclusive*.\n")


def test_fig4_of_one_learner(wb: Workbook) -> None:
    """One learner: a "successful episodes" column and "ours' best task-A configuration"."""
    fig3 = _fig3_runs(selected=True)
    text = results_fig4(_later_ctx(wb, fig3, fig4=_fig4_literal(fig3)))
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
    text = results_fig4(_later_ctx(wb, fig3, fig4=_fig4_runs(fig3).assign(episodes=20)))
    assert text == FIG4_HEAD + (
        "Successful episodes of 20 (mean +- s.e. over seeds 0-2), ours' best task-A "
        "configuration with each learner (selected: the screening's choice; literal: the "
        "paper's equations) under each steering perturbation; verdicts C2-C4 in the claims "
        "table below:\n\n| condition | selected learner | literal learner |\n|---|---|---|\n"
        "| undisturbed | 8.0 +- 0.0 | 2.0 +- 0.0 |\n| normal-0.3 | 12.0 +- 0.0 | 1.0 +- 0.0 |\n"
        "| 30 deg 1D | 7.0 +- 0.0 | 1.0 +- 0.0 |\n"
        "| best Fig. 3 baseline (qnet) | 7.0 +- 0.0 | 5.0 +- 0.0 |\n")


def test_robot_literal_bullet_lists_the_literal_verdicts() -> None:
    """The literal learner's robot line: its C11 verdicts only, joined by " / "."""
    key = "C11 (emulated, abort at {}) most seeds have both pegs in within 1200 steps"
    ctx = _ctx(verdicts=[_v(key.format("1.5 N = calibrated"), "not supported"),
                         _v(key.format("1.5 N = calibrated, literal equations"), "supported"),
                         _v(key.format("0.75 N, literal equations"), "inconclusive")])
    runs = _robot()
    text = robot_literal_bullet(ctx, runs[runs.learner_preset == "literal"])
    assert text == ("- On the paper's literal equations (4 seeds each): 0.0 successful episodes "
                    "at 0.75 N, 0.0 successful episodes at 1.5 N; C11 *inconclusive / "
                    "supported*.\n")


def test_robot_abort_table_counts_runs_without_success_as_never(tmp_path) -> None:
    from pegexplore import experiments as ex

    runs = pd.DataFrame(_abort_rows(1.0, [-1, 2000, -1]) + _abort_rows(2.0, [500, 700, -1]))
    table = ex.robot_abort_table(runs).set_index("force threshold (N)")
    assert table.loc[1.5, "share with both pegs in by 1200 steps"] == 0.0
    assert pd.isna(table.loc[1.5, "median steps to first success"])  # 2 of 3 never succeed
    assert table.loc[3.0, "share with both pegs in by 1200 steps"] == 2 / 3
    assert table.loc[3.0, "median steps to first success"] == 700
    assert table.loc[3.0, "aborted actions (share)"] == 0.01
