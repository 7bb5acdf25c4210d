"""The experiments behind Figs. 3-5 and the robot log, as the notebooks call them.

Each figure has three steps, kept apart (showyourwork): the sweeps it needs (built from the
profile, cached by config hash), a compact per-run table (``data/<name>.csv``) summarising the
run directories, and a plot drawn only from that table. The tables hold one row per run with
its per-episode successes as a string of 0/1, so the committed tables redraw every figure
without any run.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .cli import Command
from .config import Config, require, set_dotted
from .envs import geometry as geo
from .health import health_summary
from .io import load_npz
from .profiles import PROFILE_NAMES
from .rundir import is_complete, read_config
from .sweep import SweepSpec, expand, flatten_table
from .workbook import Workbook

__all__ = [
    "HOLE_RADIUS",
    "ROBOT_STEPS",
    "best_configs",
    "best_runs",
    "design_ablation_table",
    "exploration_summary",
    "fig4_summary",
    "first_success_steps",
    "has_selected",
    "hole_focus",
    "plot_fig3",
    "plot_fig4",
    "plot_robot_abort",
    "robot_abort_table",
    "robot_env_kwargs",
    "robot_ft_calibration",
    "run_design_ablations",
    "run_fig3",
    "run_fig4",
    "run_robot_abort",
    "save_partial_tables",
    "with_preset",
]

LITERAL, SELECTED = "literal", "selected"
"""Values of ``learner_preset`` (:mod:`pegexplore.presets`): the paper's equations, or each
method's configuration selected by the screening study."""

PAPER_METHODS = ("ours", "qnet", "ucb-greedy")
"""The methods Fig. 3 compares; the others are extra lines."""

HOLE_RADIUS = 0.005
"""m: a visited state is 'near the holes' when a peg tip is within this distance of a hole
mouth (claim C12). 5 mm is about one peg width; the holes are 25 mm apart."""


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
def peg_tips(raw_state: np.ndarray) -> np.ndarray:
    """(T, 2, 2): raw (x, y) of both peg tips for raw states (T, 3) of the bar (rigid pegs;
    a dangling peg's tip is within a few mm of this)."""
    x, y, th = raw_state[:, 0], raw_state[:, 1], raw_state[:, 2]
    c, s = np.cos(th), np.sin(th)
    down = -(geo.BAR_THICKNESS / 2 + geo.PEG_LENGTH)
    tips = []
    for px in geo.peg_offsets_x():
        tips.append(np.stack([x + c * px - s * down, y + s * px + c * down], axis=-1))
    return np.stack(tips, axis=1)


def hole_focus(raw_state: np.ndarray, radius: float = HOLE_RADIUS) -> float:
    """Share of visited states with a peg tip within ``radius`` of a hole mouth (claim C12)."""
    if len(raw_state) == 0:
        return math.nan
    tips = peg_tips(np.asarray(raw_state, np.float64))
    mouths = np.asarray(geo.hole_mouths())
    d = np.linalg.norm(tips[:, :, None, :] - mouths[None, None, :, :], axis=-1)
    return float(np.mean(d.min(axis=(1, 2)) <= radius))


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
        "hash": path.name.rsplit("-", 1)[-1], "task": cfg["task"], "method": cfg["method"],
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


def _summarise(specs: Sequence[SweepSpec]):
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


# ---- Fig. 3 ---------------------------------------------------------------------------------
def fig3_specs(wb: Workbook) -> list[SweepSpec]:
    """One sweep per (task, method): the method's grid times the profile's seeds, with the
    paper's literal learner; when the profile lists ``fig3`` in ``selected_figures``, also
    one sweep ``fig3-<task>-<method>-selected`` per task of ``selected_tasks`` and method
    with a selected learner configuration (:mod:`pegexplore.presets`; the same grid)."""
    p = wb.profile
    specs = [exploration_spec(wb, f"fig3-{task}-{m}",
                              {"task": task, "method": m, "episodes": p.episodes[task]},
                              grid=p.grid.get(m, {}))
             for task in p.tasks for m in p.methods]
    if "fig3" in p.selected_figures:
        specs += [exploration_spec(wb, f"fig3-{task}-{m}-selected",
                                   {"task": task, "method": m, "episodes": p.episodes[task],
                                    "learner_preset": "selected"}, grid=p.grid.get(m, {}))
                  for task in p.tasks if task in p.selected_tasks
                  for m in p.methods if _has_selection(m)]
    return specs


def _has_selection(method: str) -> bool:
    """Whether ``method``'s selected learner differs from the literal one."""
    from .runner import ExplorationConfig

    return ExplorationConfig(method=method).learner_preset == "selected"


def run_fig3(wb: Workbook) -> pd.DataFrame:
    """Fig. 3's runs (cached) summarised into ``data/fig3_runs.csv``; rows already in that
    table are kept (adding the selected sweeps runs only those)."""
    specs = fig3_specs(wb)
    return wb.table("fig3_runs", specs, _summarise(specs), reuse=["fig3_runs"],
                    relabel=_relabel(specs))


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


def best_runs(runs: pd.DataFrame, task: str, method: str,
              preset: str = LITERAL) -> pd.DataFrame:
    """The runs (one per seed) of the best configuration of ``method`` on ``task`` with the
    ``preset`` learner. ``selected`` falls back to the literal rows for a method without
    selected rows (no selection, or its selection is the literal configuration)."""
    runs = with_preset(runs)
    best = best_configs(runs)
    mine = best[(best.task == task) & (best.method == method)]
    row = mine[mine.learner_preset == preset]
    if row.empty and preset == SELECTED:
        preset, row = LITERAL, mine[mine.learner_preset == LITERAL]
    if row.empty:
        raise KeyError(f"no runs of method {method!r} on task {task!r}")
    sel = ((runs.task == task) & (runs.method == method) & (runs.learner_preset == preset)
           & (runs.point == row.iloc[0].point))
    return runs[sel].sort_values("seed")


def best_point(runs: pd.DataFrame, task: str, method: str) -> dict[str, Any]:
    """The grid values (dotted keys) of the best literal configuration of ``method`` on
    ``task`` (the later figures run it until they are rerun with the selected ones)."""
    return json.loads(best_runs(runs, task, method).iloc[0]["point"])


def plot_fig3(runs: pd.DataFrame) -> Any:
    """Fig. 3: mean cumulative successful episodes vs episode, one standard error shaded,
    for the best configuration of each method, one panel per task. On a task with selected
    configurations (issue 10) each method is drawn at its selection (solid) and, where that
    differs, at the paper's literal learner (lighter, dashed)."""
    import matplotlib.pyplot as plt

    from .plotting import plot_mean_sem, rc_context

    runs = with_preset(runs)
    tasks = sorted(runs.task.unique())
    with rc_context():
        fig, axes = plt.subplots(1, len(tasks), figsize=(5.2 * len(tasks), 3.8), squeeze=False)
        for ax, task in zip(axes[0], tasks, strict=True):
            mine = runs[runs.task == task]
            both = has_selected(mine)
            for method in _method_order(mine.method.unique()):
                sel = best_runs(mine, task, method, SELECTED if both else LITERAL)
                curves = np.cumsum(success_matrix(sel), axis=1)
                x = np.arange(1, curves.shape[1] + 1)
                own = both and (sel.learner_preset == SELECTED).all()
                tag = " selected" if own else (" literal" if both else "")
                plot_mean_sem(ax, x, curves, key=method, label=f"{method}{tag} (n={len(sel)})")
                if own:
                    lit = best_runs(mine, task, method)
                    lc = np.cumsum(success_matrix(lit), axis=1)
                    plot_mean_sem(ax, np.arange(1, lc.shape[1] + 1), lc, key=method,
                                  label=f"{method} literal (n={len(lit)})", alpha=0.08,
                                  linestyle="--", linewidth=1.0, zorder=1)
            ax.set_title(f"Task {task}" + (" (solid: selected learner; dashed: literal)"
                                           if both else ""))
            ax.set_xlabel("episode")
            ax.set_ylabel("cumulative successful episodes")
            ax.legend(loc="upper left", fontsize=7 if both else 8)
        fig.tight_layout()
    return fig


def _method_order(methods: Sequence[str]) -> list[str]:
    order = ["ours", "qnet", "ucb-greedy", "qnet-greedy", "random"]
    return [m for m in order if m in set(methods)] + sorted(set(methods) - set(order))


# ---- design ablations (C9, C10) -------------------------------------------------------------
def design_specs(wb: Workbook, fig3: pd.DataFrame) -> list[SweepSpec]:
    """C9 (bhat = b) and C10 (more sampled actions) on task A with ours' best point."""
    p = wb.profile
    point = best_point(fig3, "A", "ours")
    fields = {"task": "A", "method": "ours", "episodes": p.episodes["A"], **point}
    specs = [exploration_spec(wb, "c9-bhat-same", {**fields, "learner.bhat": "same"})]
    specs += [exploration_spec(wb, f"c10-samples-{n}", {**fields, "learner.n_samples": n})
              for n in p.n_samples_ablation]
    return specs


def run_design_ablations(wb: Workbook, fig3: pd.DataFrame) -> pd.DataFrame:
    """C9/C10 runs summarised into ``data/fig3_design.csv`` (empty if the profile skips them)."""
    if not wb.profile.design_ablations or "A" not in wb.profile.tasks:
        return pd.DataFrame()
    specs = design_specs(wb, fig3)
    return wb.table("fig3_design", specs, _summarise(specs))


def design_ablation_table(fig3: pd.DataFrame, design: pd.DataFrame) -> pd.DataFrame:
    """Mean +- s.e. of successful episodes: ours' best point on task A vs each variant."""
    ref = best_runs(fig3, "A", "ours").assign(variant="ours (bhat != b, 100 actions)")
    parts = [ref] + ([design.assign(variant=design["sweep"])] if len(design) else [])
    df = pd.concat(parts, ignore_index=True)
    return (df.groupby("variant", sort=False)["successes"]
            .agg(["mean", "sem", "count"]).rename(columns={"count": "seeds"}))


# ---- Fig. 4 ---------------------------------------------------------------------------------
def fig4_conditions(wb: Workbook) -> dict[str, dict[str, Any]]:
    """Condition label -> steering fields: undisturbed, normal-STD, X deg 1D, X deg 3D."""
    out: dict[str, dict[str, Any]] = {"undisturbed": {}}
    for std in wb.profile.steering_noise:
        out[f"normal-{std:g}"] = {"steer_noise_std": std}
    for axes in ("1d", "3d"):
        for deg in wb.profile.steering_rotation:
            out[f"{deg:g} deg {axes.upper()}"] = {"steer_rotation_deg": deg,
                                                  "steer_rotation_axes": axes}
    return out


def fig4_specs(wb: Workbook, fig3: pd.DataFrame) -> list[SweepSpec]:
    """Ours' best task-A configuration under each steering perturbation (the undisturbed
    condition is the very same runs as Fig. 3's, shared through the cache)."""
    point = best_point(fig3, "A", "ours")
    fields = {"task": "A", "method": "ours", "episodes": wb.profile.episodes["A"], **point}
    return [exploration_spec(wb, f"fig4-{label}", {**fields, **extra})
            for label, extra in fig4_conditions(wb).items()]


def run_fig4(wb: Workbook) -> pd.DataFrame:
    """Fig. 4's runs summarised into ``data/fig4_runs.csv`` (column ``condition``); the
    undisturbed condition's rows come from Fig. 3's table when its run directories are not
    here (the same config hashes: the same runs)."""
    fig3 = wb.fig3_runs()
    specs = fig4_specs(wb, fig3)
    return _with_condition(wb.table("fig4_runs", specs, _summarise(specs),
                                    reuse=["fig3_runs"], relabel=_relabel(specs)))


def read_fig4(wb: Workbook) -> pd.DataFrame:
    """Fig. 4's table (written by 02_steering_robustness) with its ``condition`` column."""
    return _with_condition(wb.read_table("fig4_runs"))


def _with_condition(df: pd.DataFrame) -> pd.DataFrame:
    return df.assign(condition=df["sweep"].str.removeprefix("fig4-"))


def fig4_summary(runs: pd.DataFrame) -> pd.DataFrame:
    """Mean +- s.e. of successful episodes per steering condition."""
    return (runs.groupby("condition", sort=False)["successes"].agg(["mean", "sem", "count"])
            .rename(columns={"count": "seeds"}))


def best_baseline(fig3: pd.DataFrame, task: str = "A") -> str:
    """The Fig. 3 baseline (qnet or ucb-greedy) with the highest best-configuration mean."""
    best = best_configs(fig3)
    b = best[(best.task == task) & best.method.isin(["qnet", "ucb-greedy"])]
    return str(b.sort_values("mean_successes", ascending=False).iloc[0].method)


def plot_fig4(runs: pd.DataFrame, fig3: pd.DataFrame) -> Any:
    """Fig. 4: cumulative successes per steering condition; grey = undisturbed s.e.;
    dotted = the best Fig. 3 baseline's mean."""
    import matplotlib.pyplot as plt

    from .plotting import plot_reference_band, rc_context, sequential_colors

    conds = [c for c in runs["condition"].unique() if c != "undisturbed"]
    colors = dict(zip(conds, sequential_colors(len(conds)), strict=True))
    with rc_context():
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        ref = np.cumsum(success_matrix(runs[runs.condition == "undisturbed"]), axis=1)
        x = np.arange(1, ref.shape[1] + 1)
        plot_reference_band(ax, x, ref)
        for c in conds:
            cur = np.cumsum(success_matrix(runs[runs.condition == c]), axis=1)
            ls = "--" if "3D" in c else ("-." if c.startswith("normal") else "-")
            ax.plot(x, cur.mean(axis=0), color=colors[c], linestyle=ls, label=c)
        base = best_baseline(fig3)
        bcur = np.cumsum(success_matrix(best_runs(fig3, "A", base)), axis=1)
        ax.plot(x[: bcur.shape[1]], bcur.mean(axis=0), color="k", linestyle=":",
                label=f"best baseline ({base})")
        ax.plot(x, ref.mean(axis=0), color="0.35", label="undisturbed")
        ax.set_xlabel("episode")
        ax.set_ylabel("cumulative successful episodes")
        ax.set_title("Task A: corrupted steering function")
        ax.legend(fontsize=7, ncol=2, loc="upper left")
        fig.tight_layout()
    return fig


# ---- Fig. 5 ---------------------------------------------------------------------------------
EPISODE_STEPS = 200
"""Steps per episode (paper footnote 2)."""

ENV_IDS = {"A": "pegexplore/DoublePegA-v0", "B": "pegexplore/DoublePegB-v0",
           "robot": "pegexplore/DoublePegRobot-v0"}
"""Task -> gymnasium id."""


def fig5_demos(wb: Workbook) -> pd.DataFrame:
    """Per task, the exploration run used as demonstrations: among the seeds of ours' best
    configuration, the one closest to average (:func:`pegexplore.ddpg.demos.closest_index`,
    on the cumulative-success curves of Fig. 3's table)."""
    from .ddpg.demos import closest_index

    fig3 = wb.fig3_runs()
    rows = []
    for task in wb.profile.tasks:
        runs = best_runs(fig3, task, "ours")
        curves = np.cumsum(success_matrix(runs), axis=1)
        i = closest_index(curves)
        row = runs.iloc[i]
        n = wb.profile.demo_episodes[task]
        rows.append({"task": task, "seed": int(row.seed), "hash": row.hash,
                     "run": f"explore-{row.hash}", "demo_episodes": n,
                     "random_episodes": int(row.random_episodes),
                     "successes_in_demo": int(sum(c == "1" for c in row.success[:n])),
                     "mean_successes_of_config": float(runs.successes.mean()),
                     "successes": int(row.successes)})
    df = pd.DataFrame(rows)
    wb.write_table("fig5_demos", df)
    return df


def fig5_variants(wb: Workbook, demos: pd.DataFrame, task: str) -> dict[str, dict[str, Any]]:
    """Variant label -> DDPGConfig fields for ``task``: DDPG from scratch per noise, DDPG from
    exploration data (``ddpgfd``) and the same with successful episodes removed (C7)."""
    p = wb.profile
    d = demos[demos.task == task].iloc[0]
    common = {"env": ENV_IDS[task], "total_steps": p.ddpg_steps[task],
              "eval_every": p.ddpg_eval_every, "eval_episodes": p.ddpg_eval_episodes,
              **p.ddpg_base}
    # DDPG from scratch also gets the env steps the exploration data cost (Fig. 5's x offset),
    # so that both kinds of curve span the same range of total episodes.
    extra = int(d.demo_episodes) * EPISODE_STEPS
    out = {f"scratch {n}": {**common, "total_steps": p.ddpg_steps[task] + extra, "noise": n}
           for n in p.ddpg_noises}
    fd = {**common, "noise": p.ddpgfd_noise, "demos": [str(wb.paths.runs / d.run)],
          "demo_episodes": int(d.demo_episodes)}
    out["ddpgfd"] = fd
    out["ddpgfd no-success"] = {**fd, "demo_drop_success": True}
    return out


def fig5_specs(wb: Workbook, demos: pd.DataFrame) -> list[SweepSpec]:
    """One DDPG sweep per (task, variant) over the profile's seeds, plus behaviour cloning on
    the same exploration data (claim C8, kind ``bc``)."""
    p = wb.profile
    specs = []
    for task in p.tasks:
        for label, fields in fig5_variants(wb, demos, task).items():
            specs.append(SweepSpec(name=f"fig5-{task}-{label.replace(' ', '-', 1)}", kind="ddpg",
                                   base=dict(fields), grid={}, seeds=list(p.seeds)))
        fd = fig5_variants(wb, demos, task)["ddpgfd"]
        bc = {"env": fd["env"], "demos": fd["demos"], "demo_episodes": fd["demo_episodes"],
              "gradient_steps": p.bc_steps, "eval_every": max(1, p.bc_steps // 4),
              "eval_episodes": p.ddpg_eval_episodes}
        specs.append(SweepSpec(name=f"fig5-{task}-bc", kind="bc", base=bc, grid={},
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
    names = {}
    for spec in specs:
        for cfg in expand(spec):
            names[cfg.hash()] = spec.name

    def summarise(paths: list[Path]) -> pd.DataFrame:
        rows = []
        for p in paths:
            cfg = read_config(p)
            h = p.name.rsplit("-", 1)[-1]
            name = names[h]
            task, variant = name.split("-", 2)[1:]
            variant = variant.replace("-", " ", 1)  # undo fig5_specs' name encoding
            ev = pd.read_csv(p / "eval.csv")
            offset = offset_steps = 0
            if cfg.get("demos"):
                offset = int(demos[demos.task == task].iloc[0].demo_episodes)
                offset_steps = exploration_steps(cfg["demos"], offset)
            if "gradient_step" in ev:  # behaviour cloning: no training episodes
                ev = ev.assign(episode=0, env_steps=0)
            rows.append({"hash": h, "sweep": name, "task": task, "variant": variant,
                         "seed": int(cfg["seed"]), "noise": cfg.get("noise", ""),
                         "offset_episodes": offset,
                         "eval_episode": " ".join(map(str, ev["episode"])),
                         "eval_success": "".join(str(int(s)) for s in ev["success"]),
                         "eval_success_rate": " ".join(f"{r:.3g}" for r in ev["success_rate"]),
                         "final_success_rate": float(ev["success_rate"].iloc[-1]),
                         "env_steps": int(ev["env_steps"].iloc[-1]),
                         "wall_s": json.loads((p / "complete.json").read_text()).get("wall_s"),
                         "eval_env_steps": " ".join(map(str, ev["env_steps"])),
                         "offset_env_steps": offset_steps})
        return pd.DataFrame(rows)

    return summarise


def run_fig5(wb: Workbook, demos: pd.DataFrame) -> pd.DataFrame:
    """Fig. 5's DDPG runs summarised into ``data/fig5_runs.csv`` (one row per run with its
    evaluation curve)."""
    specs = fig5_specs(wb, demos)
    return wb.table("fig5_runs", specs, _summarise_ddpg(specs, demos))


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


def success_auc(run: pd.Series, horizon: int) -> float:
    """Mean of the 0/1 'policy succeeds' step function over episodes [0, horizon) (0 before
    the first evaluation, so DDPGfD pays for its exploration episodes): Fig. 5's 'learns
    faster' as one number per seed."""
    return float(_step_values(*success_curve(run), np.arange(horizon)).mean())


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
    :func:`pegexplore.stats.wilson_interval`)."""
    from .stats import wilson_interval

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


def fig5_summary(runs: pd.DataFrame) -> pd.DataFrame:
    """Per task and variant: seeds, AUC of success (see :func:`success_auc`), final ratio."""
    rows = []
    for task in sorted(runs.task.unique()):
        h = fig5_horizon(runs, task)
        for variant, g in runs[runs.task == task].groupby("variant", sort=False):
            auc = [math.nan if variant == "bc" else success_auc(r, h) for _, r in g.iterrows()]
            rows.append({"task": task, "variant": variant, "seeds": len(g),
                         "auc_mean": float(np.mean(auc)), "auc_sem": float(pd.Series(auc).sem()),
                         "final_success_ratio": float((g.final_success_rate >= 0.5).mean()),
                         "horizon_episodes": h})
    return pd.DataFrame(rows)


def _fig5_style(variant: str) -> dict[str, Any]:
    from .plotting import COLORS, LABELS, style

    if variant.startswith("scratch"):
        noise = variant.split(" ", 1)[1]
        key, _, sigma = noise.rpartition("_")
        return {**style(key, from_scratch=True),
                "label": f"{LABELS[key]} {sigma}, from scratch"}
    if "no-success" in variant:
        return {"color": COLORS["ddpgfd-no-success"], "linestyle": "-.",
                "label": LABELS["ddpgfd-no-success"]}
    return {"color": COLORS["ddpgfd"], "linestyle": "-", "label": LABELS["ddpgfd"]}


def _fig5_panel(ax: Any, sel: pd.DataFrame, view: str, lo: float, hi: float,
                band_until: float | None, light: bool = False,
                variants: Sequence[str] | None = None, banded: Sequence[str] | None = None
                ) -> None:
    """DDPG variants of one task over [lo, hi] (``variants``; default all but ``bc``): the
    ratio over the seeds whose runs reach each point, drawn while at least half of them do,
    and for ``banded`` variants (default all) its band over [lo, ``band_until``] (a range
    every seed covers)."""
    names = [v for v in dict.fromkeys(sel.variant) if v != "bc"] if variants is None \
        else list(variants)
    for variant in names:
        g = sel[sel.variant == variant]
        xs = np.unique(np.concatenate([success_curve(r, view)[0] for _, r in g.iterrows()]))
        ends = [lo, hi] if band_until is None else [lo, hi, min(band_until, hi)]
        grid = np.unique(np.concatenate([ends, xs[(xs >= lo) & (xs <= hi)]]))
        cur = success_ratio(g, grid, view)
        kw = _fig5_style(variant)
        if band_until is not None and (banded is None or variant in banded):
            inside = (cur.x <= band_until).to_numpy()
            ax.fill_between(cur.x[inside], cur.low[inside], cur.high[inside], step="post",
                            color=kw["color"], alpha=0.15, linewidth=0)
        ratio = np.where(cur.seeds >= math.ceil(len(g) / 2), cur.ratio, np.nan)
        ax.step(cur.x, ratio, where="post", alpha=0.55 if light else 1.0,
                lw=1.1 if light else 1.5, **kw)
    ax.set_xlim(lo, hi)
    ax.set_ylim(-0.03, 1.03)
    if light:
        ax.set_facecolor("0.965")


def plot_fig5(runs: pd.DataFrame, demos: pd.DataFrame) -> Any:
    """Fig. 5, two rows per task. Top: over the episodes every variant covers (the range
    C5-C7 are judged on), one panel per DDPG-from-scratch noise against DDPG from our
    exploration data (charged its exploration episodes), and one for the data with its
    successes removed (C7) with behaviour cloning's final ratio (C8); each curve is the ratio
    of seeds whose policy succeeds with a Wilson 95% band over seeds. Bottom: lighter, the
    episodes beyond that range over the seeds whose runs go on (DDPGfD's successful episodes
    end early, so its runs cover more episodes in the same env steps); and every variant
    against env steps (the exploration data's + training's), where they cover about the same
    range. Drawn from ``fig5_runs`` / ``fig5_demos`` only; a table without per-evaluation env
    steps leaves the env-steps panel with a note."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from .plotting import rc_context

    tasks = sorted(runs.task.unique())
    with rc_context():
        fig = plt.figure(figsize=(13.0, 5.6 * len(tasks) + 0.6), layout="constrained")
        for sub, task in zip(fig.subfigures(len(tasks), 1, squeeze=False)[:, 0], tasks,
                             strict=True):
            sel = runs[runs.task == task]
            ddpg = sel[sel.variant != "bc"]
            variants = list(dict.fromkeys(ddpg.variant))
            scratch = [v for v in variants if v.startswith("scratch")]
            fds = [v for v in variants if not v.startswith("scratch")]
            seeds = int(ddpg.groupby("variant").size().min())
            h = fig5_horizon(runs, task)
            d = demos[demos.task == task].iloc[0]
            ncol = max(1, len(scratch) + (len(fds) > 1))
            gs = sub.add_gridspec(2, 2 * ncol)
            tops = [sub.add_subplot(gs[0, 2 * i:2 * i + 2]) for i in range(ncol)]
            sub.suptitle(f"Task {task} ({seeds} seeds per variant)", fontsize=11)
            pairs = [(f"C5: vs {_fig5_style(v)['label'].split(', ', 1)[1]}", [*fds[:1], v])
                     for v in scratch]
            if len(fds) > 1:
                pairs.append(("C7: the data without its successes; C8", fds))
            for i, (ax, (title, names)) in enumerate(zip(tops, pairs, strict=False)):
                _fig5_panel(ax, sel, "episodes", 0, h, band_until=h, variants=names,
                            banded=names if i < len(scratch) else names[1:])
                ax.axvline(int(d.demo_episodes), color="0.5", lw=0.8, ls=":",
                           label="end of the exploration episodes")
                ax.set_title(title, fontsize=9)
                ax.set_xlabel(f"episode (exploration + training), 0-{h}")
                if i == 0:
                    ax.set_ylabel("ratio of successful policies")
                else:
                    ax.tick_params(labelleft=False)
            bc = sel[sel.variant == "bc"]
            if len(bc) and len(tops) > len(scratch):
                tops[-1].axhline(float((bc.final_success_rate >= 0.5).mean()), color="0.2",
                                 lw=1, ls=(0, (1, 2)),
                                 label="behaviour cloning on the data (final, C8)")
            half = max(1, ncol - ncol // 2)
            rest = sub.add_subplot(gs[1, :2 * half - 1])
            steps = sub.add_subplot(gs[1, 2 * half - 1:])
            end = max(success_curve(r)[0][-1] for _, r in ddpg.iterrows())
            if end > h:
                _fig5_panel(rest, sel, "episodes", h, end, band_until=None, light=True)
                rest.set_title(f"beyond episode {h}: the seeds still running", fontsize=9,
                               color="0.35")
                rest.set_xlabel("episode", color="0.35")
                rest.set_ylabel("ratio of successful policies", color="0.35")
                rest.tick_params(colors="0.35")
            else:
                rest.set_axis_off()
            if all(has_env_steps(r) for _, r in ddpg.iterrows()):
                hs = fig5_horizon(runs, task, "env_steps")
                ends = max(success_curve(r, "env_steps")[0][-1] for _, r in ddpg.iterrows())
                _fig5_panel(steps, sel, "env_steps", 0, ends, band_until=hs, banded=fds[:1])
                fd = ddpg[ddpg.variant == fds[0]] if fds else ddpg.iloc[:0]
                if len(fd):
                    steps.axvline(int(fd.offset_env_steps.iloc[0]), color="0.5", lw=0.8,
                                  ls=(0, (1, 3)), label="end of the exploration data's steps")
                steps.axvline(hs, color="0.5", lw=0.8, ls="--",
                              label="end of the env steps every variant covers")
                steps.set_title("every variant against env steps (samples)", fontsize=9)
                steps.set_xlabel("env steps (exploration data + training)")
                steps.ticklabel_format(axis="x", style="sci", scilimits=(3, 3))
                if end > h:  # the panel beyond carries the row's y labels
                    steps.tick_params(labelleft=False)
                else:
                    steps.set_ylabel("ratio of successful policies")
            else:
                steps.text(0.5, 0.5, "env steps per evaluation are not in this table\n"
                           "(fig5_runs.csv predates them: re-summarising the runs\nadds "
                           "eval_env_steps and offset_env_steps)", ha="center", va="center",
                           transform=steps.transAxes, fontsize=8, color="0.35")
                steps.set_xticks([])
                steps.set_yticks([])
                steps.set_title("env steps", fontsize=9, color="0.35")
        handles: list[Any] = []
        labels: list[str] = []
        for ax in fig.axes:
            for hh, ll in zip(*ax.get_legend_handles_labels(), strict=True):
                if ll not in labels:
                    handles.append(hh)
                    labels.append(ll)
        handles.append(Patch(color="0.5", alpha=0.3, linewidth=0))
        labels.append("Wilson 95% interval over seeds (ratio of seeds)")
        fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=7.5,
                   frameon=False)
    return fig


# ---- the robot experiment (Sec. V-C), emulated ------------------------------------------------
ROBOT_STEPS = 1200
"""Claim C11: on the robot both pegs were in "after less than 1200 steps" (Sec. V-C)."""


def robot_ft_calibration(wb: Workbook) -> pd.DataFrame:
    """The force-torque guard's calibration rule recomputed
    (:func:`pegexplore.envs.calibration.calibrate_ft_guard`), written to
    ``data/robot_ft_calibration.json``; raises if the thresholds in :mod:`~.envs.geometry` are
    not the ones it gives. Returns the quantiles, the multiple and the thresholds as a table."""
    from .envs.calibration import calibrate_ft_guard, check_geometry
    from .io import atomic_write_json

    cal = calibrate_ft_guard()
    atomic_write_json(wb.paths.data / "robot_ft_calibration.json", cal)
    check_geometry(cal)
    q = f"{cal['quantile']:g} quantile"
    return pd.DataFrame([
        {"reading": "force (N)", "median peak": cal["force_peak_median_n"],
         q: cal["force_peak_quantile_n"], "max": cal["force_peak_max_n"],
         "multiple": cal["multiple"], "threshold": cal["force_threshold_n"]},
        {"reading": "|torque| (N m)", "median peak": cal["torque_peak_median_nm"],
         q: cal["torque_peak_quantile_nm"], "max": cal["torque_peak_max_nm"],
         "multiple": cal["multiple"], "threshold": cal["torque_threshold_nm"]},
    ]).assign(insertions=f"{cal['successes']}/{cal['episodes']}")


def robot_env_kwargs(scale: float = 1.0) -> dict[str, float]:
    """The emulated robot's sensor model and guard, explicit in every robot run's config (so
    its hash changes with them): the calibrated thresholds of :mod:`~.envs.geometry` times
    ``scale`` and the force-torque filter's time constant."""
    return {"ft_force_threshold": round(geo.FT_FORCE_THRESHOLD * scale, 6),
            "ft_torque_threshold": round(geo.FT_TORQUE_THRESHOLD * scale, 6),
            "ft_filter_tau": geo.FT_FILTER_TAU}


def _robot_fields(wb: Workbook) -> dict[str, Any]:
    fig3 = wb.fig3_runs()
    task = "B" if "B" in wb.profile.tasks else wb.profile.tasks[0]
    point = best_point(fig3, task, "ours")
    return {"task": "robot", "method": "ours", "episodes": wb.profile.robot_episodes,
            "random_episodes": 2, "env_kwargs": robot_env_kwargs(), **point}


def robot_spec(wb: Workbook) -> SweepSpec:
    """The emulated robot run: ours' best task-B configuration on ``DoublePegRobot-v0`` with
    2 random episodes (Sec. V-C), one seed (the first of the profile)."""
    return exploration_spec(wb, "robot-emulated", _robot_fields(wb),
                            seeds=[wb.profile.seeds[0]])


def robot_abort_specs(wb: Workbook) -> list[SweepSpec]:
    """C11's sensitivity to the "manually set threshold" of the force-torque guard (Sec. V-C):
    the emulated robot run over all the profile's seeds, with the abort thresholds scaled by
    each factor of ``robot_abort_scales`` (factor 1 is the calibrated guard and shares its
    config hash with :func:`robot_spec`'s run)."""
    fields = _robot_fields(wb)
    return [exploration_spec(wb, f"robot-abort-x{scale:g}",
                             {**fields, "env_kwargs": robot_env_kwargs(scale)})
            for scale in wb.profile.robot_abort_scales]


def _summarise_robot_abort(specs: Sequence[SweepSpec]):
    base = _summarise(specs)

    def summarise(paths: list[Path]) -> pd.DataFrame:
        extra = []
        for p in paths:
            ep = pd.read_csv(p / "episodes.csv")
            first = ep["first_success_step"].dropna()
            extra.append({"hash": p.name.rsplit("-", 1)[-1],
                          "first_success_step": int(first.iloc[0]) if len(first) else -1,
                          "aborted_actions": int(ep["aborted"].sum())})
        df = base(paths).merge(pd.DataFrame(extra), on="hash")
        scale = df["sweep"].str.removeprefix("robot-abort-x").astype(float)
        return df.assign(abort_scale=scale,
                         force_threshold_n=(scale * geo.FT_FORCE_THRESHOLD).round(6),
                         torque_threshold_nm=(scale * geo.FT_TORQUE_THRESHOLD).round(6))

    return summarise


def run_robot_abort(wb: Workbook) -> pd.DataFrame:
    """The abort-threshold sensitivity runs summarised into ``data/robot_abort_runs.csv``
    (columns ``abort_scale``, ``force_threshold_n``, ``first_success_step`` (-1: none),
    ``aborted_actions``)."""
    specs = robot_abort_specs(wb)
    return wb.table("robot_abort_runs", specs, _summarise_robot_abort(specs))


def first_success_steps(runs: pd.DataFrame) -> np.ndarray:
    """Run steps until the first success per run, ``inf`` for runs without one."""
    steps = runs["first_success_step"].to_numpy(np.float64)
    return np.where(steps < 0, np.inf, steps)


def robot_abort_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per abort threshold: successes, share of seeds with both pegs in within 1200 steps
    (C11), median steps to the first success (NaN when most seeds never succeed) and the
    share of aborted actions."""
    rows = []
    for scale, g in runs.groupby("abort_scale"):
        first = first_success_steps(g)
        med = float(np.median(first))
        rows.append({
            "force threshold (N)": float(g["force_threshold_n"].iloc[0]),
            "torque threshold (N m)": float(g["torque_threshold_nm"].iloc[0])
            if "torque_threshold_nm" in g else round(geo.FT_TORQUE_THRESHOLD * float(scale), 6),
            "seeds": len(g),
            "successful episodes (mean)": float(g["successes"].mean()),
            "s.e.": float(g["successes"].sem()),
            f"share with both pegs in by {ROBOT_STEPS} steps": float(np.mean(first <= ROBOT_STEPS)),
            "median steps to first success": med if math.isfinite(med) else math.nan,
            "aborted actions (share)": float(g["aborted_actions"].sum() / g["steps"].sum()),
        })
    return pd.DataFrame(rows)


def plot_robot_abort(runs: pd.DataFrame) -> Any:
    """Cumulative successful episodes vs episode (mean +- s.e. over seeds), the share of
    seeds with both pegs in by each step (one line per abort threshold), and the share of
    actions the guard aborted per threshold."""
    import matplotlib.pyplot as plt

    from .plotting import plot_mean_sem, rc_context, sequential_colors

    groups = list(runs.groupby("abort_scale"))
    colors = sequential_colors(len(groups))
    with rc_context():
        fig, axes = plt.subplots(1, 3, figsize=(15, 3.8))
        for i, ((scale, g), color) in enumerate(zip(groups, colors, strict=True)):
            label = (f"abort at {g['force_threshold_n'].iloc[0]:g} N"
                     f"{' (calibrated)' if scale == 1.0 else ''} (n={len(g)})")
            curves = np.cumsum(success_matrix(g), axis=1)
            plot_mean_sem(axes[0], np.arange(1, curves.shape[1] + 1), curves, label=label,
                          color=color)
            first = np.sort(first_success_steps(g))
            horizon = int(g["steps"].max())
            t = np.concatenate([[0], first[np.isfinite(first)], [horizon]])
            share = np.concatenate([[0], np.arange(1, np.isfinite(first).sum() + 1),
                                    [np.isfinite(first).sum()]]) / len(g)
            axes[1].step(t, share, where="post", color=color, label=label)
            per_seed = g["aborted_actions"].to_numpy(np.float64) / g["steps"].to_numpy()
            axes[2].bar(i, per_seed.mean(), yerr=per_seed.std(ddof=1) / np.sqrt(len(g))
                        if len(g) > 1 else None, color=color, capsize=3)
        axes[0].set_xlabel("episode")
        axes[0].set_ylabel("cumulative successful episodes")
        axes[0].set_title("Emulated robot: successes per abort threshold")
        axes[0].legend(fontsize=7, loc="upper left")
        axes[1].axvline(ROBOT_STEPS, color="k", ls=":", lw=0.8,
                        label=f"{ROBOT_STEPS} steps (paper)")
        axes[1].set_xlabel("run step")
        axes[1].set_ylabel("share of seeds with both pegs in")
        axes[1].set_ylim(-0.03, 1.03)
        axes[1].set_title("Emulated robot: first success (C11)")
        axes[1].legend(fontsize=7, loc="upper left")
        axes[2].set_xticks(range(len(groups)),
                           [f"{g['force_threshold_n'].iloc[0]:g} N" for _, g in groups])
        axes[2].set_xlabel("abort threshold (force; torque scaled alike)")
        axes[2].set_ylabel("aborted actions (share, mean ± s.e.)")
        axes[2].set_title("Emulated robot: how often the guard aborts")
        fig.tight_layout()
    return fig


def robot_log(wb: Workbook, log_path: str = "") -> tuple[pd.DataFrame, str]:
    """The log to analyse and its source: a real robot's log at ``log_path`` (validated), or
    the emulated one, produced (cached) and written to ``data/robot_log_emulated.csv``."""
    from .robot_log import RobotLogError, from_exploration, load_robot_log, write_robot_log

    if log_path:
        df = load_robot_log(log_path)
        src = "/".join(sorted(df["source"].unique())) if "source" in df else "robot"
        return df, src
    out = wb.paths.data / "robot_log_emulated.csv"
    spec = robot_spec(wb)
    (cfg,) = expand(spec)
    if out.is_file():
        try:
            cached = load_robot_log(out)
        except RobotLogError:  # another schema (an older version): regenerate it
            cached = pd.DataFrame()
        if "config_hash" in cached and set(cached["config_hash"]) == {cfg.hash()}:
            return cached, "emulated"
    (path,) = wb.run([spec])
    df = from_exploration(path).assign(config_hash=cfg.hash())
    write_robot_log(df, out)
    return load_robot_log(out), "emulated"


def robot_summary(wb: Workbook, log: pd.DataFrame, source: str) -> dict[str, Any]:
    """C11 (steps until both pegs are in) and C12 (visits near the holes vs the contour) of a
    robot log, with the abort statistics; written to ``data/robot_log_summary.json``."""
    from .io import atomic_write_json
    from .robot_log import abort_summary, steps_to_success

    raw = log[["x_m", "y_m", "theta_rad"]].to_numpy(np.float64)
    explored = (log["phase"] != "random").to_numpy()
    summary = {
        "source": source, "steps": len(log), "episodes": int(log["episode"].nunique()),
        "successful_episodes": int(log.groupby("episode")["success"].any().sum()),
        "steps_to_success": steps_to_success(log),
        "hole_focus": hole_focus(raw[explored]),
        "hole_focus_random_episodes": hole_focus(raw[~explored]),
        "hole_radius_m": HOLE_RADIUS,
        **{f"abort_{k}": v for k, v in abort_summary(log).items()},
    }
    if "config_hash" in log:
        summary["config_hash"] = str(log["config_hash"].iloc[0])
    atomic_write_json(wb.paths.data / "robot_log_summary.json", summary)
    return summary


def plot_robot_log(wb: Workbook, log: pd.DataFrame, source: str) -> Any:
    """Visitation of the peg tips over the box with the holes marked (C12), the peak force
    reading of each step (what the guard acts on) with the aborts and the threshold, and
    cumulative successes vs step (C11)."""
    import matplotlib.pyplot as plt

    from .plotting import heatmap_with_landmarks, rc_context
    from .robot_log import visitation_histogram

    raw = log[["x_m", "y_m", "theta_rad"]].to_numpy(np.float64)
    tips = peg_tips(raw).reshape(-1, 2)
    bounds = ((geo.TASKS["robot"].low[0] - 0.02, geo.TASKS["robot"].high[0] + 0.02),
              (-geo.HOLE_DEPTH - 0.01, geo.TASKS["robot"].high[1]))
    hist = visitation_histogram(tips, bounds, bins=(60, 40))
    label = "EMULATED (simulator at robot scale)" if source == "emulated" else source
    with rc_context():
        fig, axes = plt.subplots(1, 3, figsize=(15, 3.9))
        heatmap_with_landmarks(axes[0], hist, bounds, holes=geo.hole_mouths(),
                               outline=geo.object_outline(), log=True, label="peg-tip visits")
        axes[0].set_title(f"Peg-tip visitation — {label}")
        t = np.arange(1, len(log) + 1)
        ab = log["aborted"].to_numpy(bool)
        if "force_threshold_n" in log:  # both readings against their thresholds
            f_th = float(log["force_threshold_n"].iloc[0])
            t_th = float(log["torque_threshold_nm"].iloc[0])
            rf = log["force_peak_n"].to_numpy() / f_th
            rt = log["torque_peak_nm"].to_numpy() / t_th
            axes[1].plot(t, rf, lw=0.6, color="#0072B2", label="peak force reading / threshold")
            axes[1].plot(t, rt, lw=0.6, color="#009E73", alpha=0.7,
                         label="peak |torque| reading / threshold")
            axes[1].scatter(t[ab], np.maximum(rf, rt)[ab], s=8, color="#D55E00",
                            label="aborted action", zorder=3)
            axes[1].axhline(1.0, color="k", ls=":", lw=0.8,
                            label=f"abort threshold ({f_th:g} N, {t_th:g} N m)")
            axes[1].set_ylabel("peak reading within the step / threshold")
        else:
            axes[1].plot(t, log["force_peak_n"], lw=0.6, color="#0072B2",
                         label="peak force reading within the step (N)")
            axes[1].scatter(t[ab], log["force_peak_n"].to_numpy()[ab], s=8, color="#D55E00",
                            label="aborted action", zorder=3)
            axes[1].axhline(geo.FT_FORCE_THRESHOLD, color="k", ls=":", lw=0.8,
                            label="abort threshold")
            axes[1].set_ylabel("force (N)")
        axes[1].set_xlabel("step")
        axes[1].set_title(f"Force-torque guard — {label}")
        axes[1].legend(fontsize=7, loc="upper right")
        succ = log.groupby("episode")["success"].any().cumsum()
        ends = log.groupby("episode").size().cumsum()
        axes[2].step(ends.to_numpy(), succ.to_numpy(), where="post", color="#0072B2")
        axes[2].axvline(ROBOT_STEPS, color="k", ls=":", lw=0.8,
                        label=f"{ROBOT_STEPS} steps (paper)")
        axes[2].set_xlabel("step")
        axes[2].set_ylabel("successful episodes")
        axes[2].set_title(f"Successes — {label}")
        axes[2].legend(fontsize=7)
        fig.tight_layout()
    return fig


# ---- the tour ---------------------------------------------------------------------------------
def plot_tasks(wb: Workbook) -> Any:
    """The three tasks rendered at an informative pose each (Fig. 1's two rows + the robot)."""
    import matplotlib.pyplot as plt

    from .envs import make_env
    from .plotting import rc_context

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

    from .config import from_mapping, merge
    from .exploration import Explorer
    from .runner import ExplorationConfig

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
        frames = explorer.env.render()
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

    from .plotting import rc_context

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


# ---- redrawing from the committed tables --------------------------------------------------------
def redraw(wb: Workbook, tour: bool = True) -> dict[str, Any]:
    """Every table-backed figure of ``wb``'s profile whose tables are here, drawn again from
    those tables only (no run): what CI compares with the committed figures. A profile whose
    later notebooks have not run yet (their tables absent) redraws the figures it has.
    ``tour``: also the tour's figures (a short in-memory run, deterministic: seconds), with
    ``tour_rollout`` as the GIF's bytes."""
    from .robot_log import load_robot_log
    from .workbook import gif_bytes

    data = wb.paths.data
    names = ("fig3_runs", "fig4_runs", "fig5_runs", "fig5_demos", "robot_log_emulated",
             "robot_abort_runs")
    have = {name for name in names if (data / f"{name}.csv").is_file()}
    out: dict[str, Any] = {}
    if tour:
        out["tour_tasks"] = plot_tasks(wb)
        run = tour_run(wb)
        out["tour_rollout"] = gif_bytes(run.frames)
        out["tour_ucb"] = plot_ucb_landscape(run)
    if (data / "screening_runs.csv").is_file():
        from . import screening

        runs = wb.read_table("screening_runs")
        out["learner_health"] = screening.plot_learner_health(runs,
                                                              screening.select_configs(runs))
        out["screening"] = screening.plot_screening(runs)
    if "fig3_runs" not in have:
        return out
    fig3 = wb.fig3_runs()
    out["fig3_ablation"] = plot_fig3(fig3)
    if "fig4_runs" in have:
        out["fig4_steering"] = plot_fig4(read_fig4(wb), fig3)
    if {"fig5_runs", "fig5_demos"} <= have:
        out["fig5_policy_learning"] = plot_fig5(wb.read_table("fig5_runs"),
                                                wb.read_table("fig5_demos"))
    if "robot_log_emulated" in have:
        log = load_robot_log(data / "robot_log_emulated.csv")
        out["robot_log"] = plot_robot_log(wb, log, "emulated")
    if "robot_abort_runs" in have:
        out["robot_abort_sensitivity"] = plot_robot_abort(wb.read_table("robot_abort_runs"))
    return out


# ---- carrying finished runs to another machine ----------------------------------------------
def partial_tables(wb: Workbook) -> dict[str, tuple[list[SweepSpec], Callable[..., Any]]]:
    """Table name -> (specs, summarise) of the big sweeps (Figs. 3-5) whose inputs are here."""
    out: dict[str, tuple[list[SweepSpec], Callable[..., Any]]] = {}
    specs = fig3_specs(wb)
    out["fig3_runs"] = (specs, _summarise(specs))
    data = wb.paths.data
    if (data / "fig3_runs.csv").is_file():
        specs = fig4_specs(wb, wb.fig3_runs())
        out["fig4_runs"] = (specs, _summarise(specs))
    if (data / "fig5_demos.csv").is_file():
        demos = wb.read_table("fig5_demos")
        specs = fig5_specs(wb, demos)
        out["fig5_runs"] = (specs, _summarise_ddpg(specs, demos))
    return out


def save_partial_tables(wb: Workbook) -> dict[str, Path]:
    """For each of Figs. 3-5 whose table does not exist yet, save the rows of its finished
    runs into ``data/<table>.partial.csv`` (:meth:`Workbook.save_partial`): committed, they
    let another machine, without this one's ``data/runs/``, run only the rest."""
    out = {}
    for name, (specs, summarise) in partial_tables(wb).items():
        if (wb.paths.data / f"{name}.csv").is_file():
            continue
        path = wb.save_partial(name, specs, summarise)
        if path is not None:
            out[name] = path
    return out


@dataclasses.dataclass(frozen=True)
class PartialConfig(Config):
    """How ``pegexplore partial`` saves finished runs of an unfinished profile."""

    profile: str = "default"
    """Experiment scale: smoke, quick, default or paper."""

    def check(self) -> None:
        require(self.profile in PROFILE_NAMES, "profile", "one of " + ", ".join(PROFILE_NAMES),
                self.profile)


def _save_partial(cfg: PartialConfig, args: Any) -> int:
    wb = Workbook.open(cfg.profile)
    saved = save_partial_tables(wb)
    for name, path in saved.items():
        rows = sum(1 for _ in path.open()) - 1
        print(f"{name}: {rows} finished run(s) saved in {path}")
    if not saved:
        print("nothing to save: every table is complete or no run has finished")
    return 0


COMMAND = Command(
    name="partial",
    help="save the finished runs of Figs. 3-5 whose tables are unfinished into "
    "data/<table>.partial.csv, so that another machine runs only the rest",
    config_cls=PartialConfig,
    run=_save_partial,
)
