"""The results' Fig. 3 block (:mod:`pegexplore.report.results_fig3`): the per-method table, the
C1/C12 bullets, the literal-equations line and the C9/C10 bullets, on small hand-made tables
whose lines are known."""

from __future__ import annotations

import json
import warnings
from collections.abc import Sequence
from pathlib import Path

import pandas as pd
import pytest
from test_claims import _selected
from test_claims_later import _design_unsorted
from test_context import _v
from test_results_later import _later_ctx

from pegexplore import experiments as ex
from pegexplore.report.context import ResultsContext
from pegexplore.report.results_fig3 import (
    design_bullets,
    fig3_bullets,
    fig3_table,
    literal_bullets,
    task_preset,
)
from pegexplore.stats.verdicts import Verdict
from pegexplore.workbook.session import Workbook
from test_later_figures_per_learner import _design, _sel_fig3
from test_selected_learner_figures import _fig3_runs

C1 = "C1 task {}: ours > {} (successful episodes)"


C1_LIT = "C1 task {} (literal equations): ours > {} (successful episodes)"


C12 = "C12 task {}: ours visits near the holes more than {} (share of visited states)"


def _runs(task: str, method: str, success: list[str], point: dict[str, float] | None = None
          ) -> list[dict]:
    """One literal row per seed of ``success`` (its 0/1 episode strings): successes and first
    success episode (-1: never) follow from the strings."""
    label = json.dumps(point or {}, sort_keys=True)
    return [{"hash": f"{task}{method}{label}{seed}", "task": task, "method": method,
             "seed": seed, "sweep": f"fig3-{task}-{method}", "point": label,
             "learner_preset": "literal", "episodes": len(s), "successes": s.count("1"),
             "first_success_episode": s.find("1"), "success": s, "hole_focus": 0.1,
             "wall_s": 1.0} for seed, s in enumerate(success)]


def _f3_ctx(tmp_path: Path, rows: list[dict], verdicts: Sequence[Verdict] = ()
         ) -> ResultsContext:
    """A results context on ``rows`` written as Fig. 3's table of a tmp smoke workbook."""
    wb = Workbook.open("smoke", root=tmp_path)
    wb.write_table("fig3_runs", pd.DataFrame(rows))
    return ResultsContext(wb, wb.fig3_runs(), {v.claim: v for v in verdicts})


def _f3_v(claim: str, verdict: str = "supported", effect: float = 1.0) -> Verdict:
    """A hand-made verdict (CI effect +- 0.5)."""
    return Verdict(claim, verdict, effect, effect - 0.5, effect + 0.5, (3, 3), "")


def _same(n: int, success: str) -> list[str]:
    """``n`` seeds with the same episodes."""
    return [success] * n


def _bullet_rows() -> list[dict]:
    """Tasks A and B, one point: ours beats both baselines; a first success at episode 0
    counts in the medians (ours on A: 0, qnet on A: 1.5)."""
    return (_runs("A", "ours", ["1011", "0110", "1111"])
            + _runs("A", "qnet", ["0001", "1000", "0000"])
            + _runs("A", "ucb-greedy", ["0001", "0011", "0000"])
            + _runs("B", "ours", ["0111", "0011", "0111"])
            + _runs("B", "qnet", ["0001", "0000", "0010"])
            + _runs("B", "ucb-greedy", ["0000", "0001", "0001"]))


GREEDY_LEAD = "**Trajectory optimisation over the UCB is what helps**: "


QNET_LEAD = "**The advantage split does not beat a Q ensemble here**: "


SAME = "The learning-rate grid does not explain it (every rate gives the same ordering)."


CHANGES = "The ordering changes with the learning rate."


OPPOSITE = ", the opposite of the paper's Fig. 3"


def _c1(verdicts: dict[str, str], bases: tuple[str, ...] = ("qnet", "ucb-greedy")
        ) -> list[Verdict]:
    """C1 verdicts {task: verdict} against ``bases`` (effect +1.5 on A, +2.0 on B)."""
    return [_f3_v(C1.format(t, b), v, {"A": 1.5, "B": 2.0}[t]) for t, v in verdicts.items()
            for b in bases]


def _qnet_sentence(ctx: ResultsContext) -> str:
    """The Q-net bullet's sentence on the learning-rate grid (the table's one task A)."""
    bullet = fig3_bullets(ctx).splitlines()[0]
    return bullet.split("C1 vs Q-net *supported* on A. ")[1].split(" How the two")[0]


def _selected_rows() -> list[dict]:
    """Task A with selected rows (ours 4 > qnet 3; literal: ours 1 < qnet 2), task B with
    literal rows only (ours 3, qnet 1)."""
    return (_runs("A", "ours", _same(2, "1000")) + _runs("A", "qnet", _same(2, "1100"))
            + _selected(_runs("A", "ours", _same(2, "1111"))
                        + _runs("A", "qnet", _same(2, "1110")))
            + _runs("B", "ours", _same(2, "1110")) + _runs("B", "qnet", _same(2, "0100")))


def _selected_ctx(tmp_path: Path) -> ResultsContext:
    """:func:`_selected_rows` with the claims :func:`evaluate_claims` names on it."""
    return _f3_ctx(tmp_path, _selected_rows(),
                [_f3_v(C1.format("A", "qnet")), _f3_v(C1_LIT.format("A", "qnet"), "not supported"),
                 _f3_v(C1_LIT.format("B", "qnet"))])


def _design_ctx(wb: Workbook, fig3: pd.DataFrame, design: pd.DataFrame) -> ResultsContext:
    """A context on ``fig3`` and ``design`` whose C9/C10 verdicts (on every label the table
    can give) are "supported" at effect 2 (C9: -3)."""
    names = ["(task A)", "(task A, literal equations)"]
    verdicts = [_v(f"C9 bhat = b lowers performance {w}", "supported", -3.0) for w in names]
    verdicts += [_v(f"C10 {n} sampled actions do not improve on 100 {w}", "supported", 2.0)
                 for w in names for n in ("300", "1000", "c10")]
    return _later_ctx(wb, fig3, verdicts, design=design)


C9_LINE = ("C9 *supported*: with bhat = b ours{} finds {} successful episodes instead of {} "
           "(-3.0, [-3.0, -3.0]).")


C10_LINE = ("C10{} *supported* ({} sampled actions: {}, difference +2.0 [2.0, 2.0]; the 10% "
            "no-gain margin is {} episodes).")


def test_table_rows_medians_never_notes_and_missing_cells(tmp_path: Path) -> None:
    """Medians count a first success at episode 0, "one seed never" / "k seeds never" only
    when some but not all seeds never succeed, "-" for a method missing on a task (first
    task included) or with no success at all, and no learning rate in the head without a
    grid."""
    rows = (_runs("A", "ours", ["1000", "0100", "0010"])
            + _runs("B", "ours", _same(3, "1100"))
            + _runs("A", "qnet", ["0000", "0001", "0000"])
            + _runs("B", "qnet", ["0000", "0100", "0011"])
            + _runs("B", "ucb-greedy", ["0110", "0010", "0001"])
            + _runs("A", "random", _same(3, "0000")))
    ctx = _f3_ctx(tmp_path, rows)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        table = fig3_table(ctx)
    assert table == (
        "Successful episodes (mean +- s.e. over seeds 0-2):\n\n"
        "| method | task A (of 4) | task B (of 4) | first success, median episode (A / B) |\n"
        "|---|---|---|---|\n"
        "| ours | 1.0 +- 0.0 | 2.0 +- 0.0 | 1 / 0 |\n"
        "| qnet (same planner, parameter-matched Q ensemble) | 0.3 +- 0.3 | 1.0 +- 0.6 | "
        "3 / 1.5 (2 seeds never, on A; one seed never, on B) |\n"
        "| ucb-greedy (our network, no planner) | - | 1.3 +- 0.3 | - / 2 |\n"
        "| random | 0 | - | - |\n")


def test_learning_rate_tag_only_where_the_method_has_several_points(tmp_path: Path) -> None:
    """The head lists the grid's values; a row is tagged with its best learning rate only when
    its own (task, method, preset) rows have more than one point, and only for a learning-rate
    grid (a grid over another key is not tagged)."""
    lr = "learner.lr"
    rows = (_runs("A", "ours", _same(2, "1100"), {lr: 1e-3})
            + _runs("A", "qnet", _same(2, "1000"), {lr: 1e-3})
            + _runs("A", "qnet", _same(2, "0110"), {lr: 3e-4})
            + _runs("A", "ucb-greedy", _same(2, "0001"), {"tau": 0.01})
            + _runs("A", "ucb-greedy", _same(2, "0000"), {"tau": 0.02}))
    lines = fig3_table(_f3_ctx(tmp_path, rows)).splitlines()
    assert lines[0] == ("Successful episodes (mean +- s.e. over seeds 0-1, best learning rate "
                        "of the grid {3e-4, 1e-3, 1e-2, 2e-2}):")
    assert lines[4:] == [
        "| ours | 2.0 +- 0.0 | 0 |",
        "| qnet (same planner, parameter-matched Q ensemble) | 2.0 +- 0.0 (lr 3e-4) | 1 |",
        "| ucb-greedy (our network, no planner) | 1.0 +- 0.0 | 3 |"]


def test_a_one_seed_table_has_rows(tmp_path: Path) -> None:
    """A profile with one seed: the row reads its only run (no standard error)."""
    rows = _runs("A", "ours", ["0110"], {"learner.lr": 1e-3}) + \
        _runs("A", "ours", ["0000"], {"learner.lr": 3e-4})
    assert fig3_table(_f3_ctx(tmp_path, rows)).splitlines()[-1] == \
        "| ours | 2.0 +- - (lr 1e-3) | 1 |"


@pytest.mark.parametrize(("verdicts", "on", "greedy_lead", "qnet_lead"), [
    ({"A": "supported", "B": "supported"}, "*supported* on both tasks", True, False),
    ({"A": "not supported", "B": "not supported"}, "*not supported* on both tasks", False,
     True),
    ({"A": "supported", "B": "not supported"}, "*supported* on A, *not supported* on B", False,
     False)])
def test_c1_bullets_lead_only_when_every_task_agrees(tmp_path: Path, verdicts: dict[str, str],
                                                     on: str, greedy_lead: bool,
                                                     qnet_lead: bool) -> None:
    """The UCB-greedy bullet leads with "what helps" and says "as in the paper" only when C1 is
    supported on every task; the Q-net bullet leads with "does not beat" and says "the
    opposite of the paper's" only when it is not supported on every task; the medians,
    effects and quarters of both tasks."""
    bullets = fig3_bullets(_f3_ctx(tmp_path, _bullet_rows(), _c1(verdicts)))
    assert bullets == (
        f"- {GREEDY_LEAD if greedy_lead else ''}ours - UCB-greedy = +1.5 on A (95% BCa CI "
        "[1.0, 2.0]) and +2.0 on B ([1.5, 2.5]) successful episodes: C1 vs UCB-greedy "
        f"{on}{', as in the paper' if greedy_lead else ''}.\n"
        f"- {QNET_LEAD + 'w' if qnet_lead else 'W'}ith the same planner, the parameter-matched "
        "Q-net finds its first success at median episode 1.5 vs 0 on A, 2.5 vs 1 on B (Q-net vs "
        "ours); ours - qnet = +1.5 on A ([1.0, 2.0]) and +2.0 on B ([1.5, 2.5]). Per quarter "
        "of the run, the share of successful episodes is on A ours 67%, 67%, 100%, 67% "
        "(Q-net: 33%, 0%, 0%, 33%); on B ours 0%, 67%, 100%, 100% (Q-net: 0%, 0%, 33%, 33%). "
        f"C1 vs Q-net {on}{OPPOSITE if qnet_lead else ''}. {SAME} How the two UCBs differ "
        "over a run: `figures/ucb_landscape.png` and "
        "\"Why ours collapsed\" in `docs/learner-health.md`.\n")


@pytest.mark.parametrize(("effects", "how"), [
    ((1.0, 2.0, -1.0, -0.5), ("more often than", "less often than")),
    ((0.0, 0.0, 1.0, -1.0), ("as often as", "vs"))])
def test_c12_bullet_says_more_less_or_as_often(tmp_path: Path,
                                              effects: tuple[float, ...],
                                              how: tuple[str, str]) -> None:
    """C12's line per baseline: the sign of the effect when both tasks agree on it (0: "as
    often as"), "vs" when they do not; the baselines' short names."""
    vs = [_f3_v(C12.format(t, b), "supported", e) for (b, t), e in
          zip([(b, t) for b in ("ucb-greedy", "qnet") for t in "AB"], effects, strict=True)]
    assert fig3_bullets(_f3_ctx(tmp_path, _bullet_rows(), vs)) == (
        f"- C12: ours puts a peg tip near a hole {how[0]} ucb-greedy (*supported* on both "
        f"tasks), {how[1]} qnet (*supported* on both tasks).\n")


@pytest.mark.parametrize(("rows", "sentence"), [
    # best: ours 3 > qnet 2; at lr 3e-4 ours 1 < qnet 2
    (_runs("A", "ours", _same(2, "1110"), {"learner.lr": 1e-3})
     + _runs("A", "ours", _same(2, "1000"), {"learner.lr": 3e-4})
     + _runs("A", "qnet", _same(2, "1000"), {"learner.lr": 1e-3})
     + _runs("A", "qnet", _same(2, "1100"), {"learner.lr": 3e-4}), CHANGES),
    # one point with a third method on it: ours 3 > qnet 2 > ucb-greedy 0
    (_runs("A", "ours", _same(2, "1110")) + _runs("A", "qnet", _same(2, "1100"))
     + _runs("A", "ucb-greedy", _same(2, "0000")), SAME)])
def test_the_grid_sentence_compares_ours_and_qnet_at_every_point(
        tmp_path: Path, rows: list[dict], sentence: str) -> None:
    """"The ordering changes" when ours and qnet swap at some learning rate of the task's
    grid, "does not explain it" when every point (only ours' and qnet's rows of it) orders
    them as their best configurations do."""
    assert _qnet_sentence(_f3_ctx(tmp_path, rows, _c1({"A": "supported"}, ("qnet",)))) == sentence


def test_selected_rows_have_their_own_table_rows_and_literal_bullet(tmp_path: Path) -> None:
    """A method with both learners gets a row per learner ("selected learner" first, "-" on
    the task without selected rows); the literal-equations bullet covers the tasks with
    selected rows only."""
    ctx = _selected_ctx(tmp_path)
    assert fig3_table(ctx).splitlines()[4:] == [
        "| ours, selected learner | 4.0 +- 0.0 | - | 0 / - |",
        "| ours, literal equations | 1.0 +- 0.0 | 3.0 +- 0.0 | 0 / 0 |",
        "| qnet (same planner, parameter-matched Q ensemble), selected learner | 3.0 +- 0.0 | "
        "- | 0 / - |",
        "| qnet (same planner, parameter-matched Q ensemble), literal equations | 2.0 +- 0.0 | "
        "1.0 +- 0.0 | 0 / 1 |"]
    assert literal_bullets(ctx) == [
        "With the paper's literal equations ours finds 1.0 on A successful episodes (its "
        "selected learner: 4.0 on A); C1 on the literal rows: vs qnet *not supported* on A."]


def test_the_grid_sentence_on_selected_rows_compares_ours_selected_learner(
        tmp_path: Path) -> None:
    """On a task with selected rows the ordering of the best configurations is that of the
    selected learners (ours 4 > qnet 3), not ours' literal one (1)."""
    assert _qnet_sentence(_selected_ctx(tmp_path)) == SAME


def test_no_literal_bullet_without_a_literal_verdict(tmp_path: Path) -> None:
    """Selected rows but no baseline (no C1 verdict on the literal rows): no bullet."""
    rows = _runs("A", "ours", _same(2, "1000")) + _selected(_runs("A", "ours", _same(2, "1111")))
    assert literal_bullets(_f3_ctx(tmp_path, rows)) == []


@pytest.mark.parametrize("ours_selected", [True, False])
def test_the_grid_sentence_compares_each_method_on_the_learner_of_its_best_runs(
        tmp_path: Path, ours_selected: bool) -> None:
    """Per grid point, each method is taken on the learner its best runs come from: qnet's
    selected rows (4) against ours' selected ones (3) or, without those, ours' literal ones
    (3; its literal ones find 1): the same ordering as the best configurations, at the one
    point. (It compared ours'
    selected rows with qnet's literal ones (2), and read no rows at all for ours without
    selected rows, so it said the ordering changes.)"""
    ours = _runs("A", "ours", _same(2, "1110"))
    rows = ((_selected(ours) + _runs("A", "ours", _same(2, "1000")) if ours_selected else ours)
            + _runs("A", "qnet", _same(2, "1100"))
            + _selected(_runs("A", "qnet", _same(2, "1111"))))
    ctx = _f3_ctx(tmp_path, rows, [_f3_v(C1.format("A", "qnet"))])
    assert _qnet_sentence(ctx) == SAME


def test_preset_is_per_task() -> None:
    """``_preset``: selected only for a task that has selected rows."""
    fig3 = _fig3_runs(selected=True)  # task A only
    both = pd.concat([fig3, fig3.assign(task="B", learner_preset="literal",
                                        hash=fig3.hash + "B")], ignore_index=True)
    assert task_preset(both, "A") == ex.SELECTED
    assert task_preset(both, "B") == ex.LITERAL
    assert task_preset(_fig3_runs(selected=False), "A") == ex.LITERAL


def test_design_bullets_of_the_literal_table_beside_selected_fig3_rows(wb: Workbook) -> None:
    """Fig. 3 has selected rows, the design table only literal ones: C9 and C10 say "(literal
    equations, as C9 and C10 are run)" on C9 only; reference ours' literal mean 11.5."""
    lit = " (literal equations, as C9 and C10 are run)"
    design = _design(selected=False)[lambda d: d.sweep != "c10-samples-300"]
    ctx = _design_ctx(wb, _sel_fig3(), pd.concat([design, _design_unsorted()], ignore_index=True))
    assert design_bullets(ctx) == [
        C9_LINE.format(lit, "6.5", "11.5"), C10_LINE.format("", "c10", "12.5", "1.2"),
        C10_LINE.format("", "1000", "15.5", "1.2"), C10_LINE.format("", "300", "21.5", "1.2")]


def test_design_bullets_without_selected_rows_anywhere(wb: Workbook) -> None:
    """Neither table has selected rows: no learner remark at all."""
    fig3 = _sel_fig3()[lambda d: d.learner_preset == "literal"]
    ctx = _design_ctx(wb, fig3, _design(selected=False))
    assert design_bullets(ctx) == [C9_LINE.format("", "6.5", "11.5"),
                                           C10_LINE.format("", "300", "11.5", "1.2")]


def test_design_bullets_of_two_learners_tag_each(wb: Workbook) -> None:
    """Both learners: each line tagged "(selected learner)" / "(literal learner)", the C10
    sweeps of each in sorted name order."""
    design = _design()[lambda d: d.sweep != "c10-samples-300-selected"]
    ctx = _design_ctx(wb, _sel_fig3(), pd.concat([_design_unsorted("selected"), design],
                                             ignore_index=True))
    got = design_bullets(ctx)
    sel, lit = " (selected learner)", " (literal learner)"
    assert got == [C9_LINE.format(sel, "19.5", "31.5"),
                   C10_LINE.format(sel, "c10", "12.5", "3.2"),
                   C10_LINE.format(sel, "1000", "15.5", "3.2"),
                   C10_LINE.format(sel, "300", "21.5", "3.2"),
                   C9_LINE.format(lit, "6.5", "11.5"),
                   C10_LINE.format(lit, "300", "11.5", "1.2")]
