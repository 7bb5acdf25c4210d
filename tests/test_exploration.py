"""The episode logic of Sec. IV: the waypoint rule on its own, then instrumented real runs."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pegexplore.config import from_mapping
from pegexplore.exploration import (
    METHODS,
    PHASES,
    WAYPOINT_STATUS,
    EpisodeLog,
    Explorer,
    Phase,
    WaypointFollower,
)
from pegexplore.networks import AdvantageEnsemble, QEnsemble
from pegexplore.runner import ExplorationConfig
from pegexplore.steering import bound_action, rotation_matrix, steer

MAX_OFFSET = np.array([0.1, 0.1, 0.1])


def follow(waypoints: np.ndarray, start: np.ndarray, steps: int, wall: float | None = None,
           random_steps: int = 5, tolerance: float = 0.02, patience: int = 2
           ) -> tuple[list[tuple[Phase, int]], WaypointFollower]:
    """A point mass in free space (optionally a wall x <= wall) driven by the follower;
    non-steering steps do not move it, so the phase order is all that changes."""
    f = WaypointFollower(waypoints, tolerance, random_steps, progress_min=1e-3,
                         patience=patience)
    s = start.astype(float)
    trace = []
    for _ in range(steps):
        phase, k = f.next(s)
        trace.append((phase, k))
        if phase == Phase.STEER:
            s = s + steer(s, waypoints[k], MAX_OFFSET) * MAX_OFFSET
            if wall is not None:
                s[0] = min(s[0], wall)
    return trace, f


def runs(trace: list[tuple[Phase, int]]) -> list[tuple[Phase, int, int]]:
    """Run-length encoding (phase, waypoint, count)."""
    return [(p, k, len(list(g))) for (p, k), g in itertools.groupby(trace)]


def test_follower_visits_waypoints_in_the_papers_order() -> None:
    w = np.array([[0.5, 0, 0], [0.5, 0.5, 0], [0, 0.5, 0.3]])
    trace, f = follow(w, np.zeros(3), 60, random_steps=5)
    enc = runs(trace)
    # steer to w0 (5 steps of 0.1), argmax, 5 random steps, then w1, then w2, then greedy
    assert [(p, k) for p, k, _ in enc] == [
        (Phase.STEER, 0), (Phase.ARGMAX, 0), (Phase.RANDOM_STEP, 0),
        (Phase.STEER, 1), (Phase.ARGMAX, 1), (Phase.RANDOM_STEP, 1),
        (Phase.STEER, 2), (Phase.ARGMAX, 2), (Phase.RANDOM_STEP, 2),
        (Phase.GREEDY, -1)]
    counts = [n for _, _, n in enc]
    assert counts[0] == 5 and counts[1] == 1 and counts[2] == 5 and counts[3] == 5
    assert counts[6] == 5  # the largest component of (-0.5, 0, 0.3) takes 5 full steps
    assert list(f.status) == [WAYPOINT_STATUS["reached"]] * 3


def test_follower_drops_a_waypoint_it_gets_no_closer_to() -> None:
    w = np.array([[0.8, 0, 0], [0, 0.3, 0]])
    trace, f = follow(w, np.zeros(3), 40, wall=0.3, patience=2)
    enc = runs(trace)
    # 3 steps to the wall, then 2 steps without progress -> dropped, no argmax for it
    assert enc[0] == (Phase.STEER, 0, 5)
    assert enc[1][:2] == (Phase.STEER, 1)
    assert (Phase.ARGMAX, 0) not in trace
    assert list(f.status) == [WAYPOINT_STATUS["dropped"], WAYPOINT_STATUS["reached"]]
    assert trace[-1] == (Phase.GREEDY, -1)


def test_patience_counts_consecutive_stalls() -> None:
    w = np.array([[0.8, 0, 0]])
    trace, _ = follow(w, np.zeros(3), 20, wall=0.3, patience=4)
    assert runs(trace)[0] == (Phase.STEER, 0, 3 + 4)


def test_a_waypoint_already_reached_triggers_argmax_at_once() -> None:
    w = np.array([[0.01, 0, 0], [0.01, 0, 0]])
    trace, f = follow(w, np.zeros(3), 14, random_steps=2)
    assert trace[:7] == [(Phase.ARGMAX, 0), (Phase.RANDOM_STEP, 0), (Phase.RANDOM_STEP, 0),
                         (Phase.ARGMAX, 1), (Phase.RANDOM_STEP, 1), (Phase.RANDOM_STEP, 1),
                         (Phase.GREEDY, -1)]
    assert list(f.status) == [WAYPOINT_STATUS["reached"]] * 2


def test_unvisited_waypoints_stay_open() -> None:
    w = np.array([[0.9, 0, 0], [0, 0.9, 0]])
    _, f = follow(w, np.zeros(3), 4)
    assert list(f.status) == [WAYPOINT_STATUS["open"]] * 2


def test_phase_codes_and_methods() -> None:
    assert PHASES == {"random_episode": 0, "steer": 1, "argmax": 2, "random_step": 3,
                      "greedy": 4}
    assert set(METHODS) == {"random", "ucb-greedy", "ours", "qnet", "qnet-greedy"}
    # the methods differ only in the swapped component
    assert METHODS["ours"].network == METHODS["ucb-greedy"].network == "advantage"
    assert METHODS["qnet"].network == METHODS["qnet-greedy"].network == "q"
    assert METHODS["ours"].strategy == METHODS["qnet"].strategy == "planned"
    assert METHODS["ucb-greedy"].strategy == METHODS["qnet-greedy"].strategy == "greedy"


@pytest.mark.parametrize("tolerance", [0.02, 0.2])
def test_tolerance_decides_when_a_waypoint_counts_as_reached(tolerance: float) -> None:
    w = np.array([[0.5, 0, 0]])
    trace, _ = follow(w, np.zeros(3), 10, tolerance=tolerance, random_steps=0)
    steer_steps = runs(trace)[0][2]
    assert steer_steps == (5 if tolerance == 0.02 else 3)


def test_progress_resets_the_stall_count() -> None:
    """Stall, progress, stall with patience 2: never two consecutive stalls, so the waypoint
    stays; a second stall in a row then drops it."""
    f = WaypointFollower(np.array([[1.0, 0, 0]]), tolerance=0.01, random_steps=0,
                         progress_min=0.1, patience=2)
    trace = [f.next(np.array([1.0 - d, 0, 0])) for d in (0.9, 0.9, 0.7, 0.7, 0.7)]
    assert trace == [(Phase.STEER, 0)] * 4 + [(Phase.GREEDY, -1)]
    assert list(f.status) == [WAYPOINT_STATUS["dropped"]]


@given(moves=st.lists(st.sampled_from(["progress", "stall", "creep"]), min_size=1,
                      max_size=30), patience=st.integers(1, 4))
def test_a_waypoint_is_dropped_after_patience_consecutive_stalls(moves, patience) -> None:
    """Any mix of progress (the distance drops by 0.3 > progress_min), stalls (no change)
    and creeping (0.02 < progress_min: no progress either): the waypoint is dropped exactly
    at the first run of ``patience`` consecutive non-progress steps."""
    f = WaypointFollower(np.array([[20.0, 0, 0]]), tolerance=0.01, random_steps=0,
                         progress_min=0.1, patience=patience)
    d, run, dropped_at = 15.0, 0, None
    for i, m in enumerate(moves):
        d -= {"progress": 0.3, "stall": 0.0, "creep": 0.02}[m]
        run = 0 if (i == 0 or m == "progress") else run + 1  # the first state is progress
        phase, _ = f.next(np.array([20.0 - d, 0, 0]))
        if run >= patience:
            dropped_at = i
            assert phase == Phase.GREEDY
            break
        assert phase == Phase.STEER
    expected = "dropped" if dropped_at is not None else "open"
    assert list(f.status) == [WAYPOINT_STATUS[expected]]


# -- instrumented real runs -------------------------------------------------------------------

TINY = {"task": "A", "seed": 1, "episode_steps": 120, "planner_max_evals": 40,
        "learner": {"n_heads": 3, "hidden": 16, "batch_size": 2, "n_samples": 20,
                    "act_samples": 20}}


class Recorder:
    """Wraps an Explorer's components to log, per env step, which one chose the action."""

    def __init__(self, ex: Explorer):
        self.events: list[tuple[str, Any]] = []
        self.plans: list[Any] = []
        for name, tag in (("random_action", "random"), ("ucb_action", "ucb"), ("plan", "plan")):
            setattr(ex, name, self._wrap(getattr(ex, name), tag))
        perturb = ex.perturb
        ex.perturb = self._wrap(perturb, "steer")  # type: ignore[assignment]
        ex.env.step = self._wrap(ex.env.step, "step")  # type: ignore[method-assign]
        if ex.learner is not None:
            ex.learner.update = self._wrap(ex.learner.update, "update")

    def _wrap(self, fn: Any, tag: str) -> Any:
        def wrapped(*args: Any) -> Any:
            out = fn(*args)
            self.events.append((tag, (args, out)))
            if tag == "plan":
                self.plans.append(out)
            return out
        return wrapped

    def per_step(self) -> list[tuple[str, tuple[Any, ...], np.ndarray, np.ndarray]]:
        """(source, its arguments, its output, executed action) per env step, checking one
        source per step; counts the updates."""
        out: list[tuple[str, tuple[Any, ...], np.ndarray, np.ndarray]] = []
        source, updates = None, 0
        for tag, (args, res) in self.events:
            if tag in ("random", "ucb", "steer"):
                assert source is None, "two action sources for one step"
                source = (tag, args, np.asarray(res, np.float64))
            elif tag == "step":
                assert source is not None
                out.append((*source, np.asarray(args[0], np.float64)))
                source = None
            elif tag == "update":
                updates += 1
        self.updates = updates
        return out


def run_instrumented(**changes: Any) -> tuple[Explorer, Recorder, list[EpisodeLog]]:
    cfg = from_mapping(ExplorationConfig, {**TINY, **changes})
    ex = Explorer(cfg)
    rec = Recorder(ex)
    logs = [ex.run_episode() for _ in range(cfg.episodes)]
    ex.close()
    return ex, rec, logs


SOURCE = {Phase.RANDOM_EPISODE: "random", Phase.RANDOM_STEP: "random", Phase.STEER: "steer",
          Phase.ARGMAX: "ucb", Phase.GREEDY: "ucb"}


def test_instrumented_run_follows_the_papers_order() -> None:
    ex, rec, logs = run_instrumented(method="ours", episodes=4, random_episodes=1)
    cfg = ex.cfg
    steps = rec.per_step()
    phases = np.concatenate([log.steps["phase"] for log in logs])
    assert len(steps) == len(phases) == rec.updates  # learning after every env step
    for (source, _, chosen, executed), phase in zip(steps, phases, strict=True):
        assert source == SOURCE[Phase(phase)]
        assert np.allclose(executed, np.clip(chosen, -1, 1), atol=1e-6)
    # one plan per planned episode, made before the episode's first step
    plan_at = [i for i, (t, _) in enumerate(rec.events) if t == "plan"]
    first_step = np.cumsum([0] + [len(log.steps["step"]) for log in logs])
    step_index = [i for i, (t, _) in enumerate(rec.events) if t == "step"]
    assert len(plan_at) == cfg.episodes - cfg.random_episodes
    for e, at in zip(range(cfg.random_episodes, cfg.episodes), plan_at, strict=True):
        assert step_index[first_step[e] - 1] < at < step_index[first_step[e]]
    reached = 0
    for log, plan in zip(logs[cfg.random_episodes:], rec.plans, strict=True):
        st = log.steps
        assert np.array_equal(log.plan.waypoints, plan.waypoints)
        ph, wp, obs = st["phase"], st["waypoint"], st["obs"].astype(np.float64)
        assert Phase.RANDOM_EPISODE not in ph
        active = ph != Phase.GREEDY
        assert np.all(np.diff(wp[active]) >= 0)  # waypoints in order
        greedy = np.flatnonzero(ph == Phase.GREEDY)
        if greedy.size:  # greedy only after every waypoint was reached or dropped
            assert np.all(ph[greedy[0]:] == Phase.GREEDY)
            assert WAYPOINT_STATUS["open"] not in log.waypoint_status
        for t in range(len(ph)):
            d = np.linalg.norm(obs[t] - plan.waypoints[wp[t]]) if wp[t] >= 0 else None
            if ph[t] == Phase.STEER:
                assert d > cfg.waypoint_tolerance
                expected = steer(obs[t], plan.waypoints[wp[t]], ex.max_offset)
                assert np.allclose(st["action"][t], expected, atol=1e-6)
            if ph[t] == Phase.ARGMAX:
                reached += 1
                assert d <= cfg.waypoint_tolerance
                after = ph[t + 1:t + 1 + cfg.random_steps]
                assert np.all(after == Phase.RANDOM_STEP) and np.all(wp[t + 1:t + 1 + len(after)]
                                                                     == wp[t])
                assert len(after) == min(cfg.random_steps, len(ph) - t - 1)
            if ph[t] == Phase.RANDOM_STEP:
                assert ph[t - 1] in (Phase.ARGMAX, Phase.RANDOM_STEP)
        n_reached = int(np.sum(log.waypoint_status == WAYPOINT_STATUS["reached"]))
        assert n_reached == int(np.sum(ph == Phase.ARGMAX))
    assert reached > 0  # the check above was not vacuous


def test_perturbation_touches_only_the_steering_action() -> None:
    ex, rec, logs = run_instrumented(method="ours", episodes=2, random_episodes=1,
                                     steer_rotation_deg=30.0, steer_rotation_axes="3d")
    steps = rec.per_step()
    phases = np.concatenate([log.steps["phase"] for log in logs])
    obs = np.concatenate([log.steps["obs"] for log in logs]).astype(np.float64)
    wp = np.concatenate([log.steps["waypoint"] for log in logs])
    waypoints = logs[1].plan.waypoints
    rotation = rotation_matrix(30.0, "3d")
    n_steer = 0
    for t, ((source, args, chosen, executed), phase) in enumerate(zip(steps, phases,
                                                                      strict=True)):
        assert np.allclose(executed, np.clip(chosen, -1, 1), atol=1e-6)
        if phase == Phase.STEER:
            n_steer += 1
            clean = steer(obs[t], waypoints[wp[t]], ex.max_offset)
            assert source == "steer" and np.allclose(args[0], clean)
            assert np.allclose(executed, bound_action(rotation @ clean), atol=1e-6)
        else:
            assert source != "steer"
    assert n_steer > 0


@pytest.mark.parametrize("method", ["random", "ucb-greedy", "qnet-greedy", "qnet"])
def test_each_method_swaps_only_its_component(method: str) -> None:
    ex, rec, logs = run_instrumented(method=method, episodes=3, random_episodes=1,
                                     episode_steps=30)
    phases = [set(log.steps["phase"].tolist()) for log in logs]
    assert phases[0] == {Phase.RANDOM_EPISODE}
    spec = METHODS[method]
    if spec.network is None:
        assert ex.learner is None
        assert all(p == {Phase.RANDOM_EPISODE} for p in phases)
        return
    net = QEnsemble if spec.network == "q" else AdvantageEnsemble
    assert type(ex.learner.net) is net
    if spec.strategy == "greedy":
        assert all(p == {Phase.GREEDY} for p in phases[1:])
        assert not rec.plans
    else:
        assert len(rec.plans) == 2 and all(Phase.STEER in p for p in phases[1:])
