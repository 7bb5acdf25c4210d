"""One replay memory per head (paper Sec. IV)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from pegexplore.learner.replay import EnsembleReplay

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


class RingReference:
    """Brute-force model of one memory per head: plain lists, oldest dropped past capacity."""

    def __init__(self, n_heads: int, capacity: int):
        self.capacity = capacity
        self.data: list[list[tuple]] = [[] for _ in range(n_heads)]
        self.start = [0] * n_heads  # storage slot of the oldest kept transition

    def add(self, b: int, transition: tuple) -> None:
        rows = self.data[b]
        if len(rows) < self.capacity:
            rows.append(transition)
        else:  # the ring overwrites slot `start`, the oldest
            rows[self.start[b]] = transition
            self.start[b] = (self.start[b] + 1) % self.capacity


@given(n_heads=st.integers(1, 3), capacity=st.integers(1, 6),
       episodes=st.lists(st.integers(0, 9), min_size=1, max_size=8), seed=st.integers(0, 99))
def test_storage_and_sampling_match_a_brute_force_reference(n_heads, capacity, episodes, seed):
    """Every field of every stored transition (wrap-around included), sizes and positions
    equal a list-based reference, and sampled batches return the reference's transitions."""
    mem = EnsembleReplay(n_heads, capacity, 2, 1)
    ref = RingReference(n_heads, capacity)
    rng = np.random.default_rng(seed)
    k = 0
    for steps in episodes:
        b = mem.start_episode(rng)
        for _ in range(steps):
            k += 1
            tr = ([k, -k], [0.5 * k], 0.25 * k, [k + 0.5, -k - 0.5], k % 3 == 0)
            mem.add(*tr)
            ref.add(b, tr)
    for b in range(n_heads):
        rows = ref.data[b]
        assert mem.size[b] == len(rows) and mem.pos[b] == (ref.start[b] if len(rows) == capacity
                                                           else len(rows) % capacity)
        got = mem.transitions(b)
        for f, j in (("obs", 0), ("action", 1), ("reward", 2), ("next_obs", 3)):
            np.testing.assert_array_equal(got[f], np.array([r[j] for r in rows], np.float32)
                                          .reshape(got[f].shape))
        np.testing.assert_array_equal(got["terminated"], [float(r[4]) for r in rows])
    if all(ref.data):
        idx = mem.sample_indices(np.random.default_rng(seed + 1), 5)
        assert idx.shape == (n_heads, 5) and (idx >= 0).all()
        assert (idx < mem.size[:, None]).all()
        batch = mem.gather(idx)
        for b in range(n_heads):
            for j in range(5):
                r = ref.data[b][idx[b, j]]
                assert batch.next_obs[b, j].tolist() == [np.float32(v) for v in r[3]]
                assert batch.reward[b, j].item() == np.float32(r[2])
                assert batch.terminated[b, j].item() == float(r[4])


def test_sample_indices_draws_uniformly_from_the_generator():
    """Row b of the indices is the generator's integers(0, size[b]) draw (reproducible)."""
    mem = EnsembleReplay(3, 10, 1, 1)
    rng = np.random.default_rng(0)
    for steps in (2, 5, 7):
        mem.start_episode(rng)
        for _ in range(steps):
            mem.add([0], [0], 0.0, [0], False)
    idx = mem.sample_indices(np.random.default_rng(4), 6)
    expect = np.random.default_rng(4).integers(0, mem.size[:, None], size=(3, 6))
    np.testing.assert_array_equal(idx, expect)


def test_one_transition_per_memory_is_enough_to_sample():
    """Sampling needs every memory non-empty, not more: one transition each is drawable."""
    mem = EnsembleReplay(2, 5, 1, 1)
    rng = np.random.default_rng(0)
    for _ in range(2):
        b = mem.start_episode(rng)
        mem.add([b], [0], float(b), [b], False)
    idx = mem.sample_indices(rng, 3)
    assert (idx == 0).all()
    assert mem.gather(idx).reward.tolist() == [[0.0] * 3, [1.0] * 3]


def test_next_obs_is_stored():
    """``next_obs`` holds the given successor state, in every stored transition."""
    mem = EnsembleReplay(1, 3, 2, 1)
    mem.start_episode(np.random.default_rng(0))
    mem.add([1, 2], [0], 0.0, [3, 4], True)
    assert mem.transitions(0)["next_obs"].tolist() == [[3.0, 4.0]]
    assert mem.gather(np.zeros((1, 1), int)).next_obs.tolist() == [[[3.0, 4.0]]]


def test_batches_are_float32_tensors():
    """Memories are float32 (module contract): batches feed float32 networks without casts,
    and stored values are rounded to float32."""
    mem = EnsembleReplay(2, 4, 3, 2)
    rng = np.random.default_rng(0)
    for _ in range(2):
        mem.start_episode(rng)
        mem.add(np.full(3, 0.1), np.full(2, 0.1), 0.1, np.full(3, 0.1), False)
    batch = mem.gather(mem.sample_indices(rng, 2))
    for f in batch:
        assert f.dtype == torch.float32
    assert batch.reward[0, 0].item() == float(np.float32(0.1))


def test_saved_file_format(tmp_path):
    """The npz holds float32 memories cut to the largest size, and int64 sizes, positions,
    head and pending cycle (empty at a cycle boundary)."""
    mem = EnsembleReplay(2, 8, 3, 2)
    rng = np.random.default_rng(0)
    for steps in (3, 5):  # a whole cycle: nothing pending
        mem.start_episode(rng)
        for _ in range(steps):
            mem.add(np.ones(3), np.ones(2), 1.0, np.ones(3), False)
    mem.save(tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz") as z:
        for f, shape in (("obs", (2, 5, 3)), ("action", (2, 5, 2)), ("reward", (2, 5)),
                         ("next_obs", (2, 5, 3)), ("terminated", (2, 5))):
            assert z[f].shape == shape and z[f].dtype == np.float32, f
        for f in ("size", "pos", "head", "pending"):
            assert z[f].dtype == np.int64, f
        assert z["pending"].shape == (0,)


def test_fresh_memory_saves_empty_and_loads(tmp_path):
    """A memory saved before any episode has no transitions in the file, head -1 and no
    pending cycle, and loads to the same state."""
    mem = EnsembleReplay(2, 8, 3, 2)
    assert mem.head == -1
    mem.save(tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz") as z:
        assert z["obs"].shape == (2, 0, 3) and int(z["head"]) == -1
        assert z["pending"].dtype == np.int64 and z["pending"].shape == (0,)
    back = EnsembleReplay.load(tmp_path / "m.npz")
    assert back.head == -1 and back._pending == [] and len(back) == 0
    with pytest.raises(RuntimeError, match="before start_episode"):
        back.add(np.zeros(3), np.zeros(2), 0.0, np.zeros(3), False)


def test_uniform_choice_survives_save_load(tmp_path):
    """The memory-choice rule is saved and restored ("uniform" does not come back "cycle")."""
    mem = EnsembleReplay(3, 4, 1, 1, "uniform")
    mem.save(tmp_path / "m.npz")
    back = EnsembleReplay.load(tmp_path / "m.npz")
    assert back.choice == "uniform"
    r1, r2 = np.random.default_rng(2), np.random.default_rng(2)
    assert [mem.start_episode(r1) for _ in range(12)] == [back.start_episode(r2) for _ in range(12)]


def test_add_before_start_episode_message():
    """The exact error of writing before the first episode."""
    with pytest.raises(RuntimeError, match=r"^EnsembleReplay\.add before start_episode$"):
        EnsembleReplay(1, 1, 1, 1).add([0], [0], 0.0, [0], False)


@pytest.mark.parametrize("pos", range(4))
@pytest.mark.parametrize("bad", [0, -1, 2.0])
def test_invalid_sizes_name_the_argument(pos, bad):
    """Each size argument is checked and the error names it exactly."""
    names = ("n_heads", "capacity", "state_dim", "action_dim")
    args = [2, 3, 4, 5]
    args[pos] = bad
    with pytest.raises(ValueError, match=rf"^{names[pos]}={bad!r} is invalid: must be a positive"
                                         r" integer$"):
        EnsembleReplay(*args)
