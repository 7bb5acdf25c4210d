"""The calibrated simulator v1 (docs/calibration.md): the pre-registered criteria hold on it
(A1, B1 and R exactly, A2 on a fixed subset of its resets), its parameters are the committed
screening's selection, v0 is unchanged, and the selection rule does what it says."""

from __future__ import annotations

import dataclasses
import json

import gymnasium
import numpy as np
import pymunk
import pytest

from pegexplore.config import ConfigError
from pegexplore.envs import ENV_IDS, VERSIONS, env_id, make_env
from pegexplore.envs import geometry as G
from pegexplore.envs.servo import LEAD, PathReference
from pegexplore.experiments.sim_calibration import (
    A2_MAX,
    A2_RESETS,
    ALIGNED_RESETS,
    AMENDMENT_1,
    RANDOM_RESETS,
    combinations,
    passes,
    relative_change,
    select,
    single_candidates,
)
from pegexplore.experiments.sim_calibration_io import read_rows
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.exploration.difficulty import aligned_episode, control_episode
from pegexplore.exploration.explorer import Explorer
from pegexplore.paths import ROOT

V1 = G.SIM_VERSIONS.get("v1")
needs_v1 = pytest.mark.skipif(V1 is None, reason="v1 is not defined: the calibration's "
                              "selection rule has chosen no parameter set (docs/calibration.md)")
TABLE = ROOT / "data" / "sim_calibration.csv"
A2_SUBSET = A2_RESETS[:100]
"""The fixed subset of A2's resets `make test` runs (the committed table has all 300)."""


def test_v0_is_the_original_simulator() -> None:
    assert G.SIM_VERSIONS["v0"] == G.SimParams()
    v0 = G.SIM_VERSIONS["v0"]
    assert (v0.friction, v0.hole_width, v0.max_force, v0.max_torque, v0.servo_coupling) == (
        G.FRICTION, G.HOLE_WIDTH, G.MAX_FORCE, G.MAX_TORQUE, 0.0)
    for task, id_ in ENV_IDS.items():
        assert gymnasium.registry[id_].kwargs == {"task": task}  # v0's spec as registered
        assert make_env(task).unwrapped.sim == v0


def test_the_versions_are_the_committed_selection() -> None:
    """v1 exists exactly when the committed screening selected a set, and is that set."""
    rows = read_rows(TABLE)
    chosen = [r for r in rows if r["selected"]]
    assert VERSIONS == tuple(G.SIM_VERSIONS) and VERSIONS[0] == "v0"
    if V1 is None:
        assert not chosen and VERSIONS == ("v0",)
        with pytest.raises(RuntimeError, match="no screened candidate"):
            select(rows)
        with pytest.raises(ConfigError, match="env_version"):
            ExplorationConfig(env_version="v1")
        with pytest.raises(ValueError, match="unknown version"):
            make_env("A", version="v1")
    else:
        assert len(chosen) == 1 and select(rows)[0]["candidate"] == chosen[0]["candidate"]
        assert dataclasses.replace(G.SIM_VERSIONS["v0"],
                                   **json.loads(chosen[0]["candidate"])) == V1


def test_the_committed_table_is_the_pre_registered_screening() -> None:
    rows = read_rows(TABLE)
    singles = {r["candidate"] for r in rows if r["n_changed"] <= 1}
    amended = {json.dumps(c, sort_keys=True) for c in AMENDMENT_1}
    assert singles - amended == {json.dumps(c, sort_keys=True) for c in single_candidates()}
    assert amended <= {r["candidate"] for r in rows}  # Amendment 1's candidates screened
    for r in rows:
        assert passes(r) == {k: r[k] for k in passes(r)}  # the stored verdicts recompute
        assert (r["a1_n"], r["b1_n"], r["r_n"], r["a2_n"]) == (
            len(ALIGNED_RESETS), len(ALIGNED_RESETS), len(RANDOM_RESETS), len(A2_RESETS))


@needs_v1
def test_v1_is_registered_for_every_task() -> None:
    for task in ENV_IDS:
        spec = gymnasium.registry[env_id(task, "v1")]
        assert spec.kwargs == {"task": task, "version": "v1"}
        assert spec.max_episode_steps == 200
        assert make_env(task, version="v1").unwrapped.sim == V1
    assert V1 != G.SIM_VERSIONS["v0"]


@needs_v1
def test_v1_keeps_the_papers_numbers() -> None:
    for task in ENV_IDS:
        a, b = make_env(task).unwrapped, make_env(task, version="v1").unwrapped
        assert (a.max_offset == b.max_offset).all() and (a.goal == b.goal).all()
        assert (a._lo, a._hi, a.sigma) == (b._lo, b._hi, b.sigma)
        assert a.observation_space == b.observation_space
        assert a.action_space == b.action_space
        oa, _ = a.reset(seed=5)
        ob, _ = b.reset(seed=5)
        assert (oa == ob).all()  # the same initial distribution


@needs_v1
def test_a1_aligned_straight_insertion_on_task_a() -> None:
    eps = [aligned_episode("A", s, "straight", version="v1") for s in ALIGNED_RESETS]
    assert sum(e.success and not e.touched_before_mouth for e in eps) >= 19


@needs_v1
def test_b1_task_b_needs_sustained_contact() -> None:
    straight = [aligned_episode("B", s, "straight", version="v1") for s in ALIGNED_RESETS]
    contact = [aligned_episode("B", s, "contact", version="v1") for s in ALIGNED_RESETS]
    assert sum(e.success for e in straight) <= 1
    assert sum(e.success for e in contact) >= 18


@needs_v1
@pytest.mark.parametrize("task", ["A", "B"])
def test_r_a_random_policy_never_succeeds(task: str) -> None:
    assert not any(control_episode(task, s, "random", version="v1").success
                   for s in RANDOM_RESETS)


@needs_v1
@pytest.mark.parametrize("task", ["A", "B"])
def test_a2_goal_steer_on_a_fixed_subset(task: str) -> None:
    """On the first 100 of A2's resets goal-steer succeeds at most as often as the committed
    table's count over all 300; when v1 met A2 (not the rule's fallback) also within A2's bound
    scaled to the subset (with the fallback, docs/calibration.md states the gap to A2)."""
    n = sum(control_episode(task, s, "goal-steer", version="v1").success for s in A2_SUBSET)
    row = next(r for r in read_rows(TABLE) if r["selected"])
    assert n <= row[f"a2_{task.lower()}"]
    if row["pass_a2"]:
        assert n <= A2_MAX[task] * len(A2_SUBSET) / len(A2_RESETS)


@needs_v1
def test_env_version_v0_keeps_the_hashes() -> None:
    old = ExplorationConfig(task="A", method="goal-steer", seed=1)
    assert old.replace(env_version="v0").hash() == old.hash()
    assert "env_version" not in old.to_dict() or old.to_dict()["env_version"] == "v0"


@needs_v1
def test_env_version_reaches_the_environment() -> None:
    old = ExplorationConfig(task="A", method="goal-steer", seed=1)
    v1 = old.replace(env_version="v1")
    assert v1.hash() != old.hash()
    ex = Explorer(v1.replace(episodes=1))
    assert ex.env.unwrapped.sim == V1
    assert ex.env.spec is not None and ex.env.spec.id == env_id("A", "v1")


def _row(changes: dict[str, float], **counts: int) -> dict:
    v0 = G.SIM_VERSIONS["v0"]
    row = {"candidate": json.dumps(changes, sort_keys=True),
           **{k: changes.get(k, getattr(v0, k)) for k in G.SIM_KNOBS},
           "n_changed": len(changes),
           "relative_change": relative_change(changes),
           "a1": 20, "a1_n": 20, "b1_straight": 0, "b1_contact": 20, "b1_n": 20,
           "r_a": 0, "r_b": 0, "r_n": 100, "a2_a": 50, "a2_b": 20, "a2_n": 300, **counts}
    return {**row, **passes(row)}


def test_selection_prefers_fewest_changes_then_the_smallest_relative_change() -> None:
    rows = [_row({}), _row({"max_torque": 0.02}, a2_a=0, a2_b=0),
            _row({"max_torque": 0.075}, a2_a=6, a2_b=3),
            _row({"friction": 0.6, "max_torque": 0.075}, a2_a=0, a2_b=0)]
    chosen, fallback = select(rows)
    assert chosen["candidate"] == json.dumps({"max_torque": 0.075}) and not fallback
    rows[2] = _row({"max_torque": 0.075}, a2_a=7, a2_b=0)  # just above A2's bound on A
    assert select(rows)[0]["candidate"] == json.dumps({"max_torque": 0.02})


def test_selection_falls_back_to_the_lowest_goal_steer_rate() -> None:
    rows = [_row({}), _row({"max_torque": 0.02}, a2_a=9, a2_b=1),
            _row({"friction": 0.6}, a2_a=8, a2_b=1, r_a=1),  # fails R: not eligible
            _row({"max_force": 1.5}, a2_a=12, a2_b=0),
            _row({"friction": 0.7}, a2_a=7, a2_b=0)]  # the range's upper end: plausible
    chosen, fallback = select(rows)
    assert fallback and chosen["candidate"] == json.dumps({"friction": 0.7})
    rows[-1] = _row({"friction": 0.9}, a2_a=7, a2_b=0)  # implausible friction
    assert not rows[-1]["pass_physical"]
    assert select(rows)[0]["candidate"] == json.dumps({"max_torque": 0.02})


def test_combinations_use_only_the_knobs_that_move_a2() -> None:
    rows = [_row({}, a2_a=60, a2_b=30),
            _row({"max_torque": 0.075}, a2_a=30), _row({"max_torque": 0.0375}, a2_a=20),
            _row({"max_torque": 0.02}, a2_a=10),
            _row({"friction": 0.6}, a2_a=55, a2_b=15), _row({"friction": 0.25}, a2_a=60),
            _row({"max_force": 1.5}, a2_a=50, a2_b=25)]  # moves neither count by a third
    combos = combinations(rows)
    assert all(set(c) <= {"max_torque", "friction"} and len(c) == 2 for c in combos)
    assert len(combos) == 3 * 2


def test_relative_change_counts_the_coupling_switch_as_one() -> None:
    assert relative_change({"servo_coupling": 1.0}) == 1.0
    assert relative_change({"servo_coupling": 1.0, "max_force": 1.5}) == 1.5
    with pytest.raises(ValueError, match="servo_coupling"):
        G.SimParams(servo_coupling=0.5)


def _reference(substeps: int) -> tuple[pymunk.Body, pymunk.Body, PathReference]:
    ctrl, bar = pymunk.Body(body_type=pymunk.Body.KINEMATIC), pymunk.Body(1.0, 1.0)
    ref = PathReference(ctrl, bar, (0.0, 0.0, 0.0), (4.0, -3.0, 0.2), substeps, (5.0, 0.2))
    return ctrl, bar, ref


def test_the_coupled_reference_stops_every_axis_when_the_bar_is_blocked() -> None:
    ctrl, bar, ref = _reference(40)
    for _ in range(40):  # the bar never moves: the reference leads it by LEAD substeps at most
        ref.advance()
    assert ref.s == pytest.approx(LEAD / 40, rel=1e-12)
    assert ctrl.angle == pytest.approx(0.2 * LEAD / 40, rel=1e-12)
    assert tuple(ctrl.position) == pytest.approx((4.0 * LEAD / 40, -3.0 * LEAD / 40), rel=1e-12)
    bar.position = (4.0, -3.0)  # the translation arrives, the rotation does not: still held
    for _ in range(40):
        ref.advance()
    assert ref.s == pytest.approx(LEAD / 40, rel=1e-12)


def test_the_coupled_reference_reaches_the_target_when_the_bar_follows() -> None:
    ctrl, bar, ref = _reference(40)
    for n in range(1, 41):
        ref.advance()
        bar.position, bar.angle = ctrl.position, ctrl.angle  # an ideal servo
        assert ref.s == pytest.approx(min(n / 40, 1.0), rel=1e-12)
    assert tuple(ctrl.position) == pytest.approx((4.0, -3.0), rel=1e-12)
    assert ctrl.angle == pytest.approx(0.2, rel=1e-12)


def test_blocked_descent_stops_the_coupled_servos_rotation() -> None:
    """Pegs resting just above the top face between the holes, command down and a turn: v0's
    rotational servo turns the whole commanded angle while the face blocks the descent; the
    coupled servo stops the turn with the translation."""
    y = G.PEG_LENGTH + G.BAR_THICKNESS / 2 + 0.0015
    turned = {}
    for c in (0.0, 1.0):
        env = make_env("A", sim={"servo_coupling": c}).unwrapped
        obs, _ = env.reset(options={"state": env.scale((0.006, y, 0.0))})
        after = env.step(np.array([0.0, -1.0, 0.5], dtype=np.float32))[0]
        turned[c] = float(env.unscale(after)[2] - env.unscale(obs)[2])
        assert env.unscale(after)[1] > G.PEG_LENGTH + G.BAR_THICKNESS / 2 - 0.001  # blocked
    commanded = 0.5 * env.max_offset[2] * G.THETA_RANGE
    assert turned[0.0] == pytest.approx(commanded, rel=0.05)
    assert turned[1.0] < 0.6 * commanded
