"""The steering function (Sec. IV) and its perturbations (Sec. V-B, Fig. 4).

The steering function is the method's only piece of domain knowledge: straight-line velocity
control in configuration space. Observations are the scaled configuration ``s`` in [-1, 1]^3
and an action ``a`` moves the next scaled state by ``a * max_offset`` (DESIGN.md), so the action
that heads straight for a waypoint ``w`` is ``(w - s) / max_offset``, shrunk uniformly (the
direction kept) until every component lies in [-1, 1]. Far from the waypoint that is a full
step along the straight line; the last step lands on it. Blocked by contact, the agent simply
stops getting closer, which the waypoint follower detects
(:mod:`pegexplore.exploration.follower`).

Perturbations of Fig. 4 act on the steering action only (never on the UCB or random actions):

1. a systematic mis-calibration, a fixed rotation ``R`` of the action vector (in action units,
   so it keeps the action's Euclidean norm):

   - ``"1d"``: by ``deg`` degrees about the third action axis (theta), i.e. the translational
     (x, y) part of the action is turned in the x-y plane and the rotation part is untouched;
   - ``"3d"``: by ``deg`` degrees about each of the three axes in turn,
     ``R = Rz(deg) @ Ry(deg) @ Rx(deg)`` (first about x, then y, then theta; extrinsic axes);

2. additive Gaussian noise ``N(0, std^2)`` per component, drawn from the run's generator;

applied in this order, ``a' = R a + n``, and bounded into the action box by the same uniform
shrink as the steering action (so a perturbed action keeps its direction; the rotation itself
keeps the norm, the bounding only shortens actions that would leave the box).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np

__all__ = [
    "SteeringPerturbation",
    "bound_action",
    "rotation_matrix",
    "steer",
]


def bound_action(a: np.ndarray) -> np.ndarray:
    """Shrink ``a`` uniformly so that every component is in [-1, 1] (direction kept)."""
    a = np.asarray(a, dtype=np.float64)
    m = float(np.max(np.abs(a))) if a.size else 0.0
    return a / m if m > 1.0 else a.copy()


def steer(state: np.ndarray, waypoint: np.ndarray, max_offset: np.ndarray) -> np.ndarray:
    """Straight-line velocity control toward ``waypoint`` (Sec. IV "steering function").

    :param state: current scaled configuration (3,).
    :param waypoint: target scaled configuration (3,).
    :param max_offset: scaled offset of a unit action per dimension (env ``max_offset``).
    :returns: the action (3,) in [-1, 1], parallel to ``(waypoint - state) / max_offset``.
    """
    d = (np.asarray(waypoint, np.float64) - np.asarray(state, np.float64)) / np.asarray(
        max_offset, np.float64
    )
    return bound_action(d)


def _axis_rotation(axis: int, rad: float) -> np.ndarray:
    """Right-handed rotation by ``rad`` about coordinate axis ``axis`` of R^3."""
    c, s = math.cos(rad), math.sin(rad)
    i, j = [k for k in range(3) if k != axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    if axis == 1:  # keep the right-handed convention for the y axis (z x x)
        r = r.T
    return r


def rotation_matrix(deg: float, axes: Literal["1d", "3d"]) -> np.ndarray:
    """The mis-calibration rotation of Fig. 4 (see the module docstring for axes and order)."""
    rad = math.radians(deg)
    if axes == "1d":
        return _axis_rotation(2, rad)
    if axes == "3d":
        return _axis_rotation(2, rad) @ _axis_rotation(1, rad) @ _axis_rotation(0, rad)
    raise ValueError(f"axes={axes!r} is invalid: must be '1d' or '3d'")


@dataclasses.dataclass
class SteeringPerturbation:
    """Rotation then additive Gaussian noise on the steering action (Sec. V-B).

    :param noise_std: std of the additive Gaussian noise per action component (0 = none).
    :param rotation_deg: mis-calibration angle in degrees (0 = none).
    :param axes: ``"1d"`` (about the theta axis) or ``"3d"`` (about x, then y, then theta).
    :param rng: the generator the noise is drawn from.
    """

    noise_std: float
    rotation_deg: float
    axes: Literal["1d", "3d"]
    rng: np.random.Generator

    def __post_init__(self) -> None:
        self.rotation = rotation_matrix(self.rotation_deg, self.axes)

    @property
    def active(self) -> bool:
        """Whether the perturbation changes anything."""
        return self.noise_std > 0 or self.rotation_deg != 0

    def __call__(self, action: np.ndarray) -> np.ndarray:
        """``bound(R a + n)``; the identity (no draw) when inactive."""
        a = np.asarray(action, np.float64)
        if not self.active:
            return a.copy()
        a = self.rotation @ a
        if self.noise_std > 0:
            a = a + self.rng.normal(0.0, self.noise_std, size=a.shape)
        return bound_action(a)

    def __repr__(self) -> str:
        return (f"SteeringPerturbation(noise_std={self.noise_std}, "
                f"rotation_deg={self.rotation_deg}, axes={self.axes!r})")
