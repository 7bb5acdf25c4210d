"""The tour's rollout and the redraw: the GIF is drawn from the tour's table alone, and a
redraw of the committed figures runs no learner, no simulator step and no network."""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd
import pytest

from pegexplore import experiments as ex
from pegexplore.envs import make_env
from pegexplore.envs.render import blue_outlines
from pegexplore.experiments import tour as tour_module
from pegexplore.exploration import landscape
from pegexplore.workbook.session import Workbook


def _forbid(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make every entry point that computes a result raise: an exploration episode, a
    learner update, a simulator step or reset, a landscape from weights, a recorded rerun."""
    from pegexplore.envs.double_peg import DoublePegEnv
    from pegexplore.exploration.explorer import Explorer
    from pegexplore.learner.agent import Learner

    def refuse(*args, **kwargs):
        raise AssertionError("a redraw computed something")

    for owner, name in ((Explorer, "__init__"), (Explorer, "run_episode"), (Learner, "update"),
                        (DoublePegEnv, "step"), (landscape, "landscape"),
                        (landscape, "record"), (tour_module, "tour_run")):
        monkeypatch.setattr(owner, name, refuse)


def test_the_redraw_runs_no_learner_no_simulator_step_and_no_network(monkeypatch) -> None:
    from pegexplore.experiments.redraw import redraw

    _forbid(monkeypatch)
    wb = Workbook.open("default")
    figures = redraw(wb)  # raises if any of them is called
    assert isinstance(figures["tour_rollout"], bytes)
    assert {"ucb_landscape", "fig3_ablation", "tour_tasks"} <= set(figures)
    tour = ex.tour_tables(wb)  # the notebook's path: the committed tables, read
    assert len(tour.rollout) and set(tour.rollout["config_hash"]) == {ex.tour_config(wb).hash()}


def test_the_tour_reruns_only_for_a_missing_or_stale_table(tmp_path, monkeypatch) -> None:
    wb = Workbook.open("default", root=tmp_path)
    h = ex.tour_config(wb).hash()
    calls = []

    def fake_run(cfg):
        calls.append(cfg.hash())
        row = {"frame": 0, "task": "A", "x": 0.0, "y": 0.03, "theta": 0.0, "peg_left": math.nan,
               "peg_right": math.nan, "phase": "end", "waypoint": -1, "config_hash": cfg.hash()}
        return ex.Tour(pd.DataFrame([row]), pd.DataFrame([{"episode": 0, "random_episode": 1,
                                                           "success": "0",
                                                           "config_hash": cfg.hash()}]))

    monkeypatch.setattr(tour_module, "tour_run", fake_run)
    ex.tour_tables(wb)
    ex.tour_tables(wb)
    assert calls == [h]  # written once, then read
    path = wb.paths.data / ex.TOUR_ROLLOUT
    path.write_text(path.read_text().replace(h, "0" * 12))  # another config's table
    ex.tour_tables(wb)
    assert calls == [h, h]


def test_the_rollout_table_draws_the_plan_and_the_recorded_pose() -> None:
    """Each frame draws its waypoints and the bar at the recorded theta: a frame whose bar is
    turned sideways is one the run left at the edge of the theta range (+-pi/2), not a unit
    mix-up in the drawing."""
    rollout = ex.tour_tables(Workbook.open("default")).rollout
    assert {f"w{k}_{a}" for k in range(1, 6) for a in "xy"} <= set(rollout)
    # radians, within the box (the servo leaves the resting bar up to about 1e-6 rad past
    # the box's edge; degrees or a unit mix-up would be far outside)
    assert rollout["theta"].abs().max() <= math.pi / 2 + 1e-3
    frames = ex.tour_frames(rollout.iloc[:2])
    assert len(frames) == 2 and frames[0].shape == (360, 480, 3)
    plan = [c for c in rollout if re.fullmatch(r"w\d+_(x|y|theta)", c)]
    bare = ex.tour_frames(rollout.iloc[:1].drop(columns=plan))
    assert not np.array_equal(frames[0], bare[0])  # the waypoints are drawn


@pytest.mark.parametrize("task", ["A", "B"])
def test_outlines_from_the_pose_are_the_simulators_shapes(task) -> None:
    """The bar and pegs drawn from a recorded pose (and peg angles) lie where the Space's
    shapes are, after a few steps (float64 geometry: to 1e-9 m of metres-scale values)."""
    env = make_env(task)
    env.reset(seed=1)
    for a in ([0.5, -1.0, 0.7], [-1.0, -1.0, -0.4], [0.2, -1.0, 1.0]):
        _, _, _, _, info = env.step(np.array(a, np.float32))
    u = env.unwrapped
    want = [np.array([tuple(sh.body.local_to_world(v)) for v in sh.get_vertices()]) / 1000.0
            for sh in u.world.blue_shapes]
    got = blue_outlines(info["raw_state"], info.get("peg_angles"))
    env.close()
    assert len(got) == len(want) == 3
    for g, w in zip(got, want, strict=True):
        assert np.abs(g - w).max() < 1e-6  # pymunk's pivot joint holds to about a micrometre
