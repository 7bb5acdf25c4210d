"""Fig. 5's curves read from its table (``fig5_runs``, one row per run with its evaluation
curve): a run's success step function, its area (Fig. 5's "learns faster" as one number per
seed), the range every variant covers, the ratio of successful policies over seeds, the views
per learner preset and the summary per variant (Sec. V-D)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from ..stats.estimates import wilson_interval
from .common import LITERAL, table_presets, with_preset

SAC = "sac"
"""The variant of stable-baselines3's SAC from scratch (v1 only): a reference line, not in
the paper, drawn but never judged (:data:`REFERENCE_VARIANTS`)."""

REFERENCE_VARIANTS = (SAC,)
"""Variants outside the paper's comparison: left out of the range every variant covers
(:func:`fig5_horizon`) and of the claims."""

FIG5_VIEWS = ("episodes", "env_steps")
"""Fig. 5's two x-axes: episodes (exploration + training; what C5-C7 are judged on) and env
steps (exploration data + training: samples, where DDPGfD's short successful episodes count
for little)."""


def success_curve(run: pd.Series, view: str = "episodes") -> tuple[np.ndarray, np.ndarray]:
    """(x, success) of one DDPG run: x = exploration episodes (DDPGfD's data, Fig. 5's
    offset) + training episodes at each evaluation, or with ``view="env_steps"`` the env
    steps of the exploration data + of training; success = the evaluation succeeded."""
    if view == "episodes":
        x = np.array([int(v) for v in str(run.eval_episode).split()]) + int(run.offset_episodes)
    elif view == "env_steps":
        if not has_env_steps(run):
            raise ValueError("this fig5_runs row has no eval_env_steps (a table written before "
                             "they were recorded: re-summarise the runs)")
        x = np.array([int(v) for v in str(run.eval_env_steps).split()]) + \
            int(run.offset_env_steps)
    else:
        raise ValueError(f"view must be one of {FIG5_VIEWS}, got {view!r}")
    return x, np.array([c == "1" for c in str(run.eval_success)], dtype=np.float64)


def has_env_steps(run: pd.Series) -> bool:
    """Whether a ``fig5_runs`` row records the env steps of each evaluation (tables written
    before they were recorded lack ``eval_env_steps`` and ``offset_env_steps``)."""
    steps = run.get("eval_env_steps")
    return isinstance(steps, str) and bool(steps.strip()) and \
        bool(pd.notna(run.get("offset_env_steps")))


def _step_values(x: np.ndarray, s: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The 0/1 'policy succeeds' step function of evaluations (x, s) at ``grid``: the last
    evaluation at or before each point, 0 before the first."""
    idx = np.searchsorted(x, grid, side="right") - 1
    return np.where(idx >= 0, s[np.clip(idx, 0, None)], 0.0)


def success_auc(run: pd.Series, horizon: int, view: str = "episodes") -> float:
    """Mean of the 0/1 'policy succeeds' step function over episodes [0, horizon) (0 before
    the first evaluation, so DDPGfD pays for its exploration episodes): Fig. 5's 'learns
    faster' as one number per seed. With ``view="env_steps"`` the same over env steps
    [0, horizon) (the integral of the step function / horizon; DDPGfD pays for its
    exploration data's steps): a descriptive view, the claims use episodes."""
    x, s = success_curve(run, view)
    if view == "episodes":
        return float(_step_values(x, s, np.arange(horizon)).mean())
    ends = np.append(x[1:], np.inf)  # evaluation i holds from x[i] to the next one
    covered = np.clip(np.minimum(ends, horizon) - np.clip(x, 0, horizon), 0, None)
    return float((s * covered).sum() / horizon)


def fig5_horizon(runs: pd.DataFrame, task: str, view: str = "episodes") -> int:
    """The common range of every DDPG variant's runs on ``task``, in episodes (C5-C7's
    comparison range) or env steps (the reference variants, :data:`REFERENCE_VARIANTS`,
    left out)."""
    sel = runs[(runs.task == task) & (runs.variant != "bc")
               & ~runs.variant.isin(REFERENCE_VARIANTS)]
    return int(min(success_curve(r, view)[0][-1] for _, r in sel.iterrows()))


def success_ratio(runs: pd.DataFrame, grid: Any, view: str = "episodes",
                  confidence: float = 0.95) -> pd.DataFrame:
    """Fig. 5's curve for one variant at ``grid`` (episodes or env steps): per point, the
    seeds whose run reaches it (``seeds``), the ratio of those whose policy succeeds
    (``ratio``) and its Wilson interval over seeds (``low``, ``high``;
    :func:`pegexplore.stats.estimates.wilson_interval`)."""
    g = np.asarray(grid, dtype=np.float64)
    vals, covered = [], []
    for _, r in runs.iterrows():
        x, s = success_curve(r, view)
        vals.append(_step_values(x, s, g))
        covered.append(g <= x[-1])
    v, c = np.array(vals), np.array(covered)
    n = c.sum(axis=0)
    k = (v * c).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(n > 0, k / np.maximum(n, 1), np.nan)
    low, high = wilson_interval(k, n, confidence)
    return pd.DataFrame({"x": g, "seeds": n, "ratio": ratio, "low": low, "high": high})


def fig5_presets(runs: pd.DataFrame) -> list[str]:
    """The learner presets of Fig. 5's exploration data, the selected one first."""
    return table_presets(runs[runs.variant.map(uses_demos)])


def uses_demos(variant: str) -> bool:
    """Whether a Fig. 5 variant learns from the exploration data (not DDPG or SAC from
    scratch)."""
    return not variant.startswith("scratch") and variant not in REFERENCE_VARIANTS


def fig5_view(runs: pd.DataFrame, preset: str = LITERAL) -> pd.DataFrame:
    """Fig. 5 as one learner's exploration data makes it: DDPG from scratch (the same runs
    for every preset) and the variants that learn from the ``preset`` learner's data."""
    r = with_preset(runs)
    return r[~r.variant.map(uses_demos) | (r.learner_preset == preset)]


def fig5_summary(runs: pd.DataFrame) -> pd.DataFrame:
    """Per task and variant: seeds, AUC of success (see :func:`success_auc`), final ratio.
    With the exploration data of both learner presets, one block per preset (its own
    :func:`fig5_view` and horizon; DDPG from scratch in the first only) with a
    ``learner_preset`` column."""
    presets = fig5_presets(runs)
    if len(presets) > 1:
        parts = [_view_summary(fig5_view(runs, p)).assign(learner_preset=p) for p in presets]
        parts[1:] = [p[p.variant.map(uses_demos)] for p in parts[1:]]
        return pd.concat(parts, ignore_index=True)
    return _view_summary(runs)


def _view_summary(runs: pd.DataFrame) -> pd.DataFrame:
    """Per task and variant; with the env steps in every DDPG row, also the success AUC over
    the env steps every variant covers (``auc_steps_mean``, ``auc_steps_sem``,
    ``horizon_env_steps``)."""
    rows = []
    ddpg = runs[runs.variant != "bc"]
    steps = bool(len(ddpg)) and all(has_env_steps(r) for _, r in ddpg.iterrows())
    for task in sorted(runs.task.unique()):
        h = fig5_horizon(runs, task)
        hs = fig5_horizon(runs, task, "env_steps") if steps else 0
        for variant, g in runs[runs.task == task].groupby("variant", sort=False):
            auc = [math.nan if variant == "bc" else success_auc(r, h) for _, r in g.iterrows()]
            row = {"task": task, "variant": variant, "seeds": len(g),
                   "auc_mean": float(np.mean(auc)), "auc_sem": float(pd.Series(auc).sem()),
                   "final_success_ratio": float((g.final_success_rate >= 0.5).mean()),
                   "horizon_episodes": h}
            if steps:
                auc = [math.nan if variant == "bc" else success_auc(r, hs, "env_steps")
                       for _, r in g.iterrows()]
                row |= {"auc_steps_mean": float(np.mean(auc)),
                        "auc_steps_sem": float(pd.Series(auc).sem()), "horizon_env_steps": hs}
            rows.append(row)
    return pd.DataFrame(rows)
