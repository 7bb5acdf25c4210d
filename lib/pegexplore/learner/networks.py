"""Bootstrapped advantage networks and the bootstrapped Q-net baseline (paper Sec. IV, Fig. 2).

:class:`AdvantageEnsemble` is the network of Fig. 2: four MLPs, each of 4 fully connected layers
(leaky ReLU after the first three, linear last). The state-MLP encodes ``s``, the action-MLP
encodes ``a``; their outputs are added element-wise and fed to the advantage-MLP, whose output
goes through a ReLU and is negated, so ``A(s, a) <= 0``. The state-MLP's output also feeds the
value-MLP, giving the single ``V(s)``. The action-MLP and the advantage-MLP ("the lower part")
are bootstrapped: ``n_heads`` independently initialised copies, giving ``n_heads`` advantage
estimates and one ``V``.

:class:`QEnsemble` is the ablation's "Q-net" (Sec. V-A): the same layout without the V/A split;
the bootstrapped last MLP predicts ``Q_b(s, a)`` (linear output) and is widened
(:func:`q_head_width`) so the total parameter count matches :class:`AdvantageEnsemble`'s.

The shared part (the grid over states x actions, the UCB, the argmax over sampled actions) is
:class:`~pegexplore.learner.ensemble.BootstrappedEnsemble`.
"""

from __future__ import annotations

from typing import Literal

import torch
import torch.nn.functional as F
from torch import Tensor

from .ensemble import BootstrappedEnsemble, check_sizes
from .layers import HeadMLP

__all__ = ["ADVANTAGE_OUTPUTS", "AdvantageEnsemble", "AdvantageOutput", "QEnsemble",
           "q_head_width"]

AdvantageOutput = Literal["neg_relu", "neg_softplus", "neg_leaky_relu"]
"""Map from the advantage-MLP's linear output ``x`` to ``A``: ``neg_relu`` = ``-ReLU(x)``, the
paper's (Sec. IV; zero gradient for ``x < 0``: a head there is dead); ``neg_softplus`` =
``-softplus(x)`` (smooth, ``A < 0``, never a zero gradient); ``neg_leaky_relu`` =
``-LeakyReLU(x)`` with the network's leaky slope (``A`` may be slightly positive)."""
ADVANTAGE_OUTPUTS: tuple[str, ...] = ("neg_relu", "neg_softplus", "neg_leaky_relu")


class AdvantageEnsemble(BootstrappedEnsemble):
    """The bootstrapped advantage network of Fig. 2 (see the module docstring).

    :param state_dim: state size (3 for the peg tasks).
    :param action_dim: action size (3).
    :param n_heads: bootstrap copies ``B`` of the action- and advantage-MLP.
    :param hidden: width of every layer of the four MLPs (and of the feature sum).
    :param slope: negative slope of the leaky ReLUs.
    :param generator: torch generator for the initial weights (heads drawn independently).
    :param output_bias: initial bias of the advantage-MLP's last layer. With the usual
        small random bias about half of the heads start with a negative pre-activation for
        every input, i.e. ``A = 0`` with zero gradient, and never learn (measured in the
        chain test); a positive bias starts every head at ``A ~ -output_bias`` with live
        gradients.
    :param output: the map from the advantage-MLP's output to ``A`` (:data:`AdvantageOutput`;
        ``neg_relu`` is the paper's).
    """

    has_value = True

    def __init__(self, state_dim: int, action_dim: int, n_heads: int, hidden: int,
                 slope: float = 0.01, generator: torch.Generator | None = None,
                 output_bias: float = 1.0, output: AdvantageOutput = "neg_relu"):
        if output not in ADVANTAGE_OUTPUTS:
            raise ValueError(f"output={output!r} is invalid: must be one of {ADVANTAGE_OUTPUTS}")
        super().__init__(state_dim, action_dim, n_heads, hidden, hidden, slope, generator)
        self.output = output
        self.value_mlp = HeadMLP(1, hidden, hidden, 1, slope, generator)
        with torch.no_grad():
            self.head_mlp.layer(-1).bias.fill_(output_bias)

    def head_output(self, x: Tensor) -> Tensor:
        """``A = -g(x) <= 0`` (Sec. IV: advantages of the optimal policy are not positive),
        ``g`` = ReLU (the paper), softplus or leaky ReLU (:data:`AdvantageOutput`)."""
        if self.output == "neg_softplus":
            return F.softplus(x).neg()
        if self.output == "neg_leaky_relu":
            return F.leaky_relu(x, self.head_mlp.slope).neg()
        return torch.relu(x).neg()

    def value_from_features(self, fs: Tensor) -> Tensor:
        """Value-MLP on state features ``(..., hidden) -> (...)``."""
        lead = fs.shape[:-1]
        return self.value_mlp(fs.reshape(1, -1, self.hidden)).reshape(lead)

    def value(self, s: Tensor) -> Tensor:
        """The single ``V(s)``: ``(N, S) -> (N,)`` (or ``(heads, N, S) -> (heads, N)``)."""
        if s.shape[-1] != self.state_dim:
            raise ValueError(f"s must have {self.state_dim} columns, got {tuple(s.shape)}")
        return self.value_from_features(self.state_features(s))


def q_head_width(state_dim: int, action_dim: int, n_heads: int, hidden: int) -> int:
    """Width of :class:`QEnsemble`'s Q-MLP that makes its parameter count closest to
    :class:`AdvantageEnsemble`'s (the paper "changed the number of states in the last MLP to
    match the total number of parameters", Sec. V-A). One unit of width changes a head's
    count by about ``4 / hidden`` of it, so the match is within 2% from hidden 16 on (0.2% at
    hidden 32 with 10 heads), not always below."""
    def mlp(d_in: int, h: int, d_out: int) -> int:
        return d_in * h + h + 2 * (h * h + h) + h * d_out + d_out

    target = mlp(hidden, hidden, 1) * (n_heads + 1)  # advantage heads + the value MLP
    return min(range(1, 4 * hidden + 8), key=lambda w: abs(n_heads * mlp(hidden, w, 1) - target))


class QEnsemble(BootstrappedEnsemble):
    """The "Q-net" baseline (Sec. V-A): bootstrapped Q networks without the V/A split.

    Same state- and action-MLPs as :class:`AdvantageEnsemble`; the bootstrapped last MLP
    predicts ``Q_b(s, a)`` with a linear output and has width :func:`q_head_width` so the
    parameter count matches. :meth:`advantage` returns the Q heads ``(heads, N)``;
    :meth:`value` is the greedy value ``max_a mu_Q(s, a)`` over sampled actions.
    """

    def __init__(self, state_dim: int, action_dim: int, n_heads: int, hidden: int,
                 slope: float = 0.01, generator: torch.Generator | None = None):
        check_sizes(hidden=hidden)  # before the width search trips on it
        width = q_head_width(state_dim, action_dim, n_heads, hidden)
        super().__init__(state_dim, action_dim, n_heads, hidden, width, slope, generator)

    def value(
        self, s: Tensor, n_samples: int = 100, generator: torch.Generator | None = None
    ) -> Tensor:
        """``max_a mu_Q(s, a)`` over ``n_samples`` sampled actions: ``(N, S) -> (N,)``."""
        return self.best_action(s, n_samples, "mean", generator=generator)[1]
