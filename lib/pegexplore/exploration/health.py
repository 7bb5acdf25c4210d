"""Learner health: is the ensemble's uncertainty signal (Sec. IV) alive during a run?

The exploration of Sec. IV rests on two properties of the bootstrapped ensemble: its UCB
``mu(s, a) + kappa * sigma^2(s, a)`` varies over the state space (else the planner's objective
``sum_i max_a UCB_A(s_i, a)`` is flat and the waypoints carry no information), and its spread
is larger where the run has no data (else "optimism under uncertainty" is not optimism about
the unknown). This module measures both, plus what a diagnosis of a failure needs, on a
fixed seeded probe set, every ``health_every`` episodes of a run (``health.csv``).

Probe set (drawn once per run from its own generators, ``spawn(seed, "health/...")``, so the
learner's and the explorer's random streams are untouched; inference only, no weight changes):

- :data:`PROBE_STATES` states uniform in the scaled state box [-1, 1]^3, fixed for the run,
  plus :data:`DATA_STATES` states drawn at probe time from the states the run has visited;
- :data:`PROBE_ACTIONS` actions uniform in [-1, 1]^3, fixed for the run.

Measures (one row per probe; the ensemble's heads evaluated at every probe state x action):

- ``dead_heads``: advantage heads whose output is exactly 0 for >= 95% of the probe pairs
  (:data:`DEAD_SHARE`): a head in the zero region of the paper's ``-ReLU`` gets no gradient
  and never leaves it. 0 for the Q-net (linear output).
- ``ucb_range``: max minus min over the probe states of ``max_a UCB(s, a)``: how much the
  planner's objective can vary. 0 means the planner follows nothing.
- ``ucb_spread``: median over the probe states of ``kappa * spread`` (the UCB's bonus; spread
  = variance or std per ``learner.spread``) at the UCB's argmax action.
- ``novelty_ratio``: the median of that bonus over probe states *far* from the run's data
  (nearest visited state farther than :data:`FAR` = 0.3 scaled units, Euclidean) divided by
  its median over states *close* to it (nearer than :data:`CLOSE` = 0.05, the waypoint
  tolerance); > 1 when the ensemble is more uncertain where it has no data. NaN when either
  set is empty or the close median is 0 (``n_far`` and ``n_close`` give the set sizes).
- ``mean_range``: max minus min over the probe states of ``max_a mu(s, a)`` (the mean's part of
  ``ucb_range``: a range from the mean alone is value-seeking, not uncertainty).
- ``v_bias``, ``v_corr``: ``V(s)`` (the Q-net: ``max_a mu_Q(s, a)`` over the probe actions) at
  up to :data:`MC_STATES` visited states of the window's episodes (evenly spaced) against their
  discounted Monte-Carlo returns ``sum_k gamma^k r_{t+k}`` to the end of the episode (a
  truncated episode's returns miss the rest); bias = mean(V - G), correlation = Pearson.
- ``plan_vs_random``: per planned episode of the window, the plan's objective minus the median
  objective of :data:`RANDOM_PLANS` uniform random waypoint sets under the plan's own action
  set, at planning time; the window's median. "The planner beats its own start" is no health
  signal (Powell beats it even on a flat objective plus noise); beating random sets by a
  margin is.
- ``waypoint_goal_dist``: per planned episode, the scaled distance from the goal to the
  closest planned waypoint; the window's median.

The probe's cost (``health_s`` in timings.csv) is a few per cent of a run at the defaults.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import Tensor

from ..learner.ensemble import BootstrappedEnsemble
from ..learner.networks import AdvantageEnsemble
from ..learner.ucb import Spread, spread_bonus
from ..seeding import spawn

__all__ = [
    "CLOSE",
    "DATA_STATES",
    "DEAD_SHARE",
    "FAR",
    "HEALTH_COLUMNS",
    "MC_STATES",
    "PROBE_ACTIONS",
    "PROBE_STATES",
    "RANDOM_PLANS",
    "SERIES_MEASURES",
    "SUMMARY_MEASURES",
    "HealthMonitor",
    "dead_heads",
    "discounted_returns",
    "grid_stats",
    "health_summary",
    "nearest_distance",
    "novelty_ratio",
    "read_series",
    "value_fit",
]

PROBE_STATES = 500
"""Uniform probe states in the scaled box, fixed per run."""
DATA_STATES = 100
"""Probe states drawn from the run's visited states at each probe."""
PROBE_ACTIONS = 100
"""Uniform probe actions, fixed per run (the argmax over actions is over these)."""
RANDOM_PLANS = 20
"""Random waypoint sets the plan's objective is compared with."""
MC_STATES = 200
"""Visited states of the window at which V is compared with the Monte-Carlo return."""
DEAD_SHARE = 0.95
"""A head is dead when at least this share of its probe outputs is exactly 0."""
FAR = 0.3
"""Scaled distance to the nearest visited state above which a probe state is 'far'."""
CLOSE = 0.05
"""Scaled distance below which a probe state is 'close' (the waypoint tolerance)."""

HEALTH_COLUMNS = ("episode", "steps", "dead_heads", "ucb_range", "ucb_spread",
                  "novelty_ratio", "n_far", "n_close", "mean_range", "v_bias", "v_corr",
                  "plan_vs_random", "waypoint_goal_dist")
"""Columns of health.csv (``episode``: the last episode of the window, 0-based; ``steps``:
env steps of the run so far)."""


# ---- the measures on arrays --------------------------------------------------------------------
def grid_stats(grid: Tensor, kappa: float, spread: Spread) -> dict[str, np.ndarray]:
    """Per state, from every head at every state x action ``grid (H, N, M)``: ``max_ucb``
    (``max_a UCB``), ``bonus`` (``kappa * spread`` at the UCB's argmax) and ``max_mean``
    (``max_a mu``), each ``(N,)`` float64. Population variance, as the UCB (Sec. IV)."""
    mean = grid.mean(0)
    var = ((grid - mean) ** 2).mean(0)
    bonus = spread_bonus(var, kappa, spread)
    ucb = mean + bonus
    best, idx = ucb.max(dim=1)
    at = bonus.gather(1, idx[:, None])[:, 0]
    return {"max_ucb": best.double().numpy(), "bonus": at.double().numpy(),
            "max_mean": mean.max(dim=1).values.double().numpy()}


def dead_heads(grid: Tensor, share: float = DEAD_SHARE) -> int:
    """Heads of ``grid (H, N, M)`` with at least ``share`` of their outputs exactly 0."""
    zero = (grid == 0).reshape(grid.shape[0], -1).double().mean(1)
    return int((zero >= share).sum())


def nearest_distance(points: np.ndarray, data: np.ndarray) -> np.ndarray:
    """Euclidean distance from each of ``points (N, S)`` to its nearest row of ``data (K, S)``
    (inf when ``data`` is empty)."""
    if len(data) == 0:
        return np.full(len(points), np.inf)
    d, _ = cKDTree(np.asarray(data, np.float64)).query(np.asarray(points, np.float64), k=1)
    return np.asarray(d, np.float64)


def novelty_ratio(bonus: np.ndarray, nearest: np.ndarray, far: float = FAR,
                  close: float = CLOSE) -> tuple[float, int, int]:
    """``(median bonus on far states / median bonus on close states, n_far, n_close)``; NaN
    when a set is empty or the close median is 0 (see the module docstring)."""
    is_far, is_close = nearest > far, nearest < close
    n_far, n_close = int(is_far.sum()), int(is_close.sum())
    if not n_far or not n_close:
        return math.nan, n_far, n_close
    den = float(np.median(bonus[is_close]))
    if den <= 0.0:
        return math.nan, n_far, n_close
    return float(np.median(bonus[is_far])) / den, n_far, n_close


def discounted_returns(reward: np.ndarray, episode: np.ndarray, gamma: float) -> np.ndarray:
    """``G_t = sum_k gamma^k r_{t+k}`` to the end of each step's episode (rows in time order,
    ``episode`` the episode index of each row)."""
    reward = np.asarray(reward, np.float64)
    out = np.empty_like(reward)
    g = 0.0
    for t in range(len(reward) - 1, -1, -1):
        if t == len(reward) - 1 or episode[t] != episode[t + 1]:
            g = 0.0
        g = reward[t] + gamma * g
        out[t] = g
    return out


def value_fit(v: np.ndarray, g: np.ndarray) -> tuple[float, float]:
    """``(mean(v - g), Pearson correlation)``; the correlation is NaN when either is
    constant, both NaN for no rows."""
    v, g = np.asarray(v, np.float64), np.asarray(g, np.float64)
    if len(v) == 0:
        return math.nan, math.nan
    bias = float(np.mean(v - g))
    if len(v) < 2 or np.std(v) == 0.0 or np.std(g) == 0.0:
        return bias, math.nan
    return bias, float(np.corrcoef(v, g)[0, 1])


# ---- during a run ------------------------------------------------------------------------------
class HealthMonitor:
    """Collects the health rows of one run (module docstring).

    :param learner: the run's :class:`~pegexplore.learner.Learner` (``None`` for the random
        method: rows of NaN).
    :param seed: the run's seed (the probe set's generators).
    :param state_dim, action_dim: sizes.
    :param goal: the scaled goal state.
    :param every: one row per ``every`` episodes (after episodes every-1, 2 every-1, ...).
    """

    def __init__(self, learner: Any, seed: int, state_dim: int, action_dim: int,
                 goal: np.ndarray, every: int):
        self.learner, self.every = learner, every
        self.goal = np.asarray(goal, np.float64)
        self.states = spawn(seed, "health/states").uniform(-1.0, 1.0, (PROBE_STATES, state_dim))
        self.actions = spawn(seed, "health/actions").uniform(-1.0, 1.0,
                                                             (PROBE_ACTIONS, action_dim))
        self._data_rng = spawn(seed, "health/data")
        self._plan_rng = spawn(seed, "health/plans")
        self._visited: list[np.ndarray] = []
        self._window: list[dict[str, np.ndarray]] = []
        self._plans: list[tuple[float, float]] = []
        self.steps = 0
        self.rows: list[dict[str, Any]] = []

    def on_plan(self, plan: Any, actions: np.ndarray) -> None:
        """Record a plan (:class:`~pegexplore.exploration.planner.Plan`) made with the fixed
        ``actions``: its objective against random waypoint sets, and its waypoints' distance to
        the goal."""
        h, dim = plan.waypoints.shape
        sets = self._plan_rng.uniform(-1.0, 1.0, (RANDOM_PLANS * h, dim))
        values = self.learner.max_ucb(sets.astype(np.float32),
                                      actions=np.ascontiguousarray(actions, np.float32))
        random_j = np.asarray(values, np.float64).reshape(RANDOM_PLANS, h).sum(1)
        goal_dist = float(np.linalg.norm(plan.waypoints - self.goal, axis=1).min())
        self._plans.append((float(plan.objective) - float(np.median(random_j)), goal_dist))

    def end_episode(self, index: int, steps: dict[str, np.ndarray]) -> dict[str, Any] | None:
        """Take in episode ``index``'s steps (transitions.npz keys); return the new health row
        when the episode ends a window (also kept in :attr:`rows`), else ``None``."""
        self.steps += len(steps["obs"])
        self._visited += [np.asarray(steps["obs"], np.float64),
                          np.asarray(steps["next_obs"][-1:], np.float64)]
        self._window.append({k: np.asarray(steps[k]) for k in ("obs", "reward", "episode")})
        if (index + 1) % self.every:
            return None
        row = {"episode": index, "steps": self.steps, **self._measure()}
        self.rows.append(row)
        self._window, self._plans = [], []
        return row

    def _measure(self) -> dict[str, Any]:
        nan = dict.fromkeys(HEALTH_COLUMNS[2:], math.nan)
        if self.learner is None:
            return nan
        cfg, net = self.learner.cfg, self.learner.net
        visited = np.concatenate(self._visited)
        picks = self._data_rng.integers(0, len(visited), DATA_STATES)
        states = np.concatenate([self.states, visited[picks]])
        actions = torch.as_tensor(self.actions, dtype=torch.float32)
        with torch.inference_mode():
            grid = net.grid(torch.as_tensor(states, dtype=torch.float32), actions, cache=False)
        stats = grid_stats(grid, cfg.kappa, cfg.spread)
        ratio, n_far, n_close = novelty_ratio(stats["bonus"], nearest_distance(states, visited))
        out = {**nan, "dead_heads": dead_heads(grid) if isinstance(net, AdvantageEnsemble) else 0,
               "ucb_range": _range(stats["max_ucb"]),
               "ucb_spread": float(np.median(stats["bonus"])), "novelty_ratio": ratio,
               "n_far": n_far, "n_close": n_close, "mean_range": _range(stats["max_mean"])}
        out["v_bias"], out["v_corr"] = self._value_fit(net, cfg.gamma, actions)
        if self._plans:
            out["plan_vs_random"] = float(np.median([p for p, _ in self._plans]))
            out["waypoint_goal_dist"] = float(np.median([d for _, d in self._plans]))
        return out

    def _value_fit(self, net: BootstrappedEnsemble, gamma: float,
                   actions: Tensor) -> tuple[float, float]:
        """V at up to :data:`MC_STATES` of the window's visited states vs their returns."""
        w = {k: np.concatenate([e[k] for e in self._window]) for k in self._window[0]}
        g = discounted_returns(w["reward"], w["episode"], gamma)
        idx = np.unique(np.linspace(0, len(g) - 1, min(MC_STATES, len(g))).astype(int))
        s = torch.as_tensor(w["obs"][idx], dtype=torch.float32)
        with torch.inference_mode():
            if isinstance(net, AdvantageEnsemble):
                v = net.value(s)
            else:
                v = net.grid(s, actions, cache=False).mean(0).max(dim=1).values
        return value_fit(v.double().numpy(), g[idx])


def _range(x: Sequence[float] | np.ndarray) -> float:
    x = np.asarray(x, np.float64)
    return float(x.max() - x.min()) if len(x) else math.nan


# ---- per-run summary for the compact tables ----------------------------------------------------
SUMMARY_MEASURES = ("dead_heads", "ucb_range", "ucb_spread", "novelty_ratio", "mean_range",
                    "v_bias", "v_corr", "plan_vs_random", "waypoint_goal_dist")
"""Measures summarised as ``health_<name>`` columns of the compact tables."""
SERIES_MEASURES = ("dead_heads", "ucb_range", "ucb_spread", "novelty_ratio", "mean_range",
                   "v_bias")
"""Measures kept per row in the ``health_series`` column (for plotting over episodes)."""


def health_summary(rows: Any, random_episodes: int) -> dict[str, Any]:
    """``health_<measure>`` = the median over the rows after the random episodes (``episode
    >= random_episodes``; NaN rows skipped, NaN when none) and ``health_series``, the JSON
    string ``{"episode": [...], "<measure>": [...]}`` of every row (4 significant digits, NaN
    as null; "" without rows). ``rows``: a DataFrame of health.csv, or ``None``."""
    out: dict[str, Any] = {f"health_{m}": math.nan for m in SUMMARY_MEASURES}
    out["health_series"] = ""
    if rows is None or not len(rows):
        return out
    after = rows[rows["episode"] >= random_episodes]
    for m in SUMMARY_MEASURES:
        x = after[m].to_numpy(np.float64) if m in after else np.zeros(0)
        x = x[np.isfinite(x)]
        out[f"health_{m}"] = float(np.median(x)) if len(x) else math.nan
    series: dict[str, list[Any]] = {"episode": [int(e) for e in rows["episode"]]}
    for m in (m for m in SERIES_MEASURES if m in rows):
        series[m] = [None if not np.isfinite(v) else float(f"{v:.4g}")
                     for v in rows[m].to_numpy(np.float64)]
    out["health_series"] = json.dumps(series, separators=(",", ":"))
    return out


def read_series(cell: Any) -> dict[str, np.ndarray]:
    """A ``health_series`` cell back as arrays (null -> NaN); ``{}`` for a missing cell (tables
    written before the health probes existed)."""
    if not isinstance(cell, str) or not cell:
        return {}
    return {k: np.array([np.nan if v is None else v for v in vals], np.float64)
            for k, vals in json.loads(cell).items()}
