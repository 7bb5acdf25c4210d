"""Simulator benchmark of ``pegexplore bench`` (suite ``env``): the speed of ``env.step``.

For each task, uniformly random actions (``seeding.spawn``) drive the ``gymnasium.make``
environment (all wrappers included); only ``env.step`` calls are timed, resets are not.

``<task>.steps_per_s``: env steps per second on one core.

``<task>.step_to_space_ratio``: total ``env.step`` wall time / bare ``space.step`` time of the
substeps those steps ran, measured in the same process:

- tasks A and B (``ratio_method = "replay"``): a second, unwrapped copy of the environment
  replays every step right after the measured one (interleaved, so machine load hits both
  alike): it puts its control target where the step put it and calls ``space.step`` exactly
  ``info["substeps"]`` times in a bare ``for`` loop, timed as a block. The simulation is
  deterministic, so the replay runs the very same physics (``<task>.replay_exact`` checks that
  both end every step in bitwise the same state).
- robot (``"timed-substeps"``): the force-torque abort changes the target inside a step, which a
  bare loop cannot replay, so the same episodes are rerun with each ``space.step`` call wrapped
  in a ``perf_counter`` pair (``timer_overhead_us`` per pair is included in the bare time, which
  slightly favours the ratio).

Targets: ratio <= 1.5, >= 2000 steps/s on task A and >= 1000 on task B. Each
measurement is repeated and the fastest run kept (see :func:`run`).
"""

from __future__ import annotations

import time
from typing import Any, cast

import numpy as np

from ..envs import make_env
from ..envs.double_peg import DoublePegEnv
from ..seeding import spawn

TASKS = ("A", "B", "robot")


def _replay(task: str, actions: np.ndarray, seed: int) -> dict[str, Any]:
    """Time env.step and, interleaved, a bare replay of its substeps."""
    env, copy = make_env(task), DoublePegEnv(task=task)
    env.reset(seed=seed)
    copy.reset(seed=seed)
    u, clock, dt = cast(DoublePegEnv, env.unwrapped), time.perf_counter, copy.dt
    wall = bare = 0.0
    substeps: list[int] = []
    exact, episode = True, 0
    for a in actions:
        t0 = clock()
        _, _, terminated, truncated, info = env.step(a)
        wall += clock() - t0
        n = info["substeps"]
        copy.set_target(*a.tolist())
        assert copy.space is not None  # reset() has built one
        step = copy.space.step
        t0 = clock()
        for _ in range(n):
            step(dt)
        bare += clock() - t0
        copy.read_state()
        exact &= copy.raw_state == u.raw_state
        substeps.append(n)
        if terminated or truncated:
            episode += 1
            env.reset(seed=seed + episode)
            copy.reset(seed=seed + episode)
    return {"wall": wall, "bare": bare, "substeps": substeps, "replay_exact": bool(exact)}


def _timed_substeps(task: str, actions: np.ndarray, seed: int, timed: bool) -> dict[str, Any]:
    """Time env.step; with ``timed``, also every ``space.step`` call inside it."""
    env = make_env(task)
    clock, physics = time.perf_counter, [0.0]

    def instrument() -> None:
        space = cast(DoublePegEnv, env.unwrapped).space
        assert space is not None  # env.reset() has built one
        bare = type(space).step

        def step(dt: float) -> None:
            t0 = clock()
            bare(space, dt)
            physics[0] += clock() - t0

        # an instance attribute: the environment calls self.space.step (mypy: method-assign)
        space.step = step  # type: ignore[method-assign]

    env.reset(seed=seed)
    if timed:
        instrument()
    wall, substeps, episode = 0.0, [], 0
    for a in actions:
        t0 = clock()
        _, _, terminated, truncated, info = env.step(a)
        wall += clock() - t0
        substeps.append(info["substeps"])
        if terminated or truncated:
            episode += 1
            env.reset(seed=seed + episode)
            if timed:
                instrument()
    return {"wall": wall, "bare": physics[0], "substeps": substeps}


def _timer_overhead_us(n: int = 20000) -> float:
    clock = time.perf_counter
    t0 = clock()
    for _ in range(n):
        t1 = clock()
        t1 = clock() - t1
    return 1e6 * (clock() - t0) / n


def run(cfg: Any) -> dict:
    """Steps per second and the env.step / space.step ratio of each task.

    Each measurement is repeated (``repeats``) on the same actions and the fastest wall and bare
    times are kept (as ``timeit`` does), so that other processes on a shared machine inflate
    the numbers less."""
    n_steps, repeats = (300, 1) if cfg.quick else (2000, 3)
    out: dict[str, Any] = {"n_steps": n_steps, "repeats": repeats,
                           "timer_overhead_us": round(_timer_overhead_us(), 3)}
    for task in TASKS:
        actions = spawn(cfg.seed, "bench-env", task).uniform(-1, 1, (n_steps, 3))
        actions = actions.astype(np.float32)
        if task == "robot":
            _timed_substeps(task, actions[:100], cfg.seed, timed=False)  # warm-up
            plain = [_timed_substeps(task, actions, cfg.seed, False) for _ in range(repeats)]
            timed = [_timed_substeps(task, actions, cfg.seed, True) for _ in range(repeats)]
            res = {"wall": min(r["wall"] for r in plain), "bare": min(r["bare"] for r in timed),
                   "substeps": plain[0]["substeps"]}
            out[f"{task}.ratio_method"] = "timed-substeps"
            out[f"{task}.replay_exact"] = all(
                r["substeps"] == res["substeps"] for r in plain + timed
            )
        else:
            _replay(task, actions[:100], cfg.seed)  # warm-up
            runs = [_replay(task, actions, cfg.seed) for _ in range(repeats)]
            res = {"wall": min(r["wall"] for r in runs), "bare": min(r["bare"] for r in runs),
                   "substeps": runs[0]["substeps"]}
            out[f"{task}.ratio_method"] = "replay"
            out[f"{task}.replay_exact"] = all(r["replay_exact"] for r in runs)
        total = sum(res["substeps"])
        out[f"{task}.steps_per_s"] = round(n_steps / res["wall"], 1)
        out[f"{task}.step_us"] = round(1e6 * res["wall"] / n_steps, 2)
        out[f"{task}.substeps_per_step"] = round(total / n_steps, 2)
        out[f"{task}.space_step_us"] = round(1e6 * res["bare"] / total, 3)
        out[f"{task}.step_to_space_ratio"] = round(res["wall"] / res["bare"], 3)
    return out
