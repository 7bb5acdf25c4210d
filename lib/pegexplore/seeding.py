"""Explicit random generators: every random draw in the workbook comes from one of these.

No global random state is used anywhere (STYLE.md): a component receives a
:class:`numpy.random.Generator` and/or a :class:`torch.Generator` derived from the run's seed
through :func:`spawn`, so adding draws in one component never shifts another's stream.
"""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["spawn", "torch_generator"]


def spawn(seed: int, *keys: str | int) -> np.random.Generator:
    """An independent numpy generator for ``(seed, *keys)`` (keys name the consumer)."""
    words = [seed & 0xFFFFFFFF] + [_key_word(k) for k in keys]
    return np.random.default_rng(np.random.SeedSequence(words))


def torch_generator(seed: int, *keys: str | int) -> torch.Generator:
    """A CPU torch generator seeded deterministically from ``(seed, *keys)``."""
    g = torch.Generator()
    g.manual_seed(int(spawn(seed, "torch", *keys).integers(0, 2**63 - 1)))
    return g


def _key_word(k: str | int) -> int:
    if isinstance(k, int):
        return k & 0xFFFFFFFF
    h = 2166136261
    for ch in k.encode():  # FNV-1a: stable across processes, unlike hash()
        h = ((h ^ ch) * 16777619) & 0xFFFFFFFF
    return h
