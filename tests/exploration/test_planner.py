"""The Powell planner over waypoints (Sec. IV)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from float32 import EPS32
from pegexplore.config import from_mapping
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.exploration.explorer import Explorer
from pegexplore.exploration.planner import plan_waypoints, ucb_objective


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


PEAK = np.array([0.3, -0.5, 0.2])


class LandscapeLearner:
    """A known UCB landscape: ``UCB(s, a) = -||s - PEAK||^2 - 0.1 ||a - s||^2``, so
    ``max_a UCB(s, a)`` is largest at ``s = PEAK`` (the best waypoint set puts every
    waypoint there)."""

    def max_ucb(self, states: np.ndarray, actions: np.ndarray | None = None) -> np.ndarray:
        assert actions is not None
        s = np.asarray(states, np.float64)
        a = np.asarray(actions, np.float64)
        ucb = -((s - PEAK) ** 2).sum(-1)[:, None] - 0.1 * ((a[None] - s[:, None]) ** 2).sum(-1)
        return ucb.max(axis=1)


def true_objective(waypoints: np.ndarray, actions: np.ndarray) -> float:
    """J computed here: the sum over waypoints of max_a UCB."""
    return float(np.sum(LandscapeLearner().max_ucb(waypoints, actions)))


def float32_inputs_bound(n_waypoints: int) -> float:
    """How far J moves when ``ucb_objective`` rounds waypoints and actions (in ``[-1, 1]``) to
    float32 (at most ``eps32 / 2`` each): a squared difference ``d^2`` (``|d| <= 2``) moves by
    ``2 |d| delta_d``, so per waypoint ``3 x 4 x eps32 / 2`` for ``||s - PEAK||^2`` and
    ``0.1 x 3 x 4 x eps32`` for ``0.1 ||a - s||^2``: under 8 eps32 (the max over actions is
    1-Lipschitz, the float64 sums exact to far less)."""
    return 8 * EPS32 * n_waypoints


@given(seed=st.integers(0, 2**16), h=st.integers(1, 6), n_actions=st.integers(1, 50))
def test_ucb_objective_is_the_sum_of_max_ucb_over_waypoints(seed, h, n_actions) -> None:
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (n_actions, 3))
    waypoints = rng.uniform(-1, 1, (h, 3))
    objective = ucb_objective(LandscapeLearner(), actions)
    want, tol = true_objective(waypoints, actions), float32_inputs_bound(h)
    assert objective(waypoints) == pytest.approx(want, rel=0, abs=tol)


def random_sets_best(actions: np.ndarray, seed: int, n: int = 200) -> float:
    rng = np.random.default_rng(seed)
    return max(true_objective(rng.uniform(-1, 1, (5, 3)), actions) for _ in range(n))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_plan_beats_random_waypoint_sets_on_a_known_landscape(seed: int) -> None:
    actions = np.random.default_rng(100 + seed).uniform(-1, 1, (100, 3))
    plan = plan_waypoints(ucb_objective(LandscapeLearner(), actions), 5, 3,
                          np.random.default_rng(seed), max_evals=150)
    score = true_objective(plan.waypoints, actions)
    assert plan.objective == pytest.approx(score, rel=0, abs=float32_inputs_bound(5))
    assert score >= random_sets_best(actions, seed)
    assert np.allclose(plan.waypoints, PEAK, atol=0.1)


def test_the_explorers_plan_maximises_the_learners_ucb() -> None:
    """Explorer.plan (the planned episodes' planner) wired to a known landscape."""
    cfg = from_mapping(ExplorationConfig, {"task": "A", "seed": 1, "method": "ours",
                                           "planner_max_evals": 150,
                                           "learner": {"n_heads": 3, "hidden": 16}})
    ex = Explorer(cfg)
    try:
        ex.learner = LandscapeLearner()
        plan = ex.plan()
    finally:
        ex.close()
    grid = np.stack(np.meshgrid(*[np.linspace(-1, 1, 5)] * 3), -1).reshape(-1, 3)
    score = true_objective(plan.waypoints, grid)  # any action set: the max is at a = s
    assert score >= random_sets_best(grid, 0)
    assert np.allclose(plan.waypoints, PEAK, atol=0.1)


@pytest.mark.parametrize("args", [(0, 3, 10), (5, 0, 10), (5, 3, 0)])
def test_each_bad_argument_is_rejected_with_the_message(args) -> None:
    n, dim, budget = args
    with pytest.raises(ValueError, match=r"^n_waypoints, dim and max_evals must be positive$"):
        plan_waypoints(bumpy, n, dim, np.random.default_rng(0), max_evals=budget)


def test_one_waypoint_in_one_dimension_is_a_plan() -> None:
    plan = plan_waypoints(lambda w: -float((w[0, 0] - 0.5) ** 2), 1, 1,
                          np.random.default_rng(0), max_evals=50)
    assert plan.waypoints.shape == (1, 1) and plan.waypoints[0, 0] == pytest.approx(0.5, abs=0.02)


def test_a_flat_objective_keeps_the_start() -> None:
    """Ties keep the first best point (the start): no drift on a plateau."""
    plan = plan_waypoints(lambda w: 0.0, 5, 3, np.random.default_rng(0), max_evals=60)
    assert np.array_equal(plan.waypoints, plan.start)


@pytest.mark.parametrize("tolerances", [{}, {"xtol": 0.3, "ftol": 0.2}])
def test_the_plan_is_powells_over_the_box(tolerances) -> None:
    """Same start, bounds, budget and tolerances as a direct scipy Powell run (defaults
    xtol 1e-2, ftol 1e-4): the same evaluations and the same optimum."""
    from scipy.optimize import minimize

    plan = plan_waypoints(bumpy, 5, 3, np.random.default_rng(3), max_evals=300, **tolerances)
    x0 = np.random.default_rng(3).uniform(-1.0, 1.0, 15)
    seen: list[float] = []

    def negative(x: np.ndarray) -> float:
        seen.append(bumpy(x.reshape(5, 3)))
        return -seen[-1]

    res = minimize(negative, x0, method="Powell", bounds=[(-1.0, 1.0)] * 15,
                   options={"maxfev": 300, "xtol": tolerances.get("xtol", 1e-2),
                            "ftol": tolerances.get("ftol", 1e-4)})
    assert plan.n_evals == res.nfev
    assert plan.objective == pytest.approx(max(seen))  # the best point Powell evaluated


def test_ucb_objective_passes_float32_states_and_sums_in_float64() -> None:
    class Float32Learner:
        def max_ucb(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
            assert states.dtype == np.float32 and actions.dtype == np.float32
            return np.array([1e8, 1.0, -1e8], np.float32)  # float32 sum: 0

    objective = ucb_objective(Float32Learner(), np.zeros((4, 3)))
    assert objective(np.zeros((3, 3))) == 1.0
