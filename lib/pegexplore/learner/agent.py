"""The learner of the paper's Sec. IV (:class:`Learner`): the bootstrapped advantage network
(or the Q-net baseline) with one replay memory per head, its gradient steps (the targets of
:mod:`pegexplore.learner.targets`, autograd or :mod:`pegexplore.learner.fused`), its actions
(the UCB, :mod:`pegexplore.learner.ucb`) and its checkpoints.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from ..io import atomic_open
from ..optim import FlatOptimiser, flatten_parameters
from ..seeding import spawn, torch_generator
from .config import LearnerConfig, UpdateRule
from .ensemble import BootstrappedEnsemble
from .fused import FusedStep, StepMask
from .layers import sample_actions
from .networks import AdvantageEnsemble, QEnsemble
from .replay import Batch, EnsembleReplay
from .targets import compute_targets, draw_bhat
from .update_start import UpdateMask, resolve_update_start, update_mask

__all__ = ["Learner", "head_groups", "make_network"]


def head_groups(net: BootstrappedEnsemble) -> Tensor:
    """The optimiser group of every element of the flat parameter vector
    (:func:`~pegexplore.optim.flatten_parameters`): 0 for the shared state-MLP and the value
    stream, ``1 + b`` for head b's action- and head-MLP."""
    parts = []
    for name, p in net.named_parameters():
        if name.startswith(("action_mlp.", "head_mlp.")):
            assert p.shape[0] == net.n_heads, name
            parts.append(torch.arange(1, net.n_heads + 1).repeat_interleave(p[0].numel()))
        else:
            parts.append(torch.zeros(p.numel(), dtype=torch.int64))
    return torch.cat(parts)


def make_network(
    cfg: LearnerConfig, state_dim: int, action_dim: int, generator: torch.Generator
) -> BootstrappedEnsemble:
    """The network ``cfg.network`` selects, initialised from ``generator``."""
    if cfg.network == "q":
        return QEnsemble(state_dim, action_dim, cfg.n_heads, cfg.hidden, cfg.leaky_slope,
                         generator)
    return AdvantageEnsemble(state_dim, action_dim, cfg.n_heads, cfg.hidden, cfg.leaky_slope,
                             generator, cfg.advantage_bias_init, cfg.advantage_output)


class Learner:
    """Bootstrapped advantage learner (or the Q-net baseline) with its replay memories.

    :param cfg: the learner's settings.
    :param state_dim: state size.
    :param action_dim: action size; actions live in ``[-1, 1]^action_dim``.
    :param seed: seed of every random draw (initial weights, batches, target heads, sampled
        actions, memory choice), each from its own generator (:mod:`pegexplore.seeding`).
    :param update_start: the rule :attr:`LearnerConfig.update_start` resolves to for the task
        (:func:`resolve_update_start`); ``None``: ``cfg.update_start`` on a v0 task.

    The exploration loop calls :meth:`begin_episode` at each episode start, then per env step
    :meth:`act` (or the planner's :meth:`max_ucb`), :meth:`observe` and :meth:`update`.
    """

    def __init__(self, cfg: LearnerConfig, state_dim: int, action_dim: int, seed: int,
                 update_start: UpdateRule | None = None):
        self.cfg = cfg
        self.state_dim, self.action_dim, self.seed = state_dim, action_dim, seed
        self.update_rule: UpdateRule = (resolve_update_start(cfg.update_start)
                                        if update_start is None else update_start)
        """When heads and value stream start learning (:func:`update_mask`)."""
        self.net = make_network(cfg, state_dim, action_dim, torch_generator(seed, "learner/init"))
        self.flat = flatten_parameters(self.net)
        self.target = self.net
        self.target_flat = self.flat
        if cfg.target_network == "polyak":
            self.target = copy.deepcopy(self.net).requires_grad_(False)
            self.target_flat = flatten_parameters(self.target)
        self.memory = EnsembleReplay(cfg.n_heads, cfg.capacity, state_dim, action_dim,
                                     cfg.memory_choice)
        self.optim = FlatOptimiser(self.flat, cfg.optimiser, cfg.lr, head_groups(self.net))
        self.batch_rng = spawn(seed, "learner/batches")
        self.memory_rng = spawn(seed, "learner/memory")
        self.target_gen = torch_generator(seed, "learner/target-actions")
        self.act_gen = torch_generator(seed, "learner/act")
        self.plan_gen = torch_generator(seed, "learner/plan")
        self.n_updates = 0
        """Gradient steps taken so far."""
        self.head_updates = np.zeros(cfg.n_heads, np.int64)
        """Gradient steps each head took (all of them but under ``per_head``)."""
        self.fused_step: Any = None
        if cfg.update_impl == "fused":
            self.fused_step = FusedStep(self)

    # -- data ------------------------------------------------------------------------------
    def begin_episode(self) -> int:
        """Choose the memory of the episode that starts now; return its index."""
        return self.memory.start_episode(self.memory_rng)

    def observe(self, s, a, r: float, s2, terminated: bool) -> None:
        """Store a transition in the current episode's memory (``terminated``: ``s2`` is a
        terminal state; a time-limit truncation is not)."""
        self.memory.add(s, a, r, s2, terminated)

    # -- learning --------------------------------------------------------------------------
    def update(self) -> dict[str, float]:
        """``cfg.updates_per_step`` gradient steps of the heads and of V.

        A no-op returning ``{}`` until the memories hold the data :attr:`update_rule` asks
        for (:func:`update_mask`); else the last step's losses and the number of steps so far.
        """
        mask = self.update_mask()
        if mask is None:
            return {}
        for _ in range(self.cfg.updates_per_step):
            stats = self.gradient_step(*self.draw(), mask=None if mask.full else mask)
        return stats

    def update_mask(self) -> UpdateMask | None:
        """What a gradient step would move now (:func:`update_mask` on the memory sizes)."""
        return update_mask(self.memory.size, self.cfg.batch_size, self.update_rule)

    def draw(self) -> tuple[Batch, Tensor, Tensor]:
        """The random inputs of one gradient step: per-head batches, target heads ``bhat``
        and the candidate actions of the targets' argmax (an empty memory's rows are its
        first slot's zeros, masked out of the step)."""
        cfg = self.cfg
        idx = self.memory.sample_indices(self.batch_rng, cfg.batch_size,
                                         empty_ok=self.update_rule == "per_head")
        bhat = draw_bhat(self.batch_rng, cfg.n_heads, cfg.batch_size, cfg.bhat == "same")
        actions = sample_actions(cfg.n_samples, self.action_dim, self.target_gen)
        return self.memory.gather(idx), torch.from_numpy(bhat), actions

    def gradient_step(self, batch: Batch, bhat: Tensor, actions: Tensor,
                      mask: UpdateMask | None = None) -> dict[str, float]:
        """One gradient step of both streams on ``batch`` (see :func:`compute_targets`);
        ``mask``: only its heads step, the value loss is the mean over its memories' rows
        (``None``: everything, the all-memories step)."""
        if self.fused_step is not None:
            return self.fused_step.step(batch, bhat, actions, mask)
        y = compute_targets(self.target, batch, bhat, actions, self.cfg.gamma,
                            self.cfg.value_target)
        net = self.net
        fs = net.state_features(batch.obs)  # (H, N, hidden)
        pred = net.heads_from_features(fs, net.action_features(batch.action))
        y_heads = y.heads
        if mask is not None:  # a head without its batch: target = prediction, no gradient
            y_heads = torch.where(torch.from_numpy(mask.heads)[:, None], y_heads, pred.detach())
        # sum over heads of each head's mean loss (= n_heads x the mean over all)
        loss_heads = self._loss(pred, y_heads) * self.cfg.n_heads
        loss = loss_heads
        stats = {}
        if y.value is not None:  # the advantage network's value target
            assert isinstance(net, AdvantageEnsemble)
            v, y_value = net.value_from_features(fs), y.value
            if mask is not None:
                rows = torch.from_numpy(mask.value)
                v, y_value = v[rows], y_value[rows]
            loss_value = self._loss(v, y_value)
            loss = loss + loss_value
            stats["loss_value"] = loss_value.detach()
        self.apply_gradients(loss, mask)
        stats["loss_heads"] = loss_heads.detach() / self._heads_stepping(mask)
        out = {k: float(v) for k, v in stats.items()}
        out["n_updates"] = float(self.n_updates)
        return out

    def _heads_stepping(self, mask: UpdateMask | None) -> int:
        """The number of heads ``mask`` steps (at least 1: the divisor of the mean loss)."""
        return self.cfg.n_heads if mask is None else max(1, int(mask.heads.sum()))

    def apply_gradients(self, loss: Tensor, mask: UpdateMask | None = None) -> None:
        """Backpropagate ``loss``, take one optimiser step, move the target network."""
        grad = self.flat.grad
        assert grad is not None
        grad.zero_()
        loss.backward()
        self.finish_step(mask)

    def finish_step(self, mask: StepMask | None = None) -> None:
        """Given the gradients in the flat vector: one optimiser step (of the shared part and
        ``mask``'s heads; all when ``None``), move the target network (the same parts), count
        the step."""
        heads = np.ones(self.cfg.n_heads, bool) if mask is None else mask.heads
        active = np.concatenate([[True], heads])  # group 0: state-MLP and value stream
        self.optim.step(active)
        self.net.weights_changed()
        if self.target is not self.net:
            tau: float | Tensor = self.cfg.tau
            if not heads.all():
                tau = self.optim.spread(active * self.cfg.tau)
            with torch.no_grad():
                self.target_flat.lerp_(self.flat, tau)
            self.target.weights_changed()
        self.n_updates += 1
        self.head_updates += heads

    def _loss(self, pred: Tensor, target: Tensor) -> Tensor:
        """Mean regression loss (``cfg.loss``) of ``pred`` toward ``target``."""
        if self.cfg.loss == "huber":
            return F.huber_loss(pred, target, delta=self.cfg.huber_delta)
        return F.mse_loss(pred, target)

    # -- acting ----------------------------------------------------------------------------
    def act(self, s, criterion: Literal["ucb", "mean"] = "ucb") -> np.ndarray:
        """``argmax_a`` of the UCB (greedy exploration, Sec. IV) or of the mean advantage over
        ``cfg.act_samples`` sampled actions at state ``s (S,)`` -> action ``(A,)`` in [-1, 1]."""
        st = torch.as_tensor(np.asarray(s, np.float32).reshape(1, self.state_dim))
        a, _ = self._best_action(st, self.cfg.act_samples, criterion, self.cfg.kappa,
                                 self.cfg.spread, generator=self.act_gen)
        return a[0].numpy()

    def max_ucb(self, states, actions=None) -> np.ndarray:
        """``max_a UCB(s_i, a)`` for ``states (N, S)`` -> ``(N,)`` float64: the planner's
        objective terms (Sec. IV, global exploration). ``actions (M, A)``: a fixed candidate
        set (deterministic objective); else ``cfg.act_samples`` fresh ones per call."""
        st = torch.as_tensor(np.asarray(states, np.float32).reshape(-1, self.state_dim))
        if actions is not None:
            actions = torch.as_tensor(np.asarray(actions, np.float32))
        _, score = self._best_action(st, self.cfg.act_samples, "ucb", self.cfg.kappa,
                                     self.cfg.spread, generator=self.plan_gen, actions=actions)
        return score.numpy().astype(np.float64)

    def _best_action(self, *args: Any, **kwargs: Any) -> tuple[Tensor, Tensor]:
        """The network's :meth:`~pegexplore.learner.ensemble.BootstrappedEnsemble.best_action`, or
        the fused path's equivalent (:attr:`LearnerConfig.update_impl`)."""
        if self.fused_step is not None:
            return self.fused_step.best_action(*args, **kwargs)
        return self.net.best_action(*args, **kwargs)

    # -- checkpoints -----------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Networks, optimiser and generator states (tensors and plain values only; the replay
        memories are saved separately, :meth:`EnsembleReplay.save`)."""
        return {
            "net": self.net.state_dict(),
            "target": self.target.state_dict(),
            "optim": self.optim.state_dict(),
            "n_updates": self.n_updates,
            "head_updates": torch.from_numpy(self.head_updates.copy()),
            # the generators' keys: their attribute names with a leading underscore (the
            # checkpoint format)
            "numpy_rngs": {f"_{k}": getattr(self, k).bit_generator.state
                           for k in ("batch_rng", "memory_rng")},
            "torch_rngs": {f"_{k}": getattr(self, k).get_state()
                           for k in ("target_gen", "act_gen", "plan_gen")},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned."""
        self.net.load_state_dict(state["net"])
        if self.target is not self.net:
            self.target.load_state_dict(state["target"])
        self.optim.load_state_dict(state["optim"])
        self.n_updates = int(state["n_updates"])
        # a checkpoint from before per-head counts: every head took every step
        self.head_updates[:] = np.asarray(state.get("head_updates", self.n_updates))
        for k, v in state["numpy_rngs"].items():
            getattr(self, k.removeprefix("_")).bit_generator.state = v
        for k, v in state["torch_rngs"].items():
            getattr(self, k.removeprefix("_")).set_state(v)

    def __deepcopy__(self, memo: dict) -> Learner:
        """An independent copy (rebuilt, so its parameters alias its own flat vector)."""
        new = Learner(self.cfg, self.state_dim, self.action_dim, self.seed, self.update_rule)
        new.load_state_dict(copy.deepcopy(self.state_dict(), memo))
        new.memory = copy.deepcopy(self.memory, memo)
        return new

    def save(self, path: str | Path) -> None:
        """``torch.save`` of :meth:`state_dict` to ``path``, atomically."""
        with atomic_open(path, "wb") as f:
            torch.save(self.state_dict(), f)

    def load(self, path: str | Path) -> None:
        """Restore a file written by :meth:`save` (``torch.load(weights_only=True)``)."""
        self.load_state_dict(torch.load(path, weights_only=True))
