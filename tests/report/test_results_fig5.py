"""The results' Fig. 5 block (:mod:`pegexplore.report.results_fig5`): its table and bullets from
small hand-made tables whose markdown lines are stated exactly (the text is the product)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd
from test_context import _ctx, _v

from pegexplore.report.results_fig5 import fig5_bullets, fig5_steps_bullet, fig5_table
from pegexplore.workbook.session import Workbook
from test_later_figures_per_learner import _run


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
    return fig5_bullets(ctx).splitlines()


def _steps_summary(tasks: dict[str, tuple[str, ...]]) -> pd.DataFrame:
    """A Fig. 5 summary with env-step AUCs: per task, its variants."""
    return pd.DataFrame([{"task": t, "variant": v, "auc_mean": 0.5, "auc_steps_mean": 0.25,
                          "horizon_env_steps": 12000} for t, vs in tasks.items() for v in vs])


def test_fig5_table_of_one_learner(tmp_path: Path) -> None:
    """One learner: no "learner's data" tags; a variant missing on a task gets "-" there;
    DDPGfD bold; seeds at a final success rate of exactly 0.5 count as succeeding; the
    behaviour-cloning note only below 0.5; DDPGfD's own offsets."""
    ctx = _ctx(Workbook.open("smoke", root=tmp_path), fig5=_fig5_literal())
    lines = fig5_table(ctx).splitlines()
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
    assert fig5_table(ctx).splitlines()[2:] == [
        "| variant | task A, over 100 episodes | policies succeeding at the end (A) |",
        "|---|---|---|",
        "| DDPGfD on our exploration data | **0.60 +- 0.00** | 2 of 2 |"]


def test_fig5_table_adds_the_literal_learners_rows_with_their_horizon(tmp_path: Path) -> None:
    """Two learners: the literal learner's data-driven rows follow, tagged, not bold, with
    their own horizon where it differs (not on behaviour cloning, which has no AUC)."""
    ctx = _ctx(Workbook.open("smoke", root=tmp_path), fig5=_fig5_two_learners())
    assert fig5_table(ctx).splitlines()[4:] == [
        "| DDPG from scratch, normal 0.2 | 0.10 +- 0.00 | 2 of 2 |",
        "| DDPGfD on our exploration data (selected learner's data) | **0.70 +- 0.00** | "
        "2 of 2 |",
        "| behaviour cloning on the data (selected learner's data) | - | 0 of 2 |",
        "| DDPGfD on our exploration data (literal learner's data) | 0.38 +- 0.00 (over 80) | "
        "2 of 2 |",
        "| behaviour cloning on the data (literal learner's data) | - | 0 of 2 |"]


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


def test_fig5_steps_bullet() -> None:
    """The env-steps line: empty without env steps or without a comparable task; a task
    lacking DDPGfD is left out, the next one kept."""
    assert fig5_steps_bullet(pd.DataFrame({"task": ["A"], "auc_mean": [0.1]})) == ""
    assert fig5_steps_bullet(_steps_summary({"A": ("scratch ou_0.2",)})) == ""
    text = fig5_steps_bullet(_steps_summary({"A": ("scratch ou_0.2",),
                                                     "B": ("scratch ou_0.2", "ddpgfd")}))
    assert text.endswith("success AUC on B over 12,000 steps DDPGfD 0.25 vs DDPG from scratch "
                         "0.25-0.25 (over episodes 0.50 vs 0.50-0.50).")
