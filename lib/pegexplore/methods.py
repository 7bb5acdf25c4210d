"""The exploration methods of the ablation (Sec. V-A and [21]): their names, what each is made
of, and the order figures and tables list them in. Every other module imports them from here.
"""

from __future__ import annotations

import dataclasses
from typing import Literal, get_args

__all__ = ["METHODS", "METHOD_NAMES", "METHOD_ORDER", "PAPER_METHODS", "Method", "MethodName"]

MethodName = Literal["random", "ucb-greedy", "ours", "qnet", "qnet-greedy"]
"""The methods' names (``ExplorationConfig.method``)."""

METHOD_NAMES: tuple[str, ...] = get_args(MethodName)
"""The methods' names, as a tuple."""


@dataclasses.dataclass(frozen=True)
class Method:
    """A method of the ablation: which network it learns and how it explores."""

    network: Literal["advantage", "q"] | None
    """The learner's network (``None``: no learner)."""
    strategy: Literal["random", "greedy", "planned"]
    """How episodes after the initial random ones choose actions."""


METHODS: dict[str, Method] = dict(zip(METHOD_NAMES, (
    Method(None, "random"),             # random
    Method("advantage", "greedy"),      # ucb-greedy
    Method("advantage", "planned"),     # ours
    Method("q", "planned"),             # qnet
    Method("q", "greedy"),              # qnet-greedy
), strict=True))
"""The five methods (Sec. V-A and [21]); they differ only in these two components."""

METHOD_ORDER: tuple[str, ...] = ("ours", "qnet", "ucb-greedy", "qnet-greedy", "random")
"""The order figures, legends and profiles list the methods in: ours, the paper's two
baselines (:data:`PAPER_METHODS`), then the extra lines."""

PAPER_METHODS: tuple[str, ...] = METHOD_ORDER[:3]
"""The methods Fig. 3 of the paper compares; the others are extra lines."""
