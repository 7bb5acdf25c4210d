"""DDPG from exploration data (paper Sec. V-D): loading exploration runs, injecting them into
the replay memory, and choosing "the seed closest to the average".

The paper discards the exploration run's initial random episodes and adds the samples of 10
exploration episodes at each training episode, "similar to" DDPGfD [25], which keeps
demonstrations in the replay memory for good. Here: after each training episode the next
``demo_episodes_per_train_episode`` exploration episodes are appended to the permanent region
of :class:`~.replay.ReplayMemory` (never evicted), and the running observation statistics are
updated with their states, as with any stored transition.

Exploration run directories are those of the exploration runner (DESIGN.md "Exploration"):
``config.json``, ``complete.json``, ``transitions.npz`` with keys ``episode``, ``obs``,
``action`` (in [-1, 1]), ``reward``, ``next_obs``, ``terminated``, ``truncated``,
``random_episode`` (and ``step``, ``phase``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..io import load_npz
from ..rundir import is_complete
from .normalization import RunningMeanStd
from .replay import ReplayMemory

__all__ = [
    "DemoFeeder",
    "Episode",
    "average_distances",
    "closest_index",
    "closest_to_average",
    "load_demos",
    "load_exploration",
    "run_cumulative_successes",
]

REQUIRED = ("episode", "obs", "action", "reward", "next_obs", "terminated", "truncated",
            "random_episode")


class Episode(NamedTuple):
    """The transitions of one exploration episode."""

    number: int
    """The episode number in the exploration run."""
    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray

    @property
    def steps(self) -> int:
        return len(self.reward)


def _transitions(run_dir: str | Path) -> dict[str, np.ndarray]:
    d = Path(run_dir)
    if not d.is_dir():
        raise ValueError(f"exploration run {d} does not exist")
    if not is_complete(d):
        raise ValueError(f"exploration run {d} is not complete (no complete.json): only "
                         "finished runs can be used")
    path = d / "transitions.npz"
    if not path.is_file():
        raise ValueError(f"exploration run {d} has no transitions.npz")
    data = load_npz(path)
    missing = [k for k in REQUIRED if k not in data]
    if missing:
        raise ValueError(f"{path} lacks the keys {', '.join(missing)}")
    t = len(data["episode"])
    if t == 0:
        raise ValueError(f"{path} holds no transitions: an exploration run has at least one "
                         "step per episode")
    for k in REQUIRED:
        if len(data[k]) != t:
            raise ValueError(f"{path}: {k} has {len(data[k])} rows, episode has {t}")
    if data["obs"].ndim != 2 or data["next_obs"].shape != data["obs"].shape or \
            data["action"].ndim != 2:
        raise ValueError(f"{path}: obs/next_obs must be (T, obs_dim), action (T, act_dim)")
    if t and np.diff(data["episode"]).min(initial=0) < 0:
        raise ValueError(f"{path}: episode numbers must be non-decreasing")
    for k in ("obs", "action", "reward", "next_obs"):
        if not np.all(np.isfinite(data[k])):
            raise ValueError(f"{path}: {k} has non-finite values")
    if t and np.abs(data["action"]).max() > 1.0 + 1e-6:
        raise ValueError(f"{path}: actions must lie in [-1, 1]")
    return data


def load_exploration(run_dir: str | Path, max_episodes: int = 0,
                     drop_success: bool = False) -> list[Episode]:
    """The exploration episodes of a complete run, initial random episodes dropped.

    :param max_episodes: keep only the run's first ``max_episodes`` episodes (random ones
        counted) before dropping the random ones; 0 = all.
    :param drop_success: also drop the episodes that end in a terminal state (claim C7).
    """
    data = _transitions(run_dir)
    numbers, starts = np.unique(data["episode"], return_index=True)
    ends = [*starts[1:], len(data["episode"])]
    spans = list(zip(numbers, starts, ends, strict=True))[:max_episodes or None]
    episodes = []
    for n, a, b in spans:
        if data["random_episode"][a:b].any() or (drop_success and data["terminated"][a:b].any()):
            continue
        episodes.append(Episode(
            int(n),
            data["obs"][a:b].astype(np.float32), data["action"][a:b].astype(np.float32),
            data["reward"][a:b].astype(np.float32), data["next_obs"][a:b].astype(np.float32),
            data["terminated"][a:b].astype(bool), data["truncated"][a:b].astype(bool)))
    return episodes


def load_demos(run_dirs: Sequence[str | Path], max_episodes: int = 0,
               drop_success: bool = False) -> list[Episode]:
    """The episodes of several runs, in the order given (see :func:`load_exploration`)."""
    return [ep for d in run_dirs for ep in load_exploration(d, max_episodes, drop_success)]


class DemoFeeder:
    """Appends the next ``per_episode`` exploration episodes to the replay memory each time
    :meth:`inject` is called (after each training episode)."""

    def __init__(self, episodes: Sequence[Episode], per_episode: int, gamma: float,
                 bootstrap_truncated: bool = True) -> None:
        self.episodes = list(episodes)
        self.per_episode = int(per_episode)
        self.gamma, self.bootstrap_truncated = gamma, bootstrap_truncated
        self.injected = 0

    @property
    def transitions(self) -> int:
        """Total number of exploration transitions (the permanent region's size)."""
        return sum(ep.steps for ep in self.episodes)

    @property
    def remaining(self) -> int:
        return len(self.episodes) - self.injected

    def inject(self, memory: ReplayMemory, obs_rms: RunningMeanStd | None = None) -> int:
        """Append the next episodes; returns how many were added (0 once all are in)."""
        batch = self.episodes[self.injected:self.injected + self.per_episode]
        if not batch:
            return 0
        cat = {k: np.concatenate([getattr(ep, k) for ep in batch])
               for k in ("obs", "action", "reward", "next_obs", "terminated", "truncated")}
        end = cat["terminated"] if self.bootstrap_truncated else \
            cat["terminated"] | cat["truncated"]
        discount = (self.gamma * (1.0 - end)).astype(np.float32)
        memory.add_demos(cat["obs"], cat["action"], cat["reward"], cat["next_obs"], discount)
        if obs_rms is not None:
            obs_rms.update(cat["obs"])
        self.injected += len(batch)
        return len(batch)


def run_cumulative_successes(run_dir: str | Path) -> np.ndarray:
    """Fig. 3's performance curve of an exploration run: after each of its episodes (random
    ones included), the number of episodes so far that ended in a terminal state."""
    data = _transitions(run_dir)
    numbers, inverse = np.unique(data["episode"], return_inverse=True)
    success = np.zeros(len(numbers), dtype=bool)
    np.logical_or.at(success, inverse, data["terminated"].astype(bool))
    return np.cumsum(success)


def average_distances(curves: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
    """Each curve's root-mean-square distance, over episodes, to the mean of all the curves
    (curves cut to the shortest one)."""
    if len(curves) == 0:
        raise ValueError("need at least one performance curve")
    n = min(len(c) for c in curves)
    if n == 0:
        raise ValueError("a performance curve is empty")
    c = np.stack([np.asarray(x[:n], dtype=np.float64) for x in curves])
    return np.sqrt(((c - c.mean(axis=0)) ** 2).mean(axis=1))


def closest_index(curves: Sequence[np.ndarray] | np.ndarray) -> int:
    """"The random seed whose performance was closest to average" (Sec. V-D), given one
    performance curve per seed (Fig. 3's cumulative number of successful episodes after each
    episode): the seed whose curve has the smallest RMS distance over episodes to the seeds'
    mean curve (:func:`average_distances`); ties go to the first seed."""
    return int(np.argmin(average_distances(curves)))


def closest_to_average(run_dirs: Sequence[str | Path]) -> Path:
    """:func:`closest_index` over exploration run directories (their
    :func:`run_cumulative_successes` curves)."""
    return Path(run_dirs[closest_index([run_cumulative_successes(d) for d in run_dirs])])
