"""The upper confidence bound of the paper's Sec. IV (eq. after (1), footnote 1): the mean
over the bootstrap heads plus ``kappa`` times their spread, the population variance (the
paper's) or the standard deviation (``learner.spread``). One formula for the networks, the
seeds in lockstep and the health probes."""

from __future__ import annotations

from typing import Literal

from torch import Tensor

__all__ = ["Spread", "spread_bonus", "ucb_from_heads"]

Spread = Literal["var", "std"]
"""The spread in the UCB: the variance over heads (the paper's) or its square root."""


def spread_bonus(var: Tensor, kappa: float, spread: Spread) -> Tensor:
    """The UCB's exploration bonus from the variance over heads ``var``: ``kappa * var``, or
    ``kappa * sqrt(var)`` for ``spread="std"``."""
    return kappa * (var if spread == "var" else var.sqrt())


def ucb_from_heads(heads: Tensor, kappa: float, spread: Spread, dim: int = 0) -> Tensor:
    """``mean + kappa * var`` (or ``* std``) over the head axis ``dim``; population variance
    (divide by the number of heads), so one head gives zero spread."""
    if spread not in ("var", "std"):
        raise ValueError(f"spread={spread!r} is invalid: must be 'var' or 'std'")
    mean = heads.mean(dim)
    dev = heads - mean.unsqueeze(dim)
    var = (dev * dev).mean(dim)  # two passes: torch.var_mean over dim 0 is ~10x slower here
    return mean + spread_bonus(var, kappa, spread)
