"""The tour (``00_tour``): the three tasks, a short run of ``ours`` with its last episode
animated, and the grid the figures search (the UCB landscape over a full run is Fig. 3's
notebook's: :mod:`.ucb_landscape`).

The short run is recorded once into two small tables (:data:`TOUR_ROLLOUT`: the last
episode's states and plan; :data:`TOUR_EPISODES`: its episodes) and the GIF is drawn from them
alone (:func:`tour_frames`), so a redraw runs nothing and gives the same bytes on any machine;
:func:`tour_tables` reruns the run only when a table is missing or holds another config."""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any, cast

import gymnasium as gym
import numpy as np
import pandas as pd

from ..config import from_mapping, merge, set_dotted
from ..envs import geometry as G
from ..envs import make_env
from ..exploration.config import ExplorationConfig
from ..exploration.explorer import Explorer
from ..exploration.follower import PHASES
from ..plotting import rc_context
from ..workbook.session import Workbook
from .common import best_runs


# ---- the tour ---------------------------------------------------------------------------------
def plot_tasks(wb: Workbook) -> Any:
    """The three tasks rendered at an informative pose each (Fig. 1's two rows + the robot)."""
    import matplotlib.pyplot as plt

    poses = {"A": [0.0, -0.3, 0.0], "B": [0.0, -0.3, 0.0], "robot": [0.3, 0.2, 0.3]}
    with rc_context():
        fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
        for ax, (task, pose) in zip(axes, poses.items(), strict=True):
            env = make_env(task, render_mode="rgb_array")
            env.reset(seed=0, options={"state": pose})
            ax.imshow(env.render())
            env.close()
            ax.set_title({"A": "Task A: rigid pegs", "B": "Task B: dangling pegs",
                          "robot": "Robot scale (emulated)"}[task])
            ax.axis("off")
        fig.tight_layout()
    return fig


TOUR_ROLLOUT = "tour_rollout.csv"
"""The tour's last episode, one row per recorded state (``data/``; what the GIF is drawn from)."""
TOUR_EPISODES = "tour_episodes.csv"
"""The tour run's episodes.csv (``data/``; the table and sentence under the GIF)."""
GIF_FRAMES = 80
"""At most this many frames (every k-th state, the last one always) make the GIF."""


@dataclasses.dataclass(frozen=True)
class Tour:
    """The tour's tables: its last episode state by state and its episodes."""

    rollout: pd.DataFrame
    """Per state of the last episode (``frame`` 0 = after the reset): ``task``, the bar pose
    ``x``, ``y``, ``theta`` (m, m, rad), ``peg_left``/``peg_right`` (rad relative to the
    bar; empty on task A), the ``phase`` and ``waypoint`` (0-based, -1 none) of the step
    taken from it (``end`` for the last), the plan's waypoints ``w<k>_x/y/theta`` (raw; empty
    in an unplanned episode), the goal ``goal_x/y/theta`` and the run's ``config_hash``."""
    episodes: pd.DataFrame
    """The run's episodes.csv, with its ``config_hash``."""

    @property
    def summary(self) -> pd.DataFrame:
        """episodes.csv of the tour's run."""
        return self.episodes.drop(columns="config_hash")


def tour_config(wb: Workbook, episodes: int = 8, random_episodes: int = 3,
                seed: int = 0) -> ExplorationConfig:
    """The tour's run: ``episodes`` episodes of ``ours`` on task A with the profile's shared
    settings and the literal learner."""
    base: dict[str, Any] = {}
    for k, v in wb.profile.base.items():
        set_dotted(base, k, v)
    return from_mapping(ExplorationConfig, merge(base, {
        "task": "A", "method": "ours", "episodes": episodes, "random_episodes": random_episodes,
        "seed": seed,
        # the committed figures are the literal learner's until their reruns with the
        # selected one (docs/learner-health.md): the tour shows the same learner
        "learner_preset": "literal"}))


def tour_run(cfg: ExplorationConfig) -> Tour:
    """Run ``cfg`` in memory (one thread, as every run) and record its last episode's states
    (pose and peg angles after the reset and after each step) with its plan: the tables the
    tour is drawn from. The only place the tour runs the learner and the simulator."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        explorer = Explorer(cfg)
        logs = [explorer.run_episode() for _ in range(cfg.episodes - 1)]
        explorer.env = recorder = _PoseRecorder(explorer.env)  # the last episode's states
        logs.append(explorer.run_episode())
    finally:
        torch.set_num_threads(threads)
    last, u = logs[-1], cast(Any, explorer.env.unwrapped)
    names = {code: name for name, code in PHASES.items()}
    rows: list[dict[str, Any]] = []
    for t, (raw, pegs) in enumerate(recorder.poses):
        row: dict[str, Any] = {"frame": t, "task": cfg.task, "x": raw[0], "y": raw[1],
                               "theta": raw[2], "peg_left": pegs[0], "peg_right": pegs[1]}
        steps = last.steps
        more = t < len(steps["phase"])
        row["phase"] = names[int(steps["phase"][t])] if more else "end"
        row["waypoint"] = int(steps["waypoint"][t]) if more else -1
        rows.append(row)
    rollout = pd.DataFrame(rows)
    if last.plan is not None:
        for k, w in enumerate(u.unscale(last.plan.waypoints), 1):
            for axis, v in zip(("x", "y", "theta"), w, strict=True):
                rollout[f"w{k}_{axis}"] = float(v)
    for axis, v in zip(("x", "y", "theta"), G.goal_raw(), strict=True):
        rollout[f"goal_{axis}"] = float(v)
    episodes = pd.DataFrame([log.summary for log in logs])
    episodes = episodes.astype({c: int for c in episodes if episodes[c].dtype == bool})
    rollout["config_hash"] = episodes["config_hash"] = cfg.hash()
    return Tour(rollout, episodes)


class _PoseRecorder(gym.Wrapper):
    """Records the bar pose and the peg angles after the reset and after each step."""

    def __init__(self, env: Any) -> None:
        super().__init__(env)
        self.poses: list[tuple[tuple[float, ...], tuple[float, float]]] = []

    def _keep(self, info: dict[str, Any]) -> None:
        pegs = info.get("peg_angles")
        self.poses.append((tuple(float(v) for v in info["raw_state"]),
                           (float(pegs[0]), float(pegs[1])) if pegs is not None
                           else (math.nan, math.nan)))

    def reset(self, **kwargs: Any) -> Any:
        obs, info = self.env.reset(**kwargs)
        self._keep(info)
        return obs, info

    def step(self, action: Any) -> Any:
        out = self.env.step(action)
        self._keep(out[-1])
        return out


def tour_tables(wb: Workbook) -> Tour:
    """The tour's tables from ``data/`` (:data:`TOUR_ROLLOUT`, :data:`TOUR_EPISODES`); the
    run (:func:`tour_run`, seconds) only when one is missing or was made by another config,
    and then written there."""
    from ..workbook.tables import read_csv_table

    cfg = tour_config(wb)
    paths = [wb.paths.data / name for name in (TOUR_ROLLOUT, TOUR_EPISODES)]
    if all(p.is_file() for p in paths):
        tables = [read_csv_table(p) for p in paths]
        if all(len(t) and set(t["config_hash"]) == {cfg.hash()} for t in tables):
            return Tour(*tables)
    tour = tour_run(cfg)
    wb.write_table(TOUR_ROLLOUT.removesuffix(".csv"), tour.rollout)
    wb.write_table(TOUR_EPISODES.removesuffix(".csv"), tour.episodes)
    return tour


def tour_frames(rollout: pd.DataFrame) -> list[np.ndarray]:
    """The GIF's frames, drawn from the rollout table only (no run, no simulator): every
    k-th state (at most :data:`GIF_FRAMES`, the last included) with the plan's numbered
    waypoints (the one being steered to highlighted) and the goal."""
    from ..envs.render import SceneRenderer

    n = len(rollout)
    keep = sorted(set(range(0, n, max(1, math.ceil(n / GIF_FRAMES)))) | {n - 1})
    wcols = sorted({c.split("_")[0] for c in rollout if re.fullmatch(r"w\d+_x", c)},
                   key=lambda c: int(c[1:]))
    renderer = SceneRenderer()
    frames = []
    try:
        for t in keep:
            r = rollout.iloc[t]
            way = np.array([[r[f"{w}_x"], r[f"{w}_y"], r[f"{w}_theta"]] for w in wcols],
                           np.float64).reshape(-1, 3)
            pegs = None if np.isnan(r["peg_left"]) else (r["peg_left"], r["peg_right"])
            doing = {"steer": f"steering to waypoint {int(r['waypoint']) + 1}",
                     "greedy": "greedy UCB policy", "end": "episode over"
                     }.get(str(r["phase"]), str(r["phase"]).replace("_", " "))
            caption = (f"task {r['task']}, the tour's last episode, step {int(r['frame'])}\n"
                       f"{doing}, theta = {math.degrees(float(r['theta'])):+.0f} deg")
            target = int(r["waypoint"]) if r["phase"] == "steer" else -1
            frames.append(renderer.draw_state(str(r["task"]), (r["x"], r["y"], r["theta"]),
                                              pegs, way, target, caption))
    finally:
        renderer.close()
    return frames


def tour_note(wb: Workbook, tour: Tour) -> str:
    """One markdown sentence on the tour's outcome: how many of its episodes succeeded and,
    from Fig. 3's table when it is here, when the profile's full runs of ``ours`` on task A
    first succeed (so a reader knows whether a few episodes are expected to)."""
    s = tour.summary
    n, won = len(s), int(s["success"].astype(int).sum())
    rand = int(s["random_episode"].astype(bool).sum())
    text = (f"{won} of the tour's {n} episodes ({rand} of them random) ended with both pegs "
            "in.")
    if (wb.paths.data / "fig3_runs.csv").is_file():
        fig3 = wb.fig3_runs()
        runs = best_runs(fig3, "A", "ours") if "A" in set(fig3.task) else fig3.iloc[:0]
        first = runs["first_success_episode"].to_numpy(np.float64) if len(runs) else []
        found = [f for f in first if f >= 0]
        if len(runs):
            med = float(np.median(found)) if found else float("nan")
            late = sum(f >= n for f in found) + len(first) - len(found)
            expect = "so a tour this short is not expected to succeed" if late > len(first) / 2 \
                else "so a tour this short may succeed"
            text += (f" In the {wb.profile.name} profile's full runs of `ours` on task A (best "
                     f"configuration, {len(first)} seeds), the first success comes at median "
                     f"episode {med:g} (counting from 0), and {late} of {len(first)} seeds have "
                     f"none within the first {n} episodes: {expect}.")
    return text


def grid_table(wb: Workbook) -> pd.DataFrame:
    """The grid searched per method (Fig. 3) and the fields every exploration run shares."""
    rows = [{"method": m, "field": k, "values": v} for m in wb.profile.methods
            for k, v in wb.profile.grid.get(m, {}).items()]
    rows += [{"method": "(all)", "field": k, "values": v} for k, v in wb.profile.base.items()]
    rows.append({"method": "(all)", "field": "seeds", "values": wb.profile.seeds})
    rows.append({"method": "(all)", "field": "episodes", "values": wb.profile.episodes})
    return pd.DataFrame(rows)
