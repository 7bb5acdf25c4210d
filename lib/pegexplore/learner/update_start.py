"""When the learner starts updating (:attr:`LearnerConfig.update_start
<pegexplore.learner.config.LearnerConfig.update_start>`; docs/learner-update-start.md): the
rule a task's version resolves to, which parts one gradient step moves given the memories'
sizes, and the run step of a learner's first gradient step (Sec. IV: each head "is updated
independently with data from its separate replay memory")."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..seeding import spawn
from .config import LearnerConfig, UpdateRule, UpdateStart
from .replay import EnsembleReplay

__all__ = ["UpdateMask", "first_update_step", "resolve_update_start", "update_mask"]

_AUTO_RULE: dict[str, UpdateRule] = {"v0": "all_memories", "v1": "per_head"}


def resolve_update_start(update_start: UpdateStart, env_version: str = "v0") -> UpdateRule:
    """The rule :attr:`LearnerConfig.update_start` means on tasks of ``env_version``:
    ``auto`` is ``all_memories`` on v0 (what every run before the field did) and ``per_head``
    on v1; the other two values mean themselves."""
    if update_start != "auto":
        return update_start
    if env_version not in _AUTO_RULE:
        raise ValueError(f"env_version={env_version!r} is invalid: must be one of "
                         + ", ".join(map(repr, _AUTO_RULE)))
    return _AUTO_RULE[env_version]


class UpdateMask(NamedTuple):
    """Which parts of the learner one gradient step moves (:func:`update_mask`)."""

    heads: np.ndarray
    """``(H,)`` bool: head b steps (its memory holds a batch)."""
    value: np.ndarray
    """``(H,)`` bool: memory b's transitions enter the value loss (it holds any)."""

    @property
    def full(self) -> bool:
        """Every head steps and every memory feeds the value loss (the all-memories step)."""
        return bool(self.heads.all() and self.value.all())


def update_mask(sizes: np.ndarray, batch_size: int, rule: UpdateRule) -> UpdateMask | None:
    """The readiness rule of :attr:`LearnerConfig.update_start` on memory ``sizes (H,)``: the
    parts a gradient step moves, or ``None`` for no step."""
    sizes = np.asarray(sizes)
    ready = sizes >= batch_size
    if rule == "all_memories":
        return UpdateMask(ready, ready) if ready.all() else None
    if int(sizes.sum()) < batch_size:
        return None
    return UpdateMask(ready, sizes > 0)


def first_update_step(cfg: LearnerConfig, seed: int, episode_lengths: Sequence[int],
                      rule: UpdateRule) -> int | None:
    """The run step (1-based: the update after the step's transition) of a learner's first
    gradient step, for episodes of ``episode_lengths`` steps: the memories the learner of
    ``seed`` chooses (:meth:`Learner.begin_episode`'s generator) filled one transition per
    step, and :func:`update_mask` after each; ``None`` if the episodes end before it."""
    memory = EnsembleReplay(cfg.n_heads, cfg.capacity, 1, 1, cfg.memory_choice)
    rng = spawn(seed, "learner/memory")
    zero = np.zeros(1, np.float32)
    step = 0
    for length in episode_lengths:
        memory.start_episode(rng)
        for _ in range(int(length)):
            memory.add(zero, zero, 0.0, zero, False)
            step += 1
            if update_mask(memory.size, cfg.batch_size, rule) is not None:
                return step
    return None
