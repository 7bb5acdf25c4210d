"""Sec. IV's rule for following planned waypoints, and the phase codes of a run's steps.

A planned episode (``ours``, ``qnet``; the controls too, :mod:`pegexplore.methods`) follows its
waypoints with :class:`WaypointFollower`:

1. steer toward the current waypoint (:mod:`pegexplore.exploration.steering`, perturbed for
   Fig. 4);
2. when it is reached (``||s - w||_2 <= tolerance`` in scaled coordinates) execute
   ``argmax_a UCB_A(s, a)``, then ``random_steps`` uniform random steps (footnote 3), and go
   on to the next waypoint from wherever the agent is;
3. when the agent gets no closer (the no-progress rule: the distance to the waypoint has not
   dropped below its best value so far by more than ``progress_min`` for ``patience``
   consecutive steering steps), drop the waypoint and go on to the next;
4. after the last waypoint was reached or dropped, the greedy UCB policy for the rest of the
   episode.

Every step records its phase code (:data:`PHASES`).
"""

from __future__ import annotations

from collections import deque
from enum import IntEnum

import numpy as np

__all__ = ["PHASES", "WAYPOINT_STATUS", "Phase", "WaypointFollower"]


class Phase(IntEnum):
    """What chose a step's action (the ``phase`` column of transitions.npz)."""

    RANDOM_EPISODE = 0
    """A step of an initial random episode (or of the ``random`` method)."""
    STEER = 1
    """The steering function toward the current waypoint."""
    ARGMAX = 2
    """``argmax_a UCB_A(s, a)`` right after a waypoint was reached."""
    RANDOM_STEP = 3
    """One of the random steps after a reached waypoint."""
    GREEDY = 4
    """The greedy UCB policy (after the last waypoint, or every step of the greedy methods)."""


PHASES: dict[str, int] = {p.name.lower(): int(p) for p in Phase}
"""Phase name -> code stored in ``transitions.npz["phase"]``."""

WAYPOINT_STATUS: dict[str, int] = {"open": 0, "reached": 1, "dropped": 2}
"""Outcome of each planned waypoint (``waypoints.npz["status"]``): ``open`` = the episode ended
before the waypoint was reached or dropped."""


class WaypointFollower:
    """Sec. IV's rule for following planned waypoints (steps 1-4 of the module docstring).

    Call :meth:`next` with the current scaled state before every step of a planned episode;
    it returns the phase of that step and the index of the waypoint it concerns (-1 after
    the last). It never looks at actions, so it can be checked on its own.
    """

    def __init__(self, waypoints: np.ndarray, tolerance: float, random_steps: int,
                 progress_min: float, patience: int):
        self.waypoints = np.asarray(waypoints, dtype=np.float64)
        self.tolerance, self.random_steps = tolerance, random_steps
        self.progress_min, self.patience = progress_min, patience
        self.status = np.zeros(len(self.waypoints), dtype=np.int8)
        self.current = 0
        self._queue: deque[tuple[Phase, int]] = deque()
        self._best = np.inf
        self._stalls = 0

    def _advance(self, outcome: str) -> None:
        self.status[self.current] = WAYPOINT_STATUS[outcome]
        self.current += 1
        self._best, self._stalls = np.inf, 0

    def next(self, state: np.ndarray) -> tuple[Phase, int]:
        """The phase of the step taken from ``state`` and its waypoint index."""
        if self._queue:
            return self._queue.popleft()
        s = np.asarray(state, dtype=np.float64)
        while self.current < len(self.waypoints):
            k = self.current
            d = float(np.linalg.norm(s - self.waypoints[k]))
            if d <= self.tolerance:
                self._advance("reached")
                self._queue.extend([(Phase.RANDOM_STEP, k)] * self.random_steps)
                return Phase.ARGMAX, k
            if d < self._best - self.progress_min:
                self._best, self._stalls = d, 0
            elif np.isfinite(self._best):
                self._stalls += 1
                if self._stalls >= self.patience:
                    self._advance("dropped")
                    continue
            return Phase.STEER, k
        return Phase.GREEDY, -1
