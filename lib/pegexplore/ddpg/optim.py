"""Flat parameter vectors and baselines' Adam on them (``baselines/common/mpi_adam.py``).

The actor's and the critic's parameters are made views into one flat tensor (and their
gradients views into another), so that zeroing gradients, the Adam step and the soft target
update are a handful of vector operations instead of a loop over a dozen small tensors; with
64-unit networks that loop cost as much as the gradient itself.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

__all__ = ["FlatAdam", "flatten"]


@torch.no_grad()
def flatten(params: Sequence[nn.Parameter], with_grad: bool = True) -> tuple[torch.Tensor,
                                                                              torch.Tensor | None]:
    """Make ``params`` views into one new flat tensor (values kept); with ``with_grad``, also
    give each a ``.grad`` view into a flat gradient tensor, into which backward accumulates.

    Modules whose parameters are flattened must ``refresh()`` any cached aliases.
    """
    flat = torch.cat([p.detach().reshape(-1) for p in params])
    grad = torch.zeros_like(flat) if with_grad else None
    offset = 0
    for p in params:
        n = p.numel()
        p.data = flat[offset:offset + n].view_as(p)
        if grad is not None:
            p.grad = grad[offset:offset + n].view_as(p)
        offset += n
    return flat, grad


class FlatAdam:
    """Adam as baselines' ``MpiAdam``: a = lr sqrt(1 - b2^t) / (1 - b1^t),
    m <- b1 m + (1 - b1) g, v <- b2 v + (1 - b2) g^2, theta <- theta - a m / (sqrt(v) + eps),
    with a learning rate and an L2 coefficient per element (g += l2 * theta, i.e. the gradient
    of l2/2 ||theta||^2, TensorFlow's ``l2_regularizer``).
    """

    def __init__(self, param: torch.Tensor, grad: torch.Tensor, lr: torch.Tensor,
                 l2: torch.Tensor, betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8) -> None:
        self.param, self.grad, self.lr, self.l2 = param, grad, lr, l2
        self.has_l2 = bool((l2 != 0).any())
        self.b1, self.b2 = betas
        self.eps = eps
        self.m = torch.zeros_like(param)
        self.v = torch.zeros_like(param)
        self.t = 0

    def zero_grad(self) -> None:
        self.grad.zero_()

    @torch.no_grad()
    def step(self) -> None:
        """One update from the accumulated gradient."""
        self.t += 1
        g = torch.addcmul(self.grad, self.param, self.l2) if self.has_l2 else self.grad
        self.m.lerp_(g, 1.0 - self.b1)
        self.v.mul_(self.b2).addcmul_(g, g, value=1.0 - self.b2)
        a = math.sqrt(1.0 - self.b2**self.t) / (1.0 - self.b1**self.t)
        self.param.addcdiv_(self.m * self.lr, self.v.sqrt().add_(self.eps), value=-a)
