"""Seeds in lockstep: K learners of one configuration as one batched computation.

The runs of one exploration configuration that differ only in their seed share a process;
their networks (the paper's Fig. 2 ensembles, Sec. IV) are stacked along the existing head
dimension, so one gradient step (targets, both losses, backward, Adam, Polyak average) and one
action selection is one set of batched ops for all of them instead of one per run: eager
torch's per-op cost (about 5 us) is paid once per tick instead of once per run.

:class:`StackedLearners` holds the stacked weights and their optimiser
(:mod:`pegexplore.learner.lockstep_stack`); every run's own
:class:`~pegexplore.learner.agent.Learner` keeps its replay memories and random generators, and
its network's parameters become views of its slice of the stacked weights (so the planner, the
health probes and checkpoints read them unchanged). The arithmetic is the fused step's
(:mod:`pegexplore.learner.fused`), applied per stacked head; every element-wise factor that
depends on the run (Adam's bias corrections, whether the run updates at all this tick) is a
per-element vector, so the same ops act on a run's numbers whoever shares the batch. The
factors are kept per run and optimiser group (the shared part, each head:
:func:`pegexplore.learner.agent.head_groups`), so a run whose learner starts its heads one at a
time (``update_start="per_head"``, :func:`pegexplore.learner.update_start.update_mask`) steps
only the heads whose memories hold a batch, as its own learner would.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from .agent import Learner
from .fused import FusedStep
from .fused_ops import (
    augmented_transposed,
    chunked_grid,
    mlp_apply,
    mlp_backward,
    mlp_forward,
    output_backward,
)
from .layers import sample_actions
from .lockstep_stack import MLPS, StackedOptimiser, StackedWeights
from .networks import AdvantageEnsemble
from .targets import draw_bhat
from .ucb import ucb_from_heads
from .update_start import UpdateMask

__all__ = ["MIN_STACK", "StackedLearners"]

MIN_STACK = 2
"""Stacks have at least this many runs: torch's ``bmm`` with a batch of one takes another
kernel (matrix-vector for one output column) whose rounding differs from the batched one's,
so a lone run would not match itself among companions."""


class StackedLearners:
    """K learners of one :class:`~pegexplore.learner.config.LearnerConfig` updated and queried as
    one batched computation (module docstring). The learners must be fresh (no step taken);
    afterwards only this object updates them."""

    def __init__(self, learners: Sequence[Learner]):
        cfg = learners[0].cfg
        if any(ln.cfg != cfg for ln in learners):
            raise ValueError("lockstep learners must share one LearnerConfig")
        if any(ln.n_updates for ln in learners):
            raise ValueError("lockstep learners must be fresh")
        rule = learners[0].update_rule
        if any(ln.update_rule != rule for ln in learners):
            raise ValueError("lockstep learners must share one update rule")
        self.runs = len(learners)
        """The real runs; a lone run gets an idle ghost companion (:data:`MIN_STACK`)."""
        learners = list(learners)
        while len(learners) < MIN_STACK:
            ghost = learners[0]
            learners.append(Learner(cfg, ghost.state_dim, ghost.action_dim, ghost.seed, rule))
        self.learners = learners
        self.cfg = cfg
        self.k, self.h = len(learners), cfg.n_heads
        net = learners[0].net
        self.split = isinstance(net, AdvantageEnsemble)
        self.net = net  # a template (its head_output, sizes and slope)
        self.slope = net.head_mlp.slope
        mlps = MLPS if self.split else MLPS[:3]
        self.online = StackedWeights([ln.net for ln in learners], mlps, True, self.h)
        polyak = learners[0].target is not learners[0].net
        self.target = (StackedWeights([ln.target for ln in learners], mlps, False, self.h) if polyak
                       else self.online)
        self.optimiser = StackedOptimiser(cfg, self.online, self.target, self.k * (1 + self.h))
        """Adam (or SGD) and the Polyak move of the stacked weights, per run and group."""
        for ln in learners:
            ln.optim = None  # type: ignore[assignment]  # this object steps them
            if ln.fused_step is not None:
                ln.fused_step = FusedStep(ln)  # its views must see the stacked storage
        self._weights_t: list[Tensor] | None = None

    # -- the update -------------------------------------------------------------------------
    def update(self, active: np.ndarray) -> None:
        """One gradient step of every run whose ``active[r]`` is true and whose learner's
        memories hold the data its rule asks for (:meth:`Learner.update_mask`; of the heads
        that mask names); the others' weights, optimiser and generators are left untouched."""
        active = self._pad(active)
        masks: list[UpdateMask | None] = [
            ln.update_mask() if a else None for ln, a in zip(self.learners, active, strict=True)]
        active &= np.array([m is not None for m in masks])
        cfg, k, h = self.cfg, self.k, self.h
        n, s_dim, a_dim = cfg.batch_size, self.net.state_dim, self.net.action_dim
        obs = np.zeros((k, h, n, s_dim), np.float32)
        act = np.zeros((k, h, n, a_dim), np.float32)
        rew = np.zeros((k, h, n), np.float32)
        nxt = np.zeros((k, h, n, s_dim), np.float32)
        term = np.zeros((k, h, n), np.float32)
        bhat = np.zeros((k, h, n), np.int64)
        actions = torch.zeros(k, cfg.n_samples, a_dim)
        heads = np.arange(h)[:, None]
        head_mask = np.ones((k, h), bool)
        value_rows = np.ones((k, h), bool)
        for r in np.flatnonzero(active):
            ln = self.learners[r]
            mask = masks[r]
            assert mask is not None
            head_mask[r], value_rows[r] = mask.heads, mask.value
            mem = ln.memory
            idx = mem.sample_indices(ln.batch_rng, n, empty_ok=ln.update_rule == "per_head")
            bhat[r] = draw_bhat(ln.batch_rng, h, n, cfg.bhat == "same")
            actions[r] = sample_actions(cfg.n_samples, a_dim, ln.target_gen)
            obs[r] = mem.obs[heads, idx]
            act[r] = mem.action[heads, idx]
            rew[r] = mem.reward[heads, idx]
            nxt[r] = mem.next_obs[heads, idx]
            term[r] = mem.terminated[heads, idx]
        full = bool(head_mask.all() and value_rows.all())
        self.step(torch.from_numpy(obs), torch.from_numpy(act), torch.from_numpy(rew),
                  torch.from_numpy(nxt), torch.from_numpy(term), torch.from_numpy(bhat),
                  actions, active, None if full else (head_mask, value_rows))

    def grid(self, stack: StackedWeights, fs: Tensor, pa: Tensor,
             weights: list[Tensor] | None = None) -> Tensor:
        """Every stacked head at its own run's states x actions: ``fs (K, R, hidden)``,
        ``pa (K H, h, M)`` (feature-major first-layer action terms) -> ``(K H, R, M)``;
        :func:`pegexplore.learner.fused_ops.grid_feature_major` with per-run states."""
        head = stack.layers["head"]
        w1, b1 = head[0]
        kh, k = pa.shape[0], fs.shape[0]
        r, m = fs.shape[1], pa.shape[2]
        hh = w1.shape[2]
        fst = fs.transpose(1, 2).unsqueeze(1).expand(k, kh // k, -1, -1).reshape(kh, -1, r)
        ps = torch.baddbmm(b1.transpose(1, 2), w1.transpose(1, 2), fst)  # (KH, h, R)
        if weights is None:
            weights = augmented_transposed(head[1:])
        c = max(1, min(self.h, self.net.chunk_bytes // (4 * (2 * hh + 1) * r * m)))
        c = -(-self.h // -(-self.h // c))  # balanced chunks of one run's heads
        return self.net.head_output(chunked_grid(ps, pa, weights, self.slope, c))

    def _targets(self, obs: Tensor, nxt: Tensor, rew: Tensor, term: Tensor, bhat: Tensor,
                 actions: Tensor) -> tuple[Tensor | None, Tensor]:
        cfg, k, h = self.cfg, self.k, self.h
        tg = self.target
        n = rew.shape[2]
        hn = h * n
        s_dim = obs.shape[-1]
        s2 = nxt.reshape(k, hn, s_dim)
        states = torch.cat([s2, obs.reshape(k, hn, s_dim)], 1) if self.split else s2
        fs = mlp_apply(tg.layers["state"], states, self.slope)  # (K, HN or 2HN, hidden)
        m = actions.shape[1]
        a = actions.unsqueeze(1).expand(k, h, m, -1).reshape(k * h, m, -1)
        fa = mlp_apply(tg.layers["action"], a, self.slope)
        pa = torch.bmm(tg.layers["head"][0][0].transpose(1, 2), fa.transpose(1, 2))
        grid = self.grid(tg, fs[:, :hn], pa).view(k, h, hn, m)
        mu = grid.mean(1)  # (K, HN, M)
        pi = mu.argmax(2)  # (K, HN)
        kk = torch.arange(k).unsqueeze(1)
        rows = torch.arange(hn).unsqueeze(0)
        head_next = grid[kk, bhat.reshape(k, hn), rows, pi]  # (K, HN)
        reward = rew.reshape(k, hn)
        discount = (1.0 - term.reshape(k, hn)) * cfg.gamma
        if not self.split:
            return None, (reward + discount * head_next).view(k * h, n)
        v = mlp_apply(tg.layers["value"], fs, self.slope).view(k, -1)
        v2, v1 = v[:, :hn], v[:, hn:]
        nx = v2 + mu[kk, rows, pi] if cfg.value_target == "greedy" else v2
        value = reward + discount * nx
        heads = reward + discount * (v2 + head_next) - v1
        return value.view(k, hn), heads.view(k * h, n)

    def _loss_grad(self, pred: Tensor, target: Tensor, scale: float,
                   per_run: np.ndarray | None = None) -> Tensor:
        """``scale`` x the gradient of each run's mean loss; ``per_run (K,)``: each run's
        count of loss terms instead of the rows' (the value loss over present memories; its
        factors rounded to float32 from float64, as a Python scalar factor is)."""
        cfg = self.cfg
        diff = pred - target
        n = diff[0].numel() * (self.h if diff.shape[0] == self.k * self.h else 1)
        first = 1.0 if cfg.loss == "huber" else 2.0
        if cfg.loss == "huber":
            diff.clamp_(-cfg.huber_delta, cfg.huber_delta)
        if per_run is not None:
            factor = (first * scale / per_run.astype(np.float64)).astype(np.float32)
            return diff.mul_(torch.from_numpy(factor[:, None]))
        return diff.mul_(first * scale / n)

    @torch.no_grad()
    def step(self, obs: Tensor, act: Tensor, rew: Tensor, nxt: Tensor, term: Tensor,
             bhat: Tensor, actions: Tensor, active: np.ndarray,
             masks: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        """One stacked gradient step on per-run batches ``(K, H, N, ...)``; ``masks``: per
        run ``(K, H)`` the heads that step and the memories that feed the value loss
        (:class:`~pegexplore.learner.update_start.UpdateMask`; ``None``: all)."""
        k, h = self.k, self.h
        n = rew.shape[2]
        on, slope, net = self.online, self.slope, self.net
        y_value, y_heads = self._targets(obs, nxt, rew, term, bhat, actions)
        fs, s_in, s_pre = mlp_forward(on.layers["state"], obs.reshape(k, h * n, -1), slope)
        fa, a_in, a_pre = mlp_forward(on.layers["action"], act.reshape(k * h, n, -1), slope)
        z = fs.view(k * h, n, -1) + fa
        x, h_in, h_pre = mlp_forward(on.layers["head"], z, slope)
        x = x.squeeze(-1)
        pred = net.head_output(x)
        heads = np.ones((k, h), bool) if masks is None else masks[0]
        if masks is not None:  # a head without its batch: target = prediction, no gradient
            y_heads = torch.where(torch.from_numpy(heads.reshape(-1, 1)), y_heads, pred)
        d_pred = self._loss_grad(pred, y_heads, float(h))
        dx = output_backward(net, x, d_pred).unsqueeze(-1)
        dz = mlp_backward(on.layers["head"], on.grads["head"], h_in, h_pre, dx, slope, True)
        assert dz is not None
        mlp_backward(on.layers["action"], on.grads["action"], a_in, a_pre, dz, slope, False)
        dfs = dz.view(k, h * n, -1)
        if self.split:
            assert y_value is not None
            v, v_in, v_pre = mlp_forward(on.layers["value"], fs, slope)
            v = v.view(k, h * n)
            per_run = None
            if masks is not None:  # each run's mean over its present memories' rows
                rows = torch.from_numpy(np.repeat(masks[1], n, axis=1))
                y_value = torch.where(rows, y_value, v)
                per_run = masks[1].sum(1) * n
            d_v = self._loss_grad(v, y_value, 1.0, per_run)
            d_fs_v = mlp_backward(on.layers["value"], on.grads["value"], v_in, v_pre,
                               d_v.view(k, -1, 1), slope, True)
            assert d_fs_v is not None
            dfs = dfs + d_fs_v
        mlp_backward(on.layers["state"], on.grads["state"], s_in, s_pre, dfs, slope, False)
        active = np.asarray(active, bool)
        groups = np.concatenate([active[:, None], heads & active[:, None]], 1).reshape(-1)
        self.optimiser.step(groups)
        for r in np.flatnonzero(active):
            ln = self.learners[r]
            ln.n_updates += 1
            ln.head_updates += heads[r]
        for ln in self.learners:
            ln.net.weights_changed()
            if ln.target is not ln.net:
                ln.target.weights_changed()
        self._weights_t = None

    # -- acting -----------------------------------------------------------------------------
    @torch.inference_mode()
    def act(self, states: np.ndarray, which: np.ndarray) -> np.ndarray:
        """``argmax_a UCB`` over ``cfg.act_samples`` fresh actions for the runs ``which``
        (each from its own ``learner/act`` generator) at ``states (K, S)`` -> ``(K, A)``
        (rows of the other runs: zeros)."""
        which = self._pad(which)
        states = np.concatenate([np.asarray(states, np.float32).reshape(self.runs, -1),
                                 np.zeros((self.k - self.runs, self.net.state_dim), np.float32)])
        cfg, k, h = self.cfg, self.k, self.h
        a_dim = self.net.action_dim
        m = cfg.act_samples
        actions = torch.zeros(k, m, a_dim)
        for r in np.flatnonzero(which):
            actions[r] = sample_actions(m, a_dim, self.learners[r].act_gen)
        on = self.online
        if self._weights_t is None:
            self._weights_t = augmented_transposed(on.layers["head"][1:])
        s = torch.as_tensor(np.asarray(states, np.float32)).view(k, 1, -1)
        fs = mlp_apply(on.layers["state"], s, self.slope)  # (K, 1, hidden)
        a = actions.unsqueeze(1).expand(k, h, m, -1).reshape(k * h, m, -1)
        fa = mlp_apply(on.layers["action"], a, self.slope)
        pa = torch.bmm(on.layers["head"][0][0].transpose(1, 2), fa.transpose(1, 2))
        g = self.grid(on, fs, pa, self._weights_t).view(k, h, 1, m)
        score = ucb_from_heads(g, cfg.kappa, cfg.spread, dim=1)  # (K, 1, M)
        idx = score[:, 0].argmax(1)
        out = actions[torch.arange(k), idx]
        out[torch.from_numpy(~np.asarray(which, bool))] = 0.0
        return out.numpy()[:self.runs]

    def _pad(self, mask: np.ndarray) -> np.ndarray:
        """A per-run mask extended with ``False`` for the ghost runs."""
        out = np.zeros(self.k, bool)
        out[:self.runs] = np.asarray(mask, bool)
        return out
