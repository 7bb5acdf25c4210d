"""The emulated wrist force-torque sensor of the robot task (Sec. V-C): the simulator's
contact wrench through a first-order low-pass (time constant ``ft_filter_tau``, 5 ms by
default, :data:`~.geometry.FT_FILTER_TAU`), read once per physics substep, and the peak
readings of an action, which the abort guard (:mod:`~pegexplore.envs.abort`) acts on and the
environment reports (``info["ft_force_peak"]``, ``info["ft_torque_peak"]``)."""

from __future__ import annotations

import math

from . import geometry as G

__all__ = ["ForceTorqueSensor", "check_filter_tau"]


def check_filter_tau(tau: object) -> None:
    """ValueError unless ``tau`` (s) is a finite number >= 0 (0: the raw wrench)."""
    if isinstance(tau, bool) or not (isinstance(tau, int | float) and 0 <= tau < math.inf):
        raise ValueError(f"ft_filter_tau={tau!r} is invalid: must be a finite number >= 0")


class ForceTorqueSensor:
    """Each component of the contact wrench (fx, fy in N, torque in N m) through a first-order
    low-pass of time constant ``tau`` (s), backward Euler at :data:`~.geometry.DT`."""

    def __init__(self, tau: float) -> None:
        self.tau = float(tau)
        """Time constant (s) of the low-pass (0: the raw wrench)."""
        self.gain = G.DT / (self.tau + G.DT)
        """The low-pass update per substep."""
        self.wrench = [0.0, 0.0, 0.0]
        """The filtered reading's components: fx (N), fy (N), torque (N m)."""
        self.force_peak = 0.0
        """The largest force reading (N) since :meth:`start_action`."""
        self.torque_peak = 0.0
        """The largest |torque| reading (N m) since :meth:`start_action`."""

    def settle_on(self, wrench: list[float]) -> None:
        """Put the filter in the steady state of a constant ``wrench`` (fx, fy, torque)."""
        self.wrench = wrench

    def start_action(self) -> None:
        """Start the peak readings of a new action."""
        self.force_peak = self.torque_peak = 0.0

    def update(self, wrench: list[float]) -> tuple[float, float]:
        """One substep with the contact ``wrench`` (fx, fy, torque); returns the reading's force
        magnitude (N) and torque (N m, signed), and keeps the peaks."""
        ft, g = self.wrench, self.gain
        fx, fy, tq = wrench
        ft[0] += g * (fx - ft[0])
        ft[1] += g * (fy - ft[1])
        ft[2] += g * (tq - ft[2])
        force, torque = math.hypot(ft[0], ft[1]), ft[2]
        self.force_peak = max(self.force_peak, force)
        self.torque_peak = max(self.torque_peak, abs(torque))
        return force, torque

    @property
    def reading(self) -> tuple[float, float]:
        """The current reading: force magnitude (N) and torque (N m, signed), filtered."""
        return math.hypot(self.wrench[0], self.wrench[1]), self.wrench[2]
