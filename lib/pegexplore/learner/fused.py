"""A fused gradient step of the learner (:attr:`LearnerConfig.update_impl` ``= "fused"``).

The same update as :meth:`pegexplore.learner.agent.Learner.gradient_step` (the targets of
Sec. IV, both regression losses, backward, optimiser step, Polyak average), written without
autograd: a hand-written forward and backward pass through the small per-head MLPs of
:mod:`pegexplore.learner.networks` (:mod:`pegexplore.learner.fused_ops`: one batched
``baddbmm``/``bmm`` per layer and direction, the leaky ReLU's derivative from its saved
pre-activation; the loss's gradient in closed form), with the weight gradients written
straight into the views of the learner's flat gradient vector
(:func:`pegexplore.optim.flatten_parameters`), so no zeroing and no autograd graph.

At the figures' shapes (hidden 32, 10 heads, 2 transitions per head) the cost of an update is
the targets' grid and eager torch's per-op overhead, not the arithmetic of the loss. Both paths
dispatch about 300 aten ops per step (counted with a dispatch mode; here a third are views),
but this one builds no autograd graph and runs no autograd engine; ``make bench`` has the
comparison (``explore.fused_*``, ``nets.*fused_step``).

The numbers equal the autograd path's up to float rounding (summation order), not bitwise
(tests/learner/test_fused_update.py checks the tolerance), so ``update_impl`` is part of the
hash of the runs that use ``fused``.
"""

from __future__ import annotations

from typing import Literal, Protocol

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from .ensemble import BootstrappedEnsemble, Criterion
from .fused_ops import (
    action_terms,
    augmented_transposed,
    detached_layers,
    grid_feature_major,
    layer_grads,
    mlp_apply,
    mlp_backward,
    mlp_forward,
    output_backward,
)
from .layers import sample_actions
from .networks import AdvantageEnsemble
from .replay import Batch
from .ucb import Spread, ucb_from_heads

__all__ = ["FusedStep", "NetView", "StepMask", "StepOwner", "fused_targets"]


class NetView:
    """Detached layers of one network (the online one or the target)."""

    def __init__(self, net: BootstrappedEnsemble):
        self.net = net
        self.state = detached_layers(net.state_mlp)
        self.action = detached_layers(net.action_mlp)
        self.head = detached_layers(net.head_mlp)
        self.value = detached_layers(net.value_mlp) if isinstance(net, AdvantageEnsemble) else None
        self.slope = net.head_mlp.slope


def fused_targets(
    view: NetView, batch: Batch, bhat: Tensor, actions: Tensor, gamma: float,
    value_target: Literal["behaviour", "greedy"],
) -> tuple[Tensor | None, Tensor]:
    """:func:`pegexplore.learner.targets.compute_targets` on detached weights: ``(value, heads)``,
    ``(n_heads, batch)`` each (``value`` ``None`` for the Q-net)."""
    net, slope = view.net, view.slope
    n_heads, n = batch.reward.shape
    k = n_heads * n
    split = view.value is not None
    s_dim = net.state_dim
    s2 = batch.next_obs.reshape(1, k, s_dim)
    states = torch.cat([s2, batch.obs.reshape(1, k, s_dim)], 1) if split else s2
    fs = mlp_apply(view.state, states, slope)[0]  # (k or 2k, hidden)
    fa = mlp_apply(view.action, actions.expand(n_heads, -1, -1), slope)
    grid = grid_feature_major(net, view.head, fs[:k], action_terms(view.head, fa))  # (H, k, M)
    mu = grid.mean(0)
    pi = mu.argmax(1)
    rows = torch.arange(k)
    head_next = grid[bhat.reshape(-1), rows, pi]
    reward = batch.reward.reshape(-1)
    discount = (1.0 - batch.terminated.reshape(-1)) * gamma
    if not split:
        return None, (reward + discount * head_next).view(n_heads, n)
    assert view.value is not None
    v = mlp_apply(view.value, fs.unsqueeze(0), slope).view(-1)
    v2, v1 = v[:k], v[k:]
    nxt = v2 + mu[rows, pi] if value_target == "greedy" else v2
    value = reward + discount * nxt
    heads = reward + discount * (v2 + head_next) - v1
    return value.view(n_heads, n), heads.view(n_heads, n)


class _StepSettings(Protocol):
    """The learner settings a fused step reads
    (:class:`~pegexplore.learner.config.LearnerConfig`)."""

    @property
    def gamma(self) -> float: ...
    @property
    def loss(self) -> Literal["mse", "huber"]: ...
    @property
    def huber_delta(self) -> float: ...
    @property
    def value_target(self) -> Literal["behaviour", "greedy"]: ...


class StepMask(Protocol):
    """The parts of the learner a step moves
    (:class:`~pegexplore.learner.update_start.UpdateMask`)."""

    @property
    def heads(self) -> np.ndarray:
        """``(H,)`` bool: the heads that step."""
    @property
    def value(self) -> np.ndarray:
        """``(H,)`` bool: the memories whose rows enter the value loss."""


class StepOwner(Protocol):
    """What :class:`FusedStep` uses of its learner (:class:`~pegexplore.learner.agent.Learner`,
    which builds it: a protocol, so this module does not import the learner back)."""

    @property
    def cfg(self) -> _StepSettings: ...
    @property
    def net(self) -> BootstrappedEnsemble: ...
    @property
    def target(self) -> BootstrappedEnsemble: ...
    @property
    def n_updates(self) -> int: ...
    def finish_step(self, mask: StepMask | None = None) -> None:
        """One optimiser step from the gradients in the flat vector (of ``mask``'s heads
        and the shared part), the target's move."""


class FusedStep:
    """The gradient step of ``learner`` without autograd (module docstring).

    Holds detached views of the online and target networks' weights and the gradient views
    of the online network; valid while the learner's flat parameter vectors are the ones it
    was built with (:class:`~pegexplore.learner.agent.Learner` builds it once, after flattening).
    """

    def __init__(self, learner: StepOwner):
        self.learner = learner
        net = learner.net
        self.online = NetView(net)
        self.target = self.online if learner.target is net else NetView(learner.target)
        self.grads = {"state": layer_grads(net.state_mlp), "action": layer_grads(net.action_mlp),
                      "head": layer_grads(net.head_mlp)}
        if isinstance(net, AdvantageEnsemble):
            self.grads["value"] = layer_grads(net.value_mlp)
        self._weights: tuple[tuple[int, int], list[Tensor]] | None = None
        self._actions: tuple[tuple[int, int], Tensor, Tensor] | None = None

    @torch.inference_mode()
    def best_action(
        self, s: Tensor, n_samples: int, criterion: Criterion, kappa: float, spread: Spread,
        generator: torch.Generator | None = None, actions: Tensor | None = None,
    ) -> tuple[Tensor, Tensor]:
        """:meth:`BootstrappedEnsemble.best_action` of the online network (same arguments,
        same random draws) through :func:`grid_feature_major`; the layers' transposes and,
        for a fixed candidate set (the planner's), the action side are kept while the weights
        are unchanged."""
        if criterion not in ("mean", "ucb"):
            raise ValueError(f"criterion={criterion!r} is invalid: must be 'mean' or 'ucb'")
        on = self.online
        net = on.net
        given = actions is not None
        if actions is None:
            actions = sample_actions(n_samples, net.action_dim, generator)
        key = net.weights_key()
        if self._weights is None or self._weights[0] != key:
            self._weights = (key, augmented_transposed(on.head[1:]))
        cached = self._actions
        if given and cached is not None and cached[0] == key and torch.equal(cached[1], actions):
            pa = cached[2]
        else:
            fa = mlp_apply(on.action, actions.expand(net.n_heads, -1, -1), on.slope)
            pa = action_terms(on.head, fa)
            if given:
                self._actions = (key, actions.clone(), pa)
        fs = mlp_apply(on.state, s.reshape(1, -1, net.state_dim), on.slope)[0]
        g = grid_feature_major(net, on.head, fs, pa, self._weights[1])
        score = g.mean(0) if criterion == "mean" else ucb_from_heads(g, kappa, spread)
        best, idx = score.max(dim=1)
        return actions[idx], best

    def _loss_grad(self, pred: Tensor, target: Tensor, scale: float,
                   rows: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """Mean loss of ``pred`` toward ``target`` and ``scale`` x its gradient; ``rows``
        (bool, one per row): the mean over those rows only, zero gradient elsewhere."""
        cfg = self.learner.cfg
        if rows is not None:
            target = torch.where(rows[:, None], target, pred)
        diff = pred - target
        n = diff.numel() if rows is None else int(rows.sum()) * diff.shape[1]
        if cfg.loss == "huber":
            if rows is not None:
                loss = F.huber_loss(pred, target, delta=cfg.huber_delta, reduction="sum") / n
            else:
                loss = F.huber_loss(pred, target, delta=cfg.huber_delta)
            return loss, diff.clamp_(-cfg.huber_delta, cfg.huber_delta).mul_(scale / n)
        return torch.dot(diff.view(-1), diff.view(-1)) / n, diff.mul_(2.0 * scale / n)

    @torch.no_grad()
    def step(self, batch: Batch, bhat: Tensor, actions: Tensor,
             mask: StepMask | None = None) -> dict[str, float]:
        """One gradient step (same contract as :meth:`Learner.gradient_step`)."""
        learner = self.learner
        cfg = learner.cfg
        on = self.online
        net, slope = on.net, on.slope
        y_value, y_heads = fused_targets(self.target, batch, bhat, actions, cfg.gamma,
                                         cfg.value_target)
        n_heads, n = batch.reward.shape
        # forward: state-MLP on s, action-MLP on a, head-MLP on the sum, value-MLP on f_s
        fs, s_in, s_pre = mlp_forward(on.state, batch.obs.reshape(1, n_heads * n, -1), slope)
        fa, a_in, a_pre = mlp_forward(on.action, batch.action, slope)
        z = fs.view(n_heads, n, -1) + fa
        x, h_in, h_pre = mlp_forward(on.head, z, slope)
        x = x.squeeze(-1)
        pred = net.head_output(x)
        if mask is not None:  # a head without its batch: target = prediction, no gradient
            y_heads = torch.where(torch.from_numpy(mask.heads)[:, None], y_heads, pred)
        # the loss is the sum over heads of each head's mean: n_heads x the mean over all
        loss_heads, d_pred = self._loss_grad(pred, y_heads, float(n_heads))
        dx = output_backward(net, x, d_pred).unsqueeze(-1)
        dz = mlp_backward(on.head, self.grads["head"], h_in, h_pre, dx, slope, True)
        assert dz is not None
        mlp_backward(on.action, self.grads["action"], a_in, a_pre, dz, slope, False)
        dfs = dz.view(1, n_heads * n, -1)
        stats: dict[str, Tensor] = {}
        if on.value is not None:
            assert y_value is not None
            v, v_in, v_pre = mlp_forward(on.value, fs, slope)
            rows = None if mask is None else torch.from_numpy(mask.value)
            loss_value, d_v = self._loss_grad(v.view(n_heads, n), y_value, 1.0, rows)
            d_fs_v = mlp_backward(on.value, self.grads["value"], v_in, v_pre,
                               d_v.view(1, -1, 1), slope, True)
            assert d_fs_v is not None
            dfs = dfs + d_fs_v
            stats["loss_value"] = loss_value
        mlp_backward(on.state, self.grads["state"], s_in, s_pre, dfs, slope, False)
        learner.finish_step(mask)
        if mask is not None:  # the mean over the heads that stepped
            loss_heads = loss_heads * (n_heads / max(1, int(mask.heads.sum())))
        stats["loss_heads"] = loss_heads
        out = {k: float(v) for k, v in stats.items()}
        out["n_updates"] = float(learner.n_updates)
        return out
