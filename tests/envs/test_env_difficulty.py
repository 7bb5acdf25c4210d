"""Difficulty of the tasks on larger samples (a few seconds each, run by `make test`): a
uniformly random policy rarely succeeds, the contact strategy solves task B from (almost) every
start, straight lines mostly fail on B."""

from __future__ import annotations

import numpy as np
import pytest

from pegexplore.envs import make_env
from pegexplore.envs.demo_policies import ContactInsertion, straight_line_action
from pegexplore.seeding import spawn

EPISODES = 50


def _episodes(task, policy_for):
    env = make_env(task)
    successes = 0
    for seed in range(EPISODES):
        obs, _ = env.reset(seed=seed)
        policy = policy_for(env, seed)
        while True:
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            if terminated or truncated:
                break
        successes += terminated
    return successes


@pytest.mark.parametrize("task", ["A", "B"])
def test_uniform_random_policy_rarely_succeeds(task):
    def random_policy(env, seed):
        rng = spawn(seed, "random-policy", task)
        return lambda obs: rng.uniform(-1, 1, 3).astype(np.float32)

    assert _episodes(task, random_policy) <= EPISODES // 10


def test_task_b_contact_strategy_and_straight_lines_on_many_starts():
    def script(env, seed):
        policy = ContactInsertion(env)
        return lambda obs: policy()

    def line(env, seed):
        return lambda obs: straight_line_action(env, env.unwrapped.goal)

    assert _episodes("B", script) >= 0.9 * EPISODES
    assert _episodes("B", line) < EPISODES / 2
