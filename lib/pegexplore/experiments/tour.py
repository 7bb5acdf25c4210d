"""The tour (``00_tour``): the three tasks, a short in-memory run of ``ours`` with its
rollout and UCB landscape, and the grid the figures search."""

from __future__ import annotations

from typing import Any, cast

import numpy as np
import pandas as pd

from ..config import from_mapping, merge, set_dotted
from ..envs import make_env
from ..exploration import ExplorationConfig, Explorer
from ..plotting import rc_context
from ..workbook import Workbook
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


class Tour:
    """A short exploration run kept in memory: the learner, the last episode, its frames."""

    def __init__(self, explorer: Any, logs: list[Any], frames: list[np.ndarray]):
        self.explorer = explorer
        self.logs = logs
        self.frames = frames

    @property
    def summary(self) -> pd.DataFrame:
        """episodes.csv of the tour's run."""
        return pd.DataFrame([log.summary for log in self.logs])


def tour_run(wb: Workbook, episodes: int = 8, random_episodes: int = 3, seed: int = 0) -> Tour:
    """Run ``episodes`` episodes of ``ours`` on task A in memory, rendering the last one
    (gymnasium's RenderCollection records a frame per step)."""
    from gymnasium.wrappers import RenderCollection

    base: dict[str, Any] = {}
    for k, v in wb.profile.base.items():
        set_dotted(base, k, v)
    cfg = from_mapping(ExplorationConfig, merge(base, {
        "task": "A", "method": "ours", "episodes": episodes, "random_episodes": random_episodes,
        "seed": seed, "env_kwargs": {"render_mode": "rgb_array"},
        # the committed figures are the literal learner's until their reruns with the
        # selected one (README, "Why ours collapsed"): the tour shows the same learner
        "learner_preset": "literal"}))
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as every run: the same numbers (and figures) on any machine
    try:
        explorer = Explorer(cfg)
        logs = [explorer.run_episode() for _ in range(episodes - 1)]
        explorer.env = RenderCollection(explorer.env)  # record the last episode only
        logs.append(explorer.run_episode())            # (rendering does not touch the physics)
        # RenderCollection of an rgb_array env: the episode's frames, one array per step
        frames = cast(list[np.ndarray], explorer.env.render())
    finally:
        torch.set_num_threads(threads)
    return Tour(explorer, logs, frames[:: max(1, len(frames) // 80)])


def tour_note(wb: Workbook, tour: Tour) -> str:
    """One markdown sentence on the tour's outcome: how many of its episodes succeeded and,
    from Fig. 3's table when it is here, when the profile's full runs of ``ours`` on task A
    first succeed (so a reader knows whether a few episodes are expected to)."""
    s = tour.summary
    n, won = len(s), int(s["success"].astype(int).sum())
    rand = int(tour.explorer.cfg.random_episodes)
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


def plot_ucb_landscape(tour: Tour, n: int = 61) -> Any:
    """max_a UCB_A(s, a) over scaled (x, y) at theta = 0 after the tour's run, with the
    waypoints planned for its last planned episode."""
    import matplotlib.pyplot as plt

    xs = np.linspace(-1, 1, n)
    X, Y = np.meshgrid(xs, xs, indexing="xy")
    states = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1).astype(np.float32)
    ucb = np.asarray(tour.explorer.learner.max_ucb(states)).reshape(n, n)
    plans = [log.plan for log in tour.logs if log.plan is not None]
    with rc_context():
        fig, ax = plt.subplots(figsize=(5.4, 4.4))
        im = ax.imshow(ucb, origin="lower", extent=(-1, 1, -1, 1), cmap="viridis",
                       aspect="auto")
        fig.colorbar(im, ax=ax, label="max_a UCB_A(s, a)")
        if plans:
            w = np.asarray(plans[-1].waypoints)
            ax.plot(w[:, 0], w[:, 1], "w--", lw=1)
            ax.scatter(w[:, 0], w[:, 1], c="w", edgecolors="k", zorder=3,
                       label="planned waypoints")
            for i, (x, y) in enumerate(w[:, :2]):
                ax.annotate(str(i), (x, y), color="w", xytext=(4, 4),
                            textcoords="offset points")
        g = tour.explorer.goal
        ax.scatter([g[0]], [g[1]], marker="*", s=120, c="r", label="goal")
        ax.set_xlabel("x (scaled)")
        ax.set_ylabel("y (scaled)")
        ax.set_title("UCB landscape at theta = 0 and the last plan")
        ax.legend(fontsize=7, loc="upper right")
        fig.tight_layout()
    return fig


def grid_table(wb: Workbook) -> pd.DataFrame:
    """The grid searched per method (Fig. 3) and the fields every exploration run shares."""
    rows = [{"method": m, "field": k, "values": v} for m in wb.profile.methods
            for k, v in wb.profile.grid.get(m, {}).items()]
    rows += [{"method": "(all)", "field": k, "values": v} for k, v in wb.profile.base.items()]
    rows.append({"method": "(all)", "field": "seeds", "values": wb.profile.seeds})
    rows.append({"method": "(all)", "field": "episodes", "values": wb.profile.episodes})
    return pd.DataFrame(rows)
