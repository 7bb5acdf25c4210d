"""Fig. 5 (Sec. V-B): DDPG from scratch vs DDPG from our exploration data (C5-C7) and
behaviour cloning on it (C8): the demonstrations, the sweeps, the table and its curves."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..ddpg.demos import closest_index
from ..envs import ENV_IDS
from ..exploration.config import ExplorationConfig
from ..io import load_npz
from ..rundir import read_config, run_hash
from ..stats.estimates import wilson_interval
from ..workbook.session import Workbook
from ..workbook.sweep_spec import SweepSpec, expand
from .common import (
    LITERAL,
    best_runs,
    figure_presets,
    preset_suffix,
    split_preset,
    success_matrix,
    table_presets,
    with_preset,
)

EPISODE_STEPS: int = ExplorationConfig.episode_steps
"""Steps per episode of the exploration runs (their config's default; paper footnote 2)."""


def fig5_demos(wb: Workbook) -> pd.DataFrame:
    """Per task and learner preset (:func:`~.common.figure_presets`), the exploration run
    used as demonstrations: among the seeds of ours' best configuration, the one closest to
    average (:func:`pegexplore.ddpg.demos.closest_index`, on the cumulative-success curves of
    Fig. 3's table)."""
    fig3 = wb.fig3_runs()
    rows = []
    for task in wb.profile.tasks:
        for preset in figure_presets(wb, fig3, "fig5", task):
            runs = best_runs(fig3, task, "ours", preset)
            curves = np.cumsum(success_matrix(runs), axis=1)
            i = closest_index(curves)
            row = runs.iloc[i]
            n = wb.profile.demo_episodes[task]
            rows.append({"task": task, "seed": int(row.seed), "hash": row.hash,
                         "run": f"explore-{row.hash}", "demo_episodes": n,
                         "random_episodes": int(row.random_episodes),
                         "successes_in_demo": int(sum(c == "1" for c in row.success[:n])),
                         "mean_successes_of_config": float(runs.successes.mean()),
                         "successes": int(row.successes), "learner_preset": preset})
    df = pd.DataFrame(rows)
    wb.write_table("fig5_demos", df)
    return df


def demo_row(demos: pd.DataFrame, task: str, preset: str = LITERAL) -> pd.Series:
    """The ``fig5_demos`` row of ``task`` and learner ``preset`` (tables written before the
    presets existed hold the literal rows)."""
    d = with_preset(demos)
    sel = d[(d.task == task) & (d.learner_preset == preset)]
    if sel.empty:
        raise KeyError(f"fig5_demos has no row for task {task!r} with the {preset} learner")
    return sel.iloc[0]


def fig5_variants(wb: Workbook, demos: pd.DataFrame, task: str,
                  preset: str = LITERAL) -> dict[str, dict[str, Any]]:
    """Variant label -> DDPGConfig fields for ``task``: DDPG from scratch per noise, DDPG from
    exploration data (``ddpgfd``) and the same with successful episodes removed (C7). With
    the selected ``preset`` only the two that learn from the (selected learner's) data: DDPG
    from scratch does not depend on it."""
    p = wb.profile
    d = demo_row(demos, task, preset)
    common = {"env": ENV_IDS[task], "total_steps": p.ddpg_steps[task],
              "eval_every": p.ddpg_eval_every, "eval_episodes": p.ddpg_eval_episodes,
              **p.ddpg_base}
    # DDPG from scratch also gets the env steps the exploration data cost (Fig. 5's x offset),
    # so that both kinds of curve span the same range of total episodes.
    extra = int(d.demo_episodes) * EPISODE_STEPS
    out = {f"scratch {n}": {**common, "total_steps": p.ddpg_steps[task] + extra, "noise": n}
           for n in p.ddpg_noises} if preset == LITERAL else {}
    fd = {**common, "noise": p.ddpgfd_noise, "demos": [str(wb.paths.runs / d.run)],
          "demo_episodes": int(d.demo_episodes)}
    out["ddpgfd"] = fd
    out["ddpgfd no-success"] = {**fd, "demo_drop_success": True}
    return out


def fig5_specs(wb: Workbook, demos: pd.DataFrame) -> list[SweepSpec]:
    """One DDPG sweep per (task, variant, learner preset of the demonstrations) over the
    profile's seeds, plus behaviour cloning on the same exploration data (claim C8, kind
    ``bc``); the selected preset's sweeps end in ``-selected``."""
    p = wb.profile
    specs = []
    for task in p.tasks:
        for preset in with_preset(demos)[lambda d, t=task: d.task == t].learner_preset:
            sfx = preset_suffix(preset)
            variants = fig5_variants(wb, demos, task, preset)
            for label, fields in variants.items():
                specs.append(SweepSpec(name=f"fig5-{task}-{label.replace(' ', '-', 1)}{sfx}",
                                       kind="ddpg", base=dict(fields), grid={},
                                       seeds=list(p.seeds)))
            fd = variants["ddpgfd"]
            bc = {"env": fd["env"], "demos": fd["demos"], "demo_episodes": fd["demo_episodes"],
                  "gradient_steps": p.bc_steps, "eval_every": max(1, p.bc_steps // 4),
                  "eval_episodes": p.ddpg_eval_episodes}
            specs.append(SweepSpec(name=f"fig5-{task}-bc{sfx}", kind="bc", base=bc, grid={},
                                   seeds=list(p.seeds)))
    return specs


def exploration_steps(run_dirs: Sequence[str | Path], episodes: int) -> int:
    """Env steps of the first ``episodes`` episodes (random ones counted) of each exploration
    run: what the exploration data DDPGfD learns from cost in samples (Fig. 5's env-steps
    offset; its episodes offset is ``episodes``, as :func:`pegexplore.ddpg.demos.load_demos`
    counts them)."""
    total = 0
    for d in run_dirs:
        ep = load_npz(Path(d) / "transitions.npz")["episode"]
        numbers = np.unique(ep)[:episodes or None]  # 0 = all, as load_exploration
        total += int(np.isin(ep, numbers).sum())
    return total


def _summarise_ddpg(specs: Sequence[SweepSpec], demos: pd.DataFrame):
    names, demo_dirs = {}, {}
    for spec in specs:
        for cfg in expand(spec):
            names[cfg.hash()] = spec.name
            # this workbook's directories (the run's config.json holds where it ran)
            demo_dirs[cfg.hash()] = list(spec.base.get("demos", []))

    def summarise(paths: list[Path]) -> pd.DataFrame:
        rows = []
        for p in paths:
            cfg = read_config(p)
            h = run_hash(p)
            name, preset = split_preset(names[h])
            task, variant = name.split("-", 2)[1:]
            variant = variant.replace("-", " ", 1)  # undo fig5_specs' name encoding
            ev = pd.read_csv(p / "eval.csv")
            offset = offset_steps = 0
            if cfg.get("demos"):
                offset = int(demo_row(demos, task, preset).demo_episodes)
                offset_steps = exploration_steps(demo_dirs[h], offset)
            if "gradient_step" in ev:  # behaviour cloning: no training episodes
                ev = ev.assign(episode=0, env_steps=0)
            rows.append({"hash": h, "sweep": names[h], "task": task, "variant": variant,
                         "seed": int(cfg["seed"]), "noise": cfg.get("noise", ""),
                         "offset_episodes": offset,
                         "eval_episode": " ".join(map(str, ev["episode"])),
                         "eval_success": "".join(str(int(s)) for s in ev["success"]),
                         "eval_success_rate": " ".join(f"{r:.3g}" for r in ev["success_rate"]),
                         "final_success_rate": float(ev["success_rate"].iloc[-1]),
                         "env_steps": int(ev["env_steps"].iloc[-1]),
                         "wall_s": json.loads((p / "complete.json").read_text()).get("wall_s"),
                         "eval_env_steps": " ".join(map(str, ev["env_steps"])),
                         "offset_env_steps": offset_steps,
                         # the learner whose exploration data it learns from (none: literal)
                         "learner_preset": preset})
        return pd.DataFrame(rows)

    return summarise


def run_fig5(wb: Workbook, demos: pd.DataFrame) -> pd.DataFrame:
    """Fig. 5's DDPG runs summarised into ``data/fig5_runs.csv`` (one row per run with its
    evaluation curve)."""
    specs = fig5_specs(wb, demos)
    # the committed rows of the other preset are reused when their run directories are gone;
    # rows of runs that are here are summarised anew (rows of older code lack the env steps)
    return wb.table("fig5_runs", specs, _summarise_ddpg(specs, demos), reuse=["fig5_runs"],
                    relabel=with_preset, refresh=True)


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
    comparison range) or env steps."""
    sel = runs[(runs.task == task) & (runs.variant != "bc")]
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
    """Whether a Fig. 5 variant learns from the exploration data (not DDPG from scratch)."""
    return not variant.startswith("scratch")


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
