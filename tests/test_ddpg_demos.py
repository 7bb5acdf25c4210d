"""DDPG from exploration data: loading exploration runs, injection of 10 episodes per training
episode into the permanent region of the replay memory, prioritised replay, choosing the seed
closest to the average. Exploration runs are synthetic ones written here with pegexplore.io and
pegexplore.rundir in the exploration runner's format (DESIGN.md "Exploration")."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pegexplore.config import Config
from pegexplore.ddpg.config import DDPGConfig
from pegexplore.ddpg.demos import (
    DemoFeeder,
    average_distances,
    closest_index,
    closest_to_average,
    load_demos,
    load_exploration,
    run_cumulative_successes,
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
    assert list(run_cumulative_successes(runs[1])) == [0, 0, 0, 1, 1, 2, 2, 3, 3, 3]
    assert closest_to_average(runs) == runs[1]


def test_config_hash_ignores_where_the_exploration_data_lives():
    a = DDPGConfig(demos=["/data/runs/explore-0123abcd"])
    b = DDPGConfig(demos=["elsewhere/explore-0123abcd/"])
    c = DDPGConfig(demos=["/data/runs/explore-ffffffff"])
    assert a.hash() == b.hash() != c.hash()
    assert a.hash() != DDPGConfig().hash()
    assert a.to_dict()["demos"] == ["/data/runs/explore-0123abcd"]  # config.json keeps paths


# --- mutation-testing additions (ddpg/demos.py survivors) ---------------------------------

def _rewrite(d: Path, **changes) -> Path:
    """Rewrite a run's transitions.npz with some columns replaced (None: column removed)."""
    data = dict(np.load(d / "transitions.npz", allow_pickle=False))
    for k, v in changes.items():
        if v is None:
            data.pop(k)
        else:
            data[k] = v
    atomic_savez(d / "transitions.npz", **data)
    return d


def test_a_run_without_transitions_is_refused_with_its_reason(tmp_path):
    """A complete run whose transitions.npz is empty (a damaged file: every exploration
    episode has a step) is refused naming the file, not with zip's length error."""
    d = write_exploration_run(tmp_path / "a")
    data = dict(np.load(d / "transitions.npz", allow_pickle=False))
    _rewrite(d, **{k: v[:0] for k, v in data.items()})
    with pytest.raises(ValueError, match=r"transitions\.npz holds no transitions: an "
                                         r"exploration run has at least one step per episode$"):
        load_exploration(d)


def test_load_error_messages_name_the_problem(tmp_path):
    """Each malformed-run check raises with its documented message (not a bare ValueError)."""
    d = write_exploration_run(tmp_path / "a", complete=False)
    with pytest.raises(ValueError, match=r"is not complete \(no complete\.json\): only "
                                         r"finished runs can be used$"):
        load_exploration(d)
    d = write_exploration_run(tmp_path / "b")
    (d / "transitions.npz").unlink()
    with pytest.raises(ValueError, match=r"has no transitions\.npz$"):
        load_exploration(d)
    d = _rewrite(write_exploration_run(tmp_path / "c"), obs=None, action=None)
    with pytest.raises(ValueError, match=r"lacks the keys obs, action$"):
        load_exploration(d)
    d = write_exploration_run(tmp_path / "d", episodes=3, random_episodes=0)
    t = 20 + 21 + 22
    _rewrite(d, reward=np.zeros(t - 1, np.float32))
    with pytest.raises(ValueError, match=rf": reward has {t - 1} rows, episode has {t}$"):
        load_exploration(d)


def _three_episode_run(root: Path) -> tuple[Path, dict[str, np.ndarray]]:
    d = write_exploration_run(root, episodes=3, random_episodes=0)
    return d, dict(np.load(d / "transitions.npz", allow_pickle=False))


def test_load_rejects_bad_shapes_each_on_its_own(tmp_path):
    """obs not 2-D, next_obs of another shape, action not 2-D: each alone is rejected."""
    shape_msg = r"obs/next_obs must be \(T, obs_dim\), action \(T, act_dim\)$"
    d, data = _three_episode_run(tmp_path / "a")
    _rewrite(d, action=data["action"][:, 0])
    with pytest.raises(ValueError, match=shape_msg):
        load_exploration(d)
    d, data = _three_episode_run(tmp_path / "b")
    _rewrite(d, next_obs=data["next_obs"][:, :2])
    with pytest.raises(ValueError, match=shape_msg):
        load_exploration(d)
    d, data = _three_episode_run(tmp_path / "c")
    _rewrite(d, obs=data["obs"][:, 0], next_obs=data["next_obs"][:, 0])
    with pytest.raises(ValueError, match=shape_msg):
        load_exploration(d)


def test_load_rejects_decreasing_episodes_and_non_finite_values(tmp_path):
    """Episode numbers must not go down; obs/action/reward/next_obs must be finite."""
    d, data = _three_episode_run(tmp_path / "a")
    _rewrite(d, episode=data["episode"][::-1].copy())
    with pytest.raises(ValueError, match=r": episode numbers must be non-decreasing$"):
        load_exploration(d)
    for i, k in enumerate(("obs", "action", "reward", "next_obs")):
        d, data = _three_episode_run(tmp_path / f"n{i}")
        bad = data[k].copy()
        bad[5] = np.nan
        _rewrite(d, **{k: bad})
        with pytest.raises(ValueError, match=rf": {k} has non-finite values$"):
            load_exploration(d)


def test_a_single_transition_run_loads(tmp_path):
    """A run of one transition (no episode-number differences to check) is accepted."""
    d, data = _three_episode_run(tmp_path)
    _rewrite(d, **{k: v[:1] for k, v in data.items()})
    eps = load_exploration(d)
    assert [(ep.number, ep.steps) for ep in eps] == [(0, 1)]


@pytest.mark.parametrize("bound", [1.0, 1.0 + 1e-6])
def test_actions_up_to_the_bound_are_accepted(tmp_path, bound):
    """|action| up to 1 + 1e-6 (inclusive) is accepted, at either sign."""
    d, data = _three_episode_run(tmp_path)
    a = data["action"].astype(np.float64)
    a[0], a[1] = bound, -bound
    _rewrite(d, action=a)
    assert load_exploration(d)[0].action[0, 0] == np.float32(bound)


@pytest.mark.parametrize("value", [1.001, -1.5, 2.5])
def test_actions_outside_the_bound_are_rejected(tmp_path, value):
    """|action| > 1 + 1e-6 is rejected with its message."""
    d, data = _three_episode_run(tmp_path)
    a = data["action"].copy()
    a[7] = value
    _rewrite(d, action=a)
    with pytest.raises(ValueError, match=r": actions must lie in \[-1, 1\]$"):
        load_exploration(d)


def test_loaded_transitions_match_the_saved_run_as_float32(tmp_path):
    """Every loaded column equals the saved rows of its episode, cast to float32 / bool."""
    d, data = _three_episode_run(tmp_path)
    _rewrite(d, **{k: data[k].astype(np.float64) for k in ("obs", "action", "reward",
                                                          "next_obs")})
    eps = load_exploration(d)
    for ep in eps:
        rows = data["episode"] == ep.number
        for k in ("obs", "action", "reward", "next_obs"):
            got = getattr(ep, k)
            assert got.dtype == np.float32, k
            np.testing.assert_array_equal(got, data[k][rows].astype(np.float32))
        for k in ("terminated", "truncated"):
            assert getattr(ep, k).dtype == bool
            np.testing.assert_array_equal(getattr(ep, k), data[k][rows])


def test_load_demos_passes_max_episodes_and_drop_success_to_each_run(tmp_path):
    """load_demos applies max_episodes and drop_success to every run, runs in order."""
    a = write_exploration_run(tmp_path, seed=0, episodes=8, random_episodes=2, successes=(3,))
    b = write_exploration_run(tmp_path, seed=1, episodes=8, random_episodes=1, successes=(2, 5))
    nums = lambda eps: [ep.number for ep in eps]  # noqa: E731
    assert nums(load_demos([a, b])) == [*range(2, 8), *range(1, 8)]
    assert nums(load_demos([a, b], max_episodes=5)) == [2, 3, 4, 1, 2, 3, 4]
    assert nums(load_demos([a, b], drop_success=True)) == [2, 4, 5, 6, 7, 1, 3, 4, 6, 7]
    assert nums(load_demos([a, b], 5, True)) == [2, 4, 1, 3, 4]


def test_injection_stores_every_column_of_the_exploration_transitions(tmp_path):
    """The permanent region holds the episodes' obs, action, reward, next_obs, in order."""
    d = write_exploration_run(tmp_path, episodes=6, random_episodes=1)
    eps = load_demos([d])
    feeder = DemoFeeder(eps, 2, gamma=0.95)
    memory = _memory(feeder)
    while feeder.inject(memory):
        pass
    n = memory.n_demo
    assert n == feeder.transitions
    for k in ("obs", "action", "reward", "next_obs"):
        np.testing.assert_array_equal(getattr(memory, k)[:n],
                                      np.concatenate([getattr(ep, k) for ep in eps]), err_msg=k)


def test_cumulative_successes_are_integer_counts(tmp_path):
    """Fig. 3's curve is an integer count per episode, random episodes included."""
    d = write_exploration_run(tmp_path, episodes=6, random_episodes=2, successes=(0, 4))
    c = run_cumulative_successes(d)
    assert c.dtype.kind in "iu"
    assert list(c) == [1, 1, 1, 1, 2, 2]


def test_average_distances_edge_cases_and_messages():
    """One curve is its own mean (distance 0); length-1 curves work; empty inputs are refused."""
    np.testing.assert_array_equal(average_distances([np.array([1, 2, 3])]), [0.0])
    np.testing.assert_allclose(average_distances([np.array([1]), np.array([3])]), [1.0, 1.0])
    assert closest_index([np.array([4, 9])]) == 0
    with pytest.raises(ValueError, match=r"^need at least one performance curve$"):
        average_distances([])
    with pytest.raises(ValueError, match=r"^a performance curve is empty$"):
        average_distances([np.array([1, 2]), np.array([], dtype=int)])


def test_average_distances_computes_in_float64_from_low_precision_curves():
    """Curves given in float16 are compared in float64: the result matches a brute-force
    float64 computation, not a float16 one."""
    rng = np.random.default_rng(3)
    curves = rng.uniform(0, 1000, (4, 50)).astype(np.float16)
    d = average_distances(list(curves))
    c = curves.astype(np.float64)
    mean = [sum(c[i, e] for i in range(4)) / 4 for e in range(50)]
    brute = [np.sqrt(sum((c[i, e] - mean[e]) ** 2 for e in range(50)) / 50) for i in range(4)]
    assert d.dtype == np.float64
    np.testing.assert_allclose(d, brute, rtol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(st.integers(0, 50), min_size=1, max_size=12), min_size=1, max_size=6))
def test_closest_index_matches_a_brute_force_search(raw):
    """closest_index is a seed with the smallest RMS distance to the mean curve, the curves
    cut to the shortest one (brute force in Python floats)."""
    curves = [np.cumsum(r) for r in raw]
    n = min(len(c) for c in curves)
    mean = [sum(float(c[e]) for c in curves) / len(curves) for e in range(n)]
    dist = [(sum((float(c[e]) - mean[e]) ** 2 for e in range(n)) / n) ** 0.5 for c in curves]
    np.testing.assert_allclose(average_distances(curves), dist, rtol=1e-9, atol=1e-9)
    best = min(dist)
    near = [i for i, x in enumerate(dist) if x <= best + 1e-9 * (1 + best)]
    assert closest_index(curves) in near  # (exact ties going first: tested above)
