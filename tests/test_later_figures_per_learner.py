"""The later figures per learner preset, from hand-made tables: the sweeps' preset suffix,
Fig. 5 and the emulated robot drawn from the selected learner's rows with the literal ones
beside them, the robot's C11 per learner, and the notebooks' tables keeping the learners apart
(their claims per learner: ``tests/report/test_claims_later.py``)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pegexplore import experiments as ex
from pegexplore.report.claims_later import robot_abort_claims


def _sel_fig3(seeds: int = 4) -> pd.DataFrame:
    """ours on task A: literal 10 + seed successes, selected 30 + seed."""
    rows = []
    for preset, base in (("literal", 10), ("selected", 30)):
        for seed in range(seeds):
            s = base + seed
            rows.append({"hash": f"{preset[0]}{seed}", "task": "A", "method": "ours",
                         "seed": seed, "learner_preset": preset, "point": "{}",
                         "sweep": "fig3-A-ours" + ("-selected" if preset == "selected" else ""),
                         "successes": s, "hole_focus": 0.1, "wall_s": 1.0,
                         "success": "1" * s + "0" * (50 - s)})
    return pd.DataFrame(rows)


def _design(selected: bool = True) -> pd.DataFrame:
    """C9 loses 5 (literal) / 12 (selected) episodes; C10 changes nothing / gains 1."""
    rows = []
    for preset, c9, c10 in (("literal", 5, 10), ("selected", 18, 31)):
        if preset == "selected" and not selected:
            continue
        sfx = "-selected" if preset == "selected" else ""
        for name, base in (("c9-bhat-same", c9), ("c10-samples-300", c10)):
            for seed in range(4):
                rows.append({"hash": f"{name}{sfx}{seed}", "sweep": f"{name}{sfx}",
                             "seed": seed, "task": "A", "method": "ours",
                             "successes": base + seed, "learner_preset": preset})
    return pd.DataFrame(rows)


def _run(task: str, variant: str, seed: int, preset: str, first: int,
         offset: int = 0) -> dict:
    """A DDPG run evaluated every 10 episodes up to 100 whose policy succeeds from episode
    ``first`` on (never if ``first`` > 100)."""
    episodes = list(range(10, 101, 10))
    success = "".join("1" if e >= first else "0" for e in episodes)
    return {"hash": f"{task}{variant}{seed}{preset}", "task": task, "variant": variant,
            "seed": seed, "learner_preset": preset, "offset_episodes": offset,
            "eval_episode": " ".join(map(str, episodes)), "eval_success": success,
            "final_success_rate": 1.0 if success.endswith("1") else 0.0,
            "sweep": f"fig5-{task}-{variant.replace(' ', '-', 1)}"
                     + ("-selected" if preset == "selected" else "")}


def _sel_fig5() -> pd.DataFrame:
    """Both tasks: DDPG from scratch succeeds from episode 90; DDPGfD on the literal data
    from 60, on the selected data from 30 (offset 20 episodes each); behaviour cloning
    fails."""
    rows = []
    for task in ("A", "B"):
        for seed in range(5):
            rows.append(_run(task, "scratch normal_0.2", seed, "literal", 90 + seed))
            for preset, first in (("literal", 60), ("selected", 30)):
                rows.append(_run(task, "ddpgfd", seed, preset, first, offset=0))
                rows.append(_run(task, "ddpgfd no-success", seed, preset, first + 20))
                rows.append({**_run(task, "bc", seed, preset, 999), "eval_episode": "0",
                             "eval_success": "0", "final_success_rate": 0.0})
    return pd.DataFrame(rows)


def _robot(closest: bool = True) -> pd.DataFrame:
    """Per preset and abort scale, 4 seeds; the selected learner's seeds all insert both pegs
    within 1,200 steps at the calibrated guard, the literal ones never."""
    rows = []
    for preset in ("literal", "selected"):
        for scale in (0.5, 1.0):
            for seed in range(4):
                first = 500 + seed if preset == "selected" and scale == 1.0 else -1
                near = " ".join(f"{v:.2f}" for v in np.linspace(30, 5 + seed, 6))
                rows.append({"hash": f"r{preset}{scale}{seed}", "seed": seed,
                             "sweep": f"robot-abort-x{scale:g}"
                             + ("-selected" if preset == "selected" else ""),
                             "learner_preset": preset, "abort_scale": scale,
                             "force_threshold_n": 1.5 * scale,
                             "torque_threshold_nm": 0.1 * scale, "episodes": 6,
                             "successes": 1 if first > 0 else 0,
                             "success": "000001" if first > 0 else "000000",
                             "first_success_step": first, "steps": 2000,
                             "aborted_actions": 100, **({"closest_mm": near} if closest
                                                        else {})})
    return pd.DataFrame(rows)


def test_split_preset_undoes_the_suffix_of_every_later_figures_sweep() -> None:
    assert ex.split_preset("fig5-A-ddpgfd-no-success-selected") == \
        ("fig5-A-ddpgfd-no-success", "selected")
    assert ex.split_preset("robot-abort-x0.5") == ("robot-abort-x0.5", "literal")
    assert ex.split_preset("c10-samples-300-selected") == ("c10-samples-300", "selected")


def test_fig5_draws_the_selected_learners_data_with_the_literal_ddpgfd_beside() -> None:
    fig5 = _sel_fig5()
    demos = pd.DataFrame([{"task": t, "demo_episodes": 20, "learner_preset": p}
                          for t in ("A", "B") for p in ("literal", "selected")])
    fig = ex.plot_fig5(fig5, demos)
    labels = {line.get_label() for ax in fig.axes for line in ax.get_lines()}
    assert any(lb.endswith("literal learner's data") for lb in labels)
    titles = [sf._suptitle.get_text() for sf in fig.subfigs]
    assert all("selected learner" in t for t in titles)
    lit_only = fig5[fig5.learner_preset == "literal"]
    fig = ex.plot_fig5(lit_only, demos[demos.learner_preset == "literal"])
    labels = {line.get_label() for ax in fig.axes for line in ax.get_lines()}
    assert not any(lb.endswith("literal learner's data") for lb in labels)


@pytest.mark.parametrize("literal_steps", [True, False])
def test_fig5_env_steps_panel_needs_the_env_steps_of_every_variant_it_compares(
        literal_steps) -> None:
    """The env-steps panel compares every variant of the leading learner's view; the literal
    learner's DDPGfD is a reference line, left out (and said so) when its rows predate the
    env steps; with a scratch row lacking them there is no panel but a note."""
    import matplotlib.pyplot as plt

    fig5 = _sel_fig5()
    steps = fig5.eval_episode.map(lambda e: " ".join(str(100 * int(x)) for x in e.split()))
    fig5 = fig5.assign(eval_env_steps=steps, offset_env_steps=0)
    if not literal_steps:
        lit = (fig5.learner_preset == "literal") & fig5.variant.map(ex.uses_demos)
        fig5.loc[lit, "eval_env_steps"] = np.nan
    demos = pd.DataFrame([{"task": t, "demo_episodes": 20, "learner_preset": p}
                          for t in ("A", "B") for p in ("literal", "selected")])
    fig = ex.plot_fig5(fig5, demos)
    try:
        env = [ax for ax in fig.axes if ax.get_title().startswith("every variant against env")]
        assert len(env) == 2
        labels = {ln.get_label() for ln in env[0].get_lines()}
        assert any("literal learner's data" in lb for lb in labels) == literal_steps
        assert ("predate env steps" in env[0].get_title()) != literal_steps
    finally:
        plt.close(fig)
    fig5.loc[fig5.variant.str.startswith("scratch") & (fig5.seed == 0), "eval_env_steps"] = \
        np.nan
    fig = ex.plot_fig5(fig5, demos)
    try:
        assert not any(ax.get_title().startswith("every variant against env")
                       for ax in fig.axes)
        assert sum(ax.get_title() == "env steps" for ax in fig.axes) == 2
    finally:
        plt.close(fig)


def test_robot_claims_per_learner_and_the_closest_approach_panel() -> None:
    runs = _robot()
    claims = {v.claim: v for v in robot_abort_claims(runs)}
    sel = claims["C11 (emulated, abort at 1.5 N = calibrated) most seeds have both pegs in "
                 "within 1200 steps (share of seeds)"]
    lit = claims["C11 (emulated, abort at 1.5 N = calibrated, literal equations) most seeds "
                 "have both pegs in within 1200 steps (share of seeds)"]
    assert sel.effect == pytest.approx(1.0) and lit.effect == pytest.approx(0.0)
    near = ex.closest_curves(runs)
    assert near.shape == (16, 6) and near[3, -1] == pytest.approx(8.0)
    fig = ex.plot_robot_abort(runs)
    assert len(fig.axes) == 4
    ax_near = fig.axes[3]
    medians = [line for line in ax_near.get_lines() if "n=4" in str(line.get_label())]
    assert len(medians) == 4  # 2 presets x 2 thresholds
    assert {line.get_linestyle() for line in medians} == {"-", "--"}
    fig = ex.plot_robot_abort(_robot(closest=False))  # a table from before closest_mm
    assert not fig.axes[3].get_lines()


def test_closest_curves_pads_runs_of_different_lengths_with_nan() -> None:
    near = ex.closest_curves(pd.DataFrame({"closest_mm": ["3 2 1", "4", None]}))
    assert near.shape == (3, 3)
    assert np.isnan(near[1, 1:]).all() and np.isnan(near[2]).all()
    assert near[0].tolist() == [3.0, 2.0, 1.0]


def test_the_notebooks_tables_keep_the_learners_apart() -> None:
    """What notebooks 01, 03 and 04 display: one block per learner, never pooled."""
    design = ex.design_ablation_table(_sel_fig3(), _design())
    assert design.loc[("selected", "c9-bhat-same"), "mean"] == pytest.approx(19.5)
    assert design.loc[("literal", "c9-bhat-same"), "mean"] == pytest.approx(6.5)
    assert list(ex.design_ablation_table(_sel_fig3(), _design(selected=False)).index) == \
        ["ours (bhat != b, 100 actions)", "c9-bhat-same", "c10-samples-300"]
    summary = ex.fig5_summary(_sel_fig5())
    fd = summary[summary.variant == "ddpgfd"].set_index(["task", "learner_preset"])
    assert fd.loc[("A", "selected"), "auc_mean"] > fd.loc[("A", "literal"), "auc_mean"]
    assert (summary.variant == "scratch normal_0.2").sum() == 2  # once per task
    robot = ex.robot_abort_table(_robot())
    assert list(robot.learner) == ["selected", "selected", "literal", "literal"]
    assert robot.iloc[1]["share with both pegs in by 1200 steps"] == 1.0
    assert robot.iloc[3]["share with both pegs in by 1200 steps"] == 0.0


def test_a_profile_running_fig5_on_the_selected_learner_needs_every_task() -> None:
    from pegexplore.config import ConfigError
    from pegexplore.workbook.profiles import load_profile

    base = load_profile("default")
    with pytest.raises(ConfigError, match="selected_tasks"):
        base.replace(selected_tasks=["A"]).check()
    base.replace(selected_tasks=["A"], selected_figures=["fig3", "fig4"]).check()
