"""The Powell planner over waypoints (Sec. IV)."""

from __future__ import annotations

import numpy as np
import pytest

from pegexplore.planner import plan_waypoints, ucb_objective


def bumpy(w: np.ndarray) -> float:
    """A multi-modal objective whose best point lies outside the box in x."""
    return float(np.sum(np.sin(3 * w[:, 1]) * np.cos(2 * w[:, 2]) + 0.5 * w[:, 0]))


def test_planner_improves_its_start_and_respects_bounds() -> None:
    for seed in range(10):
        plan = plan_waypoints(bumpy, 5, 3, np.random.default_rng(seed), max_evals=400)
        assert plan.waypoints.shape == plan.start.shape == (5, 3)
        assert plan.objective >= plan.objective_start
        assert plan.objective > plan.objective_start + 0.5  # a random start is far from best
        assert np.all(plan.waypoints >= -1) and np.all(plan.waypoints <= 1)
        assert plan.objective == pytest.approx(bumpy(plan.waypoints))
        assert plan.objective_start == pytest.approx(bumpy(plan.start))
        # the optimum in x is on the bound x = 1 (up to the line searches' xtol, 0.01)
        assert np.allclose(plan.waypoints[:, 0], 1.0, atol=0.02)


def test_planner_never_exceeds_its_budget() -> None:
    calls = []

    def objective(w: np.ndarray) -> float:
        calls.append(w.copy())
        assert np.all(np.abs(w) <= 1)
        return bumpy(w)

    for budget in (1, 7, 60):
        calls.clear()
        plan = plan_waypoints(objective, 5, 3, np.random.default_rng(0), max_evals=budget)
        assert len(calls) == plan.n_evals <= budget
        assert np.array_equal(calls[0], plan.start)


def test_planner_is_deterministic_given_its_generator() -> None:
    a = plan_waypoints(bumpy, 5, 3, np.random.default_rng(7), max_evals=100)
    b = plan_waypoints(bumpy, 5, 3, np.random.default_rng(7), max_evals=100)
    c = plan_waypoints(bumpy, 5, 3, np.random.default_rng(8), max_evals=100)
    assert np.array_equal(a.waypoints, b.waypoints) and a.objective == b.objective
    assert not np.array_equal(a.start, c.start)


class CountingLearner:
    """max_ucb over a fixed action set: records every call."""

    def __init__(self) -> None:
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []

    def max_ucb(self, states: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
        assert actions is not None
        self.calls.append((states.copy(), actions))
        ucb = -((states[:, None, :] - actions[None, :, :]) ** 2).sum(-1)  # (N, n_samples)
        return ucb.max(axis=1)


def test_ucb_objective_is_one_batched_call_per_evaluation() -> None:
    learner = CountingLearner()
    actions = np.random.default_rng(0).uniform(-1, 1, (100, 3))
    objective = ucb_objective(learner, actions)
    plan = plan_waypoints(objective, 5, 3, np.random.default_rng(1), max_evals=150)
    assert len(learner.calls) == plan.n_evals
    for states, acts in learner.calls:
        assert states.shape == (5, 3) and acts.shape == (100, 3)
        assert np.array_equal(acts, actions.astype(np.float32))  # the same set every call
    assert plan.objective > plan.objective_start


def test_planner_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError):
        plan_waypoints(bumpy, 0, 3, np.random.default_rng(0), max_evals=10)
    with pytest.raises(ValueError):
        plan_waypoints(bumpy, 5, 3, np.random.default_rng(0), max_evals=0)
