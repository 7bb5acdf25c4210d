"""The per-head layers of the paper's MLPs (Fig. 2): ``heads`` independent copies of a fully
connected layer or of the 4-layer MLP, evaluated in one batched matmul over a leading head
dimension (never a Python loop over heads), and the uniform action samples of Sec. IV."""

from __future__ import annotations

import itertools
import math
from typing import cast

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = ["HeadLinear", "HeadMLP", "count_parameters", "sample_actions"]


def count_parameters(module: nn.Module) -> int:
    """Total number of scalar parameters of ``module``."""
    return sum(p.numel() for p in module.parameters())


def sample_actions(n: int, action_dim: int, generator: torch.Generator | None = None) -> Tensor:
    """``n`` actions drawn uniformly from ``[-1, 1]^action_dim`` -> ``(n, action_dim)``."""
    return torch.rand(n, action_dim, generator=generator).mul_(2.0).sub_(1.0)


class HeadLinear(nn.Module):
    """``heads`` independent fully connected layers applied in one batched matmul.

    ``x (heads, N, in) -> (heads, N, out)`` via ``torch.baddbmm``; each head's weights are drawn
    independently, like :class:`torch.nn.Linear` (uniform in ``+-1/sqrt(in)``).
    """

    def __init__(self, heads: int, d_in: int, d_out: int, generator: torch.Generator | None):
        super().__init__()
        bound = 1.0 / math.sqrt(d_in)
        self.weight = nn.Parameter(torch.empty(heads, d_in, d_out))
        self.bias = nn.Parameter(torch.empty(heads, 1, d_out))
        with torch.no_grad():
            nn.init.uniform_(self.weight, -bound, bound, generator=generator)
            nn.init.uniform_(self.bias, -bound, bound, generator=generator)

    def forward(self, x: Tensor) -> Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


class HeadMLP(nn.Module):
    """The paper's MLP (Fig. 2): 4 fully connected layers, leaky ReLU on the first three,
    linear last, as ``heads`` independent copies evaluated together.

    ``x (heads, N, d_in) -> (heads, N, d_out)``.
    """

    def __init__(
        self,
        heads: int,
        d_in: int,
        hidden: int,
        d_out: int,
        slope: float,
        generator: torch.Generator | None,
    ):
        super().__init__()
        self.heads = heads
        self.slope = slope
        dims = [d_in, hidden, hidden, hidden, d_out]
        self.layers = nn.ModuleList(
            HeadLinear(heads, a, b, generator) for a, b in itertools.pairwise(dims)
        )

    def weights(self) -> list[tuple[Tensor, Tensor]]:
        """``(weight, bias)`` of each layer, the Parameter objects themselves (kept in a plain
        list: the hot paths call ``baddbmm`` on them without module-call overhead)."""
        wb = self.__dict__.get("_wb")
        if wb is None:
            wb = self.__dict__["_wb"] = [(ly.weight, ly.bias) for ly in self.layers]
        return wb

    def layer(self, i: int) -> HeadLinear:
        """Layer ``i`` (typed: indexing the ``ModuleList`` gives a plain ``Module``)."""
        return cast(HeadLinear, self.layers[i])

    def forward(self, x: Tensor) -> Tensor:
        return self.forward_layers(x, 0)

    def forward_layers(self, x: Tensor, start: int) -> Tensor:
        """Layers ``start``.. on the input ``x`` of layer ``start``."""
        wb = self.weights()
        for w, b in wb[start:-1]:
            x = F.leaky_relu(torch.baddbmm(b, x, w), self.slope)
        w, b = wb[-1]
        return torch.baddbmm(b, x, w)

    def forward_from_first(self, h1: Tensor) -> Tensor:
        """Layers 2-4 given the first layer's pre-activation ``h1 (heads, R, hidden)``."""
        return self.forward_layers(F.leaky_relu(h1, self.slope), 1)
