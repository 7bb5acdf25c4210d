"""Actor and critic of the DDPG baseline (openai/baselines 2018 ``ddpg/models.py``).

Both are MLPs with ReLU and, by default, layer normalisation after every hidden linear layer.
The critic takes the action at its second layer: Q(s, a) = W_out h2, h2 = relu(LN(W2 [h1, a])),
h1 = relu(LN(W1 s)). Hidden weights are Glorot uniform (TensorFlow's dense default), output
weights uniform in +-3e-3, biases zero; the actor's output goes through tanh (actions in
[-1, 1]).

The forward passes are functional (``F.linear``/``F.layer_norm`` on cached parameter tuples):
with 64-unit layers, module-call overhead would otherwise cost as much as the arithmetic.
:class:`ActorSnapshot` is a numpy copy of an actor for acting: between training phases the
weights do not change, and a numpy forward pass on one observation costs half of torch's.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import cast

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["Actor", "ActorSnapshot", "Critic", "perturb_actor", "perturbable_mask"]

Layer = tuple[torch.Tensor, torch.Tensor, torch.Tensor | None, torch.Tensor | None, float]
"""(weight, bias, layer-norm gain or None, layer-norm bias or None, layer-norm eps)."""


def _dense(n_in: int, n_out: int, gen: torch.Generator, out_init: float | None = None) -> nn.Linear:
    layer = nn.Linear(n_in, n_out)
    with torch.no_grad():
        if out_init is None:
            nn.init.xavier_uniform_(layer.weight, generator=gen)
        else:
            nn.init.uniform_(layer.weight, -out_init, out_init, generator=gen)
        layer.bias.zero_()
    return layer


class _MLP(nn.Module):
    """Hidden layers ``linears[i]`` (+ ``norms[i]``) and the output layer ``out``."""

    def __init__(self, ins: Sequence[int], hidden: Sequence[int], n_out: int, layer_norm: bool,
                 output_init: float, gen: torch.Generator) -> None:
        super().__init__()
        self.linears = nn.ModuleList(_dense(a, b, gen) for a, b in zip(ins, hidden, strict=True))
        self.norms = nn.ModuleList(nn.LayerNorm(w) if layer_norm else nn.Identity()
                                   for w in hidden)
        self.out = _dense(hidden[-1], n_out, gen, output_init)
        self.refresh()

    def refresh(self) -> None:
        """Rebuild the cached parameter tuples (after replacing parameters)."""
        def layer(lin: nn.Linear, norm: nn.Module, detach: bool) -> Layer:
            d = (lambda t: t.detach()) if detach else (lambda t: t)
            if isinstance(norm, nn.LayerNorm):
                return d(lin.weight), d(lin.bias), d(norm.weight), d(norm.bias), norm.eps
            return d(lin.weight), d(lin.bias), None, None, 0.0

        pairs = list(zip(self.dense_layers(), self.norms, strict=True))
        self._layers = [layer(lin, n, False) for lin, n in pairs]
        self._frozen = [layer(lin, n, True) for lin, n in pairs]
        self._out = (self.out.weight, self.out.bias)
        self._out_frozen = (self.out.weight.detach(), self.out.bias.detach())

    def dense_layers(self) -> list[nn.Linear]:
        """The hidden layers' ``nn.Linear`` modules (typed: indexing the ``ModuleList`` gives
        a plain ``Module``)."""
        return [cast(nn.Linear, lin) for lin in self.linears]

    def __deepcopy__(self, memo: dict) -> _MLP:
        new = type(self).__new__(type(self))
        memo[id(self)] = new
        for k, v in self.__dict__.items():
            if k not in ("_layers", "_frozen", "_out", "_out_frozen"):
                new.__dict__[k] = copy.deepcopy(v, memo)
        new.refresh()
        return new


def _hidden(x: torch.Tensor, layers: Sequence[Layer]) -> torch.Tensor:
    for w, b, g, beta, eps in layers:
        x = F.linear(x, w, b)
        if g is not None:
            x = F.layer_norm(x, g.shape, g, beta, eps)
        x = F.relu(x)
    return x


class Actor(_MLP):
    """mu(s) = tanh(W_out relu(LN(... relu(LN(W1 s)))))."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int], layer_norm: bool,
                 output_init: float, generator: torch.Generator) -> None:
        super().__init__([obs_dim, *hidden[:-1]], hidden, act_dim, layer_norm, output_init,
                         generator)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(F.linear(_hidden(obs, self._layers), *self._out))


class Critic(_MLP):
    """Q(s, a) with the action entering at the second layer (baselines ``Critic``)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int], layer_norm: bool,
                 output_init: float, generator: torch.Generator) -> None:
        super().__init__([obs_dim, hidden[0] + act_dim, *hidden[1:-1]], hidden, 1, layer_norm,
                         output_init, generator)

    def features(self, obs: torch.Tensor) -> torch.Tensor:
        """h1 = relu(LN(W1 s)), the part that does not see the action."""
        return _hidden(obs, self._layers[:1])

    def head(self, h1: torch.Tensor, act: torch.Tensor, frozen: bool = False) -> torch.Tensor:
        """Q from the features h1 and the action, shape (N, 1). ``frozen`` uses detached
        parameters: the actor's loss then sends gradients to the action only."""
        layers, out = (self._frozen, self._out_frozen) if frozen else (self._layers, self._out)
        return F.linear(_hidden(torch.cat((h1, act), dim=-1), layers[1:]), *out)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(obs), act)

    def l2_weights(self) -> list[torch.Tensor]:
        """The weight matrices that carry the critic's L2 penalty (all but the output's)."""
        return [lin.weight for lin in self.dense_layers()]


def perturbable_mask(actor: Actor) -> list[bool]:
    """Per parameter of ``actor`` (in ``parameters()`` order): whether parameter noise applies.

    Every parameter except the layer-norm gains and biases (Plappert et al. 2018; baselines'
    ``perturbable_vars``)."""
    norm_ids = {id(p) for n in actor.norms for p in n.parameters()}
    return [id(p) not in norm_ids for p in actor.parameters()]


@torch.no_grad()
def perturb_actor(actor: Actor, perturbed: Actor, std: float, generator: torch.Generator) -> None:
    """``perturbed`` <- ``actor`` + N(0, std^2) on every perturbable parameter (layer-norm
    parameters copied unchanged)."""
    for p, q, noisy in zip(actor.parameters(), perturbed.parameters(), perturbable_mask(actor),
                              strict=True):
        q.copy_(p)
        if noisy:
            q.add_(torch.randn(p.shape, generator=generator, dtype=p.dtype), alpha=std)


class ActorSnapshot:
    """A numpy copy of an :class:`Actor` that maps one (normalised) observation to an action."""

    def __init__(self, actor: Actor) -> None:
        def arr(t: torch.Tensor) -> np.ndarray:
            return t.detach().numpy().astype(np.float64, copy=True)

        def opt(t: torch.Tensor | None) -> np.ndarray | None:
            return None if t is None else arr(t)

        self.layers = [(arr(w).T.copy(), arr(b), opt(g), opt(beta), eps)
                       for w, b, g, beta, eps in actor._layers]
        self.w_out = arr(actor.out.weight).T.copy()
        self.b_out = arr(actor.out.bias)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = obs
        for w, b, gain, bias, eps in self.layers:
            x = x @ w + b
            if gain is not None:
                x = x - x.mean(axis=-1, keepdims=True)
                x = x / np.sqrt((x * x).mean(axis=-1, keepdims=True) + eps) * gain + bias
            x = np.maximum(x, 0.0)
        return np.tanh(x @ self.w_out + self.b_out)
