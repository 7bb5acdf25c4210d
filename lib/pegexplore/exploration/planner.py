"""Approximate trajectory optimisation over waypoints (Sec. IV, "global exploration").

Per rollout the agent plans ``h`` waypoints ``s_1..s_h`` (footnote 2: h = 5) that maximise

    J(s_1..s_h) = sum_i max_a UCB_A(s_i, a)

with scipy's Powell method (the paper's reference [28]) over the ``h * 3`` coordinates, inside
the scaled state box [-1, 1]^3 (Powell's ``bounds``). ``max_a`` is taken over a fixed set of
sampled actions drawn once per plan, so J is a deterministic function during one optimisation;
one objective evaluation is one batched call of the network on all ``h x n_samples`` pairs
(see :func:`ucb_objective`).

Budget and start: Powell runs until its own tolerances or until ``max_evals`` objective
evaluations (scipy's ``maxfev``, a hard limit: the best point found so far is returned). It
starts from waypoints drawn uniformly in the box from the run's planner generator.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.optimize import OptimizeWarning, minimize

__all__ = ["Plan", "plan_waypoints", "ucb_objective"]


@dataclasses.dataclass(frozen=True)
class Plan:
    """One plan: the waypoints and the objective before and after optimisation."""

    waypoints: np.ndarray
    """(h, dim) planned waypoints, inside [-1, 1]."""
    start: np.ndarray
    """(h, dim) Powell's start point."""
    objective_start: float
    """J at the start point."""
    objective: float
    """J at the planned waypoints (>= ``objective_start``)."""
    n_evals: int
    """Objective evaluations used."""


def ucb_objective(learner: Any, actions: np.ndarray) -> Callable[[np.ndarray], float]:
    """J(waypoints) = sum_i max_a UCB_A(s_i, a) over the fixed ``actions`` (n_samples, A).

    ``learner.max_ucb(states, actions)`` evaluates every state against every action in one
    batched network call and returns the maximum per state.
    """
    fixed = np.ascontiguousarray(actions, dtype=np.float32)

    def objective(waypoints: np.ndarray) -> float:
        values = learner.max_ucb(np.asarray(waypoints, dtype=np.float32), actions=fixed)
        return float(np.sum(np.asarray(values, dtype=np.float64)))

    return objective


def plan_waypoints(
    objective: Callable[[np.ndarray], float],
    n_waypoints: int,
    dim: int,
    rng: np.random.Generator,
    max_evals: int,
    xtol: float = 1e-2,
    ftol: float = 1e-4,
) -> Plan:
    """Maximise ``objective((h, dim) waypoints)`` with Powell inside [-1, 1]^(h*dim).

    :param objective: J, called with an (h, dim) array; larger is better.
    :param n_waypoints: h.
    :param dim: dimension of the scaled state.
    :param rng: draws the start point, uniform in the box.
    :param max_evals: hard budget of objective evaluations (scipy ``maxfev``).
    :param xtol: Powell's xtol (its bounded line searches stop at this absolute tolerance).
    :param ftol: Powell's relative tolerance on J between iterations.
    """
    if n_waypoints < 1 or dim < 1 or max_evals < 1:
        raise ValueError("n_waypoints, dim and max_evals must be positive")
    shape = (n_waypoints, dim)
    x0 = rng.uniform(-1.0, 1.0, size=shape[0] * shape[1])
    calls = 0
    first = np.nan
    best = (-np.inf, x0)

    def negative(x: np.ndarray) -> float:
        nonlocal calls, first, best
        calls += 1
        x = np.clip(x, -1.0, 1.0)  # Powell keeps to the bounds; clip guards rounding
        value = float(objective(x.reshape(shape)))
        if calls == 1:  # scipy evaluates the start point first
            first = value
        if value > best[0]:
            best = (value, x.copy())
        return -value

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OptimizeWarning)
        minimize(negative, x0, method="Powell", bounds=[(-1.0, 1.0)] * x0.size,
                 options={"maxfev": max_evals, "xtol": xtol, "ftol": ftol})
    value, x = best
    return Plan(waypoints=x.reshape(shape), start=x0.reshape(shape), objective_start=first,
                objective=value, n_evals=calls)
