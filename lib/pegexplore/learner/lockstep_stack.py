"""The stacked weights and optimiser of seeds in lockstep (:mod:`pegexplore.learner.lockstep`):
K runs' networks concatenated along the head dimension as views of one padded flat vector, and
Adam (or SGD) and the Polyak move on it with per-run, per-group factors.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from ..optim import FlatOptimiser, flatten
from .config import LearnerConfig
from .fused_ops import Layers

__all__ = ["MLPS", "StackedOptimiser", "StackedWeights"]

MLPS = ("state", "action", "head", "value")
"""The MLPs of a stacked advantage network, in the flat vector's order (the Q-net: the first
three)."""
_PAD = 64
"""The flat vectors are padded to a multiple of this many floats: no element falls in the
scalar remainder loop of torch's vectorised kernels (its rounding could differ), whatever K."""


def _mlp_of(net: nn.Module, name: str) -> Any:
    return getattr(net, f"{name}_mlp")


class StackedWeights:
    """One stacked network (online or target): per MLP, the ``(weight, bias)`` of each layer
    with the K runs' heads concatenated along dim 0, all views of one padded flat vector."""

    def __init__(self, nets: Sequence[nn.Module], mlps: Sequence[str], with_grad: bool,
                 n_heads: int):
        params: list[nn.Parameter] = []
        self.layers: dict[str, Layers] = {}
        self.grads: dict[str, Layers] = {}
        order: list[tuple[str, int, int]] = []
        for name in mlps:
            per_net = [_mlp_of(n, name).weights() for n in nets]
            for i in range(len(per_net[0])):
                for j in (0, 1):
                    params.append(nn.Parameter(torch.cat([p[i][j].detach() for p in per_net])))
                    order.append((name, i, j))
        n = sum(p.numel() for p in params)
        pad = nn.Parameter(torch.zeros(-n % _PAD))
        values, grad = flatten([*params, pad], with_grad)
        self.flat, self.grad = values, grad
        self.params = params
        for name in mlps:
            count = len(_mlp_of(nets[0], name).weights())
            self.layers[name] = [(params[order.index((name, i, 0))].detach(),
                                  params[order.index((name, i, 1))].detach())
                                 for i in range(count)]
            if grad is not None:
                self.grads[name] = [(params[order.index((name, i, 0))].grad,
                                     params[order.index((name, i, 1))].grad)  # type: ignore
                                    for i in range(count)]
        # every run's own parameters become views of its slice
        k = len(nets)
        for name in mlps:
            runs = zip(*(_mlp_of(n, name).weights() for n in nets), strict=True)
            for (w, b), run_layers in zip(self.layers[name], runs, strict=True):
                g = w.shape[0] // k
                for r, (pw, pb) in enumerate(run_layers):
                    pw.data = w[r * g:(r + 1) * g]
                    pb.data = b[r * g:(r + 1) * g]
        self.group_of = torch.zeros(values.numel(), dtype=torch.int64)
        """The optimiser group of each element of the flat vector: ``r (1 + H)`` for run r's
        shared part, ``r (1 + H) + 1 + b`` for its head b (padding: group 0)."""
        offset = 0
        for p, (name, _, _) in zip(params, order, strict=True):
            rows = torch.arange(p.shape[0])
            g = p.shape[0] // k
            group = (rows // g) * (1 + n_heads)
            if name in ("action", "head"):
                group = group + 1 + rows % g
            self.group_of[offset:offset + p.numel()] = group.repeat_interleave(p[0].numel())
            offset += p.numel()


class StackedOptimiser:
    """Adam (or SGD, ``cfg.optimiser``) and the Polyak move of K stacked runs' weights
    (``online``; ``target`` the same object without a target network), each run and optimiser
    group (:attr:`StackedWeights.group_of`, ``groups`` of them) with its own step count, as
    :class:`~pegexplore.optim.FlatOptimiser` steps one run's groups."""

    def __init__(self, cfg: LearnerConfig, online: StackedWeights, target: StackedWeights,
                 groups: int):
        self.cfg, self.online, self.target = cfg, online, target
        flat = online.flat
        self.exp_avg = torch.zeros_like(flat)
        self.exp_avg_sq = torch.zeros_like(flat)
        self._denom = torch.empty_like(flat)
        self._tmp = torch.empty_like(flat)
        self._c1 = torch.empty_like(flat)
        self._c2 = torch.empty_like(flat)
        self.steps = np.zeros(groups, np.int64)
        """Adam steps of each optimiser group (:attr:`StackedWeights.group_of`)."""

    def step(self, active: np.ndarray) -> None:
        """Adam (or SGD) on the stacked flat vector and the Polyak move, with per-group
        factors (``active``: ``(K (1 + H),)``, :attr:`StackedWeights.group_of`) as per-element
        vectors (zero for the groups that do not step): the same ops act on every run's
        elements whichever runs step."""
        cfg = self.cfg
        self.steps += active
        on = self.online
        p, g = on.flat.data, on.grad
        assert g is not None
        w1, w2, keep, tau = self._mask_vectors(active)
        if cfg.optimiser == "sgd":
            p.addcmul_(g, w1)
        else:
            b1, b2 = FlatOptimiser.betas
            t = np.maximum(self.steps, 1)
            c1 = np.where(active, -cfg.lr / (1.0 - b1 ** t), 0.0).astype(np.float32)
            c2 = ((1.0 - b2 ** t) ** -0.5).astype(np.float32)
            torch.index_select(torch.from_numpy(c1), 0, on.group_of, out=self._c1)
            torch.index_select(torch.from_numpy(c2), 0, on.group_of, out=self._c2)
            self.exp_avg.lerp_(g, w1)
            self.exp_avg_sq.mul_(keep).addcmul_(torch.mul(g, w2, out=self._tmp), g)
            denom = torch.add(self.exp_avg_sq, 1e-30, out=self._denom).sqrt_()
            denom.mul_(self._c2).add_(FlatOptimiser.eps)
            p.addcdiv_(torch.mul(self.exp_avg, self._c1, out=self._tmp), denom)
        if self.target is not self.online:
            self.target.flat.lerp_(p, tau)

    def _mask_vectors(self, active: np.ndarray) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Per-element ``(1 - b1 | -lr, 1 - b2, b2 | 1, tau)`` for the groups ``active``
        (zero, zero, one, zero elsewhere), cached per mask (it changes only while runs and
        heads start)."""
        key = tuple(bool(a) for a in active)
        cached = self.__dict__.get("_masks")
        if cached is None or cached[0] != key:
            cfg, group_of = self.cfg, self.online.group_of
            act = torch.from_numpy(np.asarray(active, np.float32))
            first = -cfg.lr if cfg.optimiser == "sgd" else 1.0 - FlatOptimiser.betas[0]
            b2 = FlatOptimiser.betas[1]

            def per_element(v: Tensor) -> Tensor:
                return torch.index_select(v, 0, group_of)

            vecs = (per_element(act * first), per_element(act * (1.0 - b2)),
                    per_element(torch.where(act > 0, b2, 1.0)), per_element(act * cfg.tau))
            cached = self.__dict__["_masks"] = (key, vecs)
        return cached[1]
