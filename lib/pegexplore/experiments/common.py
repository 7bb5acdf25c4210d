"""What every figure's experiment shares: exploration sweeps built from the profile, the
compact per-run table of exploration runs (one row per run, its per-episode successes as a
string of 0/1), the sweep labels of its rows, and the best configuration of a method."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
import pandas as pd

from ..config import set_dotted
from ..exploration.config import ExplorationConfig
from ..exploration.health import health_summary
from ..exploration.visits import hole_focus
from ..io import load_npz
from ..methods import MethodName
from ..rundir import is_complete, read_config, run_hash
from ..workbook.session import Workbook
from ..workbook.sweep_spec import SweepSpec, expand, flatten_table

LITERAL, SELECTED = "literal", "selected"
"""Values of ``learner_preset`` (:mod:`pegexplore.learner.presets`): the paper's equations, or each
method's configuration selected by the screening study."""


# ---- sweeps ---------------------------------------------------------------------------------
def _point_label(point: Mapping[str, Any]) -> str:
    return json.dumps(dict(sorted(point.items())), sort_keys=True) if point else "{}"


def exploration_spec(wb: Workbook, name: str, fields: Mapping[str, Any],
                     grid: Mapping[str, list[Any]] | None = None,
                     seeds: Sequence[int] | None = None) -> SweepSpec:
    """A sweep of exploration runs: the profile's shared fields, then ``fields`` (dotted keys
    allowed), over ``grid`` and the profile's seeds. The learner is the paper's literal one
    (``learner_preset="literal"``, the committed tables' configs) unless ``fields`` sets
    ``learner_preset="selected"``."""
    base: dict[str, Any] = {}
    for k, v in {"learner_preset": "literal", **wb.profile.base, **fields}.items():
        set_dotted(base, k, v)
    return SweepSpec(name=name, kind="explore", base=base, grid=dict(grid or {}),
                     seeds=list(seeds if seeds is not None else wb.profile.seeds))


def _labels(specs: Sequence[SweepSpec]) -> dict[str, dict[str, str]]:
    """config hash -> {sweep, point, learner_preset} for every run of ``specs``."""
    out: dict[str, dict[str, str]] = {}
    for spec in specs:
        keys = list(spec.grid)
        for cfg in expand(spec):
            flat = flatten_table(cfg.to_dict())
            out[cfg.hash()] = {"sweep": spec.name,
                               "point": _point_label({k: flat[k] for k in keys}),
                               "learner_preset": str(getattr(cfg, "learner_preset", LITERAL))}
    return out


# ---- per-run summary ------------------------------------------------------------------------


def exploration_summary(path: Path) -> dict[str, Any]:
    """One row of a compact table for the exploration run in ``path``."""
    cfg = read_config(path)
    ep = pd.read_csv(path / "episodes.csv")
    tm = pd.read_csv(path / "timings.csv")
    tr = load_npz(path / "transitions.npz")
    success = ep["success"].astype(int).to_numpy()
    first = np.flatnonzero(success)
    explored = tr["episode"] >= int(cfg["random_episodes"])  # all of them for `random`
    return {
        "hash": run_hash(path), "task": cfg["task"], "method": cfg["method"],
        "seed": int(cfg["seed"]), "episodes": len(ep),
        "random_episodes": int(cfg["random_episodes"]),
        "successes": int(success.sum()),
        "first_success_episode": int(first[0]) if first.size else -1,
        "steps": len(tr["episode"]),
        "hole_focus": hole_focus(tr["raw_state"][explored]) if explored.any() else math.nan,
        "contacts": int(ep["contacts"].sum()) if "contacts" in ep else -1,
        "wall_s": round(float(tm["total_s"].sum()), 2),
        "sim_s": round(float(tm["sim_s"].sum()), 2),
        "update_s": round(float(tm["update_s"].sum()), 2),
        "plan_s": round(float(tm["plan_s"].sum()), 2),
        "act_s": round(float(tm["act_s"].sum()), 2),
        "health_s": round(float(tm["health_s"].sum()), 2) if "health_s" in tm else math.nan,
        "success": "".join(map(str, success)),
        **health_summary(pd.read_csv(path / "health.csv") if (path / "health.csv").is_file()
                         else None, int(cfg["random_episodes"])),
    }


def _relabel(specs: Sequence[SweepSpec]) -> Callable[[pd.DataFrame], pd.DataFrame]:
    """Rewrite the ``sweep`` and ``point`` columns of table rows for ``specs``' labels."""
    labels = _labels(specs)

    def relabel(rows: pd.DataFrame) -> pd.DataFrame:
        return rows.assign(**{k: [labels[h][k] for h in rows["hash"]]
                              for k in ("sweep", "point", "learner_preset")})

    return relabel


def summarise_runs(specs: Sequence[SweepSpec]):
    """The summary function of ``specs``' exploration runs: complete run directories -> one
    row each (:func:`exploration_summary`) labelled with its sweep, point and preset."""
    labels = _labels(specs)

    def summarise(paths: list[Path]) -> pd.DataFrame:
        rows = []
        for p in paths:
            if not is_complete(p):
                raise RuntimeError(f"run {p} is not complete")
            row = exploration_summary(p)
            row.update(labels[row["hash"]])
            rows.append(row)
        return pd.DataFrame(rows)

    return summarise


def success_matrix(runs: pd.DataFrame) -> np.ndarray:
    """(runs, episodes) 0/1 array from the ``success`` strings of a table (equal lengths)."""
    strings = [str(s) for s in runs["success"]]
    if len({len(s) for s in strings}) != 1:
        raise ValueError("runs of different lengths cannot be stacked")
    return np.array([[c == "1" for c in s] for s in strings], dtype=np.int8)


def _has_selection(method: str, version: str = "v0") -> bool:
    """Whether ``method``'s selected learner on the ``version`` tasks differs from the literal
    one."""
    # the config checks the name (a ConfigError names the valid ones)
    return ExplorationConfig(method=cast(MethodName, method),
                             env_version=cast(Any, version)).learner_preset == "selected"


def with_preset(runs: pd.DataFrame) -> pd.DataFrame:
    """``runs`` with a ``learner_preset`` column (``literal`` for tables written before the
    selected configurations existed)."""
    if "learner_preset" in runs:
        return runs.assign(learner_preset=runs["learner_preset"].fillna(LITERAL))
    return runs.assign(learner_preset=LITERAL)


def has_selected(runs: pd.DataFrame, task: str | None = None) -> bool:
    """Whether the table holds selected-configuration rows (on ``task``)."""
    r = with_preset(runs)
    sel = r["learner_preset"] == SELECTED
    if task is not None:
        sel &= r["task"] == task
    return bool(sel.any())


def table_presets(runs: pd.DataFrame) -> list[str]:
    """The learner presets of a table's rows, the selected one first when it is there."""
    have = set(with_preset(runs).learner_preset)
    return [p for p in (SELECTED, LITERAL) if p in have]


def best_configs(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (task, method, learner preset) the grid point with the best mean number of
    successful episodes over seeds (Sec. V-A: 'only the set with best performance on
    average'); ties go to the first point in grid order."""
    g = (with_preset(runs).groupby(["task", "method", "learner_preset", "sweep", "point"],
                                   sort=False)
         .agg(mean_successes=("successes", "mean"), sem=("successes", "sem"),
              seeds=("seed", "nunique"), hole_focus=("hole_focus", "mean"),
              wall_s=("wall_s", "mean"))
         .reset_index())
    idx = g.groupby(["task", "method", "learner_preset"], sort=False)["mean_successes"].idxmax()
    return g.loc[idx].reset_index(drop=True)


class BestRuns:
    """:func:`best_runs` over one table, its best configurations computed once (a report asks
    for the same table's best runs a few hundred times). Callers get a copy of the rows."""

    def __init__(self, runs: pd.DataFrame) -> None:
        self.runs = with_preset(runs)
        self.best = best_configs(self.runs)
        self._cache: dict[tuple[str, str, str], pd.DataFrame] = {}

    def __call__(self, task: str, method: str, preset: str = LITERAL) -> pd.DataFrame:
        key = (task, method, preset)
        if key not in self._cache:
            self._cache[key] = self._select(task, method, preset)
        return self._cache[key].copy()

    def preset_of(self, task: str, method: str, preset: str = LITERAL) -> str:
        """The learner preset the runs of ``(task, method, preset)`` come from: ``preset``,
        or the literal one for ``selected`` without selected rows."""
        best = self.best
        mine = best[(best.task == task) & (best.method == method)]
        if preset == SELECTED and not (mine.learner_preset == SELECTED).any():
            return LITERAL
        return preset

    def _select(self, task: str, method: str, preset: str) -> pd.DataFrame:
        runs, best = self.runs, self.best
        preset = self.preset_of(task, method, preset)
        row = best[(best.task == task) & (best.method == method) & (best.learner_preset == preset)]
        if row.empty:
            raise KeyError(f"no runs of method {method!r} on task {task!r}")
        sel = ((runs.task == task) & (runs.method == method) & (runs.learner_preset == preset)
               & (runs.point == row.iloc[0].point))
        return runs[sel].sort_values("seed")


def best_runs(runs: pd.DataFrame, task: str, method: str,
              preset: str = LITERAL) -> pd.DataFrame:
    """The runs (one per seed) of the best configuration of ``method`` on ``task`` with the
    ``preset`` learner. ``selected`` falls back to the literal rows for a method without
    selected rows (no selection, or its selection is the literal configuration). Asking one
    table many times: :class:`BestRuns`."""
    return BestRuns(runs)(task, method, preset)


def best_point(runs: pd.DataFrame, task: str, method: str,
               preset: str = LITERAL) -> dict[str, Any]:
    """The grid values (dotted keys) of the best configuration of ``method`` on ``task`` with
    the ``preset`` learner."""
    return json.loads(best_runs(runs, task, method, preset).iloc[0]["point"])


def figure_presets(wb: Workbook, fig3: pd.DataFrame, figure: str, task: str) -> list[str]:
    """The learner presets a later figure runs at ours' best Fig. 3 configuration on
    ``task``: the literal one, and the selected one too when the profile lists ``figure`` in
    ``selected_figures`` and ``task`` in ``selected_tasks``, ours has a selection and Fig. 3's
    table holds its selected rows on ``task``."""
    p = wb.profile
    run_selected = (figure in p.selected_figures and task in p.selected_tasks
                    and _has_selection("ours")
                    and has_selected(fig3[fig3.method == "ours"], task))
    return [LITERAL, SELECTED] if run_selected else [LITERAL]


def preset_suffix(preset: str) -> str:
    """The sweep-name suffix of a learner preset's runs in a later figure (``-selected``)."""
    return "-selected" if preset == SELECTED else ""


def split_preset(sweep: str) -> tuple[str, str]:
    """``(name without the preset suffix, preset)`` of a later figure's sweep name."""
    if sweep.endswith("-selected"):
        return sweep.removesuffix("-selected"), SELECTED
    return sweep, LITERAL
