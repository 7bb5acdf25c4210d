"""One exploration run (Sec. IV, Sec. V-A/B/C): its config, its run directory, ``explore``.

``run_exploration(cfg, out)`` runs ``cfg.episodes`` episodes of :class:`~pegexplore.
exploration.Explorer` and, with ``out``, writes the run directory ``out/explore-<hash>/``
(:mod:`pegexplore.rundir`), every file atomically:

- ``config.json``: the resolved config (first);
- ``episodes.csv``: one row per episode: index, random_episode, success, return, length,
  total_steps (run steps so far), contacts (steps in contact), aborted (robot aborts),
  min_goal_distance, the phase counts ``n_<phase>``, waypoints reached/dropped, the plan's
  objective before/after and its evaluations, cum_successes, first_success_step (run steps up
  to the end of the first successful episode; empty before it);
- ``timings.csv``: per episode, wall seconds of simulation, network updates, planning,
  action selection and health probes, and the episode's total. Wall times live here, not in
  episodes.csv, so that episodes.csv and transitions.npz are byte-identical for the same
  config and seed;
- ``transitions.npz``: every step (keys in :data:`pegexplore.exploration.STEP_KEYS`; the
  visited states are ``obs``/``next_obs``, the raw ones ``raw_state``);
- ``health.csv``: one row of learner-health probes per ``health_every`` episodes
  (:data:`pegexplore.health.HEALTH_COLUMNS`; :mod:`pegexplore.health`);
- ``waypoints.npz``: per planned episode, ``episode``, ``waypoints`` (P, h, 3), ``start``,
  ``objective_start``, ``objective``, ``n_evals``, ``status`` (P, h)
  (:data:`pegexplore.exploration.WAYPOINT_STATUS`);
- ``complete.json``: the completion marker (last), with the run's wall time and totals.

A run whose directory is complete is not rerun: :func:`run_exploration` loads it. A run uses
one torch thread (restored afterwards), so its numbers do not depend on the machine's core
count; sweeps parallelise over processes instead.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from .cli import Command
from .config import Config, from_mapping, legacy_field, require
from .exploration import METHODS, STEP_KEYS, TIMERS, EpisodeLog, Explorer
from .health import HEALTH_COLUMNS
from .io import atomic_savez, atomic_write_csv, load_npz
from .learner import LearnerConfig
from .presets import resolve_preset
from .rundir import is_complete, mark_complete, prepare, run_dir

__all__ = ["COMMAND", "ExplorationConfig", "ExplorationResult", "load_exploration",
           "run_exploration", "run_in"]

KIND = "explore"
"""Run-directory prefix of exploration runs."""

_DEFAULT_NETWORK = LearnerConfig().network


@dataclasses.dataclass(frozen=True)
class ExplorationConfig(Config):
    """One exploration run: task, method, seed and every knob of Sec. IV's exploration."""

    _hash_exclude: ClassVar[tuple[str, ...]] = ("learner_preset",)
    """The preset is resolved into the learner's fields, which the hash covers: a run is
    identified by the learner it ran, however it was asked for (so a config read back from
    its config.json, or rebuilt in a sweep's worker, keeps its hash)."""

    task: Literal["A", "B", "robot"] = "A"
    """Simulated task: A (rigid pegs), B (dangling pegs) or robot (task B at the robot's
    scale with the force-torque abort, Sec. V-C)."""
    method: Literal["random", "ucb-greedy", "ours", "qnet", "qnet-greedy"] = "ours"
    """random, ucb-greedy (advantage nets + greedy UCB), ours (advantage nets + trajectory
    optimisation), qnet (ours with the Q ensemble) or qnet-greedy (Q ensemble + greedy UCB,
    [21]). The method sets learner.network (advantage or q)."""
    seed: int = 0
    """Seed of every random draw of the run (env, learner, planner, random actions, noise)."""
    episodes: int = 100
    """Episodes in the run (the initial random ones included)."""
    episode_steps: int = 200
    """Steps per episode before truncation (paper footnote 2: 200)."""
    random_episodes: int | None = None
    """Initial random episodes (footnote 3: 10; Sec. V-C: 2 on the robot). Unset: 10, or 2 for
    task robot."""
    n_waypoints: int = 5
    """Waypoints h planned per episode (footnote 2: 5)."""
    random_steps: int = 5
    """Random steps after each reached waypoint (footnote 3: 5)."""
    waypoint_tolerance: float = 0.05
    """A waypoint counts as reached when the scaled state is within this Euclidean distance
    (scaled units; the state box is [-1, 1]^3). The paper gives no value."""
    progress_min: float = 0.005
    """No-progress rule: a steering step makes progress when it brings the distance to the
    waypoint below the best so far by at least this much (scaled units)."""
    progress_patience: int = 2
    """No-progress rule: drop the waypoint after this many consecutive steering steps
    without progress."""
    planner_max_evals: int = 150
    """Powell's budget: at most this many objective evaluations per plan (scipy maxfev);
    150 is about one pass of line searches over the 15 coordinates at planner_xtol 0.01."""
    planner_xtol: float = 1e-2
    """Powell's xtol: its bounded line searches stop at this absolute tolerance (scaled
    units)."""
    steer_noise_std: float = 0.0
    """Fig. 4 'normal-STD': std of additive Gaussian noise on each component of the steering
    action (action units)."""
    steer_rotation_deg: float = 0.0
    """Fig. 4 'X deg': rotation of the steering action in degrees."""
    steer_rotation_axes: Literal["1d", "3d"] = "1d"
    """'1d': about the theta axis (turns the x-y part); '3d': about x, then y, then theta."""
    health_every: int = legacy_field(5, legacy=5)
    """One row of learner-health probes (health.csv, :mod:`pegexplore.health`) per this many
    episodes; 0 = none. Pure observation: it changes no result of the run."""
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Extra keyword arguments of the environment (pegexplore.envs.make_env)."""
    learner: LearnerConfig = dataclasses.field(default_factory=LearnerConfig)
    """The learner: networks, replay, updates, UCB (kappa, spread, n_samples)."""
    learner_preset: Literal["selected", "literal"] = legacy_field("selected", legacy="literal")
    """``selected``: the method's learner configuration chosen by the screening study (issue
    10; ``lib/pegexplore/selected.toml``, :mod:`pegexplore.presets`) is applied to the learner
    fields left at LearnerConfig's defaults. Caveat: a field set explicitly to its default
    value cannot be told from an unset one and is overridden too; set
    ``learner_preset="literal"`` to run exactly the learner you give. ``literal``: the paper's
    equations (Sec. IV) with LearnerConfig's defaults, what the committed tables ran. A method
    without a selection (or whose selection is the literal configuration) resolves to
    ``literal``, so its config hash is the literal one."""

    def __post_init__(self) -> None:
        learner = self.learner
        if isinstance(learner, Mapping):
            learner = from_mapping(LearnerConfig, learner, prefix="learner.")
        method = METHODS.get(self.method) if isinstance(self.method, str) else None
        if (method is not None and method.network is not None
                and isinstance(learner, LearnerConfig)
                and learner.network != method.network and learner.network == _DEFAULT_NETWORK):
            learner = learner.replace(network=method.network)  # the method picks the network
        if isinstance(learner, LearnerConfig) and isinstance(self.method, str):
            learner, preset = resolve_preset(self.method, learner, self.learner_preset)
            object.__setattr__(self, "learner_preset", preset)
        object.__setattr__(self, "learner", learner)
        if self.random_episodes is None:
            object.__setattr__(self, "random_episodes", 2 if self.task == "robot" else 10)
        super().__post_init__()

    def check(self) -> None:
        require(self.seed >= 0, "seed", "a non-negative integer", self.seed)
        require(self.episodes >= 1, "episodes", "an integer >= 1", self.episodes)
        require(self.episode_steps >= 1, "episode_steps", "an integer >= 1", self.episode_steps)
        assert self.random_episodes is not None
        require(self.random_episodes >= 0, "random_episodes", "an integer >= 0",
                self.random_episodes)
        require(self.n_waypoints >= 1, "n_waypoints", "an integer >= 1", self.n_waypoints)
        require(self.random_steps >= 0, "random_steps", "an integer >= 0", self.random_steps)
        require(self.waypoint_tolerance > 0, "waypoint_tolerance", "a number > 0",
                self.waypoint_tolerance)
        require(self.progress_min >= 0, "progress_min", "a number >= 0", self.progress_min)
        require(self.progress_patience >= 1, "progress_patience", "an integer >= 1",
                self.progress_patience)
        require(self.planner_max_evals >= 1, "planner_max_evals", "an integer >= 1",
                self.planner_max_evals)
        require(self.health_every >= 0, "health_every", "an integer >= 0", self.health_every)
        require(self.planner_xtol > 0, "planner_xtol", "a number > 0", self.planner_xtol)
        require(self.steer_noise_std >= 0, "steer_noise_std", "a number >= 0",
                self.steer_noise_std)
        require(-180 <= self.steer_rotation_deg <= 180, "steer_rotation_deg",
                "a number of degrees in [-180, 180]", self.steer_rotation_deg)
        network = METHODS[self.method].network
        require(network is None or self.learner.network == network, "learner.network",
                f"{network!r} for method {self.method!r} (the method sets it; leave it unset)",
                self.learner.network)


@dataclasses.dataclass
class ExplorationResult:
    """A finished exploration run (in memory, or loaded from its directory)."""

    config: ExplorationConfig
    """The run's config."""
    episodes: list[dict[str, Any]]
    """Rows of episodes.csv."""
    timings: list[dict[str, Any]]
    """Rows of timings.csv."""
    transitions: dict[str, np.ndarray]
    """Arrays of transitions.npz."""
    waypoints: dict[str, np.ndarray]
    """Arrays of waypoints.npz."""
    path: Path | None = None
    """The run directory (``None`` for a run without ``out``)."""
    health: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    """Rows of health.csv (empty for runs from before it existed, or ``health_every=0``)."""

    @property
    def successes(self) -> int:
        """Episodes that ended in the terminal state."""
        return int(sum(bool(r["success"]) for r in self.episodes))

    def frame(self, which: Literal["episodes", "timings"] = "episodes") -> Any:
        """episodes.csv or timings.csv as a pandas DataFrame."""
        import pandas as pd

        return pd.DataFrame(self.episodes if which == "episodes" else self.timings)


def _collect(cfg: ExplorationConfig, logs: list[EpisodeLog], wall: list[float]) -> tuple[
        list[dict[str, Any]], list[dict[str, Any]], dict[str, np.ndarray],
        dict[str, np.ndarray]]:
    episodes, timings = [], []
    successes, first = 0, None
    for log, seconds in zip(logs, wall, strict=True):
        row = dict(log.summary)
        successes += int(row["success"])
        if row["success"] and first is None:
            first = row["total_steps"]
        row["cum_successes"] = successes
        row["first_success_step"] = first
        episodes.append(row)
        timings.append({"episode": row["episode"],
                        **{k: round(log.timing[k], 6) for k in TIMERS},
                        "total_s": round(seconds, 6)})
    transitions = {k: np.concatenate([log.steps[k] for log in logs]) for k in STEP_KEYS}
    planned = [(log.summary["episode"], log.plan, log.waypoint_status)
               for log in logs if log.plan is not None]
    h = cfg.n_waypoints
    waypoints = {
        "episode": np.array([e for e, _, _ in planned], np.int32),
        "waypoints": np.array([p.waypoints for _, p, _ in planned], np.float64).reshape(-1, h, 3),
        "start": np.array([p.start for _, p, _ in planned], np.float64).reshape(-1, h, 3),
        "objective_start": np.array([p.objective_start for _, p, _ in planned], np.float64),
        "objective": np.array([p.objective for _, p, _ in planned], np.float64),
        "n_evals": np.array([p.n_evals for _, p, _ in planned], np.int32),
        "status": np.array([st for _, _, st in planned], np.int8).reshape(-1, h),
    }
    return episodes, timings, transitions, waypoints


def run_exploration(cfg: ExplorationConfig, out: str | Path | None = None,
                    progress: bool = False) -> ExplorationResult:
    """Run (or, when ``out/explore-<hash>`` is complete, load) one exploration run.

    :param cfg: the run.
    :param out: root folder of run directories; ``None`` keeps everything in memory.
    :param progress: a tqdm bar over episodes on stderr.
    """
    path = run_dir(out, KIND, cfg) if out is not None else None
    if path is not None and is_complete(path):
        return load_exploration(path)
    if path is not None:
        prepare(path, cfg)
    import torch
    from tqdm import tqdm

    t_run = time.perf_counter()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one thread: numbers independent of the core count (module doc)
    explorer = Explorer(cfg)
    logs: list[EpisodeLog] = []
    wall: list[float] = []
    try:
        for _ in tqdm(range(cfg.episodes), desc=f"explore {cfg.task}/{cfg.method}",
                      unit="ep", disable=not progress, file=sys.stderr):
            t0 = time.perf_counter()
            logs.append(explorer.run_episode())
            wall.append(time.perf_counter() - t0)
    finally:
        explorer.close()
        torch.set_num_threads(threads)
    episodes, timings, transitions, waypoints = _collect(cfg, logs, wall)
    health = explorer.health.rows if explorer.health is not None else []
    result = ExplorationResult(cfg, episodes, timings, transitions, waypoints, path, health)
    if path is not None:
        columns = list(episodes[0])
        atomic_write_csv(path / "episodes.csv", episodes, columns)
        atomic_write_csv(path / "timings.csv", timings, list(timings[0]))
        if explorer.health is not None:
            atomic_write_csv(path / "health.csv", health, HEALTH_COLUMNS)
        atomic_savez(path / "transitions.npz", **transitions)
        atomic_savez(path / "waypoints.npz", **waypoints)
        totals = {k: round(sum(t[k] for t in timings), 3) for k in TIMERS}
        mark_complete(path, wall_s=round(time.perf_counter() - t_run, 3),
                      episodes=cfg.episodes, successes=result.successes,
                      first_success_step=episodes[-1]["first_success_step"], **totals)
    return result


def run_in(root: str | Path, cfg: ExplorationConfig) -> Path:
    """The sweep's entry point: run ``cfg`` into ``root/explore-<hash>/`` (or find it
    complete) and return that directory."""
    result = run_exploration(cfg, root)
    assert result.path is not None
    return result.path


def load_exploration(path: str | Path) -> ExplorationResult:
    """Read a complete run directory back into an :class:`ExplorationResult` (the rows as
    pandas reads the CSV files: booleans as 0/1, empty cells as NaN)."""
    import json

    import pandas as pd

    p = Path(path)
    if not is_complete(p):
        raise FileNotFoundError(f"{p} is not a complete exploration run (no complete.json)")
    cfg = from_mapping(ExplorationConfig, json.loads((p / "config.json").read_text())["config"])
    health = pd.read_csv(p / "health.csv").to_dict("records") \
        if (p / "health.csv").is_file() else []
    return ExplorationResult(cfg, pd.read_csv(p / "episodes.csv").to_dict("records"),
                             pd.read_csv(p / "timings.csv").to_dict("records"),
                             load_npz(p / "transitions.npz"), load_npz(p / "waypoints.npz"), p,
                             health)


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", metavar="DIR",
                   help="root folder of run directories (default: data/runs of the workbook)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _run(cfg: ExplorationConfig, args: argparse.Namespace) -> int:
    from .paths import for_profile

    out = Path(args.out) if args.out else for_profile("default").runs
    t0 = time.perf_counter()
    result = run_exploration(cfg, out, progress=not args.quiet)
    totals = {k: sum(float(t.get(k, 0.0)) for t in result.timings) for k in TIMERS}
    print(f"{result.path}: {result.successes}/{len(result.episodes)} successful episodes, "
          f"{time.perf_counter() - t0:.1f} s (" +
          ", ".join(f"{k[:-2]} {v:.1f} s" for k, v in totals.items()) + ")")
    return 0


COMMAND = Command(
    name="explore",
    help="one exploration run (task, method, seed...) into a run directory",
    config_cls=ExplorationConfig,
    run=_run,
    add_arguments=_add_arguments,
)
"""The ``explore`` subcommand."""
