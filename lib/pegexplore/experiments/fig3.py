"""Fig. 3 (exploration methods, Sec. V-A) and the design ablations of task A (C9: bhat = b;
C10: more sampled actions): sweeps, tables, the figure."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from ..learner.presets import selected_overrides, selection_path
from ..methods import CONTROLS, METHOD_ORDER
from ..plotting import plot_mean_sem, rc_context
from ..workbook.profiles import Profile, v1_episodes
from ..workbook.session import Workbook
from ..workbook.sweep_spec import SweepSpec
from .common import (
    LITERAL,
    SELECTED,
    _has_selection,
    _relabel,
    best_point,
    best_runs,
    exploration_spec,
    figure_presets,
    has_selected,
    preset_suffix,
    split_preset,
    success_matrix,
    summarise_runs,
    table_presets,
    with_preset,
)


# ---- Fig. 3 ---------------------------------------------------------------------------------
def fig3_specs(wb: Workbook, version: str = "v0") -> list[SweepSpec]:
    """One sweep per (task, method): the method's grid times the profile's seeds, with the
    paper's literal learner; when the profile lists ``fig3`` in ``selected_figures``, also
    one sweep ``fig3-<task>-<method>-selected`` per task of ``selected_tasks`` and method
    with a selected learner configuration (:mod:`pegexplore.learner.presets`; the same grid).

    ``version="v1"``: the same sweeps on the calibrated v1 tasks (``fig3v1-...``;
    ``env_version="v1"``, the profile's ``v1_base`` and ``v1_episodes``); empty when the
    profile's ``v1_figures`` does not list ``fig3``."""
    p = wb.profile
    if version == "v1" and "fig3" not in p.v1_figures:
        return []
    prefix, extra = ("fig3", {}) if version == "v0" else ("fig3v1", v1_fields(p))

    def episodes(task: str) -> int:
        return p.episodes[task] if version == "v0" else v1_episodes(p, task)

    specs = [exploration_spec(wb, f"{prefix}-{task}-{m}",
                              {**extra, "task": task, "method": m, "episodes": episodes(task)},
                              grid=p.grid.get(m, {}))
             for task in p.tasks for m in p.methods]
    if "fig3" in p.selected_figures:
        specs += [exploration_spec(wb, f"{prefix}-{task}-{m}-selected",
                                   {**extra, "task": task, "method": m,
                                    "episodes": episodes(task), "learner_preset": "selected"},
                                   grid=p.grid.get(m, {}))
                  for task in p.tasks if task in p.selected_tasks
                  for m in p.methods if _has_selection(m, version)]
    return specs


def run_fig3(wb: Workbook, version: str = "v0") -> pd.DataFrame:
    """Fig. 3's runs (cached) summarised into ``data/fig3_runs.csv`` (``version="v1"``:
    the calibrated tasks' runs into ``data/fig3_v1_runs.csv``, empty when the profile runs
    none); rows already in that table are kept (adding sweeps runs only those)."""
    specs = fig3_specs(wb, version)
    if not specs:
        return pd.DataFrame()
    name = FIG3_TABLES[version]
    return wb.table(name, specs, summarise_runs(specs), reuse=[name], relabel=_relabel(specs))


FIG3_TABLES = {"v0": "fig3_runs", "v1": "fig3_v1_runs"}
"""Fig. 3's table per task version."""

V0_SELECTION_TABLE = "fig3_v1_v0selection_runs"
"""The v1 runs of a method at the v0 screening's selection, once the v1 screening selected
another configuration (:func:`v0_selection_specs`)."""


def v0_selection_specs(wb: Workbook) -> list[SweepSpec]:
    """The v1 Fig. 3 sweeps at the **v0** screening's selection, kept beside the v1
    selection's: before the v1 screening wrote ``selected_v1.toml``, the v1 selected rows ran
    the v0 selection (its health check on v1 fired the v1 screening, docs/learner-health.md).
    Once the v1 selection differs for a method, its ``fig3v1-<task>-<m>-selected`` sweep runs
    the new configuration and these runs move to ``fig3v1-<task>-<m>-v0selection``: the same
    configs (the v0 overrides set explicitly, the literal preset, so the hashes are those of
    the rows already run), on the screening's task (the health check's) where the profile
    runs selected rows, the same grid and seeds. Empty while v1 reads v0's selection, or
    where no method's selection changed."""
    p = wb.profile
    if ("fig3" not in p.v1_figures or "fig3" not in p.selected_figures
            or selection_path("v1") == selection_path("v0")):
        return []
    task = str(p.screening.get("task", "A"))
    if task not in p.tasks or task not in p.selected_tasks:
        return []
    specs = []
    for m in p.methods:
        v0 = selected_overrides(m, "v0")
        if not _has_selection(m, "v0") or selected_overrides(m, "v1") == v0:
            continue
        fields = {**v1_fields(p), "task": task, "method": m, "episodes": v1_episodes(p, task),
                  **{f"learner.{k}": v for k, v in v0.items()}}
        specs.append(exploration_spec(wb, f"fig3v1-{task}-{m}-v0selection", fields,
                                      grid=p.grid.get(m, {})))
    return specs


def summarise_v0_selection(specs: Sequence[SweepSpec]) -> Any:
    """:func:`~.common.summarise_runs` of the :func:`v0_selection_specs` runs, labelled as
    what they ran: the selected learner (``learner_preset="selected"``) of the v0 screening
    (``selection="v0"``)."""
    summarise = summarise_runs(specs)

    def summary(paths: list[Any]) -> pd.DataFrame:
        return summarise(paths).assign(learner_preset=SELECTED, selection="v0")

    return summary


def v0_selection_reuse(specs: Sequence[SweepSpec]) -> tuple[list[str], Any]:
    """``(reuse, relabel)`` of the :func:`v0_selection_specs` table: its rows already run
    are in the v1 Fig. 3 table or its partial, saved under the ``-selected`` sweeps, and
    relabelled as :func:`summarise_v0_selection` labels them."""
    relabel = _relabel(specs)
    return ([f"{FIG3_TABLES['v1']}.partial", FIG3_TABLES["v1"]],
            lambda rows: relabel(rows).assign(learner_preset=SELECTED, selection="v0"))


def run_fig3_v0_selection(wb: Workbook) -> pd.DataFrame:
    """The :func:`v0_selection_specs` runs summarised into ``data/<V0_SELECTION_TABLE>.csv``
    (empty when there are none); only the runs no table holds are run."""
    specs = v0_selection_specs(wb)
    if not specs:
        return pd.DataFrame()
    reuse, relabel = v0_selection_reuse(specs)
    return wb.table(V0_SELECTION_TABLE, specs, summarise_v0_selection(specs), reuse=reuse,
                    relabel=relabel)


def runs_on_v1(wb: Workbook, fig3: pd.DataFrame, figure: str) -> bool:
    """Whether the profile runs the later ``figure`` (``fig4``, ``design``) on v1 and
    ``fig3``, the v1 Fig. 3 table, has ours' task-A rows (of the ``fig3v1-`` sweeps) to take
    its configuration from."""
    return (figure in wb.profile.v1_figures and "method" in fig3
            and bool(((fig3.method == "ours") & (fig3.task == "A")
                      & fig3.sweep.str.startswith("fig3v1-")).any()))


def v1_fields(profile: Profile) -> dict[str, Any]:
    """The fields every v1 exploration run sets: ``env_version="v1"`` and the profile's
    ``v1_base``."""
    return {"env_version": "v1", **profile.v1_base}


def plot_fig3_v1(runs: pd.DataFrame, v0_selection: pd.DataFrame | None = None) -> Any:
    """Fig. 3 on the calibrated v1 tasks (docs/calibration.md): :func:`plot_fig3` of the v1
    table, titled as such, with the v0 selection's rows (:func:`run_fig3_v0_selection`)
    where there are any."""
    return plot_fig3(runs, version="v1", v0_selection=v0_selection)


def plot_fig3(runs: pd.DataFrame, version: str = "v0",
              v0_selection: pd.DataFrame | None = None) -> Any:
    """Fig. 3: mean cumulative successful episodes vs episode, one standard error shaded,
    for the best configuration of each method, one panel per task. On a task with selected
    configurations (the screening's, :mod:`pegexplore.experiments.screening`) each method is
    drawn at its selection (solid) and, where that differs, at the paper's literal learner
    (lighter, dashed). The learner-free controls
    (:data:`~pegexplore.methods.CONTROLS`) are grey dashed lines, labelled as such.
    ``version`` names the tasks' simulator version in the panel titles. ``v0_selection``
    (v1 only): a method's runs at the v0 screening's selection, once the v1 screening chose
    another (:data:`V0_SELECTION_TABLE`), drawn dotted beside its v1 selection."""
    import matplotlib.pyplot as plt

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
                if method in CONTROLS:  # no learner: no preset to tell apart
                    plot_mean_sem(ax, x, curves, key=method,
                                  label=f"{method}, learner-free control (n={len(sel)})",
                                  alpha=0.1, linewidth=1.2)
                    continue
                tag = " selected" if own else (" literal" if both else "")
                plot_mean_sem(ax, x, curves, key=method, label=f"{method}{tag} (n={len(sel)})")
                if own:
                    lit = best_runs(mine, task, method)
                    lc = np.cumsum(success_matrix(lit), axis=1)
                    plot_mean_sem(ax, np.arange(1, lc.shape[1] + 1), lc, key=method,
                                  label=f"{method} literal (n={len(lit)})", alpha=0.08,
                                  linestyle="--", linewidth=1.0, zorder=1)
                old = _v0_selected(v0_selection, task, method)
                if old is not None:
                    oc = np.cumsum(success_matrix(old), axis=1)
                    plot_mean_sem(ax, np.arange(1, oc.shape[1] + 1), oc, key=method,
                                  label=f"{method} v0 selection (n={len(old)})", alpha=0.08,
                                  linestyle=":", linewidth=1.4, zorder=1)
            ax.set_title(f"Task {task}, {VERSION_LABELS[version]}"
                         + ("\nsolid: selected learner; dashed: literal" if both else ""))
            ax.set_xlabel("episode")
            ax.set_ylabel("cumulative successful episodes")
            ax.legend(loc="upper left", fontsize=7 if both else 8)
        fig.tight_layout()
    return fig


def _v0_selected(v0_selection: pd.DataFrame | None, task: str,
                 method: str) -> pd.DataFrame | None:
    """The best point's runs of ``method`` on ``task`` in the v0 selection's table, or None."""
    if v0_selection is None or not len(v0_selection):
        return None
    if not ((v0_selection.task == task) & (v0_selection.method == method)).any():
        return None
    return best_runs(v0_selection, task, method, SELECTED)


def show_fig3_v1(wb: Workbook, runs_v1: pd.DataFrame,
                 v0_selection: pd.DataFrame | None = None) -> Any:
    """Fig. 3 on v1 drawn from ``runs_v1`` (and the ``v0_selection`` rows, if any), saved as
    ``fig3_ablation_v1`` and returned for display; a profile without v1 runs gets a sentence
    saying so, and nothing is saved."""
    if runs_v1.empty:
        from IPython.display import Markdown

        return Markdown(f"The {wb.profile.name} profile runs no Fig. 3 on v1 yet "
                        "(its `v1_figures` is empty).")
    both = runs_v1 if v0_selection is None or not len(v0_selection) else \
        pd.concat([runs_v1, v0_selection], ignore_index=True)
    return wb.save_figure(plot_fig3_v1(runs_v1, v0_selection), "fig3_ablation_v1",
                          notebook="01_ablation", runs=both)


VERSION_LABELS = {"v0": "v0 tasks", "v1": "v1: calibrated tasks"}
"""How figures name the tasks' simulator versions (docs/calibration.md)."""


def _method_order(methods: Sequence[str]) -> list[str]:
    return [m for m in METHOD_ORDER if m in set(methods)] + sorted(set(methods) - set(METHOD_ORDER))


# ---- design ablations (C9, C10) -------------------------------------------------------------
def design_specs(wb: Workbook, fig3: pd.DataFrame, version: str = "v0") -> list[SweepSpec]:
    """C9 (bhat = b) and C10 (more sampled actions) on task A with ours' best point, per
    learner preset (:func:`~.common.figure_presets`; the selected sweeps end in
    ``-selected``). ``version="v1"``: at ours' best point of ``fig3``, the v1 Fig. 3 table,
    on the v1 tasks (sweep names prefixed :data:`DESIGN_V1_PREFIX`); empty when the profile's
    ``v1_figures`` does not list ``design`` or ``fig3`` has no ours rows on task A."""
    p = wb.profile
    if version == "v1" and not runs_on_v1(wb, fig3, "design"):
        return []
    prefix, extra, episodes = ("", {}, p.episodes["A"]) if version == "v0" else (
        DESIGN_V1_PREFIX, v1_fields(p), v1_episodes(p, "A"))
    specs = []
    for preset in figure_presets(wb, fig3, "design", "A"):
        fields = {**extra, "task": "A", "method": "ours", "episodes": episodes,
                  **best_point(fig3, "A", "ours", preset), "learner_preset": preset}
        sfx = preset_suffix(preset)
        specs.append(exploration_spec(wb, f"{prefix}c9-bhat-same{sfx}",
                                      {**fields, "learner.bhat": "same"}))
        specs += [exploration_spec(wb, f"{prefix}c10-samples-{n}{sfx}",
                                   {**fields, "learner.n_samples": n})
                  for n in p.n_samples_ablation]
    return specs


DESIGN_TABLES = {"v0": "fig3_design", "v1": "fig3_design_v1"}
"""The design ablations' table per task version."""
DESIGN_V1_PREFIX = "designv1-"
"""The sweep-name prefix of the design ablations on the v1 tasks."""


def design_variant(sweep: str) -> tuple[str, str]:
    """``(variant, preset)`` of a design ablation's sweep name (``c9-bhat-same``,
    ``c10-samples-N``; without the v1 prefix and the preset suffix)."""
    return split_preset(sweep.removeprefix(DESIGN_V1_PREFIX))


def run_design_ablations(wb: Workbook, fig3: pd.DataFrame,
                         version: str = "v0") -> pd.DataFrame:
    """C9/C10 runs summarised into ``data/fig3_design.csv`` (empty if the profile skips them;
    ``version="v1"``: ``fig3`` is the v1 Fig. 3 table, into ``data/fig3_design_v1.csv``)."""
    if not wb.profile.design_ablations or "A" not in wb.profile.tasks:
        return pd.DataFrame()
    specs = design_specs(wb, fig3, version)
    if not specs:
        return pd.DataFrame()
    name = DESIGN_TABLES[version]
    # the committed rows of the other preset are reused when their run directories are gone
    return wb.table(name, specs, summarise_runs(specs), reuse=[name], relabel=_relabel(specs))


def design_ablation_table(fig3: pd.DataFrame, design: pd.DataFrame,
                          preset: str | None = None) -> pd.DataFrame:
    """Mean +- s.e. of successful episodes: ours' best point on task A with the ``preset``
    learner vs each of its variants (variant names without the preset suffix). ``None``:
    every preset of the design table, indexed by (learner_preset, variant) when there are
    two."""
    if preset is None:
        presets = table_presets(design) if len(design) else [LITERAL]
        if len(presets) == 1:
            return design_ablation_table(fig3, design, presets[0])
        return pd.concat({p: design_ablation_table(fig3, design, p) for p in presets},
                         names=["learner_preset", "variant"])
    ref = best_runs(fig3, "A", "ours", preset).assign(variant="ours (bhat != b, 100 actions)")
    if len(design):
        names = design["sweep"].map(design_variant)
        mine = design[[pr == preset for _, pr in names]]
        design = mine.assign(variant=[n for n, pr in names if pr == preset])
    parts = [ref] + ([design] if len(design) else [])
    df = pd.concat(parts, ignore_index=True)
    return (df.groupby("variant", sort=False)["successes"]
            .agg(["mean", "sem", "count"]).rename(columns={"count": "seeds"}))
