"""Replay memory of the DDPG baseline: a FIFO ring of agent transitions plus a region of
exploration transitions that is never evicted (DDPGfD, Vecerik et al. 2017; paper Sec. V-D).

Uniform replay samples uniformly over the union of both (baselines' ``Memory`` of 1e6).
With ``prioritized=True``, proportional prioritised replay [Schaul et al. 2016]: P(i) ∝ p_i^alpha
with p_i = |delta_i| + eps (+ eps_demo for exploration transitions, DDPGfD's demonstration
bonus), new transitions at the maximum priority so far, stratified sampling, importance
weights (N P(i))^-beta normalised by the batch maximum.

Transitions are stored as (s, a, r, s', discount) with discount = gamma * (1 - terminal).
"""

from __future__ import annotations

from typing import NamedTuple, SupportsFloat

import numpy as np

__all__ = ["ReplayBatch", "ReplayMemory", "SumTree"]


class ReplayBatch(NamedTuple):
    """Sampled transitions; ``weights`` is ``None`` for uniform replay."""

    indices: np.ndarray
    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray
    discount: np.ndarray
    weights: np.ndarray | None


class SumTree:
    """A binary sum tree over ``capacity`` leaf priorities, vectorised over batches."""

    def __init__(self, capacity: int) -> None:
        self.leaves = 1 << max(0, int(capacity - 1).bit_length())
        self.tree = np.zeros(2 * self.leaves)

    @property
    def total(self) -> float:
        return float(self.tree[1])

    def set(self, index: np.ndarray, priority: np.ndarray) -> None:
        """Set leaf priorities (duplicates: the last one wins) and update the sums above."""
        node = np.asarray(index, dtype=np.int64) + self.leaves
        self.tree[node] = priority
        if node.size == 1:  # one new transition per env step: a scalar walk is 10x cheaper
            i, tree = int(node[0]) >> 1, self.tree
            while i >= 1:
                tree[i] = tree[2 * i] + tree[2 * i + 1]
                i >>= 1
            return
        node = np.unique(node >> 1)
        while node[0] >= 1:
            self.tree[node] = self.tree[2 * node] + self.tree[2 * node + 1]
            if node[0] == 1:
                break
            node = np.unique(node >> 1)

    def find(self, mass: np.ndarray) -> np.ndarray:
        """The leaf of each prefix-sum value in ``mass`` (in [0, total))."""
        node = np.ones(len(mass), dtype=np.int64)
        mass = np.array(mass, dtype=np.float64)
        while node[0] < self.leaves:
            left = 2 * node
            lsum, rsum = self.tree[left], self.tree[left + 1]
            go_right = (mass >= lsum) & (rsum > 0.0)  # rounding never leads into an empty half
            mass = np.where(go_right, np.minimum(mass - lsum, np.nextafter(rsum, 0.0)), mass)
            node = left + go_right
        return node - self.leaves

    def get(self, index: np.ndarray) -> np.ndarray:
        return self.tree[np.asarray(index) + self.leaves]


class ReplayMemory:
    """Storage index layout: ``[0, demo_capacity)`` exploration transitions (appended, never
    evicted), ``[demo_capacity, demo_capacity + capacity)`` the agent's FIFO ring."""

    def __init__(self, obs_dim: int, act_dim: int, capacity: int, demo_capacity: int = 0,
                 prioritized: bool = False, alpha: float = 0.6, beta: float = 0.4,
                 eps: float = 1e-3, demo_eps: float = 0.1) -> None:
        n = demo_capacity + capacity
        self.capacity, self.demo_capacity = int(capacity), int(demo_capacity)
        self.obs = np.zeros((n, obs_dim), dtype=np.float32)
        self.action = np.zeros((n, act_dim), dtype=np.float32)
        self.reward = np.zeros(n, dtype=np.float32)
        self.next_obs = np.zeros((n, obs_dim), dtype=np.float32)
        self.discount = np.zeros(n, dtype=np.float32)
        self.n_demo = 0
        self.n_agent = 0
        self._next = 0  # ring position of the next agent transition
        self.prioritized = prioritized
        self.alpha, self.beta, self.eps, self.demo_eps = alpha, beta, eps, demo_eps
        self.tree = SumTree(n) if prioritized else None
        self.max_priority = 1.0

    def __len__(self) -> int:
        return self.n_demo + self.n_agent

    def add(self, obs: np.ndarray, action: np.ndarray, reward: SupportsFloat,
            next_obs: np.ndarray, discount: float) -> None:
        """Append one agent transition (overwrites the oldest one when full)."""
        i = self.demo_capacity + self._next
        self.obs[i] = obs
        self.action[i] = action
        self.reward[i] = reward
        self.next_obs[i] = next_obs
        self.discount[i] = discount
        self._next = (self._next + 1) % self.capacity
        self.n_agent = min(self.n_agent + 1, self.capacity)
        if self.tree is not None:
            self.tree.set(np.array([i]), np.array([self.max_priority]))

    def add_demos(self, obs: np.ndarray, action: np.ndarray, reward: np.ndarray,
                  next_obs: np.ndarray, discount: np.ndarray) -> None:
        """Append exploration transitions to the permanent region."""
        k = len(obs)
        if self.n_demo + k > self.demo_capacity:
            raise ValueError(f"exploration region full: {self.n_demo} + {k} > "
                             f"{self.demo_capacity} transitions")
        s = slice(self.n_demo, self.n_demo + k)
        self.obs[s], self.action[s], self.reward[s] = obs, action, reward
        self.next_obs[s], self.discount[s] = next_obs, discount
        if self.tree is not None:
            self.tree.set(np.arange(s.start, s.stop), np.full(k, self.max_priority))
        self.n_demo += k

    def is_demo(self, index: np.ndarray) -> np.ndarray:
        """Whether storage indices hold exploration transitions."""
        return np.asarray(index) < self.demo_capacity

    def sample(self, rng: np.random.Generator, count: int) -> ReplayBatch:
        """``count`` transitions: uniform over all stored ones, or prioritised."""
        if len(self) == 0:
            raise ValueError("cannot sample from an empty replay memory")
        weights = None
        if self.tree is None:
            u = rng.integers(0, len(self), size=count)
            index = np.where(u < self.n_demo, u, u - self.n_demo + self.demo_capacity)
        else:
            total = self.tree.total
            mass = (np.arange(count) + rng.random(count)) * (total / count)
            index = self.tree.find(np.minimum(mass, np.nextafter(total, 0.0)))
            prob = self.tree.get(index) / total
            w = (len(self) * prob) ** (-self.beta)
            weights = (w / w.max()).astype(np.float32)
        return ReplayBatch(index, self.obs[index], self.action[index], self.reward[index],
                           self.next_obs[index], self.discount[index], weights)

    def update_priorities(self, index: np.ndarray, td_error: np.ndarray) -> None:
        """p_i = (|delta_i| + eps + eps_demo [exploration])^alpha (prioritised replay only)."""
        if self.tree is None:
            return
        p = np.abs(td_error) + self.eps + self.demo_eps * self.is_demo(index)
        self.max_priority = max(self.max_priority, float(p.max()) ** self.alpha)
        self.tree.set(index, p**self.alpha)
