"""The UCB landscape over a whole Fig. 3 run (``01_ablation``; Sec. IV's planner objective).

One run of ``ours`` (its selected learner where Fig. 3's table has it, else the literal one)
and one of ``qnet``, each its best task-A configuration at the profile's first seed (fixed, no
seed picking), drawn at three points of training from small saved network states
(:mod:`pegexplore.exploration.landscape`) committed as ``data/landscape_<method>.npz``. A state
is recorded by rerunning that run in memory (deterministic: the rerun's successes are checked
against the table's). The landscapes computed from those weights are saved too
(``data/landscape_grids.npz``), and the figure is drawn from them alone: a redraw runs no
network, so it gives the same figure on any machine.
"""

from __future__ import annotations

import warnings
from typing import Any

import pandas as pd

from ..exploration import landscape
from ..exploration.config import ExplorationConfig
from ..workbook.session import Workbook
from ..workbook.sweep_spec import expand
from .common import LITERAL, SELECTED, best_runs, has_selected
from .fig3 import fig3_specs

LANDSCAPE_METHODS = ("ours", "qnet")
"""The methods drawn, one figure row each."""

LANDSCAPE_GRIDS = "landscape_grids.npz"
"""The landscapes themselves (``data/``), what the figure is drawn from."""


def landscape_config(wb: Workbook, fig3: pd.DataFrame, method: str
                     ) -> tuple[ExplorationConfig, pd.Series]:
    """The config and table row of ``method``'s best task-A configuration (selected learner
    when Fig. 3 has its rows) at the profile's first seed."""
    preset = SELECTED if has_selected(fig3[fig3.method == method], "A") else LITERAL
    runs = best_runs(fig3, "A", method, preset)
    seed = wb.profile.seeds[0]
    mine = runs[runs.seed == seed]
    if mine.empty:
        raise KeyError(f"Fig. 3's table has no task-A run of {method!r} with seed {seed}")
    row = mine.iloc[0]
    for spec in fig3_specs(wb):
        for cfg in expand(spec):
            if cfg.hash() == row.hash:
                assert isinstance(cfg, ExplorationConfig)  # Fig. 3's sweeps are exploration runs
                return cfg, row
    raise KeyError(f"run {row.hash} of Fig. 3's table is not a config of profile "
                   f"{wb.profile.name!r}")


def snapshot_episodes(cfg: ExplorationConfig) -> tuple[int, ...]:
    """The first planned episode, the one at 40% of the run and the last (for the default
    profile's task A: 11, 40, 100)."""
    assert cfg.random_episodes is not None  # resolved in ExplorationConfig.__post_init__
    first, total = cfg.random_episodes + 1, int(cfg.episodes)
    return tuple(sorted({first, max(first, round(0.4 * total)), total}))


def landscape_runs(wb: Workbook, fig3: pd.DataFrame) -> list[landscape.RunSnapshots]:
    """The saved snapshots of each of :data:`LANDSCAPE_METHODS`, recorded (one in-memory rerun
    per method) when ``data/landscape_<method>.npz`` is missing or holds another run."""
    out = []
    for method in LANDSCAPE_METHODS:
        cfg, row = landscape_config(wb, fig3, method)
        path = wb.paths.data / f"landscape_{method}.npz"
        run = landscape.load(path) if path.is_file() else None
        if run is None or run.config_hash != cfg.hash():
            run = landscape.record(cfg, snapshot_episodes(cfg))
            if run.success != str(row.success):
                warnings.warn(f"the rerun of {method} {cfg.hash()} does not reproduce its "
                              "table row's successes (another machine's run?)", stacklevel=2)
            landscape.save(path, run)
        out.append(run)
    return out


def landscape_table(runs: list[landscape.RunSnapshots]) -> pd.DataFrame:
    """Per run: its config hash, learner, seed, snapshot episodes and saved bytes."""
    return pd.DataFrame([{
        "method": r.method, "hash": r.config_hash, "learner": r.config["learner_preset"],
        "seed": r.config["seed"], "episodes": [s.episode for s in r.snapshots],
        "successes": r.success.count("1"), "weights_bytes": r.nbytes()} for r in runs])


def landscape_title(run: landscape.RunSnapshots) -> str:
    """A figure row's label: method, learner and seed."""
    return f"{run.method} ({run.config['learner_preset']}, seed {run.config['seed']})"


def landscape_grids(wb: Workbook, runs: list[landscape.RunSnapshots]) -> list[landscape.Grids]:
    """The landscapes of ``runs`` from ``data/`` (:data:`LANDSCAPE_GRIDS`); computed from the
    saved weights (:func:`pegexplore.exploration.landscape.grids`) and written there only when the
    file is missing or holds other runs."""
    path = wb.paths.data / LANDSCAPE_GRIDS
    if landscape.grids_are_current(path, runs):
        return landscape.load_grids(path)
    rows = [landscape.grids(r, landscape_title(r)) for r in runs]
    landscape.save_grids(path, rows)
    return rows


def plot_ucb_landscape(rows: list[landscape.Grids]) -> Any:
    """The saved landscape of each run (row) at each snapshot (column): :func:`landscape.plot`
    (no network runs)."""
    return landscape.plot(rows)
