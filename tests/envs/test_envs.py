"""The double peg-in-hole environments: API contract, env checkers, determinism, invariants over
random steps, bad input, registration and rendering."""

from __future__ import annotations

import math
import subprocess
import sys

import gymnasium
import numpy as np
import pytest

import pegexplore  # noqa: F401  (registers the environments)
from pegexplore.envs import ENV_IDS, MAX_EPISODE_STEPS, VERSIONS, make_env
from pegexplore.envs import geometry as G
from pegexplore.envs.double_peg import DoublePegEnv
from pegexplore.seeding import spawn

TASKS = list(ENV_IDS)
RANDOM_STEPS = 2000


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("task", TASKS)
def test_gymnasium_check_env(task, version):
    from gymnasium.utils.env_checker import check_env

    env = make_env(task, version=version, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("task", TASKS)
def test_stable_baselines3_check_env(task, version):
    from stable_baselines3.common import env_checker as sb3_checker  # a pinned test dependency

    env = make_env(task, version=version)
    sb3_checker.check_env(env, warn=True)


@pytest.mark.parametrize("task", TASKS)
def test_spaces_contract_and_types(task):
    env = make_env(task)
    u = env.unwrapped
    box = gymnasium.spaces.Box(-1.0, 1.0, (3,), np.float32)
    assert env.observation_space == box and env.action_space == box
    assert env.spec.max_episode_steps == MAX_EPISODE_STEPS
    assert u.max_offset.shape == (3,) and u.goal.shape == (3,)
    assert np.all(np.abs(u.goal) < 1.0)
    assert np.allclose(u.unscale(u.scale([0.01, 0.02, 0.3])), [0.01, 0.02, 0.3])
    assert u.landmarks["holes"].shape == (2, 2)
    assert u.landmarks["object"].shape[1] == 2
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs[1] == 1.0  # starts at the top of the box
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
    for key in ("settled", "in_contact", "is_success"):
        assert type(info[key]) is bool
    assert type(info["substeps"]) is int and isinstance(info["contact_force"], float)
    assert all(type(b) is bool for b in info["inserted"])
    np.testing.assert_allclose(u.scale(info["raw_state"]), obs, atol=1e-6)
    assert ("peg_angles" in info) == (task != "A")
    assert ("aborted" in info) == (task == "robot")


def test_action_moves_the_commanded_offset_in_free_space():
    env = make_env("A")
    u = env.unwrapped
    obs, _ = env.reset(options={"state": [0.0, 0.5, 0.0]})
    a = np.array([0.5, -1.0, 0.25], dtype=np.float32)
    obs2, *_ = env.step(a)
    np.testing.assert_allclose(obs2 - obs, a * u.max_offset, atol=1e-4)


def test_hanging_pegs_are_tilted_at_rest():
    env = make_env("B")
    _, info = env.reset(options={"state": [0.0, 0.5, 0.0]})
    assert info["settled"]
    assert np.all(info["peg_angles"] <= -math.radians(5.0))


@pytest.mark.parametrize("task", TASKS)
def test_the_goal_state_is_a_success(task):
    env = make_env(task)
    _, info = env.reset(options={"state": env.unwrapped.goal})
    assert info["inserted"] == (True, True) and info["is_success"] and info["settled"]


@pytest.mark.parametrize("task", TASKS)
def test_same_seed_and_actions_give_identical_rollouts(task):
    def rollout():
        env = make_env(task)
        rng = spawn(7, "determinism", task)
        out = [env.reset(seed=11)]
        for _ in range(60):
            out.append(env.step(rng.uniform(-1, 1, 3).astype(np.float32)))
        return out

    first, second = rollout(), rollout()
    for a, b in zip(first, second, strict=True):
        for x, y in zip(a, b, strict=True):
            if isinstance(x, dict):
                assert x.keys() == y.keys()
                for k in x:
                    np.testing.assert_array_equal(np.asarray(x[k]), np.asarray(y[k]), err_msg=k)
            else:
                np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


@pytest.mark.parametrize("task", TASKS)
def test_invariants_over_random_steps(task):
    env = make_env(task)
    u = env.unwrapped
    rng = spawn(0, "invariants", task)
    env.reset(seed=0)
    episode, worst_overlap = 0, 0.0
    for _ in range(RANDOM_STEPS):
        action = rng.uniform(-1, 1, 3).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        assert obs.shape == (3,) and np.all(np.isfinite(obs))
        assert env.observation_space.contains(obs)
        assert -1.0 <= reward <= 0.0
        assert np.all(np.isfinite(info["raw_state"]))
        assert math.isfinite(info["contact_force"]) and math.isfinite(info["contact_torque"])
        worst_overlap = max(worst_overlap, info["penetration"], u.penetration())
        if terminated or truncated:
            episode += 1
            env.reset(seed=episode)
    assert worst_overlap <= G.PENETRATION_TOLERANCE


@pytest.mark.parametrize(
    ("action", "words"),
    [
        (np.zeros(2, np.float32), "shape"),
        (np.zeros((3, 1), np.float32), "shape"),
        ([0.0, float("nan"), 0.0], "finite"),
        ([0.0, 0.0, float("inf")], "finite"),
        ([1.5, 0.0, 0.0], "[-1, 1]"),
        ([0.0, -1.01, 0.0], "[-1, 1]"),
        ("abc", "3 numbers"),
    ],
)
def test_bad_actions_raise_value_error_saying_which(action, words):
    env = make_env("A")
    env.reset(seed=0)
    with pytest.raises(ValueError) as e:
        env.unwrapped.step(action)
    assert words in str(e.value)


def test_unknown_task_and_options_list_the_valid_ones():
    with pytest.raises(ValueError, match=r"valid tasks: A, B, robot"):
        make_env("C")
    with pytest.raises(ValueError, match=r"valid tasks"):
        DoublePegEnv(task="a")
    env = make_env("B")
    with pytest.raises(ValueError, match=r"'start'.*valid options: state"):
        env.reset(options={"start": [0, 0, 0]})
    with pytest.raises(ValueError, match=r"3 finite numbers"):
        env.reset(options={"state": [0.0, 0.0]})
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        env.reset(options={"state": [0.0, 2.0, 0.0]})
    with pytest.raises(ValueError, match=r"into the green object"):
        env.reset(options={"state": [0.0, -1.0, 0.0]})  # pegs below the hole floors


def test_bad_constructor_arguments_and_step_before_reset():
    for kwargs in ({"sigma": 0.0}, {"sigma": float("nan")}, {"render_mode": "human"},
                   {"max_substeps": 3}, {"ft_force_threshold": -1.0}):
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            DoublePegEnv(**kwargs)
    with pytest.raises(RuntimeError, match="reset"):
        DoublePegEnv().step(np.zeros(3, np.float32))


def test_reward_follows_the_paper_formula_and_sigma():
    env = make_env("A", sigma=0.5)
    u = env.unwrapped
    env.reset(options={"state": [0.2, 0.0, 0.1]})
    _, reward, *_ = env.step(np.zeros(3, np.float32))
    d = float(np.linalg.norm(u.state - u.goal))
    assert reward == pytest.approx(math.exp(-d / 0.5) - 1.0)


def test_registration_is_cheap():
    code = "import sys, pegexplore; print('matplotlib' in sys.modules, 'pymunk' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_rgb_array_render_draws_the_scene():
    env = make_env("B", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 3  # green, blue, white, grey...
    env.close()
    env.close()
    plain = make_env("A")
    plain.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert plain.render() is None  # no render_mode: a warning, no frame
