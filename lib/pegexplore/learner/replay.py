"""One replay memory per bootstrap head (paper Sec. IV, "Each advantage network is updated
independently with data from its separate replay memory").

During an episode every transition goes to one memory; head ``b`` learns only from memory
``b``; the value network learns from all of them. The paper does not say how an episode's
memory is chosen. We draw it from the learner's generator: with ``choice="cycle"`` (default)
each block of ``n_heads`` consecutive episodes visits every memory once, in a fresh random
order per block (a shuffled round robin), so after the first ``n_heads`` episodes (the 10
initial random episodes, for 10 heads) every head has data and the memories stay within one
episode of each other in size; ``choice="uniform"`` draws each episode's memory uniformly and
independently (memories can then stay empty for a while, which delays learning while the
learner waits until every memory holds a batch: ``LearnerConfig.update_start="all_memories"``;
under ``per_head`` a head waits only for its own memory).

Memories are preallocated ring buffers (oldest transitions overwritten once ``capacity`` is
reached) of float32 arrays shaped ``(n_heads, capacity, dim)``, saved to and loaded from npz.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal, NamedTuple, cast

import numpy as np
import torch

from ..io import atomic_savez, load_npz

__all__ = ["Batch", "EnsembleReplay", "MemoryChoice"]

MemoryChoice = Literal["cycle", "uniform"]
_FIELDS = ("obs", "action", "reward", "next_obs", "terminated")


class Batch(NamedTuple):
    """Per-head minibatch, every tensor with leading ``(n_heads, batch)`` dimensions."""

    obs: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    next_obs: torch.Tensor
    terminated: torch.Tensor
    """1.0 where ``next_obs`` is terminal (no bootstrapping), else 0.0."""


class EnsembleReplay:
    """``n_heads`` replay memories, one per bootstrap head.

    :param n_heads: number of memories (= heads).
    :param capacity: transitions per memory (ring buffer).
    :param state_dim: state size.
    :param action_dim: action size.
    :param choice: how an episode's memory is chosen (module docstring).
    """

    def __init__(
        self,
        n_heads: int,
        capacity: int,
        state_dim: int,
        action_dim: int,
        choice: MemoryChoice = "cycle",
    ):
        for name, v in (("n_heads", n_heads), ("capacity", capacity),
                        ("state_dim", state_dim), ("action_dim", action_dim)):
            if not isinstance(v, int | np.integer) or v < 1:
                raise ValueError(f"{name}={v!r} is invalid: must be a positive integer")
        if choice not in ("cycle", "uniform"):
            raise ValueError(f"choice={choice!r} is invalid: must be 'cycle' or 'uniform'")
        self.n_heads, self.capacity = int(n_heads), int(capacity)
        self.state_dim, self.action_dim, self.choice = int(state_dim), int(action_dim), choice
        h, c = self.n_heads, self.capacity
        # np.zeros maps untouched zero pages: an unused capacity costs no memory.
        self.obs = np.zeros((h, c, state_dim), np.float32)
        self.action = np.zeros((h, c, action_dim), np.float32)
        self.reward = np.zeros((h, c), np.float32)
        self.next_obs = np.zeros((h, c, state_dim), np.float32)
        self.terminated = np.zeros((h, c), np.float32)
        self.size = np.zeros(h, np.int64)
        """Transitions stored in each memory."""
        self.pos = np.zeros(h, np.int64)
        """Next write position of each memory."""
        self.head = -1
        """Memory receiving the current episode (-1 before the first :meth:`start_episode`)."""
        self._pending: list[int] = []  # rest of the current cycle, next memory last

    # -- writing ---------------------------------------------------------------------------
    def start_episode(self, rng: np.random.Generator) -> int:
        """Choose the memory of the episode that starts now (drawn from ``rng``); return it."""
        if self.choice == "uniform":
            self.head = int(rng.integers(self.n_heads))
        else:
            if not self._pending:
                self._pending = [int(b) for b in rng.permutation(self.n_heads)]
            self.head = self._pending.pop()
        return self.head

    def add(self, s, a, r: float, s2, terminated: bool) -> None:
        """Store one transition in the current episode's memory.

        ``terminated``: ``s2`` is a terminal state (not a time-limit truncation).
        """
        if self.head < 0:
            raise RuntimeError("EnsembleReplay.add before start_episode")
        b, i = self.head, self.pos[self.head]
        self.obs[b, i] = s
        self.action[b, i] = a
        self.reward[b, i] = r
        self.next_obs[b, i] = s2
        self.terminated[b, i] = float(bool(terminated))
        self.pos[b] = (i + 1) % self.capacity
        self.size[b] = min(self.size[b] + 1, self.capacity)

    def __len__(self) -> int:
        return int(self.size.sum())

    # -- reading ---------------------------------------------------------------------------
    def ready(self, batch_size: int) -> bool:
        """Whether every memory holds at least ``batch_size`` transitions."""
        return bool((self.size >= batch_size).all())

    def sample_indices(self, rng: np.random.Generator, batch_size: int,
                       empty_ok: bool = False) -> np.ndarray:
        """``(n_heads, batch_size)`` indices, row ``b`` uniform (with replacement) over the
        transitions of memory ``b`` only. ``empty_ok``: an empty memory's row is zeros (its
        unwritten first slot, for a step that masks it out) instead of an error; the draws
        are the same while no memory is empty."""
        if not (self.size > 0).all() and not (empty_ok and self.size.any()):
            raise RuntimeError(f"cannot sample: memory sizes {self.size.tolist()}")
        high = np.maximum(self.size, 1) if empty_ok else self.size
        return rng.integers(0, high[:, None], size=(self.n_heads, batch_size))

    def gather(self, idx: np.ndarray) -> Batch:
        """The transitions ``idx[b, j]`` of memory ``b`` as a :class:`Batch` of tensors."""
        heads = np.arange(self.n_heads)[:, None]
        return Batch(*(torch.from_numpy(getattr(self, f)[heads, idx]) for f in _FIELDS))

    def transitions(self, head: int) -> dict[str, np.ndarray]:
        """Copies of the transitions stored in memory ``head`` (storage order)."""
        n = self.size[head]
        return {f: getattr(self, f)[head, :n].copy() for f in _FIELDS}

    # -- files -----------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write the memories (filled part only), sizes, positions and the choice state to an
        npz file, atomically."""
        n = int(self.size.max(initial=0))
        arrays = {f: getattr(self, f)[:, :n] for f in _FIELDS}
        atomic_savez(
            path,
            **arrays,
            size=self.size,
            pos=self.pos,
            head=np.int64(self.head),
            pending=np.asarray(self._pending, np.int64),
            shape=np.array([self.n_heads, self.capacity, self.state_dim, self.action_dim]),
            choice=np.array(self.choice),
        )

    @classmethod
    def load(cls, path: str | Path) -> EnsembleReplay:
        """Read a file written by :meth:`save`."""
        z = load_npz(path)
        h, c, s, a = (int(v) for v in z["shape"])
        # the constructor checks the name (save() wrote a checked one)
        mem = cls(h, c, s, a, cast(MemoryChoice, str(z["choice"])))
        n = z["obs"].shape[1]
        for f in _FIELDS:
            getattr(mem, f)[:, :n] = z[f]
        mem.size[:] = z["size"]
        mem.pos[:] = z["pos"]
        mem.head = int(z["head"])
        mem._pending = [int(b) for b in z["pending"]]
        return mem
