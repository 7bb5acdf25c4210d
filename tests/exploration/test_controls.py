"""The learner-free controls of Fig. 3 (goal-steer, random-waypoints): they run through the
exploration loop, build no learner, follow the right waypoints and are deterministic."""

from __future__ import annotations

import numpy as np
import pytest

from pegexplore.exploration.config import ExplorationConfig
from pegexplore.exploration.explorer import Explorer
from pegexplore.exploration.follower import PHASES
from pegexplore.methods import CONTROLS, METHOD_ORDER, METHODS, PAPER_METHODS
from pegexplore.seeding import spawn
from pegexplore.workbook.profiles import PROFILE_NAMES, load_profile

CONTROL_NAMES = ("goal-steer", "random-waypoints")


def _explorer(method: str, seed: int = 3, episodes: int = 3, **kw) -> Explorer:
    cfg = ExplorationConfig(task="A", method=method, seed=seed, episodes=episodes,
                            random_episodes=1, episode_steps=30, health_every=0, **kw)
    return Explorer(cfg)


def test_the_controls_are_listed_after_the_methods() -> None:
    assert CONTROLS == CONTROL_NAMES
    assert METHOD_ORDER[-2:] == CONTROL_NAMES
    assert not set(CONTROLS) & set(PAPER_METHODS)
    assert all(METHODS[m].network is None and METHODS[m].control for m in CONTROLS)
    assert not any(METHODS[m].control for m in METHOD_ORDER if m not in CONTROLS)


@pytest.mark.parametrize("name", PROFILE_NAMES)
def test_every_profile_runs_the_controls_in_fig3(name: str) -> None:
    assert set(CONTROLS) <= set(load_profile(name).methods)


@pytest.mark.parametrize("method", CONTROL_NAMES)
def test_a_control_runs_without_a_learner(method: str) -> None:
    ex = _explorer(method)
    assert ex.learner is None
    logs = [ex.run_episode() for _ in range(3)]
    first, later = logs[0], logs[1:]
    assert first.summary["random_episode"]
    for log in later:
        phases = set(log.steps["phase"].tolist())
        assert PHASES["steer"] in phases
        assert log.plan is None  # no planner: nothing for waypoints.npz
        assert log.timing["update_s"] == 0.0 and log.timing["plan_s"] == 0.0


def test_goal_steer_steers_to_the_goal_first() -> None:
    ex = _explorer("goal-steer")
    np.testing.assert_array_equal(ex.control_waypoints(), ex.goal[None, :])
    ex.run_episode()
    log = ex.run_episode()
    steer = log.steps["phase"] == PHASES["steer"]
    assert steer[0]  # the first step of a control episode steers
    # every steering step heads for the goal: its action is parallel to goal - state
    obs, act = log.steps["obs"][steer].astype(np.float64), log.steps["action"][steer]
    d = (ex.goal - obs) / ex.max_offset
    cos = np.sum(d * act, axis=1) / (np.linalg.norm(d, axis=1) * np.linalg.norm(act, axis=1))
    np.testing.assert_allclose(cos, 1.0, rtol=1e-5)
    assert set(log.steps["waypoint"][steer].tolist()) == {0}


def test_random_waypoints_draws_h_uniform_waypoints_from_the_planner_stream() -> None:
    ex = _explorer("random-waypoints", seed=11)
    rng = spawn(11, "planner")
    for _ in range(2):
        np.testing.assert_array_equal(ex.control_waypoints(), rng.uniform(-1, 1, (5, 3)))
    ex = _explorer("random-waypoints", seed=11)
    ex.run_episode()  # the random episode draws no waypoints
    log = ex.run_episode()
    first = spawn(11, "planner").uniform(-1, 1, (5, 3))
    steer = log.steps["phase"] == PHASES["steer"]
    wp0 = log.steps["waypoint"] == 0
    obs, act = log.steps["obs"][steer & wp0], log.steps["action"][steer & wp0]
    d = (first[0] - obs.astype(np.float64)) / ex.max_offset
    cos = np.sum(d * act, axis=1) / (np.linalg.norm(d, axis=1) * np.linalg.norm(act, axis=1))
    np.testing.assert_allclose(cos, 1.0, rtol=1e-5)


@pytest.mark.parametrize("method", CONTROL_NAMES)
def test_a_control_is_deterministic_under_its_seed(method: str) -> None:
    def run(seed: int) -> dict[str, np.ndarray]:
        ex = _explorer(method, seed=seed)
        logs = [ex.run_episode() for _ in range(3)]
        return {k: np.concatenate([log.steps[k] for log in logs]) for k in ("obs", "action")}

    a, b, c = run(5), run(5), run(6)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert not np.array_equal(a["action"], c["action"])


def test_a_control_takes_random_actions_where_a_learner_would_be_asked() -> None:
    ex = _explorer("goal-steer", seed=2)
    first = len(ex.run_episode().steps["step"])  # the random episode's draws come first
    log = ex.run_episode()
    asked = np.isin(log.steps["phase"], [PHASES["argmax"], PHASES["greedy"]])
    assert asked.any()  # the goal was reached or dropped within 30 steps
    # those actions are the random-actions stream's draws, in order, after the random episode's
    rng = spawn(2, "random-actions")
    expected = rng.uniform(-1, 1, (first + 200, 3))[first:]
    random_phases = np.isin(log.steps["phase"], [PHASES["argmax"], PHASES["greedy"],
                                                 PHASES["random_step"]])
    got = log.steps["action"][random_phases]
    np.testing.assert_array_equal(got, expected[:len(got)].astype(np.float32))
