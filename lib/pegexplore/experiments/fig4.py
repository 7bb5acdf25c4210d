"""Fig. 4 (Sec. V-B): ours' best task-A configuration under corrupted steering, on the v0
tasks and (``v1_figures`` lists ``fig4``) on the calibrated v1 tasks."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pandas as pd

from ..workbook.profiles import v1_episodes
from ..workbook.session import Workbook
from ..workbook.sweep_spec import SweepSpec
from .common import (
    LITERAL,
    _relabel,
    best_configs,
    best_runs,
    exploration_spec,
    figure_presets,
    preset_suffix,
    success_matrix,
    summarise_runs,
    table_presets,
    with_preset,
)
from .fig3 import FIG3_TABLES, VERSION_LABELS, runs_on_v1, v1_fields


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


def fig4_specs(wb: Workbook, fig3: pd.DataFrame, version: str = "v0") -> list[SweepSpec]:
    """Ours' best task-A configuration under each steering perturbation (the undisturbed
    condition is the very same runs as Fig. 3's, shared through the cache), with the paper's
    literal learner; when the profile lists ``fig4`` in ``selected_figures`` and Fig. 3's
    table has ours' selected task-A rows, also one sweep ``fig4-<condition>-selected`` per
    condition at ours' best selected configuration.

    ``version="v1"``: the same at ours' best configuration of ``fig3``, the v1 Fig. 3 table,
    on the v1 tasks (sweeps ``fig4v1-...``; :func:`~.fig3.v1_fields`); empty when the profile's
    ``v1_figures`` does not list ``fig4`` or ``fig3`` has no ours rows on task A."""
    if version == "v1" and not runs_on_v1(wb, fig3, "fig4"):
        return []
    return [s for preset in figure_presets(wb, fig3, "fig4", "A")
            for s in _fig4_preset_specs(wb, fig3, preset, version)]


def _fig4_preset_specs(wb: Workbook, fig3: pd.DataFrame, preset: str,
                       version: str) -> list[SweepSpec]:
    point = json.loads(best_runs(fig3, "A", "ours", preset).iloc[0]["point"])
    p = wb.profile
    prefix, extra, episodes = ("fig4", {}, p.episodes["A"]) if version == "v0" else (
        "fig4v1", v1_fields(p), v1_episodes(p, "A"))
    fields = {**extra, "task": "A", "method": "ours", "episodes": episodes, **point,
              "learner_preset": preset}
    return [exploration_spec(wb, f"{prefix}-{label}{preset_suffix(preset)}",
                             {**fields, **steer})
            for label, steer in fig4_conditions(wb).items()]


FIG4_TABLES = {"v0": "fig4_runs", "v1": "fig4_v1_runs"}
"""Fig. 4's table per task version."""


def run_fig4(wb: Workbook, version: str = "v0") -> pd.DataFrame:
    """Fig. 4's runs summarised into ``data/fig4_runs.csv`` (columns ``condition`` and
    ``learner_preset``); the undisturbed condition's rows come from Fig. 3's table when its
    run directories are not here (the same config hashes: the same runs), and rows already in
    Fig. 4's table are kept (adding the selected sweeps runs only those).

    ``version="v1"``: at the v1 Fig. 3 table's best configuration into
    ``data/fig4_v1_runs.csv``; empty (nothing run) when the profile runs none or the v1 Fig. 3
    table is not written yet."""
    fig3_name, name = FIG3_TABLES[version], FIG4_TABLES[version]
    if version == "v1" and not (wb.paths.data / f"{fig3_name}.csv").is_file():
        return pd.DataFrame()
    fig3 = wb.fig3_runs() if version == "v0" else wb.read_table(fig3_name)
    specs = fig4_specs(wb, fig3, version)
    if not specs:
        return pd.DataFrame()
    return with_condition(wb.table(name, specs, summarise_runs(specs),
                                    reuse=[name, fig3_name], relabel=_relabel(specs)))


def read_fig4(wb: Workbook, version: str = "v0") -> pd.DataFrame:
    """Fig. 4's table (written by 02_steering_robustness) with its ``condition`` column."""
    return with_condition(wb.read_table(FIG4_TABLES[version]))


def with_condition(df: pd.DataFrame) -> pd.DataFrame:
    """Fig. 4's table with its learner preset and ``condition`` (the sweep's steering
    condition, read from its name)."""
    cond = df["sweep"].str.replace(r"^fig4(v1)?-", "", regex=True).str.removesuffix("-selected")
    return with_preset(df).assign(condition=cond)


def fig4_presets(runs: pd.DataFrame) -> list[str]:
    """The learner presets of Fig. 4's table, the selected one first when it is there."""
    return table_presets(runs)


def fig4_summary(runs: pd.DataFrame) -> pd.DataFrame:
    """Mean +- s.e. of successful episodes per steering condition (and learner preset, when
    the table holds more than the literal one)."""
    runs = with_preset(runs)
    keys = ["learner_preset", "condition"] if fig4_presets(runs) != [LITERAL] else ["condition"]
    return (runs.groupby(keys, sort=False)["successes"].agg(["mean", "sem", "count"])
            .rename(columns={"count": "seeds"}))


def best_baseline(fig3: pd.DataFrame, task: str = "A") -> str:
    """The Fig. 3 baseline (qnet or ucb-greedy) with the highest best-configuration mean."""
    best = best_configs(fig3)
    b = best[(best.task == task) & best.method.isin(["qnet", "ucb-greedy"])]
    return str(b.sort_values("mean_successes", ascending=False).iloc[0].method)


def plot_fig4_v1(runs: pd.DataFrame, fig3: pd.DataFrame) -> Any:
    """Fig. 4 on the calibrated v1 tasks (docs/calibration.md): :func:`plot_fig4` of the v1
    tables (Fig. 4's and Fig. 3's), titled as such."""
    return plot_fig4(runs, fig3, version="v1")


def plot_fig4(runs: pd.DataFrame, fig3: pd.DataFrame, version: str = "v0") -> Any:
    """Fig. 4: cumulative successes per steering condition; grey = undisturbed s.e.;
    dotted = the best Fig. 3 baseline's mean. One panel per learner preset of the table
    (selected left, literal right) on one y-scale. ``version="v1"`` names the v1 tasks in
    the panel titles."""
    import matplotlib.pyplot as plt

    from ..plotting import rc_context

    runs = with_preset(runs)
    presets = fig4_presets(runs)
    where = "" if version == "v0" else f" ({VERSION_LABELS[version]})"
    with rc_context():
        fig, axes = plt.subplots(1, len(presets), figsize=(6.4 * len(presets), 4.2),
                                 sharey=True, squeeze=False)
        for ax, preset in zip(axes[0], presets, strict=True):
            _fig4_panel(ax, runs[runs.learner_preset == preset], fig3, where)
            if len(presets) > 1:
                ax.set_title(f"Task A{where}: corrupted steering function ({preset} learner)")
        fig.tight_layout()
    return fig


def show_fig4_v1(wb: Workbook, runs_v1: pd.DataFrame) -> Any:
    """Fig. 4 on v1 drawn from ``runs_v1`` and the v1 Fig. 3 table, saved as
    ``fig4_steering_v1`` and returned for display; a profile without v1 runs of Fig. 4 gets a
    sentence saying so, and nothing is saved."""
    if runs_v1.empty:
        from IPython.display import Markdown

        return Markdown(f"The {wb.profile.name} profile runs no Fig. 4 on v1 yet "
                        "(its `v1_figures` does not list `fig4`, or Fig. 3 on v1 is not "
                        "complete).")
    fig = plot_fig4_v1(runs_v1, wb.read_table(FIG3_TABLES["v1"]))
    return wb.save_figure(fig, "fig4_steering_v1", notebook="02_steering_robustness",
                          runs=runs_v1)


def _fig4_panel(ax: Any, runs: pd.DataFrame, fig3: pd.DataFrame, where: str = "") -> None:
    from ..plotting import plot_reference_band, sequential_colors

    conds = [c for c in runs["condition"].unique() if c != "undisturbed"]
    colors = dict(zip(conds, sequential_colors(len(conds)), strict=True))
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
    ax.set_title(f"Task A{where}: corrupted steering function")
    ax.legend(fontsize=7, ncol=2, loc="upper left")
