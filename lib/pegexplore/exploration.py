"""The exploration loop of Sec. IV: random episodes, waypoints, steering, greedy UCB.

Each episode of a run is one of:

- a *random episode* (the first ``random_episodes`` of every run, footnote 3; every episode of
  the ``random`` method): uniform actions in [-1, 1]^3;
- a *greedy* episode (``ucb-greedy``, ``qnet-greedy``): ``pi(s) = argmax_a UCB_A(s, a)`` over
  sampled actions at every step;
- a *planned* episode (``ours``, ``qnet``): at the start, the planner (``planner.py``) picks
  h waypoints maximising ``sum_i max_a UCB_A(s_i, a)``; then :class:`WaypointFollower`:

  1. steer toward the current waypoint (``steering.py``, perturbed for Fig. 4);
  2. when it is reached (``||s - w||_2 <= tolerance`` in scaled coordinates) execute
     ``argmax_a UCB_A(s, a)``, then ``random_steps`` uniform random steps (footnote 3), and go
     on to the next waypoint from wherever the agent is;
  3. when the agent gets no closer (the no-progress rule: the distance to the waypoint has not
     dropped below its best value so far by more than ``progress_min`` for ``patience``
     consecutive steering steps), drop the waypoint and go on to the next;
  4. after the last waypoint was reached or dropped, the greedy UCB policy for the rest of the
     episode;

- a *control* episode (the learner-free controls ``goal-steer`` and ``random-waypoints``,
  :mod:`pegexplore.methods`): the same follower, with one waypoint, the goal, or with h
  waypoints drawn uniformly in the box from the run's ``planner`` stream (what Powell's start
  point is drawn from); a uniform random action wherever a planned episode asks the learner
  (step 2's argmax and step 4's greedy policy).

The methods differ only in the component the ablation (Sec. V-A) swaps: the network (advantage
ensemble or Q ensemble, :data:`METHODS`) and the strategy (random, greedy, planned). Learning is
off-policy and happens during exploration: every env step is stored in the learner's replay
memory and followed by ``learner.update()`` (the ``random`` method never consults a learner, so
it trains none). Every step records its phase code (:data:`PHASES`).
"""

from __future__ import annotations

import dataclasses
import time
from collections import deque
from collections.abc import Mapping
from enum import IntEnum
from typing import TYPE_CHECKING, Any, ClassVar, Literal, cast

import numpy as np

from .config import Config, from_mapping, legacy_field, require
from .envs import MAX_EPISODE_STEPS, VERSIONS, make_env, space_dims
from .health import HealthMonitor
from .learner.agent import Learner
from .learner.config import LearnerConfig
from .learner.presets import resolve_preset
from .learner.update_start import resolve_update_start
from .methods import METHODS, Method, MethodName
from .planner import Plan, plan_waypoints, ucb_objective
from .seeding import spawn
from .steering import SteeringPerturbation, steer

if TYPE_CHECKING:
    from .envs.double_peg import DoublePegEnv

__all__ = [
    "METHODS",
    "PHASES",
    "TIMERS",
    "WAYPOINT_STATUS",
    "EpisodeLog",
    "ExplorationConfig",
    "Explorer",
    "Method",
    "Phase",
    "WaypointFollower",
]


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
    """Sec. IV's rule for following planned waypoints (steps 1-4 in the module docstring).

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


@dataclasses.dataclass
class EpisodeLog:
    """One episode's steps (arrays of length T) and its summary."""

    steps: dict[str, np.ndarray]
    """Per-step arrays, keys as in transitions.npz."""
    summary: dict[str, Any]
    """The episode's row of episodes.csv."""
    timing: dict[str, float]
    """Wall seconds spent in simulation, updates, planning and action selection."""
    plan: Plan | None
    """The episode's plan (planned episodes only)."""
    waypoint_status: np.ndarray | None
    """(h,) :data:`WAYPOINT_STATUS` codes (planned episodes only)."""


TIMERS = ("sim_s", "update_s", "plan_s", "act_s", "health_s")
"""Wall-time categories of timings.csv (``health_s``: the health probes, :mod:`pegexplore.
health`)."""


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


class Explorer:
    """Runs the episodes of one exploration run (see the module docstring).

    Random streams, each from :func:`pegexplore.seeding.spawn` with the run's seed: ``env``
    (the first reset), ``random-actions``, ``planner`` (start points and action samples) and
    ``steering-noise``; the learner seeds its own.
    """

    def __init__(self, cfg: ExplorationConfig):
        self.cfg = cfg
        self.method = METHODS[cfg.method]
        self.env = make_env(cfg.task, version=cfg.env_version,
                            max_episode_steps=cfg.episode_steps, **cfg.env_kwargs)
        base = cast("DoublePegEnv", self.env.unwrapped)  # make_env makes only DoublePegEnvs
        self.max_offset = np.asarray(base.max_offset, dtype=np.float64)
        self.goal = np.asarray(base.goal, dtype=np.float64)
        self.state_dim, self.action_dim = space_dims(self.env)
        self.learner: Any = None
        if self.method.network is not None:  # cfg.env_version is the simulator it learns on
            rule = resolve_update_start(cfg.learner.update_start, cfg.env_version)
            self.learner = Learner(cfg.learner, self.state_dim, self.action_dim, cfg.seed, rule)
        self.rng_random = spawn(cfg.seed, "random-actions")
        self.rng_plan = spawn(cfg.seed, "planner")
        self.perturb = SteeringPerturbation(cfg.steer_noise_std, cfg.steer_rotation_deg,
                                            cfg.steer_rotation_axes,
                                            spawn(cfg.seed, "steering-noise"))
        self.env_seed = int(spawn(cfg.seed, "env").integers(0, 2**31 - 1))
        self.episode = 0
        self.total_steps = 0
        self.first_update_step: int | None = None
        """The run step (1-based) after whose transition the learner took its first gradient
        step (``None`` before it, and for ``random``)."""
        self.health: HealthMonitor | None = None
        """The health probes (pure observation: own generators, no weight change)."""
        if cfg.health_every > 0:
            self.health = HealthMonitor(self.learner, cfg.seed, self.state_dim,
                                        self.action_dim, self.goal, cfg.health_every)
        self._plan_actions: np.ndarray | None = None

    # -- the components the methods swap ----------------------------------------------------
    def is_random_episode(self, index: int) -> bool:
        """The first ``random_episodes`` episodes, and every episode of ``random``."""
        assert self.cfg.random_episodes is not None  # resolved by the config
        return self.method.strategy == "random" or index < self.cfg.random_episodes

    def random_action(self) -> np.ndarray:
        """Uniform in [-1, 1]^A."""
        return self.rng_random.uniform(-1.0, 1.0, self.action_dim)

    def ucb_action(self, s: np.ndarray) -> np.ndarray:
        """``argmax_a UCB_A(s, a)`` over sampled actions (the greedy exploration policy); a
        uniform random action for the learner-free controls."""
        if self.learner is None:
            return self.random_action()
        return np.asarray(self.learner.act(s.astype(np.float32), "ucb"), dtype=np.float64)

    def control_waypoints(self) -> np.ndarray:
        """The waypoints of a control episode: the goal (``goal-steer``) or ``n_waypoints``
        uniform in [-1, 1]^3 from the planner stream (``random-waypoints``)."""
        if self.method.strategy == "goal":
            return self.goal[None, :].copy()
        return self.rng_plan.uniform(-1.0, 1.0, (self.cfg.n_waypoints, self.state_dim))

    def plan(self) -> Plan:
        """Powell over h waypoints maximising ``sum_i max_a UCB_A(s_i, a)``; the sampled
        action set is drawn once per plan so the objective is deterministic."""
        cfg = self.cfg
        actions = self.rng_plan.uniform(-1.0, 1.0, (cfg.learner.act_samples, self.action_dim))
        self._plan_actions = actions
        objective = ucb_objective(self.learner, actions)
        return plan_waypoints(objective, cfg.n_waypoints, self.state_dim, self.rng_plan,
                              max_evals=cfg.planner_max_evals, xtol=cfg.planner_xtol)

    # -- one episode ------------------------------------------------------------------------
    def run_episode(self) -> EpisodeLog:
        """Run the next episode: reset, (plan), act until terminated or truncated, learning
        after every step."""
        cfg, learner, index = self.cfg, self.learner, self.episode
        clock: dict[str, float] = dict.fromkeys(TIMERS, 0.0)
        t0 = time.perf_counter()
        obs, _ = self.env.reset(seed=self.env_seed) if index == 0 else self.env.reset()
        clock["sim_s"] += time.perf_counter() - t0
        random_episode = self.is_random_episode(index)
        if learner is not None:
            learner.begin_episode()
        plan, follower = None, None
        waypoints: np.ndarray | None = None
        if not random_episode and self.method.control:
            waypoints = self.control_waypoints()
        elif not random_episode and self.method.strategy == "planned":
            t0 = time.perf_counter()
            plan = self.plan()
            clock["plan_s"] += time.perf_counter() - t0
            if self.health is not None:
                assert self._plan_actions is not None  # set by self.plan()
                t0 = time.perf_counter()
                self.health.on_plan(plan, self._plan_actions)
                clock["health_s"] += time.perf_counter() - t0
            waypoints = plan.waypoints
        if waypoints is not None:
            follower = WaypointFollower(waypoints, cfg.waypoint_tolerance,
                                        cfg.random_steps, cfg.progress_min,
                                        cfg.progress_patience)
        rows: dict[str, list[Any]] = {k: [] for k in STEP_KEYS}
        terminated = truncated = False
        step = 0
        while not (terminated or truncated):
            s = np.asarray(obs, dtype=np.float64)
            # what chooses this step's action (Sec. IV)
            t0 = time.perf_counter()
            if random_episode:
                phase, wp = Phase.RANDOM_EPISODE, -1
            elif follower is not None:
                phase, wp = follower.next(s)
            else:
                phase, wp = Phase.GREEDY, -1
            if phase in (Phase.RANDOM_EPISODE, Phase.RANDOM_STEP):
                a = self.random_action()
            elif phase == Phase.STEER:
                assert waypoints is not None
                a = self.perturb(steer(s, waypoints[wp], self.max_offset))
            else:
                a = self.ucb_action(s)
            action = np.clip(a, -1.0, 1.0).astype(np.float32)
            clock["act_s"] += time.perf_counter() - t0
            # the environment
            t0 = time.perf_counter()
            obs, reward, terminated, truncated, info = self.env.step(action)
            clock["sim_s"] += time.perf_counter() - t0
            # off-policy learning from every step
            if learner is not None:
                t0 = time.perf_counter()
                learner.observe(s.astype(np.float32), action, float(reward),
                                np.asarray(obs, dtype=np.float32), bool(terminated))
                learner.update()
                if self.first_update_step is None and learner.n_updates:
                    self.first_update_step = self.total_steps + step + 1
                clock["update_s"] += time.perf_counter() - t0
            for key, value in (
                ("episode", index), ("step", step), ("obs", s), ("action", action),
                ("reward", reward), ("next_obs", obs), ("terminated", terminated),
                ("truncated", truncated), ("phase", int(phase)),
                ("random_episode", random_episode), ("waypoint", wp),
                ("raw_state", info.get("raw_state", np.full(3, np.nan))),
                ("contact_force", info.get("contact_force", np.nan)),
                ("contact_torque", info.get("contact_torque", np.nan)),
                ("in_contact", info.get("in_contact", False)),
                ("aborted", info.get("aborted", False)),
                ("ft_force_peak", info.get("ft_force_peak", np.nan)),
                ("ft_torque_peak", info.get("ft_torque_peak", np.nan)),
            ):
                rows[key].append(value)
            step += 1
        self.episode += 1
        self.total_steps += step
        steps = {k: np.asarray(v, dtype=STEP_KEYS[k]) for k, v in rows.items()}
        if self.health is not None:
            t0 = time.perf_counter()
            self.health.end_episode(index, steps)
            clock["health_s"] += time.perf_counter() - t0
        return EpisodeLog(steps=steps, summary=self._summary(index, steps, plan, follower),
                          timing=clock, plan=plan,
                          waypoint_status=None if follower is None else follower.status.copy())

    def _summary(self, index: int, steps: dict[str, np.ndarray], plan: Plan | None,
                 follower: WaypointFollower | None) -> dict[str, Any]:
        success = bool(steps["terminated"][-1])
        dist = np.linalg.norm(steps["next_obs"].astype(np.float64) - self.goal, axis=1)
        row: dict[str, Any] = {
            "episode": index,
            "random_episode": bool(steps["random_episode"][0]),
            "success": success,
            "return": float(np.sum(steps["reward"], dtype=np.float64)),
            "length": len(steps["step"]),
            "total_steps": self.total_steps,
            "contacts": int(np.sum(steps["in_contact"])),
            "aborted": int(np.sum(steps["aborted"])),
            "min_goal_distance": float(dist.min()),
        }
        for name, code in PHASES.items():
            row[f"n_{name}"] = int(np.sum(steps["phase"] == code))
        status = follower.status if follower is not None else np.zeros(0, np.int8)
        row["waypoints_reached"] = int(np.sum(status == WAYPOINT_STATUS["reached"]))
        row["waypoints_dropped"] = int(np.sum(status == WAYPOINT_STATUS["dropped"]))
        row["plan_objective_start"] = plan.objective_start if plan else None
        row["plan_objective"] = plan.objective if plan else None
        row["plan_evals"] = plan.n_evals if plan else 0
        return row

    def close(self) -> None:
        """Close the environment."""
        self.env.close()


STEP_KEYS: dict[str, Any] = {
    "episode": np.int32, "step": np.int32, "obs": np.float32, "action": np.float32,
    "reward": np.float32, "next_obs": np.float32, "terminated": np.bool_,
    "truncated": np.bool_, "phase": np.int8, "random_episode": np.bool_,
    "waypoint": np.int8, "raw_state": np.float64, "contact_force": np.float32,
    "contact_torque": np.float32, "in_contact": np.bool_, "aborted": np.bool_,
    "ft_force_peak": np.float64, "ft_torque_peak": np.float64,
}
"""transitions.npz: key -> dtype. The first ten are DESIGN.md's; ``waypoint`` (index of the
waypoint a step concerns, -1 for none), ``raw_state`` (metres, metres, radians after the step),
``contact_force`` (N), ``contact_torque`` (N m) (the resting contact wrench after the step),
``in_contact``, and on the robot task ``aborted``, ``ft_force_peak`` (N) and ``ft_torque_peak``
(N m) (the largest force-torque reading within the step, what the guard acts on; NaN on A/B) come
from the env's info after the step, for the analyses of the visited states and the robot log."""
