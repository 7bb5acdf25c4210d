"""On-policy evaluation (paper Sec. V-D, Fig. 5) and the environments it runs on.

After every ``eval_every``-th training episode the deterministic policy mu(s) (no action or
parameter noise) runs ``eval_episodes`` episodes, each from a fresh draw of the initial-state
distribution (``reset(seed=...)`` with seeds from the run's evaluation generator). An episode
is a success when the env reports ``info["is_success"]`` true at any step; an env that never
reports ``is_success`` counts an episode ending with ``terminated=True`` as a success (the
pegexplore tasks terminate only when both pegs are inserted, and report both). A seed's policy
"succeeds" at an evaluation when its success rate is at least ``success_threshold``; Fig. 5's
"ratio of successful policies" is the fraction of seeds whose policy succeeds
(:func:`eval_success_ratio`).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pandas as pd

from ..config import ConfigError
from ..seeding import spawn

__all__ = [
    "ActionScaler",
    "EvalResult",
    "Evaluator",
    "SuccessSignal",
    "eval_success_ratio",
    "evaluate",
    "make_checked_env",
    "run_episode",
]

Policy = Callable[[np.ndarray], np.ndarray]
"""Maps one observation to an action in [-1, 1]."""


def make_checked_env(env_id: str) -> gym.Env:
    """``gymnasium.make(env_id)``, checked: flat Box observations, bounded Box actions. The
    tasks' v0 ids stay in use beside v1 on purpose: gymnasium's "out of date" warning is
    silenced."""
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*is out of date",
                                    category=DeprecationWarning)
            env = gym.make(env_id)
    except gym.error.Error as e:
        raise ConfigError(f"env={env_id!r} is invalid: {e}") from None
    obs, act = env.observation_space, env.action_space
    if not isinstance(act, gym.spaces.Box) or not np.all(np.isfinite(act.low)) or \
            not np.all(np.isfinite(act.high)) or act.shape is None or len(act.shape) != 1:
        env.close()
        raise ConfigError(f"env={env_id!r} is invalid: DDPG needs a bounded 1-D Box action "
                          f"space, not {act}")
    if not isinstance(obs, gym.spaces.Box) or obs.shape is None or len(obs.shape) != 1:
        env.close()
        raise ConfigError(f"env={env_id!r} is invalid: needs a 1-D Box observation space, "
                          f"not {obs}")
    return env


def action_box(env: gym.Env) -> gym.spaces.Box:
    """The action space of an env from :func:`make_checked_env` (a bounded Box, checked there)."""
    space = env.action_space
    assert isinstance(space, gym.spaces.Box)
    return space


class ActionScaler:
    """Maps actions in [-1, 1] affinely onto the env's Box bounds (the one place where
    actions are rescaled; the agent, the replay and the exploration data use [-1, 1])."""

    def __init__(self, space: gym.spaces.Box) -> None:
        self.low = space.low.astype(np.float64)
        self.half = (space.high.astype(np.float64) - self.low) / 2.0
        self.dtype = space.dtype

    def __call__(self, action: np.ndarray) -> np.ndarray:
        return (self.low + (action + 1.0) * self.half).astype(self.dtype)


@dataclass(frozen=True)
class EvalResult:
    """Per-episode returns, lengths and successes of one evaluation."""

    returns: np.ndarray
    lengths: np.ndarray
    successes: np.ndarray

    def row(self, threshold: float) -> dict:
        """The evaluation's summary columns of ``eval.csv``."""
        rate = float(self.successes.mean()) if len(self.successes) else float("nan")
        return {
            "mean_return": float(self.returns.mean()) if len(self.returns) else float("nan"),
            "std_return": float(self.returns.std()) if len(self.returns) else float("nan"),
            "mean_length": float(self.lengths.mean()) if len(self.lengths) else float("nan"),
            "success_rate": rate,
            "success": bool(rate >= threshold),
        }


class SuccessSignal:
    """An episode's success: ``info["is_success"]`` true at some step if the env reports it,
    else whether the episode ended with ``terminated=True``."""

    def __init__(self) -> None:
        self.reported = False
        self.any_success = False
        self.terminated = False

    def update(self, info: dict, terminated: bool) -> None:
        """Record one step."""
        if "is_success" in info:
            self.reported = True
            self.any_success = self.any_success or bool(info["is_success"])
        self.terminated = bool(terminated)

    @property
    def success(self) -> bool:
        return self.any_success if self.reported else self.terminated


def run_episode(env: gym.Env, policy: Policy, scaler: ActionScaler, seed: int | None) -> \
        tuple[float, int, bool]:
    """One episode of ``policy`` from ``env.reset(seed=seed)``: (return, length, success)."""
    obs, _ = env.reset(seed=seed)
    total, steps, signal = 0.0, 0, SuccessSignal()
    while True:
        obs, r, terminated, truncated, info = env.step(scaler(policy(obs)))
        total += float(r)
        steps += 1
        signal.update(info, terminated)
        if terminated or truncated:
            return total, steps, signal.success


def evaluate(env: gym.Env, policy: Policy, scaler: ActionScaler, seeds: Iterable[int]) -> \
        EvalResult:
    """Run the deterministic ``policy`` once from each reset seed."""
    out = [run_episode(env, policy, scaler, int(s)) for s in seeds]
    return EvalResult(np.array([o[0] for o in out], dtype=np.float64),
                      np.array([o[1] for o in out], dtype=np.int64),
                      np.array([o[2] for o in out], dtype=bool))


def eval_success_ratio(tables: Sequence[pd.DataFrame], on: str = "episode") -> pd.Series:
    """Fig. 5: per value of ``on`` (training episode), the fraction of runs (seeds) whose
    evaluation succeeded (column ``success`` of each run's ``eval.csv``). Only values of
    ``on`` present in every run are kept."""
    if not tables:
        raise ValueError("eval_success_ratio needs at least one eval table")
    series = [t.set_index(on)["success"].astype(bool) for t in tables]
    joined = pd.concat(series, axis=1, join="inner")
    return joined.mean(axis=1).rename("success_ratio")


class Evaluator:
    """The evaluation schedule's state shared by DDPG and behaviour cloning: its own env, the
    run's evaluation generator (``spawn(seed, "eval")``, fresh initial states each time) and
    the time spent evaluating (left out of training-speed figures)."""

    def __init__(self, env_id: str, seed: int, episodes: int, threshold: float) -> None:
        self.env = make_checked_env(env_id)
        self.scaler = ActionScaler(action_box(self.env))
        self.rng = spawn(seed, "eval")
        self.episodes, self.threshold = episodes, threshold
        self.seconds = 0.0

    def __call__(self, policy: Policy) -> dict:
        """Evaluate ``policy``; the summary columns of ``eval.csv``."""
        t0 = time.perf_counter()
        seeds = self.rng.integers(0, 2**31 - 1, size=self.episodes)
        row = evaluate(self.env, policy, self.scaler, seeds).row(self.threshold)
        self.seconds += time.perf_counter() - t0
        return row

    def close(self) -> None:
        self.env.close()
