"""The learner's settings (paper Sec. IV): :class:`LearnerConfig` and the values of its
``update_start`` field (:mod:`pegexplore.learner.update_start`)."""

from __future__ import annotations

import dataclasses
from typing import Literal

from ..config import Config, legacy_field, require
from .networks import AdvantageOutput

__all__ = ["LearnerConfig", "UpdateRule", "UpdateStart"]

UpdateStart = Literal["auto", "all_memories", "per_head"]
"""The values of :attr:`LearnerConfig.update_start`."""
UpdateRule = Literal["all_memories", "per_head"]
"""The rule ``update_start`` resolves to (:func:`resolve_update_start`)."""


@dataclasses.dataclass(frozen=True)
class LearnerConfig(Config):
    """The bootstrapped advantage learner (Sec. IV) and its ablations."""

    network: Literal["advantage", "q"] = "advantage"
    """``advantage``: the paper's V/A network (Fig. 2); ``q``: the "Q-net" baseline of Fig. 3
    (bootstrapped Q heads, last MLP widened to the same parameter count)."""
    n_heads: int = 10
    """Bootstrap heads B (= replay memories). The paper does not give B; 10 is our choice."""
    hidden: int = 32
    """Width of every layer of the four 4-layer MLPs (the paper gives none); 71k parameters
    at the defaults. The update's cost grows about as hidden^2 (``make bench``: ``nets.``);
    32 keeps it near 3 ms on one core."""
    leaky_slope: float = 0.01
    """Negative slope of the leaky ReLUs (the usual 0.01 of Maas et al., the paper's [26])."""
    advantage_bias_init: float = 1.0
    """Initial bias of the advantage-MLP's last layer (before the ReLU and the sign flip): a
    positive value starts every head at ``A ~ -advantage_bias_init`` with live gradients;
    with the usual small random bias about half the heads start (and stay) dead at ``A = 0``.
    Not used by the Q-net (linear output)."""
    advantage_output: AdvantageOutput = legacy_field("neg_relu", legacy="neg_relu")
    """Map from the advantage-MLP's output to ``A``: ``neg_relu`` = ``-ReLU``, the paper's
    (a head whose pre-activation is negative everywhere gets no gradient and stays at
    ``A = 0``: dead); ``neg_softplus`` and ``neg_leaky_relu`` have no zero-gradient region
    (:data:`pegexplore.learner.networks.AdvantageOutput`). Not used by the Q-net."""
    value_target: Literal["behaviour", "greedy"] = legacy_field("behaviour", legacy="behaviour")
    """Target of the value stream: ``behaviour`` = the paper's literal
    ``V(s) <- r + (1 - t) gamma V(s')`` on replay (TD(0): the value of the data's behaviour
    policy); ``greedy`` = ``V(s) <- r + (1 - t) gamma (V + mu_A)(s', pi(s'))``, the value of
    the greedy policy, under which ``A(s, pi(s)) = 0`` is the consistent fixed point. Not used
    by the Q-net."""
    gamma: float = 0.99
    """Discount factor (the paper does not give it)."""
    lr: float = 1e-3
    """Learning rate of the optimiser."""
    optimiser: Literal["adam", "sgd"] = "adam"
    """``adam`` (default) or plain ``sgd``; the paper says "stochastic gradient descent"."""
    loss: Literal["mse", "huber"] = "mse"
    """Regression loss of both streams toward their targets."""
    huber_delta: float = 1.0
    """Threshold of the Huber loss (used when ``loss="huber"``)."""
    batch_size: int = 2
    """Transitions drawn from each memory per gradient step: head b's batch; the value
    stream's batch is the ``n_heads * batch_size`` transitions together (20 at the
    defaults). With one update per env step each stored transition is replayed about
    ``n_heads * batch_size`` times (20; DQN's defaults give 8, DDPG's baselines 32). The
    targets' argmax evaluates ``n_heads^2 * batch_size * n_samples`` rows, the update's hot
    part: 2 keeps a 100-episode run within its 120 s (4 costs about 1.5 ms more per
    update)."""
    updates_per_step: int = 1
    """Gradient steps per :meth:`Learner.update` call (one call per env step)."""
    n_samples: int = 100
    """Sampled actions for the argmax in the targets (the paper: 100; claim C10)."""
    act_samples: int = 100
    """Sampled actions for :meth:`Learner.act` and :meth:`Learner.max_ucb`."""
    bhat: Literal["other", "same"] = "other"
    """Head evaluating the target action: ``other`` = uniform over the other heads (the
    paper's double-Q analogue), ``same`` = the head itself (ablation, claim C9)."""
    kappa: float = 1.96
    """UCB weight of the spread (footnote 1: 1.96)."""
    spread: Literal["var", "std"] = "var"
    """Spread in the UCB: ``var`` = the variance over heads, as the paper writes; ``std`` =
    the standard deviation."""
    target_network: Literal["polyak", "none"] = "polyak"
    """Networks evaluating the targets: ``polyak`` = a slowly tracking copy (tau below),
    ``none`` = the online networks themselves. The paper does not say."""
    tau: float = 0.05
    """Polyak rate: after each gradient step target <- (1 - tau) target + tau online (a
    time constant of 20 steps, a tenth of an episode; DDPG's 0.01 would be 100)."""
    capacity: int = 50_000
    """Transitions per memory (ring buffer); 100 episodes of 200 steps fill about 2000 per
    memory with 10 heads."""
    memory_choice: Literal["cycle", "uniform"] = "cycle"
    """How an episode's memory is chosen: ``cycle`` = every memory once per block of
    ``n_heads`` episodes in random order, ``uniform`` = independently uniform."""
    update_impl: Literal["autograd", "fused"] = legacy_field("autograd", legacy="autograd")
    """How a gradient step is computed: ``autograd`` = torch's autograd (the reference);
    ``fused`` = the hand-written forward and backward of :mod:`pegexplore.learner.fused` (the same
    update up to float rounding, faster at the figures' shapes: ``make bench``), whose
    feature-major grid also serves :meth:`Learner.act` and :meth:`Learner.max_ucb`. Every
    other option is supported by both. The network's own methods (``best_action``, ``grid``,
    ``value``) are the same on both paths."""

    update_start: UpdateStart = legacy_field("auto", legacy="auto")
    """When the heads start learning (Sec. IV: each head "is updated independently with data
    from its separate replay memory"; docs/learner-update-start.md): ``all_memories`` = no
    gradient step until every memory holds ``batch_size`` transitions; ``per_head`` = head b
    steps once memory b holds ``batch_size`` transitions, the value stream (and the shared
    state-MLP) once all memories together do, on the transitions of the non-empty memories,
    and a head without its batch takes no step (its weights and Adam moments stay, its
    Adam step count too); ``auto`` = ``all_memories`` on the v0 tasks, ``per_head`` on v1
    (:func:`resolve_update_start`). Once every memory holds a batch the two rules take the
    same step."""

    def check(self) -> None:
        require(self.n_heads >= 1, "n_heads", ">= 1", self.n_heads)
        require(self.bhat == "same" or self.n_heads >= 2, "bhat",
                "'same' when n_heads == 1 (no other head to draw)", self.bhat)
        require(1 <= self.hidden <= 4096, "hidden", "in [1, 4096]", self.hidden)
        require(self.advantage_bias_init >= 0.0, "advantage_bias_init", ">= 0",
                self.advantage_bias_init)
        require(0.0 <= self.leaky_slope < 1.0, "leaky_slope", "in [0, 1)", self.leaky_slope)
        require(0.0 <= self.gamma < 1.0, "gamma", "in [0, 1)", self.gamma)
        require(0.0 < self.lr <= 1.0, "lr", "in (0, 1]", self.lr)
        require(self.huber_delta > 0.0, "huber_delta", "> 0", self.huber_delta)
        require(1 <= self.batch_size <= 65_536, "batch_size", "in [1, 65536]", self.batch_size)
        require(1 <= self.updates_per_step <= 1000, "updates_per_step", "in [1, 1000]",
                self.updates_per_step)
        require(1 <= self.n_samples <= 100_000, "n_samples", "in [1, 100000]", self.n_samples)
        require(1 <= self.act_samples <= 100_000, "act_samples", "in [1, 100000]",
                self.act_samples)
        require(self.kappa >= 0.0, "kappa", ">= 0", self.kappa)
        require(0.0 < self.tau <= 1.0, "tau", "in (0, 1]", self.tau)
        require(self.capacity >= self.batch_size, "capacity", f">= batch_size "
                f"({self.batch_size})", self.capacity)
