"""How one action of :class:`~pegexplore.envs.double_peg.DoublePegEnv` runs (Sec. V): the
action's check, and the substeps until the bar and the pegs rest (tasks A and B; the robot's
guarded variant: :mod:`~pegexplore.envs.abort`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pymunk

from . import geometry as G
from .servo import PathReference
from .world import World, within_one

__all__ = ["check_action", "settle", "stepper"]


def check_action(action: Any) -> tuple[float, float, float]:
    """The action as three floats. ValueError for a wrong shape, NaN/inf or a value outside
    [-1, 1]; a float rounding slack of 1e-6 beyond the bounds is clipped, not refused."""
    if type(action) is np.ndarray and action.shape == (3,) and action.dtype.kind == "f":
        ax, ay, at = action.tolist()  # the common case, without a conversion
    else:
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be 3 numbers, got {action!r}") from None
        if a.shape != (3,):
            raise ValueError(f"action must have shape (3,), got shape {a.shape}")
        ax, ay, at = a.tolist()
    if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(at)):
        raise ValueError(f"action must be finite, got {[ax, ay, at]} (NaN or inf)")
    lim = 1.0 + 1e-6
    if not (-lim <= ax <= lim and -lim <= ay <= lim and -lim <= at <= lim):
        raise ValueError(f"action must lie in [-1, 1] in every dimension, got {[ax, ay, at]}")
    return min(max(ax, -1.0), 1.0), min(max(ay, -1.0), 1.0), min(max(at, -1.0), 1.0)


def settle(world: World, path: PathReference | None, nominal: int, cap: int
           ) -> tuple[int, bool]:
    """Step until the bar and the pegs were quiet for QUIET_CHECKS consecutive windows of
    CHECK_EVERY substeps (or ``cap`` substeps); return (substeps, settled).

    No window ends before the motion's ``nominal`` duration (the bar cannot arrive sooner;
    if contact blocks it, it keeps pushing that long). Rest is judged on displacement over a
    window rather than on instantaneous speed, so the micro-chatter of a peg pressed against
    its limit (a Chipmunk limit joint acts only once violated) does not count as motion.
    Per substep the Python cost is one loop iteration around ``space.step``.
    """
    step, dt, probe, still = stepper(world.space, path), G.DT, world.probe, within_one
    block, every = range(G.CHECK_EVERY), G.CHECK_EVERY
    quiet, need = 0, G.QUIET_CHECKS
    n = max(0, min(-(-nominal // every) - 1, cap // every - need)) * every
    for _ in range(n):  # the motion cannot be over yet: no rest checks
        step(dt)
    last = probe()
    while n < cap:
        for _ in block:
            step(dt)
        n += every
        now = probe()
        if still(last, now):
            quiet += 1
            if quiet >= need:
                return n, True
        else:
            quiet = 0
        last = now
    return n, False

def stepper(space: pymunk.Space, path: PathReference | None) -> Callable[[float], None]:
    """``space.step``, preceded by the coupled servo's reference ``path``'s advance when there
    is one."""
    raw = space.step
    if path is None:
        return raw
    advance = path.advance

    def step(dt: float) -> None:
        advance()
        raw(dt)
    return step
