"""The DDPG agent: acting with noise, the gradient step, soft target updates, parameter-noise
adaptation (openai/baselines ``ddpg_learner.py``; paper Sec. V-D, REPLICATION_SPEC §5).

One gradient step on a batch (s, a, r, s', discount = gamma (1 - terminal)):

* critic target y = r + discount * Q'(s', mu'(s')) (target networks, no gradient);
* critic loss (Q(s, a) - y)^2 averaged (importance-weighted under prioritised replay), plus
  critic_l2_reg / 2 * ||W||^2 over the non-output weights;
* actor loss -Q(s, mu(s)) averaged, with the critic's parameters held fixed;
* both gradients from the same pre-update parameters (as baselines computes them in one
  session run), one Adam step (baselines' ``MpiAdam``, :mod:`pegexplore.optim`) with the actor's and
  the critic's learning rates, then target <- (1 - tau) target + tau online.

Acting uses numpy snapshots of the actor (:class:`~.networks.ActorSnapshot`), refreshed after
every training phase, on observations normalised by the running statistics.
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import numpy as np
import torch

from ..optim import FlatAdam, flatten
from ..seeding import spawn, torch_generator
from .config import DDPGConfig
from .networks import Actor, ActorSnapshot, Critic, perturb_actor
from .noise import AdaptiveParamNoise, make_action_noise, parse_noise
from .normalization import RunningMeanStd
from .replay import ReplayBatch, ReplayMemory

__all__ = ["DDPGAgent"]


class _Tensors(NamedTuple):
    """A batch as tensors: (s, a, r, s', discount), the first arguments of a gradient step."""

    obs0: torch.Tensor
    act: torch.Tensor
    rew: torch.Tensor
    obs1: torch.Tensor
    disc: torch.Tensor


class DDPGAgent:
    """Networks, optimiser, noise and observation statistics of one DDPG run.

    :param cfg: the run's config (network shape, learning rates, noise...).
    :param obs_dim: observation size.
    :param act_dim: action size (actions live in [-1, 1]).
    """

    def __init__(self, cfg: DDPGConfig, obs_dim: int, act_dim: int) -> None:
        self.cfg = cfg
        gen = torch_generator(cfg.seed, "ddpg-init")
        net_args = (obs_dim, act_dim, cfg.hidden, cfg.layer_norm, cfg.output_init, gen)
        self.actor = Actor(*net_args)
        self.critic = Critic(*net_args)
        self.actor_target = copy.deepcopy(self.actor)
        self.critic_target = copy.deepcopy(self.critic)
        spec = parse_noise(cfg.noise)
        self.param_noise: AdaptiveParamNoise | None = None
        if spec.kind == "adaptive-param":
            self.param_noise = AdaptiveParamNoise(spec.std, spec.std,
                                                  cfg.param_noise_adoption_coefficient)
            self._param_gen = torch_generator(cfg.seed, "param-noise")
            self.perturbed_actor = copy.deepcopy(self.actor)
            self.adaptive_actor = copy.deepcopy(self.actor)
            for p in (*self.perturbed_actor.parameters(), *self.adaptive_actor.parameters()):
                p.requires_grad_(False)

        # One flat vector of online parameters (actor then critic), one of target parameters.
        online = [*self.actor.parameters(), *self.critic.parameters()]
        target = [*self.actor_target.parameters(), *self.critic_target.parameters()]
        self._online, grad = flatten(online)
        self._target, _ = flatten(target, with_grad=False)
        for p in target:
            p.requires_grad_(False)
        for net in (self.actor, self.critic, self.actor_target, self.critic_target):
            net.refresh()
        n_actor = sum(p.numel() for p in self.actor.parameters())
        lr = torch.full_like(self._online, cfg.critic_lr)
        lr[:n_actor] = cfg.actor_lr
        l2 = torch.zeros_like(self._online)
        l2_ids = {id(w) for w in self.critic.l2_weights()}
        offset = 0
        for p in online:
            if id(p) in l2_ids:
                l2[offset:offset + p.numel()] = cfg.critic_l2_reg
            offset += p.numel()
        self.optimizer = FlatAdam(self._online, grad, lr, l2, betas=(0.9, 0.999), eps=1e-8)

        self.obs_rms = RunningMeanStd(obs_dim, cfg.normalize_observations, cfg.obs_clip)
        self.action_noise = make_action_noise(spec, act_dim, spawn(cfg.seed, "action-noise"),
                                              theta=cfg.ou_theta, dt=cfg.ou_dt)
        self.policy = ActorSnapshot(self.actor)
        self.behaviour = self.policy
        self.n_updates = 0
        self.last_distance = float("nan")

    # ---- acting -----------------------------------------------------------------------------
    def reset(self) -> None:
        """Start of an episode: reset the action noise, re-perturb the acting actor."""
        if self.action_noise is not None:
            self.action_noise.reset()
        if self.param_noise is not None:
            perturb_actor(self.actor, self.perturbed_actor, self.param_noise.current_std,
                          self._param_gen)
            self.behaviour = ActorSnapshot(self.perturbed_actor)

    def act(self, obs: np.ndarray, explore: bool = True) -> np.ndarray:
        """Action in [-1, 1] for one observation: the (perturbed) actor plus action noise,
        clipped; ``explore=False`` gives the deterministic policy mu(s)."""
        x = self.obs_rms.normalize(obs)
        if not explore:
            return self.policy(x)
        a = self.behaviour(x)
        if self.action_noise is not None:
            a = a + self.action_noise()
        return np.clip(a, -1.0, 1.0)

    # ---- learning ---------------------------------------------------------------------------
    def _tensors(self, b: ReplayBatch) -> _Tensors:
        """(s, a, r, s', discount) of a batch as tensors, states normalised with the current
        statistics (as baselines normalises inside its graph)."""
        def states(x: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(self.obs_rms.normalize(x).astype(np.float32))

        reward = b.reward * np.float32(self.cfg.reward_scale)
        return _Tensors(states(b.obs), torch.from_numpy(b.action),
                        torch.from_numpy(reward)[:, None], states(b.next_obs),
                        torch.from_numpy(b.discount)[:, None])

    def train(self, memory: ReplayMemory, rng: np.random.Generator, steps: int) -> dict:
        """``steps`` gradient steps on batches from ``memory`` (uniform batches are drawn and
        normalised in one go), parameter-noise adaptation every
        ``param_noise_adaption_interval`` of them; returns mean losses."""
        cfg, bs = self.cfg, self.cfg.batch_size
        losses = np.zeros((steps, 2))
        whole = None if memory.prioritized else self._tensors(memory.sample(rng, steps * bs))
        for i in range(steps):
            if whole is not None:
                batch, weights = _Tensors._make(t[i * bs:(i + 1) * bs] for t in whole), None
            else:
                b = memory.sample(rng, bs)
                batch, weights = self._tensors(b), torch.from_numpy(b.weights)[:, None]
            if self.param_noise is not None and i % cfg.param_noise_adaption_interval == 0:
                self.adapt_param_noise(batch[0])
            td, losses[i, 0], losses[i, 1] = self._gradient_step(*batch, weights)
            if whole is None:
                memory.update_priorities(b.indices, td.numpy()[:, 0])
        self.policy = ActorSnapshot(self.actor)
        if self.param_noise is None:  # the perturbed actor only changes at episode starts
            self.behaviour = self.policy
        return {"critic_loss": float(losses[:, 0].mean()) if steps else float("nan"),
                "actor_loss": float(losses[:, 1].mean()) if steps else float("nan")}

    def _gradient_step(self, obs0: torch.Tensor, act: torch.Tensor, rew: torch.Tensor,
                       obs1: torch.Tensor, disc: torch.Tensor,
                       weights: torch.Tensor | None) -> tuple[torch.Tensor, float, float]:
        with torch.no_grad():
            y = rew + disc * self.critic_target(obs1, self.actor_target(obs1))
        h1 = self.critic.features(obs0)
        td = self.critic.head(h1, act) - y
        sq = td * td if weights is None else weights * td * td
        critic_loss = sq.mean()
        actor_loss = -self.critic.head(h1.detach(), self.actor(obs0), frozen=True).mean()
        self.optimizer.zero_grad()
        (critic_loss + actor_loss).backward()
        self.optimizer.step()
        with torch.no_grad():
            self._target.lerp_(self._online, self.cfg.tau)
        self.n_updates += 1
        return td.detach(), critic_loss.item(), actor_loss.item()

    @torch.no_grad()
    def adapt_param_noise(self, obs: torch.Tensor) -> float:
        """Perturb a second copy of the actor with the current std, measure
        d = sqrt(mean((mu(s) - mu~(s))^2)) on the (normalised) states ``obs`` and adapt."""
        assert self.param_noise is not None
        perturb_actor(self.actor, self.adaptive_actor, self.param_noise.current_std,
                      self._param_gen)
        d = torch.sqrt(torch.mean((self.actor(obs) - self.adaptive_actor(obs)) ** 2)).item()
        self.param_noise.adapt(d)
        self.last_distance = d
        return d

    @property
    def param_noise_std(self) -> float:
        """The current parameter-noise std (NaN without parameter noise)."""
        return self.param_noise.current_std if self.param_noise is not None else float("nan")
