"""Fig. 3 per simulator version: the v1 sweeps a profile asks for, and the claims that put the
v1 rows first and tag the v0 rows with what the goal-steer control solves there."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from pegexplore import experiments as ex
from pegexplore.config import ConfigError, from_mapping
from pegexplore.report.claims_fig3 import control_rate, fig3_claims, v0_tag
from pegexplore.workbook.profiles import Profile, v1_episodes
from pegexplore.workbook.session import Workbook
from pegexplore.workbook.sweep_spec import expand


def _wb(**changes):
    wb = Workbook.open("smoke")
    return dataclasses.replace(wb, profile=dataclasses.replace(wb.profile, **changes))


def test_a_profile_without_v1_figures_has_no_v1_sweeps():
    assert ex.fig3_specs(_wb(v1_figures=[]), "v1") == []
    assert ex.run_fig3(_wb(v1_figures=[]), "v1").empty


def test_the_v1_sweeps_are_the_v0_sweeps_on_v1_with_their_own_names_and_episodes():
    wb = _wb(v1_figures=["fig3"], v1_episodes={"A": 9}, v1_base={"planner_max_evals": 7})
    v0, v1 = ex.fig3_specs(wb, "v0"), ex.fig3_specs(wb, "v1")
    assert [s.name.replace("fig3-", "fig3v1-", 1) for s in v0] == [s.name for s in v1]
    for a, b in zip(v0, v1, strict=True):
        assert b.base["env_version"] == "v1" and "env_version" not in a.base
        assert b.base["planner_max_evals"] == 7
        assert b.base["episodes"] == (9 if b.base["task"] == "A" else a.base["episodes"])
        assert (a.grid, a.seeds) == (b.grid, b.seeds)
    # a v1 config hashes apart from its v0 twin
    assert {c.hash() for s in v0 for c in expand(s)}.isdisjoint(
        {c.hash() for s in v1 for c in expand(s)})


def test_v1_episodes_default_to_the_profiles_episodes():
    p = from_mapping(Profile, {"episodes": {"A": 5, "B": 6}, "demo_episodes": {"A": 5, "B": 6},
                               "v1_episodes": {"B": 8}})
    assert (v1_episodes(p, "A"), v1_episodes(p, "B")) == (5, 8)


@pytest.mark.parametrize("changes, field", [
    ({"v1_figures": ["fig9"]}, "v1_figures"),
    ({"v1_episodes": {"A": 0}}, "v1_episodes"),
    ({"v1_episodes": {"C": 3}}, "v1_episodes"),
    ({"v1_base": {"env_version": "v0"}}, "v1_base"),
])
def test_bad_v1_profile_fields_are_refused(changes, field):
    with pytest.raises(ConfigError, match=field):
        from_mapping(Profile, changes)


def _rows(task: str, method: str, successes: list[int], episodes: int = 10) -> pd.DataFrame:
    return pd.DataFrame({
        "hash": [f"{task}{method}{i}" for i in range(len(successes))], "task": task,
        "method": method, "seed": range(len(successes)), "episodes": episodes,
        "successes": successes, "hole_focus": np.linspace(0.1, 0.2, len(successes)),
        "wall_s": 1.0, "sweep": f"fig3-{task}-{method}", "point": "{}",
        "learner_preset": "literal"})


def test_control_rate_pools_the_control_episodes_of_a_task():
    fig3 = pd.concat([_rows("A", "goal-steer", [2, 4]), _rows("A", "ours", [9, 9])])
    assert control_rate(fig3, "A") == pytest.approx(6 / 20)
    assert control_rate(fig3, "B") is None


def test_c1_compares_ours_with_the_goal_steer_control_and_tags_the_version():
    fig3 = pd.concat([_rows("A", "ours", [5, 6, 7, 8]), _rows("A", "qnet", [1, 2, 1, 2]),
                      _rows("A", "goal-steer", [3, 3, 3, 3])])
    verdicts = fig3_claims(fig3, version=" (v1 tasks)")
    claims = [v.claim for v in verdicts]
    assert "C1 task A (v1 tasks): ours > goal-steer (successful episodes)" in claims
    assert "C1 task A (v1 tasks): ours > qnet (successful episodes)" in claims
    # C12 compares with the paper's baselines only
    assert not any(c.startswith("C12") and "goal-steer" in c for c in claims)
    control = next(v for v in verdicts if "goal-steer" in v.claim)
    assert control.effect == pytest.approx(6.5 - 3.0)
    assert v0_tag(fig3, "A") == " (v0 tasks: steering to the goal solves 30% of A)"
    assert v0_tag(fig3, "B") == " (v0 tasks)"  # no control rows of B


def test_each_tasks_v0_rows_carry_that_tasks_control_rate():
    fig3 = pd.concat([_rows(t, m, v) for t in ("A", "B")
                      for m, v in (("ours", [5, 6, 7, 8]), ("qnet", [1, 2, 1, 2]))]
                     + [_rows("A", "goal-steer", [3, 3, 3, 3]),
                        _rows("B", "goal-steer", [1, 1, 1, 1])])
    claims = [v.claim for v in fig3_claims(fig3, version=lambda task: v0_tag(fig3, task))]
    assert "C1 task A (v0 tasks: steering to the goal solves 30% of A): ours > qnet " \
           "(successful episodes)" in claims
    assert "C1 task B (v0 tasks: steering to the goal solves 10% of B): ours > qnet " \
           "(successful episodes)" in claims


def test_pegexplore_partial_saves_the_v1_table_when_the_profile_runs_it():
    from pegexplore.experiments.partial import partial_tables

    assert "fig3_v1_runs" in partial_tables(_wb(v1_figures=["fig3"]))
    assert "fig3_v1_runs" not in partial_tables(_wb(v1_figures=[]))
