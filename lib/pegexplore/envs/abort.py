"""The robot's force-torque abort guard (Sec. V-C): while an action runs, the sensor
(:mod:`~pegexplore.envs.sensor`) is read every substep; a reading over the force or torque
threshold stops the action and retreats the bar straight up until the pressure is relieved."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from . import geometry as G
from .servo import PathReference
from .world import World, within_one

__all__ = ["AbortGuard", "check_threshold"]

_U = G.SIM_UNITS_PER_M  # simulation length units (mm) per metre


def check_threshold(name: str, value: object) -> None:
    """ValueError unless ``value`` is a positive number (``inf``: the guard never aborts)."""
    if isinstance(value, bool) or not (isinstance(value, int | float) and 0 < value):
        raise ValueError(f"{name}={value!r} is invalid: must be a positive number "
                         "(inf: never abort)")


@dataclasses.dataclass(frozen=True)
class AbortGuard:
    """The thresholds (``inf``: never abort) on the sensor's force (N) and |torque| (N m)."""

    force_threshold: float
    torque_threshold: float

    def advance(self, world: World, sense: Callable[[], tuple[float, float]],
                path: PathReference | None, cap: int, lift: float, hold_bias: float
                ) -> tuple[int, bool, bool, float]:
        """Step ``world`` while reading ``sense()`` (force N, torque N m) every substep.

        When the reading exceeds the force or torque threshold, the action stops and the bar
        moves straight up (RETREAT_SPEED, angle held, toward ``lift`` above it, in simulation
        units) until the reading has stayed below the thresholds for RELIEF_SUBSTEPS substeps;
        then it holds still (the servo's speed limit back at ``hold_bias``), the monitor still
        on (settling pegs may trigger another retreat), until everything rests, or ``cap``
        substeps. Returns (substeps, settled, aborted, the largest force reading in the
        substeps after the first abort other than those that triggered a retreat).
        """
        step, dt, probe = world.space.step, G.DT, world.probe
        bar, ctrl, pivot = world.bar, world.ctrl, world.pivot
        f_max, t_max = self.force_threshold, self.torque_threshold
        n, quiet, relief = 0, 0, 0
        aborted = retreating = False
        peak = 0.0
        last = probe()
        while n < cap:
            if path is not None and not aborted:
                path.advance()
            step(dt)
            n += 1
            force, torque = sense()
            torque = abs(torque)
            over = force > f_max or torque > t_max
            if over and not retreating:  # abort: stop pushing, move up with the angle held
                aborted = retreating = True
                relief = 0
                pos = bar.position
                ctrl.position = (pos.x, pos.y + lift)
                ctrl.angle = bar.angle
                pivot.max_bias = G.RETREAT_SPEED * _U
                continue
            if aborted:
                peak = max(peak, force)
            if retreating:
                relief = 0 if over else relief + 1
                if relief < G.RELIEF_SUBSTEPS:
                    continue
                retreating = False  # pressure relieved: hold still where we are
                ctrl.position, ctrl.angle = bar.position, bar.angle
                pivot.max_bias = hold_bias
                quiet, last = 0, probe()
            if n % G.CHECK_EVERY == 0:
                now = probe()
                if within_one(last, now):
                    quiet += 1
                    if quiet >= G.QUIET_CHECKS:
                        return n, True, aborted, peak
                else:
                    quiet = 0
                last = now
        if retreating:  # cap hit while retreating: stop where we are
            ctrl.position, ctrl.angle = bar.position, bar.angle
            pivot.max_bias = hold_bias
        return n, False, aborted, peak

