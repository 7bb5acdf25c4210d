"""How hard the tasks are: the learner-free episodes the simulator's calibration criteria are
measured on (docs/calibration.md), one episode per reset seed.

- :func:`control_episode`: ``goal-steer`` or ``random-waypoints`` (:mod:`pegexplore.methods`)
  from ``reset(seed=s)``, the paper's initial distribution, exactly as the exploration loop runs
  them (the same :class:`~pegexplore.exploration.follower.WaypointFollower` and steering
  function, at :class:`~pegexplore.exploration.config.ExplorationConfig`'s defaults), random
  actions from ``spawn(s, "control-actions")``, waypoints of ``random-waypoints`` from
  ``spawn(s, "control-waypoints")``; ``random``: uniform actions every step.
- :func:`aligned_episode`: from the aligned pre-insertion pose (theta = 0, straight above the
  holes, peg tips :data:`ALIGNED_TIP_GAP` above the mouths), straight-line steering to the goal
  (``"straight"``) or the scripted contact strategy (``"contact"``,
  :class:`~pegexplore.envs.demo_policies.ContactInsertion`, which starts from its own hover pose).

Every episode returns a trace summary (:class:`EpisodeTrace`): where the success came from
(the phase of the step that inserted), whether the object was touched before, and so on.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

import numpy as np

from ..envs import geometry as G
from ..envs import make_env
from ..seeding import spawn
from .config import ExplorationConfig
from .follower import Phase, WaypointFollower
from .steering import steer

__all__ = ["ALIGNED_TIP_GAP", "EpisodeTrace", "aligned_episode", "aligned_start",
           "control_episode", "rate"]

ALIGNED_TIP_GAP = (0.0005, 0.002)
"""m, range of the height of the peg tips above the hole mouths in the aligned pre-insertion
pose: uniform, drawn per reset seed from ``spawn(seed, "aligned-gap")`` (the simulator is
deterministic, so without it the 20 resets of A1/B1 would be one episode twenty times)."""

_DEFAULTS = ExplorationConfig(method="goal-steer")


@dataclasses.dataclass(frozen=True)
class EpisodeTrace:
    """One learner-free episode and where its outcome came from."""

    seed: int
    """The reset seed."""
    success: bool
    """Both pegs inserted (terminated)."""
    steps: int
    """Steps taken."""
    success_phase: str
    """Phase of the step that inserted (``steer``, ``random_step``, ``greedy`` (a random action
    after the waypoints), ``random_episode``, ``script``); "" without success."""
    contact_steps: int
    """Steps after which the blue object touched the green one."""
    touched_before_mouth: bool
    """Some step before the success (or the end) ended in contact while no peg tip corner was
    inside a hole (contact on the top face or on the mouths' edges only)."""
    steer_steps: int
    """Steering steps before the waypoints were reached or dropped."""
    goal_reached: bool
    """goal-steer: the goal waypoint was reached (not dropped)."""


def _in_a_mouth(env: Any) -> bool:
    """Some peg tip corner is inside a hole: below its mouth (deeper than the contact slop)
    and between its walls."""
    half = env.sim.hole_width / 2
    return any(y < -G.PENETRATION_TOLERANCE and abs(x - hx) <= half
               for (hx, _), tips in zip(G.hole_mouths(), env.peg_tips(), strict=True)
               for x, y in tips)


def _run(env: Any, seed: int, first_obs: Any, choose: Any) -> EpisodeTrace:
    """Step ``env`` with ``choose(obs) -> (action, phase name)`` until the episode ends."""
    obs, steps, contact, touched, phase = first_obs, 0, 0, False, ""
    terminated = truncated = False
    u: Any = env.unwrapped
    while not (terminated or truncated):
        action, phase = choose(np.asarray(obs, dtype=np.float64))
        obs, _, terminated, truncated, info = env.step(np.clip(action, -1, 1).astype(np.float32))
        steps += 1
        if info["in_contact"]:
            contact += 1
            if not terminated and not _in_a_mouth(u):
                touched = True
    return EpisodeTrace(seed, bool(terminated), steps, phase if terminated else "", contact,
                        touched, 0, False)


def control_episode(task: str, seed: int, method: Literal["goal-steer", "random-waypoints",
                                                          "random"] = "goal-steer",
                    version: str = "v0", sim: dict[str, float] | None = None,
                    episode_steps: int = 200) -> EpisodeTrace:
    """One episode of ``method`` from ``reset(seed=seed)`` (module docstring)."""
    env = make_env(task, version=version, max_episode_steps=episode_steps,
                   **({"sim": sim} if sim else {}))
    try:
        obs, _ = env.reset(seed=seed)
        u: Any = env.unwrapped
        rng = spawn(seed, "control-actions")
        if method == "random":
            return _run(env, seed, obs, lambda s: (rng.uniform(-1, 1, 3), "random_episode"))
        cfg = _DEFAULTS
        waypoints = (u.goal[None, :].copy() if method == "goal-steer" else
                     spawn(seed, "control-waypoints").uniform(-1, 1, (cfg.n_waypoints, 3)))
        follower = WaypointFollower(waypoints, cfg.waypoint_tolerance, cfg.random_steps,
                                    cfg.progress_min, cfg.progress_patience)
        counts = {"steer": 0}

        def choose(s: np.ndarray) -> tuple[np.ndarray, str]:
            phase, wp = follower.next(s)
            if phase == Phase.STEER:
                counts["steer"] += 1
                return steer(s, waypoints[wp], u.max_offset), "steer"
            return rng.uniform(-1, 1, 3), ("greedy" if phase == Phase.GREEDY
                                            else "random_step")

        ep = _run(env, seed, obs, choose)
        return dataclasses.replace(ep, steer_steps=counts["steer"],
                                   goal_reached=bool(follower.status[0] == 1))
    finally:
        env.close()


def aligned_start(env: Any, seed: int) -> np.ndarray:
    """The scaled aligned pre-insertion pose of reset ``seed``: theta = 0, above the holes,
    tips a gap drawn from :data:`ALIGNED_TIP_GAP` above the mouths."""
    gap = float(spawn(seed, "aligned-gap").uniform(*ALIGNED_TIP_GAP))
    y = gap + G.PEG_LENGTH + G.BAR_THICKNESS / 2
    return np.asarray(env.unwrapped.scale((G.goal_raw()[0], y, 0.0)), dtype=np.float64)


def aligned_episode(task: str, seed: int, policy: Literal["straight", "contact"] = "straight",
                    version: str = "v0", sim: dict[str, float] | None = None,
                    episode_steps: int = 200) -> EpisodeTrace:
    """From the aligned pose of reset ``seed`` (:func:`aligned_start`): straight-line steering
    to the goal, or the scripted contact strategy (which first rises to its hover pose)."""
    from ..envs.demo_policies import ContactInsertion, straight_line_action

    env = make_env(task, version=version, max_episode_steps=episode_steps,
                   **({"sim": sim} if sim else {}))
    try:
        obs, _ = env.reset(seed=seed, options={"state": aligned_start(env, seed)})
        if policy == "straight":
            base: Any = env.unwrapped
            goal = base.goal
            return _run(env, seed, obs, lambda s: (straight_line_action(env, goal), "steer"))
        script = ContactInsertion(env)
        return _run(env, seed, obs, lambda s: (script(), "script"))
    finally:
        env.close()


def rate(episodes: list[EpisodeTrace]) -> tuple[int, int]:
    """(successes, episodes)."""
    return sum(e.success for e in episodes), len(episodes)


PHASE_NAMES = {int(p): p.name.lower() for p in Phase}
"""Phase code -> name (as in :data:`pegexplore.exploration.follower.PHASES`)."""
