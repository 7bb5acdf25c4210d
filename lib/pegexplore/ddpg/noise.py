"""Exploration noises of the DDPG baseline (paper Sec. V-D, REPLICATION_SPEC §5).

The noise strings are those of openai/baselines' ``ddpg`` (``noise_type``):

* ``normal_X``: Gaussian action noise N(0, X^2) added to every action;
* ``ou_X``: Ornstein-Uhlenbeck action noise [Lillicrap et al. 2016, ref. 9 of the paper]
  ``x <- x + theta (mu - x) dt + X sqrt(dt) N(0, 1)`` with theta = 0.15, dt = 1e-2, x0 = 0,
  reset at the end of every episode;
* ``adaptive-param_X``: adaptive parameter-space noise [Plappert et al. 2018, ref. 12]: initial
  parameter std X and desired action std X, adapted by a factor 1.01 (see
  :class:`AdaptiveParamNoise`); no action noise on top;
* ``none``: no noise.

Every draw comes from an explicit :class:`numpy.random.Generator` (no global state).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from ..config import ConfigError

__all__ = [
    "NOISE_KINDS",
    "AdaptiveParamNoise",
    "NoiseSpec",
    "NormalActionNoise",
    "OrnsteinUhlenbeckActionNoise",
    "make_action_noise",
    "parse_noise",
]

NOISE_KINDS = ("normal", "ou", "adaptive-param")
"""Noise kinds of :func:`parse_noise`, named as openai/baselines names them."""

_NOISE_RE = re.compile(r"^(normal|ou|adaptive-param)_([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)$")


@dataclass(frozen=True)
class NoiseSpec:
    """A parsed noise string: ``kind`` in :data:`NOISE_KINDS` or ``"none"``, and its std."""

    kind: str
    std: float


def parse_noise(text: str) -> NoiseSpec:
    """Parse ``normal_X`` / ``ou_X`` / ``adaptive-param_X`` / ``none`` (X > 0, at most 10).

    A malformed string raises :class:`~pegexplore.config.ConfigError` naming the valid forms.
    """
    if text == "none":
        return NoiseSpec("none", 0.0)
    m = _NOISE_RE.match(text)
    valid = ("'none' or KIND_STD with KIND one of normal, ou, adaptive-param and STD a number "
             "in (0, 10], e.g. 'ou_0.2'")
    if m is None:
        raise ConfigError(f"noise={text!r} is invalid: must be {valid}")
    std = float(m.group(2))
    if not (0.0 < std <= 10.0 and math.isfinite(std)):
        raise ConfigError(f"noise={text!r} is invalid: the std {std} must be in (0, 10]")
    return NoiseSpec(m.group(1), std)


class NormalActionNoise:
    """Gaussian action noise N(0, sigma^2), independent per step and action dimension."""

    def __init__(self, sigma: float, size: int, rng: np.random.Generator) -> None:
        self.sigma = float(sigma)
        self.size = int(size)
        self.rng = rng

    def __call__(self) -> np.ndarray:
        return self.sigma * self.rng.standard_normal(self.size)

    def reset(self) -> None:
        """No state to reset."""

    def __repr__(self) -> str:
        return f"NormalActionNoise(sigma={self.sigma})"


class OrnsteinUhlenbeckActionNoise:
    """Euler-Maruyama discretised Ornstein-Uhlenbeck process (openai/baselines ``noise.py``).

    ``x_{t+1} = x_t + theta (mu - x_t) dt + sigma sqrt(dt) eps``, eps ~ N(0, 1). Its
    stationary std is ``sigma sqrt(dt / (1 - (1 - theta dt)^2))`` ≈ ``sigma / sqrt(2 theta)``
    (:meth:`stationary_std`); :meth:`reset` puts it back to ``x0`` (at every episode end).
    """

    def __init__(self, sigma: float, size: int, rng: np.random.Generator, theta: float = 0.15,
                 dt: float = 1e-2, mu: float = 0.0, x0: float = 0.0) -> None:
        self.sigma, self.theta, self.dt, self.mu, self.x0 = (
            float(sigma), float(theta), float(dt), float(mu), float(x0))
        self.size = int(size)
        self.rng = rng
        self.x: np.ndarray
        self.reset()

    def __call__(self) -> np.ndarray:
        eps = self.rng.standard_normal(self.size)
        self.x = (self.x + self.theta * (self.mu - self.x) * self.dt
                  + self.sigma * math.sqrt(self.dt) * eps)
        return self.x

    def reset(self) -> None:
        """Back to the initial value ``x0``."""
        self.x = np.full(self.size, self.x0)

    def stationary_std(self) -> float:
        """The exact stationary std of the discretised process."""
        a = 1.0 - self.theta * self.dt
        return self.sigma * math.sqrt(self.dt / (1.0 - a * a))

    def __repr__(self) -> str:
        return (f"OrnsteinUhlenbeckActionNoise(sigma={self.sigma}, theta={self.theta}, "
                f"dt={self.dt})")


class AdaptiveParamNoise:
    """The std of adaptive parameter noise [Plappert et al. 2018] (baselines
    ``AdaptiveParamNoiseSpec``).

    The policy distance d = sqrt(mean((mu(s) - mu~(s))^2)) between the actor and a perturbed
    copy, over a replay batch, is compared with the desired action std: ``sigma /= alpha`` if
    d exceeds it (the perturbation acts too strongly), else ``sigma *= alpha``.
    """

    def __init__(self, initial_std: float, desired_action_std: float,
                 adoption_coefficient: float = 1.01) -> None:
        self.initial_std = float(initial_std)
        self.desired_action_std = float(desired_action_std)
        self.adoption_coefficient = float(adoption_coefficient)
        self.current_std = self.initial_std

    def adapt(self, distance: float) -> None:
        """Move ``current_std`` towards the desired action-space distance."""
        if distance > self.desired_action_std:
            self.current_std /= self.adoption_coefficient
        else:
            self.current_std *= self.adoption_coefficient

    def __repr__(self) -> str:
        return (f"AdaptiveParamNoise(initial_std={self.initial_std}, desired_action_std="
                f"{self.desired_action_std}, adoption_coefficient={self.adoption_coefficient})")


def make_action_noise(spec: NoiseSpec, size: int, rng: np.random.Generator, theta: float = 0.15,
                      dt: float = 1e-2) -> NormalActionNoise | OrnsteinUhlenbeckActionNoise | None:
    """The action noise of ``spec`` (``None`` for parameter noise and ``none``)."""
    if spec.kind == "normal":
        return NormalActionNoise(spec.std, size, rng)
    if spec.kind == "ou":
        return OrnsteinUhlenbeckActionNoise(spec.std, size, rng, theta=theta, dt=dt)
    return None
