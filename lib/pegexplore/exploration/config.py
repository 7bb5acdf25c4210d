"""The config of one exploration run (Sec. IV, Sec. V): :class:`ExplorationConfig`."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar, Literal

from ..config import Config, from_mapping, legacy_field, require
from ..envs import MAX_EPISODE_STEPS, VERSIONS
from ..learner.config import LearnerConfig
from ..learner.presets import resolve_preset
from ..methods import METHODS, MethodName

__all__ = ["ExplorationConfig"]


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
    method: MethodName = "ours"
    """random, ucb-greedy (advantage nets + greedy UCB), ours (advantage nets + trajectory
    optimisation), qnet (ours with the Q ensemble) or qnet-greedy (Q ensemble + greedy UCB,
    [21]). The method sets learner.network (advantage or q)."""
    seed: int = 0
    """Seed of every random draw of the run (env, learner, planner, random actions, noise)."""
    episodes: int = 100
    """Episodes in the run (the initial random ones included)."""
    episode_steps: int = MAX_EPISODE_STEPS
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
    waypoint below the best so far by more than this much (scaled units; a strict
    inequality, so with 0 a distance that stays the same is a stall)."""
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
    env_version: Literal["v0", "v1"] = legacy_field("v0", legacy="v0")
    """Simulator version of the task (``pegexplore/DoublePeg<task>-<version>``): v0, the
    original tasks, or v1, calibrated to the paper's evidence of difficulty (the coupled servo
    and 0.2 mm clearance, chosen by the calibration's selection rule, docs/calibration.md).
    The learner is built with the config at hand, so version-dependent learner defaults can
    read it there (``Explorer.__init__``)."""
    health_every: int = legacy_field(5, legacy=5)
    """One row of learner-health probes (health.csv, :mod:`pegexplore.exploration.health`) per
    this many episodes; 0 = none. Pure observation: it changes no result of the run."""
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Extra keyword arguments of the environment (pegexplore.envs.make_env)."""
    learner: LearnerConfig = dataclasses.field(default_factory=LearnerConfig)
    """The learner: networks, replay, updates, UCB (kappa, spread, n_samples)."""
    learner_preset: Literal["selected", "literal"] = legacy_field("selected", legacy="literal")
    """``selected``: the method's learner configuration chosen by the screening study
    (``lib/pegexplore/selected.toml``; on v1 ``selected_v1.toml`` once the screening on v1
    wrote it, else v0's: :mod:`pegexplore.learner.presets`) is applied to the learner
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
            learner, preset = resolve_preset(self.method, learner, self.learner_preset,
                                             str(self.env_version))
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
        require(self.env_version in VERSIONS, "env_version",
                f"one of {', '.join(VERSIONS)} (docs/calibration.md)", self.env_version)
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
