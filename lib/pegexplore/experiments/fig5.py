"""Fig. 5 (Sec. V-B): DDPG from scratch vs DDPG from our exploration data (C5-C7) and
behaviour cloning on it (C8): the demonstrations, the sweeps and the table (its curves:
:mod:`.fig5_curves`), per simulator version (v1: also stable-baselines3's SAC from scratch as
a reference line, not in the paper, :mod:`pegexplore.ddpg.sac`)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..ddpg.config import DDPGConfig
from ..ddpg.demos import closest_index
from ..envs import ENV_IDS, env_id
from ..exploration.config import ExplorationConfig
from ..io import load_npz
from ..rundir import read_config, run_hash
from ..workbook.session import Workbook
from ..workbook.sweep_spec import SweepSpec, expand
from .common import (
    LITERAL,
    best_runs,
    figure_presets,
    preset_suffix,
    split_preset,
    success_matrix,
    with_preset,
)
from .fig3 import FIG3_TABLES
from .fig5_curves import SAC

EPISODE_STEPS: int = ExplorationConfig.episode_steps
"""Steps per episode of the exploration runs (their config's default; paper footnote 2)."""


FIG5_TABLES = {"v0": ("fig5_demos", "fig5_runs"), "v1": ("fig5_demos_v1", "fig5_v1_runs")}
"""Fig. 5's tables per task version: (demonstrations, runs)."""


def runs_on(wb: Workbook, version: str) -> bool:
    """Whether the profile runs Fig. 5 on ``version``: always on v0; on v1 when
    ``v1_figures`` lists ``fig5`` and the v1 Fig. 3 table it draws its data from exists."""
    return version == "v0" or ("fig5" in wb.profile.v1_figures and
                               (wb.paths.data / f"{FIG3_TABLES['v1']}.csv").is_file())


def fig5_demos(wb: Workbook, version: str = "v0") -> pd.DataFrame:
    """Per task and learner preset (:func:`~.common.figure_presets`), the exploration run
    used as demonstrations: among the seeds of ours' best configuration, the one closest to
    average (:func:`pegexplore.ddpg.demos.closest_index`, on the cumulative-success curves of
    Fig. 3's table), into ``data/fig5_demos.csv``. ``version="v1"``: the same from the v1
    Fig. 3 table into ``data/fig5_demos_v1.csv``; empty and nothing written when the profile
    does not run Fig. 5 on v1 (:func:`runs_on`)."""
    if not runs_on(wb, version):
        return pd.DataFrame()
    fig3 = wb.read_table(FIG3_TABLES[version])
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
    wb.write_table(FIG5_TABLES[version][0], df)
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
                  preset: str = LITERAL, version: str = "v0") -> dict[str, dict[str, Any]]:
    """Variant label -> DDPGConfig fields for ``task``: DDPG from scratch per noise, DDPG from
    exploration data (``ddpgfd``) and the same with successful episodes removed (C7). With
    the selected ``preset`` only the two that learn from the (selected learner's) data: DDPG
    from scratch does not depend on it. ``version``: the task's simulator version (the
    ``env`` id, ``pegexplore/DoublePeg<task>-<version>``)."""
    p = wb.profile
    d = demo_row(demos, task, preset)
    env = ENV_IDS[task] if version == "v0" else env_id(task, version)
    common = {"env": env, "total_steps": p.ddpg_steps[task],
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


def fig5_specs(wb: Workbook, demos: pd.DataFrame, version: str = "v0") -> list[SweepSpec]:
    """One DDPG sweep per (task, variant, learner preset of the demonstrations) over the
    profile's seeds, plus behaviour cloning on the same exploration data (claim C8, kind
    ``bc``); the selected preset's sweeps end in ``-selected``. ``version="v1"``: the same
    on the v1 tasks from the v1 demonstrations (``fig5v1-...``), plus stable-baselines3's SAC
    from scratch (kind ``sac``, :func:`sac_fields`); empty when ``demos`` is."""
    p = wb.profile
    if demos.empty or not runs_on(wb, version):
        return []
    prefix = "fig5" if version == "v0" else f"fig5{version}"
    specs = []
    for task in p.tasks:
        for preset in with_preset(demos)[lambda d, t=task: d.task == t].learner_preset:
            sfx = preset_suffix(preset)
            variants = fig5_variants(wb, demos, task, preset, version)
            for label, fields in variants.items():
                specs.append(SweepSpec(name=f"{prefix}-{task}-{label.replace(' ', '-', 1)}{sfx}",
                                       kind="ddpg", base=dict(fields), grid={},
                                       seeds=list(p.seeds)))
            fd = variants["ddpgfd"]
            bc = {"env": fd["env"], "demos": fd["demos"], "demo_episodes": fd["demo_episodes"],
                  "gradient_steps": p.bc_steps, "eval_every": max(1, p.bc_steps // 4),
                  "eval_episodes": p.ddpg_eval_episodes}
            specs.append(SweepSpec(name=f"{prefix}-{task}-bc{sfx}", kind="bc", base=bc,
                                   grid={}, seeds=list(p.seeds)))
            if version != "v0" and preset == LITERAL:  # from scratch: one run per seed
                specs.append(SweepSpec(name=f"{prefix}-{task}-{SAC}", kind="sac",
                                       base=sac_fields(wb, demos, task, version), grid={},
                                       seeds=list(p.seeds)))
    return specs


def sac_fields(wb: Workbook, demos: pd.DataFrame, task: str, version: str) -> dict[str, Any]:
    """SACConfig fields of ``task``: DDPG from scratch's env, env steps (or the profile's
    ``sac_steps`` for the task), evaluation and network widths (DDPGConfig's ``hidden`` with
    the profile's ``ddpg_base``); everything else stable-baselines3's defaults."""
    p = wb.profile
    scratch = DDPGConfig(**{**p.ddpg_base, "env": env_id(task, version)})
    steps = p.ddpg_steps[task] + int(demo_row(demos, task).demo_episodes) * EPISODE_STEPS
    return {"env": scratch.env, "total_steps": p.sac_steps.get(task, steps),
            "hidden": list(scratch.hidden), "eval_every": p.ddpg_eval_every,
            "eval_episodes": p.ddpg_eval_episodes}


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


def run_fig5(wb: Workbook, demos: pd.DataFrame, version: str = "v0") -> pd.DataFrame:
    """Fig. 5's DDPG runs summarised into ``data/fig5_runs.csv`` (one row per run with its
    evaluation curve; ``version="v1"``: the v1 runs, SAC's included, into
    ``data/fig5_v1_runs.csv``, empty when there are none: :func:`fig5_specs`)."""
    specs = fig5_specs(wb, demos, version)
    if not specs:
        return pd.DataFrame()
    name = FIG5_TABLES[version][1]
    # the committed rows of the other preset are reused when their run directories are gone;
    # rows of runs that are here are summarised anew (rows of older code lack the env steps)
    return wb.table(name, specs, _summarise_ddpg(specs, demos), reuse=[name],
                    relabel=with_preset, refresh=True)
