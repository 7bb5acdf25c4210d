"""The episode logic of Sec. IV: the waypoint rule on its own, then instrumented real runs."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from float32 import bound32, close32
from pegexplore.config import from_mapping
from pegexplore.envs import make_env
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.exploration.explorer import STEP_KEYS, TIMERS, EpisodeLog, Explorer
from pegexplore.exploration.follower import PHASES, WAYPOINT_STATUS, Phase, WaypointFollower
from pegexplore.exploration.planner import plan_waypoints, ucb_objective
from pegexplore.exploration.steering import bound_action, rotation_matrix, steer
from pegexplore.learner.networks import AdvantageEnsemble, QEnsemble
from pegexplore.methods import METHODS
from pegexplore.seeding import spawn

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
    assert set(METHODS) == {"random", "ucb-greedy", "ours", "qnet", "qnet-greedy",
                            "goal-steer", "random-waypoints"}  # the last two: controls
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
        assert close32(executed, np.clip(chosen, -1, 1), terms=1)  # one float32 rounding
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
                assert close32(st["action"][t], expected, terms=1)  # logged as float32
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
        assert close32(executed, np.clip(chosen, -1, 1), terms=1)  # one float32 rounding
        if phase == Phase.STEER:
            n_steer += 1
            clean = steer(obs[t], waypoints[wp[t]], ex.max_offset)
            assert source == "steer" and np.allclose(args[0], clean)
            assert close32(executed, bound_action(rotation @ clean), terms=3)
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


# -- the boundaries of the waypoint rule (Sec. IV) ----------------------------------------------

def test_a_waypoint_exactly_at_the_tolerance_counts_as_reached() -> None:
    """``||s - w||_2 <= tolerance`` is reached: the boundary is inclusive (0.25 is exact in
    binary, so the distance is exactly the tolerance)."""
    f = WaypointFollower(np.array([[0.5, 0, 0]]), tolerance=0.25, random_steps=0,
                         progress_min=0.0, patience=1)
    assert f.next(np.array([0.25, 0, 0])) == (Phase.ARGMAX, 0)
    assert list(f.status) == [WAYPOINT_STATUS["reached"]]


def test_with_progress_min_zero_an_unchanged_distance_is_no_progress() -> None:
    """No-progress rule with ``progress_min = 0``: a steering step that leaves the distance
    exactly where it was (the bar blocked at a wall) is a stall, so the waypoint is dropped
    after ``patience`` of them instead of being followed forever."""
    f = WaypointFollower(np.array([[1.0, 0, 0]]), tolerance=0.01, random_steps=0,
                         progress_min=0.0, patience=2)
    trace = [f.next(np.array([0.5, 0, 0])) for _ in range(4)]
    assert trace == [(Phase.STEER, 0)] * 2 + [(Phase.GREEDY, -1)] * 2
    assert list(f.status) == [WAYPOINT_STATUS["dropped"]]


# -- one episode's log and summary --------------------------------------------------------------

def scripted(ex: Explorer, terminate_at: list[int] | None = None,
             info: Any = None) -> None:
    """Wrap ``ex.env`` so that episode ``e`` terminates (success) at its step
    ``terminate_at[e]`` and, when ``info(t)`` is given, the step's info is replaced by it."""
    reset, step = ex.env.reset, ex.env.step
    count = {"episode": -1, "t": 0}

    def new_reset(**kwargs: Any) -> Any:
        count["episode"] += 1
        count["t"] = 0
        return reset(**kwargs)

    def new_step(action: np.ndarray) -> Any:
        obs, reward, terminated, truncated, env_info = step(action)
        t = count["t"]
        count["t"] += 1
        if terminate_at is not None:
            terminated = t == terminate_at[count["episode"]]
        return obs, reward, terminated, truncated, (env_info if info is None else info(t))

    ex.env.reset = new_reset  # type: ignore[method-assign]
    ex.env.step = new_step  # type: ignore[method-assign]


def expected_summary(ex: Explorer, log: EpisodeLog, total_steps: int) -> dict[str, Any]:
    """episodes.csv's row of ``log``, computed independently of ``Explorer._summary``."""
    st, plan = log.steps, log.plan
    status = log.waypoint_status if log.waypoint_status is not None else np.zeros(0)
    row: dict[str, Any] = {
        "episode": int(st["episode"][0]),
        "random_episode": bool(st["random_episode"][0]),
        "success": bool(st["terminated"][-1]),
        "return": pytest.approx(math.fsum(float(r) for r in st["reward"]), rel=1e-12),
        "length": len(st["step"]),
        "total_steps": total_steps,
        "contacts": int(st["in_contact"].sum()),
        "aborted": int(st["aborted"].sum()),
        "min_goal_distance": pytest.approx(
            min(math.dist(s.tolist(), ex.goal.tolist()) for s in st["next_obs"]), rel=1e-12),
        **{f"n_{name}": int(np.count_nonzero(st["phase"] == code))
           for name, code in PHASES.items()},
        "waypoints_reached": int(np.count_nonzero(status == WAYPOINT_STATUS["reached"])),
        "waypoints_dropped": int(np.count_nonzero(status == WAYPOINT_STATUS["dropped"])),
        "plan_objective_start": None if plan is None else plan.objective_start,
        "plan_objective": None if plan is None else plan.objective,
        "plan_evals": 0 if plan is None else plan.n_evals,
    }
    return row


def test_episode_logs_and_summaries_record_what_happened() -> None:
    """A planned run: the first ``random_episodes`` episodes act randomly (footnote 3), the
    others follow a plan; every step's columns have transitions.npz's dtypes, episode index
    and step counter; each summary is exactly the row computed from the steps and plan."""
    ex, _, logs = run_instrumented(method="ours", episodes=3, random_episodes=1,
                                   health_every=0)
    total = 0
    for e, log in enumerate(logs):
        st = log.steps
        n = len(st["step"])
        assert {k: v.dtype for k, v in st.items()} == {k: np.dtype(d)
                                                        for k, d in STEP_KEYS.items()}
        assert all(len(v) == n for v in st.values())
        assert np.array_equal(st["step"], np.arange(n)) and np.all(st["episode"] == e)
        assert n == TINY["episode_steps"] or st["terminated"][-1]
        assert np.all(st["random_episode"] == (e < 1))
        total += n
        summary = log.summary
        assert summary == expected_summary(ex, log, total)
        assert type(summary["success"]) is bool
        assert set(log.timing) == set(TIMERS)
        if e < 1:
            assert log.plan is None and log.waypoint_status is None
            assert np.all(st["phase"] == Phase.RANDOM_EPISODE) and np.all(st["waypoint"] == -1)
        else:
            assert log.plan is not None and log.waypoint_status is not None
            assert log.waypoint_status.shape == (ex.cfg.n_waypoints,)
    assert ex.total_steps == total and ex.episode == 3
    planned = [log.summary for log in logs[1:]]
    assert sum(s["waypoints_reached"] + s["waypoints_dropped"] for s in planned) > 0
    # on task A the env reports no force-torque guard: its columns are the fill values
    steps = [log.steps for log in logs]
    assert not any(st["aborted"].any() for st in steps)
    assert all(np.isnan(st[k]).all() for st in steps for k in ("ft_force_peak",
                                                                 "ft_torque_peak"))
    assert all(np.isfinite(st["raw_state"]).all() and np.isfinite(st["contact_force"]).all()
               for st in steps)


def test_greedy_episodes_concern_no_waypoint() -> None:
    """ucb-greedy: a random episode, then greedy UCB steps; no step of either names a
    waypoint (``waypoint == -1``) and the summary has no plan."""
    _, _, logs = run_instrumented(method="ucb-greedy", episodes=2, random_episodes=1,
                                  episode_steps=6, health_every=0)
    assert [set(log.steps["phase"].tolist()) for log in logs] == [{Phase.RANDOM_EPISODE},
                                                                  {Phase.GREEDY}]
    for log in logs:
        assert np.all(log.steps["waypoint"] == -1)
        s = log.summary
        assert (s["plan_objective_start"], s["plan_objective"], s["plan_evals"]) == (None,
                                                                                     None, 0)
        assert (s["waypoints_reached"], s["waypoints_dropped"]) == (0, 0)


def test_a_success_ends_the_episode_and_is_logged() -> None:
    """``terminated`` (both pegs inserted) ends the episode: a success at the first step
    gives a one-step episode, one at step 3 a four-step episode; the summary's ``success``
    is the last step's ``terminated``, and the learner's replay stores the terminal flag."""
    cfg = from_mapping(ExplorationConfig, {**TINY, "method": "ucb-greedy", "episodes": 3,
                                           "random_episodes": 2, "health_every": 0})
    ex = Explorer(cfg)
    scripted(ex, terminate_at=[0, 3, 10**6])
    heads = []
    begin = ex.learner.begin_episode

    def record_head() -> int:
        heads.append(begin())
        return heads[-1]

    ex.learner.begin_episode = record_head
    logs = [ex.run_episode() for _ in range(3)]
    assert [len(log.steps["step"]) for log in logs] == [1, 4, TINY["episode_steps"]]
    assert [log.summary["success"] for log in logs] == [True, True, False]
    assert [log.summary["random_episode"] for log in logs] == [True, True, False]
    assert [log.summary["total_steps"] for log in logs] == [1, 5, 5 + TINY["episode_steps"]]
    for log, total in zip(logs, [1, 5, 5 + TINY["episode_steps"]], strict=True):
        assert log.summary == expected_summary(ex, log, total)
    # every transition reached the learner's replay memory, unchanged
    mem = ex.learner.memory
    filled = {b: 0 for b in range(mem.n_heads)}
    for log, b in zip(logs, heads, strict=True):
        st, n = log.steps, len(log.steps["step"])
        rows = slice(filled[b], filled[b] + n)
        filled[b] += n
        assert np.array_equal(mem.obs[b, rows], st["obs"])
        assert np.array_equal(mem.action[b, rows], st["action"])
        assert np.array_equal(mem.reward[b, rows], st["reward"])
        assert np.array_equal(mem.next_obs[b, rows], st["next_obs"])
        assert np.array_equal(mem.terminated[b, rows], st["terminated"].astype(np.float32))
    assert mem.terminated.sum() == 2


def test_the_envs_info_fills_the_step_columns() -> None:
    """raw_state, contact wrench, in_contact and the robot's guard columns come from each
    step's info; an info without a key gives the fill value (NaN, or False), and the
    summary counts the contacts and aborted steps."""
    def info(t: int) -> dict[str, Any]:
        return {"raw_state": np.array([t, t + 0.5, -t]), "contact_force": 10.0 + t,
                "contact_torque": -1.0 - t, "in_contact": t % 2 == 1, "aborted": t % 3 == 2,
                "ft_force_peak": 100.0 + t, "ft_torque_peak": 200.0 + t}

    for fill in (False, True):
        cfg = from_mapping(ExplorationConfig, {**TINY, "method": "random", "episodes": 1,
                                               "episode_steps": 7, "health_every": 0})
        ex = Explorer(cfg)
        scripted(ex, info=(lambda t: {}) if fill else info)
        st = ex.run_episode().steps
        ex.close()
        t = np.arange(7)
        if fill:
            assert st["raw_state"].shape == (7, 3) and np.isnan(st["raw_state"]).all()
            for k in ("contact_force", "contact_torque", "ft_force_peak", "ft_torque_peak"):
                assert np.isnan(st[k]).all(), k
            assert not st["in_contact"].any() and not st["aborted"].any()
            continue
        assert np.array_equal(st["raw_state"], np.stack([t, t + 0.5, -t], axis=1))
        assert np.array_equal(st["contact_force"], 10.0 + t)
        assert np.array_equal(st["contact_torque"], -1.0 - t)
        assert np.array_equal(st["in_contact"], t % 2 == 1)
        assert np.array_equal(st["aborted"], t % 3 == 2)
        assert np.array_equal(st["ft_force_peak"], 100.0 + t)
        assert np.array_equal(st["ft_torque_peak"], 200.0 + t)


def test_wall_time_is_accounted_per_category(monkeypatch: pytest.MonkeyPatch) -> None:
    """timings.csv: with a clock that ticks 1 s per reading, every timed block lasts 1 s, so
    an episode of T steps accumulates sim 1 + T (the reset and the steps), act T, update T,
    plan 1 (planned episodes) and health 1 per episode end plus 1 per plan."""
    import pegexplore.exploration.explorer as explorer

    ticks = itertools.count(1000)
    monkeypatch.setattr(explorer, "time",
                        type("Clock", (), {"perf_counter": staticmethod(lambda: next(ticks))}))
    _, _, logs = run_instrumented(method="ours", episodes=2, random_episodes=1,
                                  episode_steps=5, health_every=1)
    assert [log.timing for log in logs] == [
        {"sim_s": 6.0, "update_s": 5.0, "plan_s": 0.0, "act_s": 5.0, "health_s": 1.0},
        {"sim_s": 6.0, "update_s": 5.0, "plan_s": 1.0, "act_s": 5.0, "health_s": 2.0}]
    _, _, logs = run_instrumented(method="random", episodes=1, episode_steps=3,
                                  health_every=0)
    assert logs[0].timing == {"sim_s": 4.0, "update_s": 0.0, "plan_s": 0.0, "act_s": 3.0,
                              "health_s": 0.0}


# -- every knob and every random stream reaches its use -----------------------------------------

@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_episodes_start_from_the_env_stream(seed: int) -> None:
    """The first reset is seeded from the run's ``env`` stream, later resets continue the
    env's own generator: the start states are those of a fresh env reset alike."""
    _, _, logs = run_instrumented(method="random", seed=seed, episodes=3, episode_steps=1,
                                  health_every=0)
    env = make_env("A")
    env_seed = int(spawn(seed, "env").integers(0, 2**31 - 1))
    starts = [env.reset(seed=env_seed)[0]] + [env.reset()[0] for _ in range(2)]
    env.close()
    assert np.array_equal(np.stack([log.steps["obs"][0] for log in logs]), np.stack(starts))


def test_random_actions_come_from_their_stream() -> None:
    """Random episodes (footnote 3) act uniformly in [-1, 1]^3, drawn in order from the run's
    ``random-actions`` stream."""
    _, _, logs = run_instrumented(method="random", episodes=2, episode_steps=6,
                                  health_every=0)
    rng = spawn(TINY["seed"], "random-actions")
    expected = np.stack([rng.uniform(-1.0, 1.0, 3) for _ in range(12)]).astype(np.float32)
    assert np.array_equal(np.concatenate([log.steps["action"] for log in logs]), expected)


def test_plan_draws_from_the_planner_stream_with_the_configured_budget() -> None:
    """A plan (Sec. IV): the fixed action set of ``act_samples`` uniform actions and Powell's
    start come from the ``planner`` stream, and ``n_waypoints``, ``planner_max_evals`` and
    ``planner_xtol`` reach Powell: the plan equals a hand-built one."""
    plans = {}
    for xtol in (0.01, 0.3):
        cfg = from_mapping(ExplorationConfig, {**TINY, "method": "ours", "episodes": 1,
                                               "n_waypoints": 2, "planner_max_evals": 60,
                                               "planner_xtol": xtol, "health_every": 0})
        ex = Explorer(cfg)
        rng = spawn(cfg.seed, "planner")
        actions = rng.uniform(-1.0, 1.0, (cfg.learner.act_samples, 3))
        expected = plan_waypoints(ucb_objective(ex.learner, actions), 2, 3, rng,
                                  max_evals=60, xtol=xtol)
        plan = ex.plan()
        ex.close()
        assert np.array_equal(ex.plan_actions, actions)
        assert np.array_equal(plan.waypoints, expected.waypoints)
        assert np.array_equal(plan.start, expected.start)
        assert plan.n_evals == expected.n_evals <= 60
        plans[xtol] = plan
    assert not np.array_equal(plans[0.01].waypoints, plans[0.3].waypoints)  # xtol matters


def test_steering_noise_comes_from_its_stream() -> None:
    """Fig. 4 'normal-STD': each steering action is ``bound(steer + n)``, n drawn in order
    from the run's ``steering-noise`` stream (one draw per steering step)."""
    ex, _, logs = run_instrumented(method="ours", episodes=1, random_episodes=0,
                                   episode_steps=12, steer_noise_std=0.2, health_every=0)
    st, plan = logs[0].steps, logs[0].plan
    rng = spawn(TINY["seed"], "steering-noise")
    n_steer = 0
    for t in np.flatnonzero(st["phase"] == Phase.STEER):
        n_steer += 1
        clean = steer(st["obs"][t].astype(np.float64), plan.waypoints[st["waypoint"][t]],
                      ex.max_offset)
        expected = bound_action(clean + rng.normal(0.0, 0.2, 3))
        assert close32(st["action"][t], expected, terms=1)  # logged as float32
    assert n_steer > 0


def test_health_probes_follow_health_every() -> None:
    """health.csv: one row per ``health_every`` episodes, with the plan probes of the planned
    episodes (the plan's nearest waypoint to the goal); ``health_every = 0``: no probes."""
    ex, _, logs = run_instrumented(method="ours", episodes=2, random_episodes=1,
                                   episode_steps=5, health_every=1)
    assert ex.health is not None
    assert [row["episode"] for row in ex.health.rows] == [0, 1]
    assert math.isnan(ex.health.rows[0]["waypoint_goal_dist"])
    waypoints = logs[1].plan.waypoints
    assert ex.health.rows[1]["waypoint_goal_dist"] == pytest.approx(
        min(math.dist(w.tolist(), ex.goal.tolist()) for w in waypoints), rel=1e-12)
    ex, _, logs = run_instrumented(method="ours", episodes=2, random_episodes=1,
                                   episode_steps=5, health_every=0)
    assert ex.health is None and len(logs) == 2


def test_episode_steps_and_env_kwargs_reach_the_env() -> None:
    """``episode_steps`` truncates every episode (footnote 2's 200 by default) and
    ``env_kwargs`` reach the simulator: the reward is ``exp(-||s - g|| / sigma) - 1``
    (footnote 4) with the given sigma."""
    ex, _, logs = run_instrumented(method="random", episodes=1, episode_steps=7,
                                   env_kwargs={"sigma": 0.1}, health_every=0)
    st = logs[0].steps
    assert len(st["step"]) == 7 and st["truncated"][-1] and not st["truncated"][:-1].any()
    dist = np.linalg.norm(st["next_obs"].astype(np.float64) - ex.goal, axis=1)
    want = np.exp(-dist / 0.1) - 1.0
    # float32 states (eps32 / 2 of |s|) and rewards: |dr/ds| <= 1 / sigma, 3 coordinates
    tol = bound32(np.abs(st["next_obs"]).max() / 0.1 + np.abs(want).max(), 3)
    assert np.abs(st["reward"] - want).max() <= tol
    assert not np.abs(st["reward"] - (np.exp(-dist / 0.2) - 1.0)).max() <= tol  # sigma 0.2


def test_the_logged_actions_replay_the_run() -> None:
    """transitions.npz is the run: stepping a fresh env, reset like the run's first episode,
    with the logged (float32) actions reproduces the logged raw states bit for bit."""
    ex, _, logs = run_instrumented(method="ours", episodes=2, random_episodes=1,
                                   episode_steps=15, health_every=0)
    env = make_env("A")
    for e, log in enumerate(logs):
        obs, _ = env.reset(seed=ex.env_seed) if e == 0 else env.reset()
        assert np.array_equal(obs, log.steps["obs"][0])
        for action, raw in zip(log.steps["action"], log.steps["raw_state"], strict=True):
            info = env.step(action)[4]
            assert np.array_equal(info["raw_state"], raw)
    env.close()
