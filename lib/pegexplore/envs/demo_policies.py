"""Hand-written policies that show what the tasks demand (used by the tests and by
``pegexplore render``); they are not part of the paper's method.

- :func:`straight_line_action`: straight-line velocity control toward a target state, full-size
  steps (the kind of steering the paper's Sec. IV uses between waypoints).
- :class:`ContactInsertion`: a scripted strategy for task B (and the robot) that uses contact:
  hover level above the holes, shifted right by :data:`CONTACT_SHIFT` so that the tips of the
  tilted pegs are inside the hole mouths next to their left walls, descend (the walls push the
  tips and rotate the pegs upright while the bar slides left), then steer to the goal.
  On ``DoublePegRobot-v1`` (0.2 mm clearance) it shifts by :data:`ROBOT_V1_CONTACT_SHIFT`
  instead (docs/calibration.md, "The robot task on v1").
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import geometry as G

__all__ = ["CONTACT_SHIFT", "ROBOT_V1_CONTACT_SHIFT", "ContactInsertion", "contact_shift",
           "straight_line_action"]

CONTACT_SHIFT = 0.0026  # m, x offset from the goal that puts the hanging peg tips into the holes
ROBOT_V1_CONTACT_SHIFT = 0.0028  # m, the same on the robot task in v1 (0.2 mm clearance)
HOVER_HEIGHT = 0.0225  # m, height of the bar centre above the object before the descent


def contact_shift(task: str, version: str) -> float:
    """The hover's x offset for ``task`` in simulator ``version``: :data:`CONTACT_SHIFT`
    (made for v0's 0.5 mm clearance) except on the robot task in v1, where the tips land on the
    top face at the mouth from it; :data:`ROBOT_V1_CONTACT_SHIFT` was chosen by a rule fixed
    before measuring (the middle of the inserting run of a 0.1 mm grid, docs/calibration.md)."""
    return ROBOT_V1_CONTACT_SHIFT if (task, version) == ("robot", "v1") else CONTACT_SHIFT


def straight_line_action(env: Any, target: Any, hold_theta: bool = False) -> np.ndarray:
    """The action that moves ``env.unwrapped`` straight toward the scaled ``target`` by a
    full-size step (or exactly onto it when closer); with ``hold_theta`` the angle is kept."""
    u = env.unwrapped
    d = (np.asarray(target, dtype=np.float64) - u.state) / u.max_offset
    if hold_theta:
        d[2] = 0.0
    m = float(np.max(np.abs(d)))
    if m > 1.0:
        d /= m
    return d.astype(np.float32)


class ContactInsertion:
    """Waypoints hover -> descend -> goal, each followed by straight-line steps until the state
    is within ``tol`` of it or stops getting closer for ``patience`` steps."""

    def __init__(self, env: Any, tol: float = 1e-3, patience: int = 2) -> None:
        u = env.unwrapped
        goal = u.goal
        shift = contact_shift(u.task, u.version)
        shifted = u.scale((G.goal_raw()[0] + shift, HOVER_HEIGHT, 0.0))
        self.waypoints = [shifted, np.array([shifted[0], goal[1], goal[2]]), goal]
        self.env, self.tol, self.patience = env, tol, patience
        self.reset()

    def reset(self) -> None:
        """Start again from the first waypoint."""
        self.k, self.best, self.stall = 0, np.inf, 0

    def __call__(self, obs: Any = None) -> np.ndarray:
        """The next action (``obs`` is ignored: the state is read from the env)."""
        state = self.env.unwrapped.state
        while self.k < len(self.waypoints) - 1:
            d = float(np.linalg.norm(state - self.waypoints[self.k]))
            if d < self.best - 1e-4:
                self.best, self.stall = d, 0
            else:
                self.stall += 1
            if d > self.tol and self.stall < self.patience:
                break
            self.k, self.best, self.stall = self.k + 1, np.inf, 0
        return straight_line_action(self.env, self.waypoints[self.k])
