"""The regression targets of the learner's updates (paper Sec. IV): bootstrapped advantage
networks trained with separate updates of the value and the advantage streams, each head on its
own replay memory (:class:`~pegexplore.learner.agent.Learner` takes the steps).

The updates (Sec. IV, the equations after "All networks are trained..."), for a transition
``(s, a, r, s')`` with ``t = 1`` if ``s'`` is terminal:

- value, from all memories: ``V(s) <- r + (1 - t) * gamma * V(s')``;
- head ``b``, from memory ``b`` only: ``A_b(s, a) <- Q_b(s, a) - V(s)`` with
  ``Q_b(s, a) = r + (1 - t) * gamma * Q_bhat(s', pi(s'))``, ``Q_bhat = V + A_bhat``,
  ``pi(s') = argmax_a mu_A(s', a)`` over ``n_samples`` uniformly sampled actions (``mu_A`` the
  mean over heads) and ``bhat != b`` drawn uniformly (the double-Q analogue; ``bhat="same"``
  uses ``bhat = b`` for claim C9).

For the "Q-net" baseline (:class:`~pegexplore.learner.networks.QEnsemble`) the same rule without the
value stream: ``Q_b(s, a) <- r + (1 - t) * gamma * Q_bhat(s', pi(s'))``, ``pi`` the argmax of
the mean Q. The two differ only in :func:`compute_targets`.

Choices the paper leaves open (README, "Deviations from the paper"), all config fields: target
network (Polyak-averaged copy by default), loss (MSE), optimiser (Adam), batch size per head,
updates per env step, how an episode's memory is chosen (:mod:`pegexplore.learner.replay`). Each
gradient step draws ``batch_size`` transitions from every memory; the value loss uses all of
them (``n_heads * batch_size`` transitions, ``batch_size`` from each memory), head ``b``'s loss
the ones from memory ``b``. The shared state-MLP receives the gradients of both losses. One
set of ``n_samples`` actions is drawn per gradient step and shared by every state of the batch
(the argmax is over the same random candidates for all of them; fresh ones every step).
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
import torch
from torch import Tensor

from .ensemble import BootstrappedEnsemble
from .networks import AdvantageEnsemble
from .replay import Batch

__all__ = ["Targets", "compute_targets", "draw_bhat"]


def draw_bhat(rng: np.random.Generator, n_heads: int, batch_size: int, same: bool) -> np.ndarray:
    """Per-sample target head ``(n_heads, batch_size)``: row ``b`` uniform over the heads other
    than ``b`` (``b + U{1..H-1} mod H``), or ``b`` itself when ``same``."""
    heads = np.arange(n_heads)[:, None]
    if same:
        return np.broadcast_to(heads, (n_heads, batch_size)).copy()
    if n_heads < 2:
        raise ValueError("bhat != b needs at least 2 heads")
    return (heads + rng.integers(1, n_heads, size=(n_heads, batch_size))) % n_heads


class Targets(NamedTuple):
    """Regression targets of one gradient step, ``(n_heads, batch)`` each."""

    value: Tensor | None
    """``r + (1 - t) gamma V(s')`` (``None`` for the Q-net)."""
    heads: Tensor
    """Head b's target: ``Q_b - V(s)`` (advantage net) or ``Q_b`` (Q-net)."""


def compute_targets(
    net: BootstrappedEnsemble, batch: Batch, bhat: Tensor, actions: Tensor, gamma: float,
    value_target: Literal["behaviour", "greedy"] = "behaviour",
) -> Targets:
    """The targets of Sec. IV for per-head batches (module docstring), without gradients.

    ``batch`` tensors ``(H, N, ...)``, ``bhat (H, N)`` target heads, ``actions (M, A)`` the
    candidates of ``pi(s') = argmax_a mu(s', a)``. All heads are evaluated at every next state
    of every head's batch and every candidate in one batched pass (``(H, H N, M)``).
    ``value_target="greedy"`` replaces the value target by
    ``r + (1 - t) gamma (V + mu_A)(s', pi(s'))`` (:attr:`LearnerConfig.value_target`).
    """
    n_heads, n = batch.reward.shape
    k = n_heads * n
    split = isinstance(net, AdvantageEnsemble)
    with torch.inference_mode():
        s2 = batch.next_obs.reshape(k, -1)
        states = torch.cat([s2, batch.obs.reshape(k, -1)]) if split else s2
        fs = net.state_features(states)  # s' (and s: one pass)
        grid = net.grid_from_features(fs[:k], net.action_features(actions))  # (H, HN, M)
        mu = grid.mean(0)
        pi = mu.argmax(1)  # pi(s') = argmax_a mu(s', a)
        rows = torch.arange(k)
        head_next = grid[bhat.reshape(-1), rows, pi]  # A_bhat(s', pi(s'))
        reward = batch.reward.reshape(-1)
        discount = (1.0 - batch.terminated.reshape(-1)) * gamma
        if isinstance(net, AdvantageEnsemble):  # = split
            v = net.value_from_features(fs)
            v2, v1 = v[:k], v[k:]
            if value_target == "greedy":
                value = reward + discount * (v2 + mu[rows, pi])
            else:
                value = reward + discount * v2
            heads = reward + discount * (v2 + head_next) - v1  # Q_b - V(s)
        else:
            value, heads = None, reward + discount * head_next  # Q_b
    # clones leave inference mode: the loss saves its target for the backward pass
    return Targets(None if value is None else value.view(n_heads, n).clone(),
                   heads.view(n_heads, n).clone())
