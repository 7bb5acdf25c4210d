"""The exploration loop of Sec. IV: random episodes, waypoints, steering, greedy UCB.

Each episode of a run is one of:

- a *random episode* (the first ``random_episodes`` of every run, footnote 3; every episode of
  the ``random`` method): uniform actions in [-1, 1]^3;
- a *greedy* episode (``ucb-greedy``, ``qnet-greedy``): ``pi(s) = argmax_a UCB_A(s, a)`` over
  sampled actions at every step;
- a *planned* episode (``ours``, ``qnet``): at the start, the planner
  (:mod:`pegexplore.exploration.planner`) picks h waypoints maximising
  ``sum_i max_a UCB_A(s_i, a)``; then Sec. IV's rule for following them
  (:class:`~pegexplore.exploration.follower.WaypointFollower`, steps 1-4);
- a *control* episode (the learner-free controls ``goal-steer`` and ``random-waypoints``,
  :mod:`pegexplore.methods`): the same follower, with one waypoint, the goal, or with h
  waypoints drawn uniformly in the box from the run's ``planner`` stream (what Powell's start
  point is drawn from); a uniform random action wherever a planned episode asks the learner
  (step 2's argmax and step 4's greedy policy).

The methods differ only in the component the ablation (Sec. V-A) swaps: the network (advantage
ensemble or Q ensemble, :data:`~pegexplore.methods.METHODS`) and the strategy (random, greedy,
planned). Learning is off-policy and happens during exploration: every env step is stored in
the learner's replay memory and followed by ``learner.update()`` (the ``random`` method never
consults a learner, so it trains none). Every step records its phase code
(:data:`~pegexplore.exploration.follower.PHASES`). The run's config:
:class:`~pegexplore.exploration.config.ExplorationConfig`.
"""

from __future__ import annotations

import dataclasses
import time
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ..envs import make_env, space_dims
from ..learner.agent import Learner
from ..learner.update_start import resolve_update_start
from ..methods import METHODS
from ..seeding import spawn
from .config import ExplorationConfig
from .follower import PHASES, WAYPOINT_STATUS, Phase, WaypointFollower
from .health import HealthMonitor
from .planner import Plan, plan_waypoints, ucb_objective
from .steering import SteeringPerturbation, steer

if TYPE_CHECKING:
    from ..envs.double_peg import DoublePegEnv

__all__ = ["STEP_KEYS", "TIMERS", "EpisodeLog", "Explorer"]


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
"""Wall-time categories of timings.csv (``health_s``: the health probes,
:mod:`pegexplore.exploration.health`)."""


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
        self.plan_actions: np.ndarray | None = None
        """The sampled action set of the last plan (``None`` before the first)."""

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
        self.plan_actions = actions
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
                assert self.plan_actions is not None  # set by self.plan()
                t0 = time.perf_counter()
                self.health.on_plan(plan, self.plan_actions)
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
