"""The UCB landscape over a whole exploration run (the planner's objective, Sec. IV).

``max_a UCB(s, a)`` over the scaled (x, y) plane at theta = 0 is what Powell's waypoints climb
(Eq. 4's kappa-weighted spread above the mean). A landscape drawn after a few episodes says
little; this module records the network of a full run at a few points of training
(:data:`SNAPSHOT_EPISODES`), together with the waypoints planned with it, and draws the
landscape from those small saved states (:func:`grids`), and saves the landscapes themselves
(:func:`save_grids`): the figure is drawn from those values alone (:func:`plot`), so a redraw
computes nothing and gives the same figure on any machine.

A snapshot file is one ``.npz`` (no pickles: :func:`pegexplore.io.load_npz`) holding, per
snapshot ``k``, the network's parameters ``k/<name>``, the plan ``k/waypoints`` and the
episode ``k/episode``, plus the run's config (JSON text), its goal, and the success string of
the rerun, which the caller compares with the cached run's (the run is deterministic).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..io import atomic_savez, load_npz

SNAPSHOT_EPISODES = (11, 40, -1)
"""Episodes (1-based; -1 = the last) whose plan, and the network it was planned with (after
the episodes before it), are recorded: the first planned episode after the 10 random ones,
one early in learning, and the last."""

GRID = 61
"""Landscape resolution per axis."""

LANDSCAPE_ACTIONS = 400
"""Uniform candidate actions (one fixed seeded set) for ``max_a``: the landscape is a
deterministic function of the saved weights."""


@dataclasses.dataclass(frozen=True)
class Snapshot:
    """One recorded point of a run: the network planning episode ``episode`` and its plan."""

    episode: int
    """1-based episode whose plan this is (the network after ``episode - 1`` episodes)."""
    params: dict[str, np.ndarray]
    """The network's ``state_dict`` as float32 arrays."""
    waypoints: np.ndarray
    """(h, dim) scaled waypoints of the episode's plan."""


@dataclasses.dataclass(frozen=True)
class RunSnapshots:
    """The snapshots of one run, with what is needed to rebuild its network."""

    config: dict[str, Any]
    """The run's :class:`~pegexplore.exploration.config.ExplorationConfig` as a mapping."""
    config_hash: str
    """Its config hash (the run directory's and the compact tables' key)."""
    goal: np.ndarray
    """(dim,) the scaled goal."""
    success: str
    """The rerun's per-episode successes ("0"/"1"), to compare with the cached run's."""
    action_dim: int
    """The environment's action dimension (the state's is ``len(goal)``)."""
    snapshots: list[Snapshot]

    @property
    def method(self) -> str:
        return str(self.config["method"])

    def nbytes(self) -> int:
        """Bytes of the saved parameters (what the snapshot file is made of)."""
        return sum(a.nbytes for s in self.snapshots for a in s.params.values())


def resolve_episodes(episodes: Sequence[int], total: int) -> list[int]:
    """``episodes`` with -1 read as ``total``, checked against ``1..total``."""
    out = [total if e == -1 else int(e) for e in episodes]
    bad = [e for e in out if not 1 <= e <= total]
    if bad:
        raise ValueError(f"snapshot episodes {bad} are outside 1..{total}")
    return sorted(set(out))


def record(cfg: Any, episodes: Sequence[int] = SNAPSHOT_EPISODES) -> RunSnapshots:
    """Rerun the exploration run ``cfg`` in memory (one thread, as every run) and record the
    network and plan of each of ``episodes`` (planned episodes only; :data:`SNAPSHOT_EPISODES`).
    """
    from .explorer import Explorer

    want = resolve_episodes(episodes, int(cfg.episodes))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        explorer = Explorer(cfg)
        if explorer.learner is None:
            raise ValueError(f"method {cfg.method!r} has no network to draw")
        snaps, success = [], []
        for k in range(1, int(cfg.episodes) + 1):
            params = ({n: t.detach().cpu().numpy().astype(np.float32).copy()
                       for n, t in explorer.learner.net.state_dict().items()}
                      if k in want else None)
            log = explorer.run_episode()
            success.append(str(int(bool(log.summary["success"]))))
            if params is not None:
                if log.plan is None:
                    raise ValueError(f"episode {k} of {cfg.method!r} is not planned: choose "
                                     f"episodes after the {cfg.random_episodes} random ones")
                snaps.append(Snapshot(k, params, np.asarray(log.plan.waypoints, np.float64)))
    finally:
        torch.set_num_threads(threads)
    return RunSnapshots(cfg.to_dict(), cfg.hash(), np.asarray(explorer.goal, np.float64),
                        "".join(success), explorer.action_dim, snaps)


def save(path: str | Path, run: RunSnapshots) -> Path:
    """Write ``run`` to one ``.npz`` atomically (float32 weights, no object arrays)."""
    arrays: dict[str, np.ndarray] = {
        "config": np.array(json.dumps(run.config, sort_keys=True)),
        "config_hash": np.array(run.config_hash),
        "goal": run.goal, "success": np.array(run.success),
        "action_dim": np.array(run.action_dim, np.int64),
        "episodes": np.array([s.episode for s in run.snapshots], np.int64)}
    for s in run.snapshots:
        arrays[f"{s.episode}/waypoints"] = s.waypoints
        for name, a in s.params.items():
            arrays[f"{s.episode}/net/{name}"] = a
    path = Path(path)
    atomic_savez(path, True, **arrays)
    return path


def load(path: str | Path) -> RunSnapshots:
    """Read a file written by :func:`save` (pickles disallowed)."""
    z = load_npz(path)
    snaps = []
    for ep in z["episodes"].tolist():
        prefix = f"{ep}/net/"
        params = {k[len(prefix):]: v for k, v in z.items() if k.startswith(prefix)}
        snaps.append(Snapshot(int(ep), params, z[f"{ep}/waypoints"]))
    return RunSnapshots(json.loads(str(z["config"])), str(z["config_hash"]), z["goal"],
                        str(z["success"]), int(z["action_dim"]), snaps)


def network(run: RunSnapshots, snap: Snapshot) -> Any:
    """The run's network with ``snap``'s weights."""
    from ..config import from_mapping
    from ..learner.agent import make_network
    from ..learner.config import LearnerConfig
    from ..seeding import torch_generator

    lcfg = from_mapping(LearnerConfig, run.config["learner"])
    net = make_network(lcfg, len(run.goal), run.action_dim, torch_generator(0, "landscape"))
    net.load_state_dict({k: torch.from_numpy(v) for k, v in snap.params.items()})
    return net


def landscape(run: RunSnapshots, snap: Snapshot, n: int = GRID) -> np.ndarray:
    """(n, n) ``max_a UCB(s, a)`` at theta = 0 over the scaled (x, y) box, rows = y."""
    lcfg = run.config["learner"]
    net = network(run, snap)
    xs = np.linspace(-1.0, 1.0, n)
    X, Y = np.meshgrid(xs, xs, indexing="xy")
    states = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1).astype(np.float32)
    gen = torch.Generator().manual_seed(0)
    actions = torch.rand((LANDSCAPE_ACTIONS, run.action_dim), generator=gen) * 2.0 - 1.0
    _, score = net.best_action(torch.from_numpy(states), criterion="ucb",
                               kappa=float(lcfg["kappa"]), spread=lcfg["spread"],
                               actions=actions)
    return score.numpy().astype(np.float64).reshape(n, n)


@dataclasses.dataclass(frozen=True)
class Grids:
    """One run's landscapes, computed (:func:`grids`) and saved (:func:`save_grids`): what
    the figure is drawn from, without the network."""

    title: str
    """The figure row's label."""
    config_hash: str
    """The run's config hash (the snapshot file's: a grid file for another run is stale)."""
    goal: np.ndarray
    """(dim,) the scaled goal."""
    episodes: list[int]
    """The snapshots' episodes, one panel each."""
    waypoints: list[np.ndarray]
    """Per snapshot, (h, dim) the scaled waypoints planned on it."""
    grids: list[np.ndarray]
    """Per snapshot, (n, n) float32 :func:`landscape` values (rows = y)."""


def grids(run: RunSnapshots, title: str = "", n: int = GRID) -> Grids:
    """Recompute every snapshot's landscape of ``run`` from its saved weights (what
    :func:`save_grids` stores; seconds). The values are float32 network outputs, so another
    CPU family's kernels may give values a few float32 ulps apart: redraw from the saved
    grids, and recompute only to check them or after new snapshots."""
    return Grids(title or run.method, run.config_hash, np.asarray(run.goal, np.float64),
                 [s.episode for s in run.snapshots],
                 [np.asarray(s.waypoints, np.float64) for s in run.snapshots],
                 [landscape(run, s, n).astype(np.float32) for s in run.snapshots])


def save_grids(path: str | Path, rows: Sequence[Grids]) -> Path:
    """Write the landscapes of ``rows`` (one figure row each) to one ``.npz`` atomically
    (no object arrays), with :data:`GRID` and :data:`LANDSCAPE_ACTIONS` they were made
    with."""
    arrays: dict[str, np.ndarray] = {
        "rows": np.array(len(rows), np.int64), "grid": np.array(GRID, np.int64),
        "actions": np.array(LANDSCAPE_ACTIONS, np.int64)}
    for i, r in enumerate(rows):
        arrays[f"{i}/title"] = np.array(r.title)
        arrays[f"{i}/config_hash"] = np.array(r.config_hash)
        arrays[f"{i}/goal"] = r.goal
        arrays[f"{i}/episodes"] = np.array(r.episodes, np.int64)
        for ep, w, g in zip(r.episodes, r.waypoints, r.grids, strict=True):
            arrays[f"{i}/{ep}/waypoints"] = w
            arrays[f"{i}/{ep}/grid"] = g
    path = Path(path)
    atomic_savez(path, True, **arrays)
    return path


def load_grids(path: str | Path) -> list[Grids]:
    """Read a file written by :func:`save_grids` (pickles disallowed)."""
    z = load_npz(path)
    out = []
    for i in range(int(z["rows"])):
        eps = [int(e) for e in z[f"{i}/episodes"].tolist()]
        out.append(Grids(str(z[f"{i}/title"]), str(z[f"{i}/config_hash"]), z[f"{i}/goal"], eps,
                         [z[f"{i}/{e}/waypoints"] for e in eps],
                         [z[f"{i}/{e}/grid"] for e in eps]))
    return out


def grids_are_current(path: str | Path, runs: Sequence[RunSnapshots]) -> bool:
    """Whether ``path`` holds the landscapes of ``runs`` (same runs, episodes, resolution and
    candidate actions), so that they need no recomputing."""
    path = Path(path)
    if not path.is_file():
        return False
    z = load_npz(path)
    if (int(z["rows"]), int(z["grid"]), int(z["actions"])) != (len(runs), GRID,
                                                               LANDSCAPE_ACTIONS):
        return False
    return all(str(z[f"{i}/config_hash"]) == r.config_hash and
               z[f"{i}/episodes"].tolist() == [s.episode for s in r.snapshots]
               for i, r in enumerate(runs))


def plot(rows: Sequence[Grids]) -> Any:
    """One row per run (method), one panel per snapshot: the saved landscape with the
    waypoints planned on it and the goal (drawn from :class:`Grids` only: no network runs).
    Colour is the landscape relative to its panel's peak (<= 0), on one scale per row, so
    the shape of the objective compares across training even while the value estimate's
    level drifts; each title gives the peak (in the method's own units: advantages for
    ours, Q-values for qnet)."""
    import matplotlib.pyplot as plt

    from ..plotting import rc_context

    cols = max(len(r.grids) for r in rows)
    with rc_context():
        fig, axes = plt.subplots(len(rows), cols, figsize=(3.6 * cols + 1.0, 3.1 * len(rows)),
                                 squeeze=False, sharex=True, sharey=True)
        for row, run in enumerate(rows):
            raw = [np.asarray(g, np.float64) for g in run.grids]
            grids_ = [g - g.max() for g in raw]
            lo, hi = min(float(g.min()) for g in grids_), 0.0
            lo = min(lo, -1e-9)
            im = None
            for col, (episode, w, g) in enumerate(zip(run.episodes, run.waypoints, grids_,
                                                      strict=True)):
                ax = axes[row, col]
                im = ax.imshow(g, origin="lower", extent=(-1, 1, -1, 1), cmap="viridis",
                               vmin=lo, vmax=hi, aspect="auto")
                w = np.asarray(w)
                ax.plot(w[:, 0], w[:, 1], "w--", lw=1)
                ax.scatter(w[:, 0], w[:, 1], c="w", edgecolors="k", s=22, zorder=3,
                           label="planned waypoints")
                ax.scatter([run.goal[0]], [run.goal[1]], marker="*", s=110, c="r",
                           label="goal", zorder=4)
                ax.set_title(f"episode {episode} (peak {raw[col].max():.3g})", fontsize=9)
                if row == len(rows) - 1:
                    ax.set_xlabel("x (scaled)")
                if col == 0:
                    ax.set_ylabel(f"{run.title}\ny (scaled)")
            assert im is not None  # every run has a snapshot (record() refuses none)
            for ax in axes[row, len(run.grids):]:
                ax.set_visible(False)
            fig.colorbar(im, ax=list(axes[row]), label="max_a UCB minus the panel's peak",
                         fraction=0.025, pad=0.02)
        axes[0, 0].legend(fontsize=6, loc="lower left")
        fig.suptitle("UCB landscape at theta = 0 over a full run, with the plan drawn on it",
                     fontsize=10)
    return fig
