"""DDPG from exploration data: loading exploration runs, injection of 10 episodes per training
episode into the permanent region of the replay memory, prioritised replay, choosing the seed
closest to the average. Exploration runs are synthetic ones written here with pegexplore.io and
pegexplore.rundir in the exploration runner's format (DESIGN.md "Exploration")."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from pegexplore.config import Config
from pegexplore.ddpg.config import DDPGConfig
from pegexplore.ddpg.demos import (
    DemoFeeder,
    average_distances,
    closest_index,
    closest_to_average,
    cumulative_successes,
    load_demos,
    load_exploration,
)
from pegexplore.ddpg.normalization import RunningMeanStd
from pegexplore.ddpg.replay import ReplayMemory, SumTree
from pegexplore.io import atomic_savez, atomic_write_csv
from pegexplore.rundir import mark_complete, prepare, run_dir
from pegexplore.seeding import spawn


@dataclasses.dataclass(frozen=True)
class FakeExplorationConfig(Config):
    """Stands in for the exploration runner's config in synthetic run directories."""

    seed: int = 0
    """Seed."""
    episodes: int = 12
    """Episodes in the run."""
    random_episodes: int = 2
    """Initial random episodes."""


def write_exploration_run(root: Path, seed: int = 0, episodes: int = 12,
                          random_episodes: int = 2, length: int = 20, obs_dim: int = 3,
                          act_dim: int = 1, successes: tuple[int, ...] = (),
                          complete: bool = True) -> Path:
    """A synthetic exploration run: episode e has length + e % 3 steps, obs[:, 0] = e / 100
    (to recognise the episode), ends terminated if e is in ``successes``, else truncated."""
    cfg = FakeExplorationConfig(seed=seed, episodes=episodes, random_episodes=random_episodes)
    d = prepare(run_dir(root, "explore", cfg), cfg)
    rng = spawn(seed, "fake-exploration")
    cols: dict[str, list] = {k: [] for k in ("episode", "step", "obs", "action", "reward",
                                              "next_obs", "terminated", "truncated", "phase",
                                              "random_episode")}
    rows = []
    for e in range(episodes):
        n = length + e % 3
        obs = rng.uniform(-1, 1, (n + 1, obs_dim)).astype(np.float32)
        obs[:, 0] = e / 100
        end = np.zeros(n, dtype=bool)
        end[-1] = True
        cols["episode"].append(np.full(n, e, np.int32))
        cols["step"].append(np.arange(n, dtype=np.int32))
        cols["obs"].append(obs[:-1])
        cols["next_obs"].append(obs[1:])
        cols["action"].append(rng.uniform(-1, 1, (n, act_dim)).astype(np.float32))
        cols["reward"].append(rng.uniform(-1, 0, n).astype(np.float32))
        cols["terminated"].append(end & (e in successes))
        cols["truncated"].append(end & (e not in successes))
        cols["phase"].append(np.zeros(n, np.int8))
        cols["random_episode"].append(np.full(n, e < random_episodes))
        rows.append({"episode": e, "length": n, "success": e in successes})
    atomic_savez(d / "transitions.npz", **{k: np.concatenate(v) for k, v in cols.items()})
    atomic_write_csv(d / "episodes.csv", rows)
    if complete:
        mark_complete(d)
    return d


def test_load_drops_random_episodes_and_keeps_order(tmp_path):
    d = write_exploration_run(tmp_path, episodes=12, random_episodes=2)
    eps = load_exploration(d)
    assert [ep.number for ep in eps] == list(range(2, 12))
    for ep in eps:
        assert ep.steps == 20 + ep.number % 3
        assert np.all(ep.obs[:, 0] == np.float32(ep.number / 100))
        assert ep.truncated[-1] and not ep.terminated.any()


def test_demo_episodes_counts_from_the_start_of_the_run(tmp_path):
    d = write_exploration_run(tmp_path, episodes=12, random_episodes=2, successes=(4, 7))
    assert [ep.number for ep in load_exploration(d, max_episodes=6)] == [2, 3, 4, 5]
    assert [ep.number for ep in load_exploration(d, drop_success=True)] == \
        [2, 3, 5, 6, 8, 9, 10, 11]


def test_load_rejects_incomplete_and_malformed_runs(tmp_path):
    d = write_exploration_run(tmp_path, complete=False)
    with pytest.raises(ValueError, match="not complete"):
        load_exploration(d)
    with pytest.raises(ValueError, match="does not exist"):
        load_exploration(tmp_path / "nowhere")
    d2 = write_exploration_run(tmp_path / "b", seed=1)
    atomic_savez(d2 / "transitions.npz", episode=np.zeros(3, np.int32))
    with pytest.raises(ValueError, match="lacks the keys"):
        load_exploration(d2)


def _memory(feeder: DemoFeeder, capacity: int = 100, prioritized: bool = False) -> ReplayMemory:
    return ReplayMemory(3, 1, capacity, feeder.transitions, prioritized=prioritized)


def test_injection_adds_ten_episodes_per_training_episode_and_never_evicts(tmp_path):
    d = write_exploration_run(tmp_path, episodes=37, random_episodes=2)
    eps = load_demos([d])
    feeder = DemoFeeder(eps, 10, gamma=0.99)
    memory = _memory(feeder, capacity=50)
    rms = RunningMeanStd(3)
    rng = np.random.default_rng(0)
    added = []
    for _ in range(5):  # five training episodes of 40 agent steps each
        for _ in range(40):
            memory.add(rng.uniform(2, 3, 3), rng.uniform(-1, 1, 1), -1.0, rng.uniform(2, 3, 3),
                       0.99)
        added.append(feeder.inject(memory, rms))
        k = feeder.injected
        assert memory.n_demo == sum(ep.steps for ep in eps[:k])
    assert added == [10, 10, 10, 5, 0]
    assert memory.n_agent == 50  # the agent's ring is full and has evicted
    stored = memory.obs[:memory.n_demo]
    np.testing.assert_array_equal(stored, np.concatenate([ep.obs for ep in eps]))
    np.testing.assert_array_equal(memory.discount[:memory.n_demo], np.float32(0.99))  # bootstrap
    assert rms.count > 35 * 20  # the statistics saw the exploration states
    batch = memory.sample(rng, 4000)
    demo = memory.is_demo(batch.indices)
    assert demo.mean() == pytest.approx(memory.n_demo / len(memory), abs=0.03)
    assert np.all(batch.obs[~demo] >= 2)  # agent rows are agent rows, nothing unfilled


def test_terminal_exploration_transitions_do_not_bootstrap(tmp_path):
    d = write_exploration_run(tmp_path, episodes=5, random_episodes=0, successes=(1,))
    feeder = DemoFeeder(load_demos([d]), 10, gamma=0.9)
    memory = _memory(feeder)
    feeder.inject(memory)
    ends = np.cumsum([20, 21, 22, 20, 21]) - 1
    assert memory.discount[ends[1]] == 0.0
    assert np.all(memory.discount[ends[[0, 2, 3, 4]]] == np.float32(0.9))
    nb = DemoFeeder(load_demos([d]), 10, gamma=0.9, bootstrap_truncated=False)
    m2 = _memory(nb)
    nb.inject(m2)
    assert np.all(m2.discount[ends] == 0.0)


def test_sum_tree_sampling_is_proportional():
    tree = SumTree(10)
    p = np.arange(10, dtype=np.float64)
    tree.set(np.arange(10), p)
    assert tree.total == pytest.approx(p.sum())
    mass = np.random.default_rng(0).uniform(0, tree.total, 90_000)
    counts = np.bincount(tree.find(mass), minlength=10)
    assert counts[0] == 0
    np.testing.assert_allclose(counts / counts.sum(), p / p.sum(), atol=0.01)
    tree.set(np.array([9, 9]), np.array([0.0, 0.0]))
    assert tree.total == pytest.approx(p.sum() - 9)


def test_prioritised_replay_prefers_large_errors_and_keeps_demos(tmp_path):
    d = write_exploration_run(tmp_path, episodes=4, random_episodes=0)
    feeder = DemoFeeder(load_demos([d]), 10, gamma=0.99)
    memory = _memory(feeder, capacity=20, prioritized=True)
    feeder.inject(memory)
    rng = np.random.default_rng(0)
    for _ in range(60):
        memory.add(np.full(3, 5.0), np.zeros(1), 0.0, np.zeros(3), 0.99)
    assert memory.n_demo == feeder.transitions and len(memory) == feeder.transitions + 20
    b = memory.sample(rng, 64)
    assert b.weights is not None and b.weights.max() == pytest.approx(1.0)
    idx = np.arange(memory.demo_capacity + 20)
    err = np.where(idx == 3, 100.0, 0.0)
    memory.update_priorities(idx, err)
    b = memory.sample(rng, 4000)
    p = (err + 1e-3 + 0.1 * (idx < memory.demo_capacity)) ** 0.6  # the documented priorities
    for i in (3, 4, memory.demo_capacity + 5):
        assert np.mean(b.indices == i) == pytest.approx(p[i] / p.sum(), abs=0.02)
    assert b.weights[b.indices == 3].max() < b.weights.max()  # importance weight corrects it


def test_closest_index_picks_the_middle_curve_and_breaks_ties_first():
    curves = np.array([[0, 1, 2, 3], [0, 2, 4, 6], [0, 3, 6, 9]])
    assert closest_index(curves) == 1
    assert closest_index([np.array([0, 1]), np.array([0, 3])]) == 0
    assert closest_index([np.array([0, 1, 2]), np.array([0, 1]), np.array([0, 1, 5])]) == 0
    d = average_distances(curves)
    assert d[1] == 0 and d[0] == pytest.approx(d[2])


def test_closest_to_average_over_run_directories(tmp_path):
    runs = [write_exploration_run(tmp_path, seed=s, episodes=10, random_episodes=2,
                                  successes=succ)
            for s, succ in [(0, ()), (1, (3, 5, 7)), (2, (2, 3, 4, 5, 6, 7, 8, 9))]]
    assert list(cumulative_successes(runs[1])) == [0, 0, 0, 1, 1, 2, 2, 3, 3, 3]
    assert closest_to_average(runs) == runs[1]


def test_config_hash_ignores_where_the_exploration_data_lives():
    a = DDPGConfig(demos=["/data/runs/explore-0123abcd"])
    b = DDPGConfig(demos=["elsewhere/explore-0123abcd/"])
    c = DDPGConfig(demos=["/data/runs/explore-ffffffff"])
    assert a.hash() == b.hash() != c.hash()
    assert a.hash() != DDPGConfig().hash()
    assert a.to_dict()["demos"] == ["/data/runs/explore-0123abcd"]  # config.json keeps paths
