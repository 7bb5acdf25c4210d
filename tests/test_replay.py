"""One replay memory per head (paper Sec. IV)."""

from __future__ import annotations

import numpy as np
import pytest

from pegexplore.replay import EnsembleReplay

H, C, S, A = 4, 50, 3, 2


def fill(mem: EnsembleReplay, rng: np.random.Generator, episodes: int, steps: int) -> list[int]:
    """Episodes whose reward is the episode's memory index (a marker)."""
    heads = []
    for _ in range(episodes):
        b = mem.start_episode(rng)
        heads.append(b)
        for t in range(steps):
            mem.add(np.full(S, t), np.full(A, b), float(b), np.full(S, t + 1), t == steps - 1)
    return heads


def test_cycle_visits_every_memory_once_per_block():
    mem = EnsembleReplay(H, C, S, A, "cycle")
    heads = fill(mem, np.random.default_rng(0), 5 * H, 1)
    blocks = np.array(heads).reshape(5, H)
    for block in blocks:
        assert sorted(block) == list(range(H))
    assert len({tuple(b) for b in blocks}) > 1  # a fresh random order per block
    assert (mem.size == 5).all()


def test_uniform_choice_is_independent_per_episode():
    mem = EnsembleReplay(H, C, S, A, "uniform")
    heads = fill(mem, np.random.default_rng(0), 4000, 0)
    counts = np.bincount(heads, minlength=H)
    assert abs(counts - 1000).max() < 120  # ~4 standard deviations
    assert any(sorted(heads[i : i + H]) != list(range(H)) for i in range(0, 40, H))


def test_choice_is_reproducible_from_the_generator():
    a = fill(EnsembleReplay(H, C, S, A), np.random.default_rng(7), 12, 0)
    b = fill(EnsembleReplay(H, C, S, A), np.random.default_rng(7), 12, 0)
    assert a == b


def test_an_episode_goes_to_one_memory_and_sampling_reads_only_that_memory():
    mem = EnsembleReplay(H, C, S, A)
    rng = np.random.default_rng(1)
    fill(mem, rng, 2 * H, 7)
    for b in range(H):
        data = mem.transitions(b)
        assert (data["reward"] == b).all() and len(data["reward"]) == 14
        assert data["terminated"].sum() == 2
    idx = mem.sample_indices(rng, 500)
    assert idx.shape == (H, 500) and (idx < mem.size[:, None]).all()
    batch = mem.gather(idx)
    for b in range(H):
        assert (batch.reward[b] == b).all()
        assert (batch.action[b] == b).all()
    assert len(set(idx[0].tolist())) == 14  # every stored transition can be drawn


def test_ring_buffer_overwrites_the_oldest():
    mem = EnsembleReplay(1, 5, 1, 1)
    mem.start_episode(np.random.default_rng(0))
    for t in range(8):
        mem.add([t], [0], 0.0, [t], False)
    assert mem.size[0] == 5 and len(mem) == 5
    assert sorted(mem.transitions(0)["obs"][:, 0].tolist()) == [3, 4, 5, 6, 7]


def test_ready_waits_for_every_memory():
    mem = EnsembleReplay(H, C, S, A)
    rng = np.random.default_rng(0)
    fill(mem, rng, H - 1, 10)
    assert not mem.ready(1)
    fill(mem, rng, 1, 10)
    assert mem.ready(10) and not mem.ready(11)


def test_save_load_round_trip(tmp_path):
    mem = EnsembleReplay(H, C, S, A)
    rng = np.random.default_rng(3)
    fill(mem, rng, H + 2, 9)  # mid-cycle
    path = tmp_path / "memory.npz"
    mem.save(path)
    back = EnsembleReplay.load(path)
    for b in range(H):
        for k, v in mem.transitions(b).items():
            np.testing.assert_array_equal(back.transitions(b)[k], v)
    assert (back.size == mem.size).all() and (back.pos == mem.pos).all()
    assert back.head == mem.head and back.choice == mem.choice
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    assert fill(mem, r1, H, 1) == fill(back, r2, H, 1)  # the cycle continues identically


def test_misuse_raises():
    mem = EnsembleReplay(H, C, S, A)
    with pytest.raises(RuntimeError, match="before start_episode"):
        mem.add(np.zeros(S), np.zeros(A), 0.0, np.zeros(S), False)
    with pytest.raises(RuntimeError, match="cannot sample"):
        mem.sample_indices(np.random.default_rng(0), 1)
    with pytest.raises(ValueError, match="capacity"):
        EnsembleReplay(H, 0, S, A)
    with pytest.raises(ValueError, match="choice"):
        EnsembleReplay(H, C, S, A, "random")  # type: ignore[arg-type]
