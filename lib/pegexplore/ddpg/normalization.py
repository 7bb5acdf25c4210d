"""Running mean/std observation normalisation (openai/baselines ``RunningMeanStd``).

Sums of x and x^2 and the count start at epsilon = 1e-2; std = sqrt(max(E[x^2] - E[x]^2,
1e-2)), so the std never drops below 0.1. Normalised observations are
clip((x - mean) / (std + 1e-8), -clip, clip); baselines clips even when normalisation is off.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RunningMeanStd"]


class RunningMeanStd:
    """Running statistics of observations, updated with every stored transition."""

    def __init__(self, dim: int, enabled: bool = True, clip: float = 5.0,
                 epsilon: float = 1e-2) -> None:
        self.enabled = enabled
        self.clip = float(clip)
        self.sum = np.zeros(dim)
        self.sumsq = np.full(dim, epsilon)
        self.count = float(epsilon)
        self.mean = np.zeros(dim)
        self.std = np.ones(dim)
        self._refresh()

    def _refresh(self) -> None:
        if self.enabled:
            self.mean = self.sum / self.count
            self.std = np.sqrt(np.maximum(self.sumsq / self.count - self.mean**2, 1e-2))
        self.scale = 1.0 / (self.std + 1e-8)

    def update(self, x: np.ndarray) -> None:
        """Add one observation (1-D) or a batch of observations (2-D)."""
        if not self.enabled:
            return
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 1:
            self.sum += x
            self.sumsq += x * x
            self.count += 1.0
        else:
            self.sum += x.sum(axis=0)
            self.sumsq += (x * x).sum(axis=0)
            self.count += float(len(x))
        self._refresh()

    def normalize(self, x: np.ndarray) -> np.ndarray:
        """Normalised and clipped copy of ``x`` (any leading shape)."""
        return np.clip((x - self.mean) * self.scale, -self.clip, self.clip)
