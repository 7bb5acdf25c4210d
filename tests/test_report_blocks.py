"""The generated results text, piece by piece: the number formatting helpers of
:mod:`pegexplore.report` at their boundaries, and the results blocks (status paragraph,
Fig. 5's table and bullets, the figure index, the health tables) from small hand-made
tables whose markdown lines are stated exactly (the text is the product)."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from pegexplore import experiments as ex
from pegexplore import report
from pegexplore.stats import Verdict
from pegexplore.workbook import figures
from pegexplore.workbook.session import Workbook
from test_later_figures_selected import _robot, _run
from test_learner_health_report import _fig3_runs, _screening_runs, _series


def _v(claim: str, verdict: str = "supported", effect: float = 0.0) -> Verdict:
    """A verdict with a degenerate interval at ``effect``."""
    return Verdict(claim, verdict, effect, effect, effect, (5,), "")


def _ctx(wb: Workbook | None = None, verdicts: Sequence[Verdict] = (),
         **tables: Any) -> report.ResultsContext:
    """A results context on a small literal Fig. 3 table (task A) and ``tables``."""
    return report.ResultsContext(wb=wb, fig3=_fig3_runs(selected=False),  # type: ignore[arg-type]
                                 verdicts={v.claim: v for v in verdicts}, **tables)


# ---- number formatting -------------------------------------------------------------------------
def test_n_formats_digits_thousands_and_nan() -> None:
    """``_n``: decimals, thousands separators, "-" for NaN and infinities."""
    assert report._n(1234.56) == "1,234.6"
    assert report._n(1234.56, 0) == "1,235"
    assert report._n(0.125, 2) == "0.12"
    assert report._n(float("nan")) == "-"
    assert report._n(float("inf"), 0) == "-"


def test_signed_marks_only_positive_numbers() -> None:
    """``_signed``: "+" before positive numbers only (not before 0), "-" kept."""
    assert report._signed(2.0) == "+2.0"
    assert report._signed(0.0) == "0.0"
    assert report._signed(-1.25, 2) == "-1.25"
    assert report._signed(float("nan")) == "-"


def test_mean_se_digits_and_all_zero() -> None:
    """``_mean_se``: "0" when every value is 0, else mean +- s.e. with ``digits`` on both,
    computed in float64 whatever the input's dtype."""
    assert report._mean_se(pd.Series([0, 0, 0])) == "0"
    assert report._mean_se(pd.Series([0, 0, 3])) == "1.0 +- 1.0"
    assert report._mean_se(np.array([1, 2]), 2) == "1.50 +- 0.50"
    assert report._mean_se(np.array([0.1, 0.2, 0.4], np.float16), 4) == "0.2333 +- 0.0882"


def test_rate_short_form() -> None:
    """``_rate``: one significant digit, exponent without sign padding or "+"."""
    assert report._rate(0.001) == "1e-3"
    assert report._rate(3e-4) == "3e-4"
    assert report._rate(10.0) == "1e1"
    assert report._rate(2e12) == "2e12"


def test_median_and_nan() -> None:
    """``_median``: the shortest form, "-" for NaN."""
    assert report._median(12.5) == "12.5"
    assert report._median(30.0) == "30"
    assert report._median(float("nan")) == "-"


@pytest.mark.parametrize(("seeds", "text"), [
    ([0, 1, 2], "seeds 0-2"), ([4, 2, 3, 3], "seeds 2-4"), ([0, 2, 5], "seeds 0, 2, 5"),
    ([7], "seed 7")])
def test_seeds_of_a_table(seeds: list[int], text: str) -> None:
    """``_seeds``: a contiguous range as "a-b" (wherever it starts), else the list."""
    assert report._seeds(pd.DataFrame({"seed": seeds})) == text


@pytest.mark.parametrize(("seeds", "text"), [
    ([], ""), ([3], "seeds 3"), ([0, 1], "seeds 0, 1"), ([3, 4, 5], "seeds 3-5"),
    ([0, 2, 3], "seeds 0, 2, 3")])
def test_seeds_text_of_the_manifest(seeds: list[int], text: str) -> None:
    """``_seeds_text``: empty for no seeds, a range only for 3 or more contiguous ones."""
    assert report._seeds_text(seeds) == text


def test_md_cells() -> None:
    """``_md``: floats to 3 significant digits, "NaN" for non-finite floats, pipes escaped,
    no index column."""
    df = pd.DataFrame({"a|b": ["x|y", "z"], "v": [1.23456, float("nan")], "n": [3, 4]},
                      index=[10, 11])
    assert report._md(df) == ("| a|b | v | n |\n|---|---|---|\n| x\\|y | 1.23 | 3 |\n"
                              "| z | NaN | 4 |\n")


# ---- small pieces of the results blocks --------------------------------------------------------
def test_preset_is_per_task() -> None:
    """``_preset``: selected only for a task that has selected rows."""
    fig3 = _fig3_runs(selected=True)  # task A only
    both = pd.concat([fig3, fig3.assign(task="B", learner_preset="literal",
                                        hash=fig3.hash + "B")], ignore_index=True)
    assert report._preset(both, "A") == ex.SELECTED
    assert report._preset(both, "B") == ex.LITERAL
    assert report._preset(_fig3_runs(selected=False), "A") == ex.LITERAL


def test_verdict_on_tasks_needs_two_tasks_for_both() -> None:
    """``_verdict_on_tasks``: "on both tasks" only for two agreeing tasks."""
    ctx = _ctx(verdicts=[_v("a"), _v("b"), _v("c", "inconclusive")])
    assert report._verdict_on_tasks(ctx, {"A": "a", "B": "b"}) == "*supported* on both tasks"
    assert report._verdict_on_tasks(ctx, {"A": "a"}) == "*supported* on A"
    assert report._verdict_on_tasks(ctx, {"A": "a", "B": "c", "C": "missing"}) == \
        "*supported* on A, *inconclusive* on B"


def test_load_keeps_the_given_claims(tmp_path: Path) -> None:
    """``ResultsContext.load`` uses the claims it is given instead of judging the tables."""
    wb = Workbook.open("smoke", root=tmp_path)
    wb.write_table("fig3_runs", _fig3_runs(selected=False))
    given = pd.DataFrame({"_verdict": [_v("C99 given")]})
    ctx = report.ResultsContext.load(wb, given)
    assert list(ctx.verdicts) == ["C99 given"]
    assert ctx.fig4 is None and ctx.fig5 is None and ctx.design is None and ctx.robot is None


# ---- the status paragraph ----------------------------------------------------------------------
def _walled(df: pd.DataFrame, total: float) -> pd.DataFrame:
    """``df`` with ``wall_s`` spread evenly to sum to ``total``."""
    return df.assign(wall_s=total / len(df))


def test_status_counts_hours_and_lists_what_is_run(tmp_path: Path) -> None:
    """The status paragraph of a non-default profile: hours at the rounding boundary
    (7,560 s on 2 cores = 1.05 h), "X and Y" for two parts, no protocol-shape remark."""
    wb = Workbook.open("smoke", root=tmp_path)
    fig3 = _walled(_fig3_runs(selected=False), 7560.0)
    fig5 = pd.DataFrame({"wall_s": [360.0], "seed": [0]})
    design = pd.DataFrame({"wall_s": [10.0]})
    ctx = report.ResultsContext(wb=wb, fig3=fig3, verdicts={}, design=design)
    assert report.results_status(ctx) == (
        "**Status.** The **smoke profile** (3 seeds per configuration, every method and "
        "condition) is run for **Figs. 3 and C9/C10**; their figures, tables (`data/`) and "
        "provenance (`figures/manifest.json`: commit, config hashes, seeds, wall time) are "
        "committed, and the claims table below is judged on them. Compute: Fig. 3 took 7,560 "
        "core-seconds of runs (1.1 h on the 2 cores), C9/C10 10.\n")
    ctx = report.ResultsContext(wb=wb, fig3=fig3, verdicts={}, fig5=fig5)
    assert "**Figs. 3, 5**;" in report.results_status(ctx)
    assert "Fig. 5 360 (0.1 h)." in report.results_status(ctx)


# ---- Fig. 5's table ----------------------------------------------------------------------------
def _fig5_literal() -> pd.DataFrame:
    """One learner's data (no preset column), tasks A (5 seeds) and B (3 seeds): DDPG from
    scratch succeeds from episode 90, DDPGfD (charged 20 exploration episodes) from 40;
    "ddpgfd no-success" only on B; behaviour cloning's best seed reaches 0.4 on A, 0.5 on B;
    final success rates at the 0.5 boundary."""
    rows = []
    for task, seeds in (("A", 5), ("B", 3)):
        for seed in range(seeds):
            rows.append({**_run(task, "scratch normal_0.2", seed, "literal", 90),
                         "final_success_rate": 0.5 if seed == 0 else 0.0})
            rows.append({**_run(task, "ddpgfd", seed, "literal", 40, offset=20),
                         "final_success_rate": [0.5, 1.0, 0.0][seed % 3]})
            if task == "B":
                rows.append(_run(task, "ddpgfd no-success", seed, "literal", 60))
            top = 0.4 if task == "A" else 0.5
            rows.append({**_run(task, "bc", seed, "literal", 999), "eval_episode": "0",
                         "eval_success": "0", "final_success_rate": top if seed == 0 else 0.0})
    return pd.DataFrame(rows).drop(columns="learner_preset")


def test_fig5_table_of_one_learner(tmp_path: Path) -> None:
    """One learner: no "learner's data" tags; a variant missing on a task gets "-" there;
    DDPGfD bold; seeds at a final success rate of exactly 0.5 count as succeeding; the
    behaviour-cloning note only below 0.5; DDPGfD's own offsets."""
    ctx = _ctx(Workbook.open("smoke", root=tmp_path), fig5=_fig5_literal())
    lines = report._fig5_table(ctx).splitlines()
    assert lines[0] == ("\"Learns faster\" is the mean over episodes of the 0/1 \"this seed's "
                        "policy succeeds\" step function (1 evaluation episode, success rate "
                        ">= 0.5), over the range every variant covers, with DDPGfD charged its "
                        "exploration episodes (20 on A, 20 on B):")
    assert lines[2:] == [
        "| variant | task A, over 100 episodes | task B, over 100 episodes | policies "
        "succeeding at the end (A / B) |",
        "|---|---|---|---|",
        "| DDPG from scratch, normal 0.2 | 0.10 +- 0.00 | 0.10 +- 0.00 | 1 / 1 of 5 |",
        "| DDPGfD on our exploration data | **0.40 +- 0.00** | **0.40 +- 0.00** | 4 / 2 of 5 |",
        "| DDPGfD on the same data, successful episodes removed | - | 0.40 +- 0.00 | - / 3 of 5 |",
        "| behaviour cloning on the data | - | - | 0 / 1 of 5 (best seed's final success "
        "rate: 0.4 on A) |"]


def test_fig5_table_header_of_a_single_variant(tmp_path: Path) -> None:
    """A task with one variant only: its horizon is read from that variant's row."""
    fig5 = pd.DataFrame([_run("A", "ddpgfd", s, "literal", 40) for s in range(2)])
    ctx = _ctx(Workbook.open("smoke", root=tmp_path), fig5=fig5.drop(columns="learner_preset"))
    assert report._fig5_table(ctx).splitlines()[2:] == [
        "| variant | task A, over 100 episodes | policies succeeding at the end (A) |",
        "|---|---|---|",
        "| DDPGfD on our exploration data | **0.60 +- 0.00** | 2 of 2 |"]


def _fig5_two_learners() -> pd.DataFrame:
    """Both learners' data on task A, 2 seeds: the literal learner's runs are evaluated up
    to episode 80 only (a shorter horizon than the selected view's 100)."""
    rows = []
    for seed in range(2):
        rows.append(_run("A", "scratch normal_0.2", seed, "literal", 90))
        for preset, first in (("selected", 30), ("literal", 50)):
            rows.append(_run("A", "ddpgfd", seed, preset, first))
            rows.append({**_run("A", "bc", seed, preset, 999), "eval_episode": "0",
                         "eval_success": "0", "final_success_rate": 0.0})
    df = pd.DataFrame(rows)
    short = (df.learner_preset == "literal") & (df.variant == "ddpgfd")
    df.loc[short, "eval_episode"] = "10 20 30 40 50 60 70 80"
    df.loc[short, "eval_success"] = "00001111"
    return df


def test_fig5_table_adds_the_literal_learners_rows_with_their_horizon(tmp_path: Path) -> None:
    """Two learners: the literal learner's data-driven rows follow, tagged, not bold, with
    their own horizon where it differs (not on behaviour cloning, which has no AUC)."""
    ctx = _ctx(Workbook.open("smoke", root=tmp_path), fig5=_fig5_two_learners())
    assert report._fig5_table(ctx).splitlines()[4:] == [
        "| DDPG from scratch, normal 0.2 | 0.10 +- 0.00 | 2 of 2 |",
        "| DDPGfD on our exploration data (selected learner's data) | **0.70 +- 0.00** | "
        "2 of 2 |",
        "| behaviour cloning on the data (selected learner's data) | - | 0 of 2 |",
        "| DDPGfD on our exploration data (literal learner's data) | 0.38 +- 0.00 (over 80) | "
        "2 of 2 |",
        "| behaviour cloning on the data (literal learner's data) | - | 0 of 2 |"]


# ---- Fig. 5's bullets --------------------------------------------------------------------------
C5B = "C5 task B: DDPGfD learns faster than DDPG normal_0.2 (success AUC over 100 episodes)"
C6 = "C6 the gain of DDPGfD over the best DDPG is larger on B than A"


def _bullets(tmp_path: Path, c6: float | None, fig5: pd.DataFrame | None = None,
             ddpg_steps: dict[str, int] | None = None) -> list[str]:
    """Fig. 5's bullets of ``fig5`` (default :func:`_fig5_literal`) with a C5 verdict on B only
    and a C6 verdict of effect ``c6`` (none for None)."""
    wb = Workbook.open("smoke", root=tmp_path)
    if ddpg_steps is not None:
        wb = dataclasses.replace(wb, profile=wb.profile.replace(tasks=list(ddpg_steps),
                                                                ddpg_steps=ddpg_steps))
    verdicts = [_v(C5B, effect=0.5)] + ([] if c6 is None else [_v(C6, "inconclusive", c6)])
    ctx = _ctx(wb, verdicts, fig5=_fig5_literal() if fig5 is None else fig5)
    return report._fig5_bullets(ctx).splitlines()


def test_fig5_bullets_of_one_learner_without_demos(tmp_path: Path) -> None:
    """A task without C5 verdicts is skipped (the next one is still there); seeds at a final
    success rate of exactly 0.5 count; DDPGfD's seeds are counted per task; no C6 bullet
    without a C6 verdict; no exploration-data remark without ``fig5_demos``."""
    assert _bullets(tmp_path, None) == [
        "- C5 task B: DDPGfD - DDPG from scratch = +0.50 to +0.50 over the 1 noise, "
        "*supported*; DDPG from scratch ends with a successful policy in 1-1 of 3 seeds within "
        "0.8k steps.",
        "- DDPGfD ends with a successful policy in 4 of 5 seeds on A / 2 of 3 seeds on B."]


def test_fig5_bullets_c6_direction(tmp_path: Path) -> None:
    """C6 says "larger" for any positive effect, "smaller" for 0."""
    line = ("- C6 *inconclusive*: the gain over the best DDPG is {} on B than on A "
            "({}, [{}, {}]); the paper reports a larger gain on B.")
    assert line.format("larger", "+0.50", "0.50", "0.50") in _bullets(tmp_path, 0.5)
    assert line.format("smaller", "0.00", "0.00", "0.00") in _bullets(tmp_path, 0.0)


def test_fig5_bullets_without_steps_for_the_task(tmp_path: Path) -> None:
    """A profile without DDPG steps for the task: no "within ... steps"."""
    assert _bullets(tmp_path, None, ddpg_steps={"A": 800})[0].endswith(
        "ends with a successful policy in 1-1 of 3 seeds.")


def test_fig5_bullets_name_the_exploration_data_only_when_they_are_fig3s(tmp_path: Path) -> None:
    """The "same config hash" remark only when ``fig5_demos``' hashes are Fig. 3's."""
    wb = Workbook.open("smoke", root=tmp_path)
    wb.write_table("fig5_demos", pd.DataFrame({"task": ["A"], "seed": [0], "hash": ["other"]}))
    done = "- DDPGfD ends with a successful policy in 4 of 5 seeds on A / 2 of 3 seeds on B"
    assert _bullets(tmp_path, None)[-1] == done + "."
    wb.write_table("fig5_demos", pd.DataFrame({"task": ["A"], "seed": [0],
                                               "hash": ["literalours0"]}))
    assert _bullets(tmp_path, None)[-1] == done + "; its exploration data are Fig. 3's runs " \
        "of the same config hash (seed 0 on A)."


# ---- Fig. 5 over env steps ---------------------------------------------------------------------
def _steps_summary(tasks: dict[str, tuple[str, ...]]) -> pd.DataFrame:
    """A Fig. 5 summary with env-step AUCs: per task, its variants."""
    return pd.DataFrame([{"task": t, "variant": v, "auc_mean": 0.5, "auc_steps_mean": 0.25,
                          "horizon_env_steps": 12000} for t, vs in tasks.items() for v in vs])


def test_fig5_steps_bullet() -> None:
    """The env-steps line: empty without env steps or without a comparable task; a task
    lacking DDPGfD is left out, the next one kept."""
    assert report._fig5_steps_bullet(pd.DataFrame({"task": ["A"], "auc_mean": [0.1]})) == ""
    assert report._fig5_steps_bullet(_steps_summary({"A": ("scratch ou_0.2",)})) == ""
    text = report._fig5_steps_bullet(_steps_summary({"A": ("scratch ou_0.2",),
                                                     "B": ("scratch ou_0.2", "ddpgfd")}))
    assert text.endswith("success AUC on B over 12,000 steps DDPGfD 0.25 vs DDPG from scratch "
                         "0.25-0.25 (over episodes 0.50 vs 0.50-0.50).")


# ---- the robot's literal line ------------------------------------------------------------------
def test_robot_literal_bullet_lists_the_literal_verdicts() -> None:
    """The literal learner's robot line: its C11 verdicts only, joined by " / "."""
    key = "C11 (emulated, abort at {}) most seeds have both pegs in within 1200 steps"
    ctx = _ctx(verdicts=[_v(key.format("1.5 N = calibrated"), "not supported"),
                         _v(key.format("1.5 N = calibrated, literal equations"), "supported"),
                         _v(key.format("0.75 N, literal equations"), "inconclusive")])
    runs = _robot()
    text = report._robot_literal_bullet(ctx, runs[runs.learner_preset == "literal"])
    assert text == ("- On the paper's literal equations (4 seeds each): 0.0 successful episodes "
                    "at 0.75 N, 0.0 successful episodes at 1.5 N; C11 *inconclusive / "
                    "supported*.\n")


# ---- the figure index --------------------------------------------------------------------------
def test_provenance_lines() -> None:
    """The manifest's record as index lines: nothing recorded, no sweep, no commit."""
    assert report._provenance(None) == ["- provenance: not recorded in `manifest.json`"]
    assert report._provenance({"config_hashes": []}) == \
        ["- provenance: no commit recorded (no sweep behind it)"]
    assert report._provenance({"commit": "0123456789abcdef+dirty"}) == \
        ["- provenance: recorded by commit `0123456789ab+dirty` (no sweep behind it)"]
    assert report._provenance({"config_hashes": ["h1", "h2"], "commit": ""}) == [
        "- runs: 2 runs", "", "  <details><summary>config hashes (run directories "
        "<code>data/runs/&lt;kind&gt;-&lt;hash&gt;/</code>)</summary>", "", "  `h1` `h2`", "",
        "  </details>"]
    assert report._provenance({"config_hashes": ["h1"], "commit": "abc"})[0] == \
        "- runs: 1 run; recorded by commit `abc`"
    assert report._provenance({"config_hashes": ["h1"], "seeds": [0, 1, 2],
                               "runs_wall_s": 12345.6})[0] == \
        "- runs: 1 run, seeds 0-2, 12,346 core-seconds of runs"


def test_figure_index_without_a_manifest(tmp_path: Path) -> None:
    """No figure drawn and no manifest: every figure of the profile under "Not drawn yet",
    with its notebook, the text ending with a newline."""
    md = report.figure_index(Workbook.open("smoke", root=tmp_path))
    lines = md.split("\n")
    start = lines.index("## Not drawn yet")
    assert lines[start + 1] == ""
    assert lines[start + 2] == "- The three tasks (`tour_tasks`, notebook `00_tour`)"
    assert "bench_ddpg" not in md  # drawn for the default profile only
    assert md.endswith("\n- The pre-registered screening study (`screening`, notebook "
                       "`06_learner_health`)\n")


def test_figure_index_walks_the_whole_registry(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """A figure another profile draws does not stop the index; a file name with a dot in its
    stem is linked by its extension; a missing figure names its notebook."""
    fig = figures.FIGURES[0]
    other = dataclasses.replace(fig, stem="other", profiles=("default",))
    dotted = dataclasses.replace(fig, stem="tour.v2", title="Dotted")
    missing = dataclasses.replace(fig, stem="later", title="Later")
    monkeypatch.setattr(figures, "FIGURES", (other, dotted, missing))
    wb = Workbook.open("smoke", root=tmp_path)
    for f in dotted.files():
        (wb.paths.figures / f).write_bytes(b"x")
    md = report.figure_index(wb)
    assert "- files: [png](tour.v2.png) · [pdf](tour.v2.pdf)" in md
    assert f"- Later (`later`, notebook `{fig.notebook}`)" in md
    assert "other" not in md


# ---- the health tables -------------------------------------------------------------------------
def _reprobed(runs: pd.DataFrame, episodes: list[int], drop: str = "") -> pd.DataFrame:
    """``runs`` with health series probed at ``episodes`` (0-based), without ``drop``."""
    def series(dead: float, rng: float) -> str:
        s = json.loads(_series(episodes, dead, rng))
        s.pop(drop, None)
        return json.dumps(s)

    return runs.assign(health_series=[series(d, r) for d, r in
                                      zip(runs.health_dead_heads, runs.health_ucb_range,
                                          strict=True)])


def test_collapse_table_falls_back_to_every_probed_episode() -> None:
    """Runs that reach none of the default episodes: every probed episode is a row."""
    table = report.collapse_table(_reprobed(_screening_runs(), [2, 6]))
    assert list(table["episode"]) == [3, 7]
    assert list(table["dead heads (median)"]) == [3.0, 3.0]


def test_collapse_table_skips_unprobed_episodes_and_measures() -> None:
    """Asked-for episodes that were not probed are skipped (the later ones kept); a measure
    the series lack is NaN."""
    runs = _reprobed(_screening_runs(), [4, 9, 14, 19, 24, 29, 34, 39], drop="mean_range")
    table = report.collapse_table(runs, episodes=(20, 22, 40))
    assert list(table["episode"]) == [20, 40]
    assert table["max_a mean range (median)"].isna().all()
    assert list(table["UCB range (median)"]) == [0.001, 0.001]


def test_screening_markdown_cells() -> None:
    """The screening's markdown: an empty or ``{}`` point is "-", one seed gives no s.e."""
    runs = pd.DataFrame([
        {"task": "A", "method": "ours", "seed": 0, "point": p, "successes": s,
         "health_dead_heads": 0.0, "health_ucb_range": 2.0, "health_novelty_ratio": 1.5}
        for p, s in (("", 5), ("{}", 7), ('{"learner.tau": 0.01}', 6))])
    lines = report.screening_markdown(runs).splitlines()
    assert lines[4:7] == [
        "| ours | - | 1 | 5.0 | 0 | 2 | 1.5 | yes |",
        "| ours | - | 1 | 7.0 | 0 | 2 | 1.5 | yes |",
        "| ours | tau=0.01 | 1 | 6.0 | 0 | 2 | 1.5 | yes |"]
    assert lines[-1] == "| ours | - | healthy | 7 |"
