"""One exploration run (Sec. IV, Sec. V-A/B/C): its run directory and ``explore`` (its config,
:class:`~pegexplore.exploration.config.ExplorationConfig`).

``run_exploration(cfg, out)`` runs ``cfg.episodes`` episodes of :class:`~pegexplore.
exploration.explorer.Explorer` and, with ``out``, writes the run directory ``out/explore-<hash>/``
(:mod:`pegexplore.rundir`), every file atomically:

- ``config.json``: the resolved config (first);
- ``episodes.csv``: one row per episode: index, random_episode, success, return, length,
  total_steps (run steps so far), contacts (steps in contact), aborted (robot aborts),
  min_goal_distance, the phase counts ``n_<phase>``, waypoints reached/dropped, the plan's
  objective before/after and its evaluations, cum_successes, first_success_step (run steps up
  to the end of the first successful episode; empty before it);
- ``timings.csv``: per episode, wall seconds of simulation, network updates, planning,
  action selection and health probes, and the episode's total. Wall times live here, not in
  episodes.csv, so that episodes.csv and transitions.npz are byte-identical for the same
  config and seed;
- ``transitions.npz``: every step (keys in :data:`pegexplore.exploration.explorer.STEP_KEYS`; the
  visited states are ``obs``/``next_obs``, the raw ones ``raw_state``);
- ``health.csv``: one row of learner-health probes per ``health_every`` episodes
  (:data:`pegexplore.exploration.health.HEALTH_COLUMNS`);
- ``waypoints.npz``: per planned episode, ``episode``, ``waypoints`` (P, h, 3), ``start``,
  ``objective_start``, ``objective``, ``n_evals``, ``status`` (P, h)
  (:data:`pegexplore.exploration.follower.WAYPOINT_STATUS`);
- ``complete.json``: the completion marker (last), with the run's wall time and totals and
  ``first_update_step`` (the run step after which the learner took its first gradient step,
  null if none; :func:`first_update_step` reads it, or recomputes it for runs from before).

A run whose directory is complete is not rerun: :func:`run_exploration` loads it. A run uses
one torch thread (restored afterwards), so its numbers do not depend on the machine's core
count; sweeps parallelise over processes instead.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .. import numerics
from ..config import from_mapping
from ..io import atomic_savez, atomic_write_csv, load_npz
from ..learner.update_start import first_update_step, resolve_update_start
from ..methods import METHODS
from ..rundir import MARKER, is_complete, mark_complete, prepare, run_dir
from .config import ExplorationConfig
from .explorer import STEP_KEYS, TIMERS, EpisodeLog, Explorer
from .health import HEALTH_COLUMNS

__all__ = ["ExplorationConfig", "ExplorationResult", "load_exploration_run",
           "run_exploration", "run_first_update_step", "run_in"]
# ExplorationConfig is defined in :mod:`pegexplore.exploration.config` and kept here for the
# sweep's run kind and the callers that read a run's config with its directory.

KIND = "explore"
"""Run-directory prefix of exploration runs."""

@dataclasses.dataclass
class ExplorationResult:
    """A finished exploration run (in memory, or loaded from its directory)."""

    config: ExplorationConfig
    """The run's config."""
    episodes: list[dict[str, Any]]
    """Rows of episodes.csv."""
    timings: list[dict[str, Any]]
    """Rows of timings.csv."""
    transitions: dict[str, np.ndarray]
    """Arrays of transitions.npz."""
    waypoints: dict[str, np.ndarray]
    """Arrays of waypoints.npz."""
    path: Path | None = None
    """The run directory (``None`` for a run without ``out``)."""
    health: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    """Rows of health.csv (empty for runs from before it existed, or ``health_every=0``)."""

    @property
    def successes(self) -> int:
        """Episodes that ended in the terminal state."""
        return int(sum(bool(r["success"]) for r in self.episodes))

    def frame(self, which: Literal["episodes", "timings"] = "episodes") -> Any:
        """episodes.csv or timings.csv as a pandas DataFrame."""
        import pandas as pd

        return pd.DataFrame(self.episodes if which == "episodes" else self.timings)


def _collect(cfg: ExplorationConfig, logs: list[EpisodeLog], wall: list[float]) -> tuple[
        list[dict[str, Any]], list[dict[str, Any]], dict[str, np.ndarray],
        dict[str, np.ndarray]]:
    episodes, timings = [], []
    successes, first = 0, None
    for log, seconds in zip(logs, wall, strict=True):
        row = dict(log.summary)
        successes += int(row["success"])
        if row["success"] and first is None:
            first = row["total_steps"]
        row["cum_successes"] = successes
        row["first_success_step"] = first
        episodes.append(row)
        timings.append({"episode": row["episode"],
                        **{k: round(log.timing[k], 6) for k in TIMERS},
                        "total_s": round(seconds, 6)})
    transitions = {k: np.concatenate([log.steps[k] for log in logs]) for k in STEP_KEYS}
    planned = [(log.summary["episode"], log.plan, log.waypoint_status)
               for log in logs if log.plan is not None]
    h = cfg.n_waypoints
    waypoints: dict[str, np.ndarray] = {
        "episode": np.array([e for e, _, _ in planned], np.int32),
        "waypoints": np.array([p.waypoints for _, p, _ in planned], np.float64).reshape(-1, h, 3),
        "start": np.array([p.start for _, p, _ in planned], np.float64).reshape(-1, h, 3),
        "objective_start": np.array([p.objective_start for _, p, _ in planned], np.float64),
        "objective": np.array([p.objective for _, p, _ in planned], np.float64),
        "n_evals": np.array([p.n_evals for _, p, _ in planned], np.int32),
        "status": np.array([st for _, _, st in planned], np.int8).reshape(-1, h),
    }
    return episodes, timings, transitions, waypoints


def run_exploration(cfg: ExplorationConfig, out: str | Path | None = None,
                    progress: bool = False) -> ExplorationResult:
    """Run (or, when ``out/explore-<hash>`` is complete, load) one exploration run.

    :param cfg: the run.
    :param out: root folder of run directories; ``None`` keeps everything in memory.
    :param progress: a tqdm bar over episodes on stderr.
    """
    numerics.check()  # a bad PEGEXPLORE_NUMERICS stops in-memory runs too
    path = run_dir(out, KIND, cfg) if out is not None else None
    if path is not None and is_complete(path):
        return load_exploration_run(path)
    if path is not None:
        prepare(path, cfg)
    import torch
    from tqdm import tqdm

    t_run = time.perf_counter()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one thread: numbers independent of the core count (module doc)
    explorer = Explorer(cfg)
    logs: list[EpisodeLog] = []
    wall: list[float] = []
    try:
        for _ in tqdm(range(cfg.episodes), desc=f"explore {cfg.task}/{cfg.method}",
                      unit="ep", disable=not progress, file=sys.stderr):
            t0 = time.perf_counter()
            logs.append(explorer.run_episode())
            wall.append(time.perf_counter() - t0)
    finally:
        explorer.close()
        torch.set_num_threads(threads)
    episodes, timings, transitions, waypoints = _collect(cfg, logs, wall)
    health = explorer.health.rows if explorer.health is not None else []
    result = ExplorationResult(cfg, episodes, timings, transitions, waypoints, path, health)
    if path is not None:
        columns = list(episodes[0])
        atomic_write_csv(path / "episodes.csv", episodes, columns)
        atomic_write_csv(path / "timings.csv", timings, list(timings[0]))
        if explorer.health is not None:
            atomic_write_csv(path / "health.csv", health, HEALTH_COLUMNS)
        atomic_savez(path / "transitions.npz", **transitions)
        atomic_savez(path / "waypoints.npz", **waypoints)
        totals = {k: round(sum(t[k] for t in timings), 3) for k in TIMERS}
        mark_complete(path, wall_s=round(time.perf_counter() - t_run, 3),
                      episodes=cfg.episodes, successes=result.successes,
                      first_success_step=episodes[-1]["first_success_step"],
                      first_update_step=explorer.first_update_step, **totals)
    return result


def run_in(root: str | Path, cfg: ExplorationConfig) -> Path:
    """The sweep's entry point: run ``cfg`` into ``root/explore-<hash>/`` (or find it
    complete) and return that directory."""
    result = run_exploration(cfg, root)
    assert result.path is not None
    return result.path


def load_exploration_run(path: str | Path) -> ExplorationResult:
    """Read a complete run directory back into an :class:`ExplorationResult` (the rows as
    pandas reads the CSV files: booleans as 0/1, empty cells as NaN)."""
    import json

    import pandas as pd

    p = Path(path)
    if not is_complete(p):
        raise FileNotFoundError(f"{p} is not a complete exploration run (no complete.json)")
    cfg = from_mapping(ExplorationConfig, json.loads((p / "config.json").read_text())["config"])
    health = pd.read_csv(p / "health.csv").to_dict("records") \
        if (p / "health.csv").is_file() else []
    return ExplorationResult(cfg, pd.read_csv(p / "episodes.csv").to_dict("records"),
                             pd.read_csv(p / "timings.csv").to_dict("records"),
                             load_npz(p / "transitions.npz"), load_npz(p / "waypoints.npz"), p,
                             health)


def run_first_update_step(path: str | Path) -> int | None:
    """The run step after which the learner of the complete run in ``path`` took its first
    gradient step (``None``: none, or the ``random`` method): ``complete.json``'s
    ``first_update_step``, or, for a run from before it was recorded, recomputed from the
    config and the episode lengths by the learner's own readiness rule
    (:func:`pegexplore.learner.first_update_step`)."""
    import json

    import pandas as pd

    p = Path(path)
    meta = json.loads((p / MARKER).read_text())
    if "first_update_step" in meta:
        step = meta["first_update_step"]
        return None if step is None else int(step)
    cfg = from_mapping(ExplorationConfig, json.loads((p / "config.json").read_text())["config"])
    if METHODS[cfg.method].network is None:
        return None
    rule = resolve_update_start(cfg.learner.update_start, cfg.env_version)
    lengths = pd.read_csv(p / "episodes.csv")["length"].astype(int).tolist()
    return first_update_step(cfg.learner, cfg.seed, lengths, rule)
