"""Learner health: each measure on hand-built networks and data, health.csv in a
run directory, health as pure observation, and the failures the two remedies address."""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import torch

from pegexplore.config import from_mapping
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.exploration.health import (
    CLOSE,
    FAR,
    HEALTH_COLUMNS,
    PROBE_STATES,
    HealthMonitor,
    dead_heads,
    discounted_returns,
    grid_stats,
    health_summary,
    nearest_distance,
    novelty_ratio,
    read_series,
    value_fit,
)
from pegexplore.exploration.planner import Plan
from pegexplore.exploration.runner import run_exploration
from pegexplore.learner.agent import Learner
from pegexplore.learner.config import LearnerConfig
from pegexplore.learner.networks import AdvantageEnsemble

torch.set_num_threads(1)

TINY: dict[str, Any] = {
    "task": "A", "method": "ours", "seed": 5, "episodes": 4, "random_episodes": 2,
    "episode_steps": 30, "planner_max_evals": 30,
    "learner": {"n_heads": 3, "hidden": 16, "n_samples": 20, "act_samples": 20},
}


def tiny(**changes: Any) -> ExplorationConfig:
    return from_mapping(ExplorationConfig, {**TINY, **changes})


# ---- the measures on hand-built grids ----------------------------------------------------------
def test_dead_heads_counts_heads_forced_into_the_zero_region() -> None:
    net = AdvantageEnsemble(3, 3, 4, 8, generator=torch.Generator().manual_seed(0))
    s, a = torch.rand(50, 3) * 2 - 1, torch.rand(20, 3) * 2 - 1
    last = net.head_mlp.layers[-1]
    with torch.no_grad():
        assert dead_heads(net.grid(s, a, cache=False)) == 0
        last.weight[:2].zero_()
        last.bias[:2].fill_(-5.0)  # pre-activation -5 everywhere: -ReLU gives exactly 0
        assert dead_heads(net.grid(s, a, cache=False)) == 2
        last.weight.zero_()
        last.bias.fill_(-5.0)
        assert dead_heads(net.grid(s, a, cache=False)) == 4


def test_dead_heads_threshold_is_95_percent() -> None:
    grid = -torch.ones(2, 10, 10)
    grid[0].view(-1)[:95] = 0.0  # 95 of 100 outputs exactly zero: dead
    grid[1].view(-1)[:94] = 0.0  # 94: alive
    assert dead_heads(grid) == 1


def test_grid_stats_known_spread() -> None:
    # two heads mean m(s, a) +- d(s, a): variance d^2, UCB m + kappa d^2
    m = torch.tensor([[0.0, -1.0, -2.0], [-3.0, -3.0, -3.0]])
    d = torch.tensor([[0.1, 1.0, 0.0], [0.0, 0.5, 2.0]])
    stats = grid_stats(torch.stack([m + d, m - d]), 2.0, "var")
    # state 0: UCB = 0.02, 1.0, -2 -> argmax 1, bonus 2; state 1: -3, -2.5, 5 -> argmax 2, bonus 8
    np.testing.assert_allclose(stats["bonus"], [2.0, 8.0], rtol=1e-6)
    np.testing.assert_allclose(stats["max_ucb"], [1.0, 5.0], rtol=1e-6)
    np.testing.assert_allclose(stats["max_mean"], [0.0, -3.0], rtol=1e-6)
    std = grid_stats(torch.stack([m + d, m - d]), 2.0, "std")
    np.testing.assert_allclose(std["bonus"], [2.0, 4.0], rtol=1e-6)


def test_novelty_ratio_far_over_close_and_empty_sets() -> None:
    nearest = np.array([0.0, 0.01, 0.5, 0.9, 0.1])
    bonus = np.array([1.0, 1.0, 3.0, 3.0, 100.0])  # the middle state (0.1) counts in neither
    assert novelty_ratio(bonus, nearest) == (3.0, 2, 2)
    assert novelty_ratio(bonus[::-1], nearest[::-1])[0] == pytest.approx(3.0)
    assert novelty_ratio(1.0 / bonus, nearest)[0] == pytest.approx(1 / 3)
    assert math.isnan(novelty_ratio(bonus[:2], nearest[:2])[0])  # no far state
    assert math.isnan(novelty_ratio(np.zeros(5), nearest)[0])  # zero spread near the data


def test_nearest_distance() -> None:
    d = nearest_distance(np.array([[0.0, 0.0], [3.0, 4.0]]), np.array([[0.0, 0.0], [0.0, 4.0]]))
    np.testing.assert_allclose(d, [0.0, 3.0])
    assert np.isinf(nearest_distance(np.zeros((2, 2)), np.zeros((0, 2)))).all()


def test_discounted_returns_restart_at_episode_boundaries() -> None:
    g = discounted_returns(np.array([1.0, 1.0, 1.0, 2.0, 2.0]), np.array([0, 0, 0, 1, 1]), 0.5)
    np.testing.assert_allclose(g, [1.75, 1.5, 1.0, 3.0, 2.0])


def test_value_fit() -> None:
    bias, corr = value_fit(np.array([1.0, 2.0, 3.0]), np.array([0.0, 2.0, 4.0]))
    assert bias == pytest.approx(0.0) and corr == pytest.approx(1.0)
    assert math.isnan(value_fit(np.ones(3), np.arange(3.0))[1])
    assert all(math.isnan(x) for x in value_fit(np.zeros(0), np.zeros(0)))


# ---- the monitor on a hand-built ensemble ------------------------------------------------------
class DistanceNet:
    """Two heads at mean 0 +- ``c(|s|)`` (the data sit at the origin): uncertain away from the
    data for ``c(r) = 0.1 + r``, the reverse for ``c(r) = 1 / (1 + 10 r)``."""

    def __init__(self, away: bool):
        self.away = away

    def grid(self, s: torch.Tensor, a: torch.Tensor, cache: bool = True) -> torch.Tensor:
        r = s.norm(dim=1, keepdim=True).expand(-1, a.shape[0])
        d = 0.1 + r if self.away else 1.0 / (1.0 + 10.0 * r)
        return torch.stack([d, -d])


class FakeLearner:
    def __init__(self, away: bool):
        self.cfg = LearnerConfig(network="q")
        self.net = DistanceNet(away)

    def max_ucb(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        return np.asarray(states, np.float64).sum(1)  # J = sum of the waypoints' coordinates


def _episode(index: int, n: int = 20) -> dict[str, np.ndarray]:
    obs = np.zeros((n, 3), np.float32)  # every visited state at the origin
    return {"obs": obs, "next_obs": obs, "reward": -np.ones(n, np.float32),
            "episode": np.full(n, index, np.int32)}


@pytest.mark.parametrize("away", [True, False])
def test_monitor_novelty_ratio_follows_where_the_ensemble_is_uncertain(away: bool) -> None:
    mon = HealthMonitor(FakeLearner(away), 0, 3, 3, np.ones(3), every=2)
    assert mon.end_episode(0, _episode(0)) is None
    row = mon.end_episode(1, _episode(1))
    assert row is not None and set(row) == set(HEALTH_COLUMNS)
    assert row["episode"] == 1 and row["steps"] == 40 and row["dead_heads"] == 0
    assert (row["novelty_ratio"] > 1) if away else (row["novelty_ratio"] < 1)
    # the data states (at the origin) are close, most uniform states are far
    assert row["n_close"] >= 100 and row["n_far"] > PROBE_STATES // 2
    assert FAR > CLOSE
    assert row["ucb_range"] > 0 and row["mean_range"] == 0.0
    assert math.isnan(row["plan_vs_random"])  # no plan in the window


def test_monitor_plan_against_random_sets() -> None:
    mon = HealthMonitor(FakeLearner(True), 0, 3, 3, np.zeros(3), every=1)
    wp = np.array([[1.0, 1.0, 1.0], [0.3, 0.0, 0.4], [1.0, 0.0, 1.0]])
    mon.on_plan(Plan(wp, wp, 0.0, 15.0, 1), np.zeros((4, 3)))
    row = mon.end_episode(0, _episode(0))
    assert row is not None
    # random sets: sum of 9 uniform coordinates, median near 0, so J - median is near 15
    assert row["plan_vs_random"] == pytest.approx(15.0, abs=2.0)
    assert row["waypoint_goal_dist"] == pytest.approx(0.5)


# ---- in a run -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def run_pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Any]:
    """The same run with health probes after every episode, and without any."""
    root = tmp_path_factory.mktemp("health")
    return run_exploration(tiny(health_every=1), root), run_exploration(tiny(health_every=0))


def test_health_csv_written_with_its_columns(run_pair: tuple[Any, Any]) -> None:
    with_health, _ = run_pair
    path: Path = with_health.path
    df = pd.read_csv(path / "health.csv")
    assert tuple(df.columns) == HEALTH_COLUMNS
    assert list(df["episode"]) == list(range(TINY["episodes"]))
    assert df["ucb_range"].notna().all() and (df["dead_heads"] >= 0).all()
    assert df["plan_vs_random"].iloc[TINY["random_episodes"]:].notna().all()
    assert "health_s" in pd.read_csv(path / "timings.csv")


def test_health_does_not_change_the_run(run_pair: tuple[Any, Any]) -> None:
    with_health, without = run_pair
    assert with_health.episodes == without.episodes
    for k, v in with_health.transitions.items():
        np.testing.assert_array_equal(v, without.transitions[k], err_msg=k)
    for k, v in with_health.waypoints.items():
        np.testing.assert_array_equal(v, without.waypoints[k], err_msg=k)
    assert without.health == []


def test_health_every_is_left_out_of_the_hash_at_5() -> None:
    assert "health_every" not in ExplorationConfig().to_dict() or \
        ExplorationConfig().hash() == ExplorationConfig(health_every=5).hash()
    assert ExplorationConfig(health_every=1).hash() != ExplorationConfig().hash()


def test_random_method_writes_rows_of_nan(tmp_path: Path) -> None:
    res = run_exploration(tiny(method="random", episodes=2, health_every=1), tmp_path)
    df = pd.read_csv(res.path / "health.csv")
    assert len(df) == 2 and df["ucb_range"].isna().all()


# ---- the failures the remedies address ------------------------------------------------------
@pytest.mark.parametrize(("output", "recovers"), [
    ("neg_relu", False), ("neg_softplus", True), ("neg_leaky_relu", True)])
def test_dead_head_recovers_only_without_a_zero_gradient_region(output: str,
                                                                recovers: bool) -> None:
    gen = torch.Generator().manual_seed(1)
    net = AdvantageEnsemble(3, 3, 1, 8, generator=gen, output=output)
    last = net.head_mlp.layers[-1]
    with torch.no_grad():
        last.bias.fill_(-3.0)  # pushed into the zero region of -ReLU
        last.weight.mul_(0.01)
    s, a = torch.rand(64, 3, generator=gen) * 2 - 1, torch.rand(64, 3, generator=gen) * 2 - 1
    target = torch.full((1, 64), -1.0)
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    with torch.no_grad():
        before = float((net.advantage(s, a) - target).abs().mean())
    for _ in range(300):
        opt.zero_grad()
        torch.nn.functional.mse_loss(net.advantage(s, a), target).backward()
        opt.step()
    with torch.no_grad():
        after = float((net.advantage(s, a) - target).abs().mean())
    if recovers:
        assert after < 0.1 < before
    else:
        assert last.bias.grad is not None and float(last.bias.grad.abs().max()) == 0.0
        assert after == before == 1.0  # still exactly A = 0: dead for good


def _chain_learner(value_target: str) -> Learner:
    """One non-terminal state that loops on itself with reward r(a) = -(a - 0.5)^2, uniform
    behaviour data: the greedy value is max_a r / (1 - gamma) = 0, the behaviour value
    E[r] / (1 - gamma) = -(1/3 + 1/4) / (1 - gamma)."""
    cfg = LearnerConfig(n_heads=2, hidden=8, batch_size=16, n_samples=20, gamma=0.5,
                        lr=1e-2, tau=0.2, value_target=value_target)
    learner = Learner(cfg, 1, 1, 0)
    rng = np.random.default_rng(0)
    s = np.zeros(1, np.float32)
    for _ in range(cfg.n_heads):
        learner.begin_episode()
        for a in rng.uniform(-1, 1, 400):
            learner.observe(s, np.array([a], np.float32), -(a - 0.5) ** 2, s, False)
    for _ in range(1500):
        learner.update()
    return learner


@pytest.mark.slow
@pytest.mark.parametrize("value_target", ["behaviour", "greedy"])
def test_value_target_fixed_point_under_neg_relu(value_target: str) -> None:
    """Both targets reach V = E_b[Q(s, a)], the behaviour value, not the greedy value 0: with
    A <= 0 the heads clip max_a A to 0, so ``(V + mu_A)(s', pi(s')) = V(s')`` and the greedy
    target equals the behaviour one at the fixed point (the remedy's premise, "A(s, pi(s)) = 0
    is the consistent fixed point", holds for both; neither learns V*)."""
    behaviour_value = -(1 / 3 + 1 / 4) / (1 - 0.5)
    learner = _chain_learner(value_target)
    s, a = torch.zeros(1, 1), torch.linspace(-1, 1, 201)[:, None]
    with torch.no_grad():
        v = float(learner.net.value(s)[0])
        max_mean_a = float(learner.net.grid(s, a, cache=False).mean(0).max())
    assert v == pytest.approx(behaviour_value, abs=0.2)
    assert abs(max_mean_a) < 0.05


# ---- the compact tables' summary ----------------------------------------------------------------
def test_health_summary_medians_after_the_random_episodes_and_series() -> None:
    rows = pd.DataFrame({"episode": [4, 9, 14, 19, 24], "dead_heads": [9, 9, 1, 2, 3],
                         "ucb_range": [0.0, 0.0, 1.0, 2.0, 3.0],
                         "ucb_spread": [1.0] * 5,
                         "novelty_ratio": [5.0, 5.0, np.nan, 2.0, 4.0]})
    out = health_summary(rows, random_episodes=10)
    assert out["health_dead_heads"] == 2.0 and out["health_ucb_range"] == 2.0
    assert out["health_novelty_ratio"] == 3.0  # NaN rows skipped
    assert math.isnan(out["health_v_corr"])  # a measure missing from the rows
    series = read_series(out["health_series"])
    assert list(series["episode"]) == [4, 9, 14, 19, 24]
    assert np.isnan(series["novelty_ratio"][2]) and series["dead_heads"][0] == 9
    missing = health_summary(None, 10)
    assert missing["health_series"] == "" and math.isnan(missing["health_ucb_range"])
    assert read_series(np.nan) == {} and read_series("") == {}


def test_exploration_summary_reads_runs_with_and_without_health(run_pair: tuple[Any, Any],
                                                                tmp_path: Path) -> None:
    from pegexplore.experiments import exploration_summary

    path: Path = run_pair[0].path
    row = exploration_summary(path)
    assert row["health_dead_heads"] >= 0 and row["health_series"].startswith("{")
    old = tmp_path / path.name  # a run directory from before the probes: no health.csv
    shutil.copytree(path, old)
    (old / "health.csv").unlink()
    row = exploration_summary(old)
    assert row["health_series"] == "" and math.isnan(row["health_ucb_range"])
