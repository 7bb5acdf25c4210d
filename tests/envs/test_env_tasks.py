"""What the tasks demand: task A is solvable without contact and not with a 15-degree tilt
held; task B needs contact; the robot's force-torque abort retreats."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pegexplore.envs import geometry as G
from pegexplore.envs import make_env
from pegexplore.envs.demo_policies import (
    CONTACT_SHIFT,
    ContactInsertion,
    contact_shift,
    straight_line_action,
)
from pegexplore.seeding import spawn

N_STARTS = 20  # starts of the initial distribution per statistical test


def steer(env, target, steps=80, hold_theta=False):
    """Straight-line steering toward ``target``; returns (terminated, infos)."""
    infos = []
    for _ in range(steps):
        *_, terminated, truncated, info = env.step(straight_line_action(env, target, hold_theta))
        infos.append(info)
        if terminated or truncated:
            return terminated, infos
    return False, infos


def test_task_a_straight_down_from_an_aligned_pose_inserts_without_contact():
    env = make_env("A")
    env.reset(options={"state": [0.0, 1.0, 0.0]})
    done, infos = steer(env, env.unwrapped.goal)
    assert done and infos[-1]["is_success"]
    assert not any(i["in_contact"] for i in infos[:-1])


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_task_a_with_the_bar_tilted_15_degrees_held_does_not_insert(sign):
    env = make_env("A")
    u = env.unwrapped
    tilt = sign * math.radians(15.0)
    env.reset(options={"state": [0.0, 1.0, tilt / (math.pi / 2)]})
    done, infos = steer(env, u.goal, steps=60, hold_theta=True)
    assert not done and not any(any(i["inserted"]) for i in infos)
    assert any(i["in_contact"] for i in infos)  # it got there, and was stopped by contact
    assert abs(infos[-1]["raw_state"][2] - tilt) <= G.ROTATION_COMPLIANCE


def test_task_a_contact_turns_the_held_bar_by_at_most_the_compliance():
    env = make_env("A")
    rng = spawn(0, "compliance")
    worst, pushes = 0.0, 0
    for tilt_deg in (-45.0, -5.0, -3.0, 0.0, 2.0, 4.0, 15.0, 90.0):
        for x in (-0.3, 0.0, 0.3):
            env.reset(options={"state": [x, 0.0, math.radians(tilt_deg) / (math.pi / 2)]})
            before = env.unwrapped.state[2]
            for k in range(25):
                down = -1.0 if k < 15 else rng.uniform(-1.0, 0.3)
                action = np.array([rng.uniform(-1, 1), down, 0.0], dtype=np.float32)
                _, _, terminated, _, info = env.step(action)
                pushes += info["in_contact"]
                turn = abs(env.unwrapped.state[2] - before) * math.pi / 2
                worst = max(worst, turn)
                before = env.unwrapped.state[2]
                if terminated:
                    break
    assert pushes > 200  # most of these steps press the bar against the object
    assert worst <= G.ROTATION_COMPLIANCE


def test_task_b_straight_line_steering_fails_from_the_aligned_pose_and_most_starts():
    env = make_env("B")
    env.reset(options={"state": [0.0, 1.0, 0.0]})
    done, infos = steer(env, env.unwrapped.goal)
    assert not done and infos[-1]["in_contact"]
    successes = 0
    for seed in range(N_STARTS):
        env.reset(seed=seed)
        successes += steer(env, env.unwrapped.goal, steps=200)[0]
    assert successes < N_STARTS / 2


@pytest.mark.parametrize("task", ["B", "robot"])
def test_task_b_scripted_contact_strategy_succeeds(task):
    env = make_env(task)
    policy = ContactInsertion(env)
    successes = 0
    for seed in range(N_STARTS if task == "B" else N_STARTS // 4):
        env.reset(seed=seed)
        policy.reset()
        touched_while_turning = False
        angles = None
        for _ in range(200):
            _, _, terminated, truncated, info = env.step(policy())
            if angles is not None and info["in_contact"]:
                touched_while_turning |= bool(np.any(info["peg_angles"] - angles > 0.01))
            angles = info["peg_angles"]
            if terminated or truncated:
                break
        successes += terminated and touched_while_turning
    assert successes == (N_STARTS if task == "B" else N_STARTS // 4)


def test_robot_v1_scripted_contact_strategy_inserts_with_its_own_shift():
    # v1's 0.2 mm clearance: the v0 shift lands the tips on the top face (docs/calibration.md)
    assert contact_shift("robot", "v0") == contact_shift("B", "v1") == CONTACT_SHIFT
    env = make_env("robot", "v1", ft_force_threshold=math.inf, ft_torque_threshold=math.inf)
    policy = ContactInsertion(env)
    successes = 0
    for seed in range(N_STARTS // 4):
        env.reset(seed=seed)
        policy.reset()
        for _ in range(200):
            *_, terminated, truncated, _ = env.step(policy())
            if terminated or truncated:
                break
        successes += terminated
    assert successes >= N_STARTS // 4 - 1


def _trace_substeps(env):
    """Record (bar height m, force-torque reading N) after every substep of the next env.step
    (the reading the guard acts on: the filtered contact force)."""
    u = env.unwrapped
    sense, trace = u.sense, []

    def traced():
        reading = sense()
        trace.append((u.state[1], reading[0]))
        return reading

    u.sense = traced
    return trace


def test_robot_scripted_contact_strategy_inserts_with_few_aborts_at_the_calibrated_guard():
    # the calibration used starts 100-119; these are others
    env = make_env("robot")
    policy = ContactInsertion(env)
    successes, aborts = 0, []
    for seed in range(N_STARTS):
        env.reset(seed=seed)
        policy.reset()
        n = 0
        for _ in range(200):
            _, _, terminated, truncated, info = env.step(policy())
            n += info["aborted"]
            if terminated or truncated:
                break
        successes += terminated
        aborts.append(n)
    assert successes >= 18
    assert np.median(aborts) <= 1


# The calibrated guard (4.85 N) lies above the servo's whole pushing force (MAX_FORCE + the blue
# weight): sustained pushing can abort only at a lower threshold, like the sensitivity's 0.5x.
PUSH_THRESHOLDS = [0.5 * G.FT_FORCE_THRESHOLD, 1.5]


@pytest.mark.parametrize("threshold", PUSH_THRESHOLDS)
@pytest.mark.parametrize("x", [-0.5, 0.0, 0.1, 0.5])
def test_robot_pushing_into_the_object_aborts_and_retreats(x, threshold):
    env = make_env("robot", ft_force_threshold=threshold,
                   ft_torque_threshold=threshold / G.FT_FORCE_THRESHOLD * G.FT_TORQUE_THRESHOLD)
    u = env.unwrapped
    env.reset(options={"state": [x, -0.2, 0.0]})
    threshold, aborted_steps = u.ft_force_threshold, 0
    for _ in range(6):
        trace = _trace_substeps(env)
        *_, info = env.step(np.array([0.0, -1.0, 0.0], dtype=np.float32))
        forces = np.array([f for _, f in trace])
        if not info["aborted"]:
            assert forces.max() <= threshold
            continue
        aborted_steps += 1
        first = int(np.argmax(forces > threshold))
        heights = np.array([h for h, _ in trace])
        lowest = int(heights[first:].argmin()) + first
        assert heights[-1] > heights[lowest]  # it moved up after the abort
        assert forces[first + 1:].max() <= threshold + G.FT_FORCE_MARGIN
        assert info["ft_peak_after_abort"] <= threshold + G.FT_FORCE_MARGIN
        assert forces[-1] <= threshold  # the pressure is relieved at the end of the action
    assert aborted_steps >= 3
    # without the abort (task B) the same pushes keep pressing with the servo's full force
    env_b = make_env("B")
    env_b.reset(options={"state": [x, -0.2, 0.0]})
    for _ in range(10):
        *_, info_b = env_b.step(np.array([0.0, -1.0, 0.0], dtype=np.float32))
    assert info_b["contact_force"] > threshold


def test_robot_sustained_push_stays_below_the_calibrated_guard():
    env = make_env("robot")
    env.reset(options={"state": [0.1, -0.2, 0.0]})
    for _ in range(6):
        *_, info = env.step(np.array([0.0, -1.0, 0.0], dtype=np.float32))
        assert not info["aborted"]
        weight = (G.BAR_MASS + 2 * G.PEG_MASS) * G.GRAVITY
        assert info["ft_force_peak"] <= 1.02 * (G.MAX_FORCE + weight)
    assert info["contact_force"] > 0.9 * G.MAX_FORCE  # it is pressing with the servo's force


def _impact(env, x, speed):
    """Start the bar 1 mm above the top face at ``x`` (scaled), moving down at ``speed`` (m/s),
    and hold still for one action; return the step's info."""
    u = env.unwrapped
    env.reset(options={"state": [x, -0.36, 0.0]})
    for body in (u.world.bar, *u.world.pegs):
        body.velocity = (0.0, -speed * G.SIM_UNITS_PER_M)
    return env.step(np.zeros(3, dtype=np.float32))[-1]


@pytest.mark.parametrize("x", [-0.3, 0.3])
def test_robot_fast_impact_into_the_face_aborts_despite_the_filter(x):
    env = make_env("robot")
    info = _impact(env, x, speed=2.0)  # 40x the robot's speed limit
    assert info["aborted"] and info["ft_force_peak"] > G.FT_FORCE_THRESHOLD
    # an impact at the speed limit does not, though its raw spike exceeds the old 1.5 N guard
    slow = _impact(env, x, speed=env.unwrapped.max_speed * 10)
    assert not slow["aborted"] and slow["ft_force_peak"] < 1.5
    raw = make_env("robot", ft_force_threshold=1.5, ft_filter_tau=0.0)
    assert _impact(raw, x, speed=env.unwrapped.max_speed * 10)["aborted"]


def test_robot_force_after_an_abort_stays_within_the_margin_in_random_use():
    env = make_env("robot", ft_force_threshold=0.5 * G.FT_FORCE_THRESHOLD,
                   ft_torque_threshold=0.5 * G.FT_TORQUE_THRESHOLD)
    rng = spawn(1, "robot-abort")
    env.reset(seed=1)
    aborts = 0
    for _ in range(400):
        a = np.clip(rng.uniform(-1, 1, 3) - [0.0, 0.4, 0.0], -1, 1).astype(np.float32)
        *_, terminated, truncated, info = env.step(a)
        if info["aborted"]:
            aborts += 1
            limit = env.unwrapped.ft_force_threshold + G.FT_FORCE_MARGIN
            assert info["ft_peak_after_abort"] <= limit
        if terminated or truncated:
            env.reset(seed=aborts)
    assert aborts > 20
