"""The robot experiment's figures (Sec. V-C, emulated): the abort sensitivity over seeds
(C11) and one log's visitation, force-torque guard and closest approach (C11, C12); drawn from
the tables and the log only; on the v0 tasks and, as ``*_v1`` figures, on the calibrated v1
tasks (:func:`show_robot_v1`)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from ..envs import geometry as geo
from ..exploration.visits import closest_approach, peg_tips, visitation_histogram
from ..plotting import (
    heatmap_with_landmarks,
    mark_horizontal,
    mark_vertical,
    plot_mean_sem,
    rc_context,
    sequential_colors,
)
from ..workbook.session import Workbook
from .common import LITERAL, SELECTED, success_matrix, table_presets, with_preset
from .robot import (
    ROBOT_STEPS,
    first_success_steps,
    robot_abort_table,
    robot_ft_calibration,
    robot_log,
    robot_summary,
    robot_versions,
    run_robot_abort,
)

VERSION_TITLES = {"v0": "", "v1": ", v1: calibrated tasks"}
"""What the robot figures' titles add per task version (docs/calibration.md)."""


def _hole_width(version: str) -> float:
    """m, the hole width of ``version``'s tasks."""
    return geo.sim_params(version).hole_width


def closest_curves(runs: pd.DataFrame) -> np.ndarray:
    """(runs, episodes) closest approach in mm (``closest_mm`` of the abort table: per
    episode, the farther peg tip's distance to its inserted spot at its nearest,
    :func:`pegexplore.exploration.visits.closest_approach`); NaN past a run's end or for rows
    written before the column existed."""
    rows = [np.array(str(v).split(), dtype=np.float64) if isinstance(v, str) and v.strip()
            else np.zeros(0) for v in runs.get("closest_mm", pd.Series([None] * len(runs)))]
    width = max((len(r) for r in rows), default=0)
    out = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
    return out


def plot_robot_abort_v1(runs: pd.DataFrame) -> Any:
    """:func:`plot_robot_abort` of the v1 tasks' table, titled as such."""
    return plot_robot_abort(runs, version="v1")


def plot_robot_abort(runs: pd.DataFrame, version: str = "v0") -> Any:
    """Per abort threshold: cumulative successful episodes vs episode (mean +- s.e. over
    seeds), the share of seeds with both pegs in by each step, the share of actions the guard
    aborted, and each episode's closest approach (median over seeds, quartile band). With
    both learner presets in the table, the selected learner's runs are solid and the literal
    ones dashed (and hatched in the bars). ``version``: the tasks' simulator version."""
    import matplotlib.pyplot as plt

    runs = with_preset(runs)
    presets = table_presets(runs)
    scales = sorted(runs.abort_scale.unique())
    colors = dict(zip(scales, sequential_colors(len(scales)), strict=True))
    lines = {SELECTED: "-", LITERAL: "--" if len(presets) > 1 else "-"}
    with rc_context():
        # 11.5 in wide: the notebook's width at 100 dpi; one legend below the grid, off data
        fig, axes = plt.subplots(2, 2, figsize=(11.5, 8.6), layout="constrained")
        ax_succ, ax_first, ax_abort, ax_near = axes.ravel()
        width = 0.8 / len(presets)
        for k, preset in enumerate(presets):
            for i, scale in enumerate(scales):
                g = runs[(runs.learner_preset == preset) & (runs.abort_scale == scale)]
                if g.empty:
                    continue
                color, ls = colors[scale], lines[preset]
                label = (f"abort at {g['force_threshold_n'].iloc[0]:g} N"
                         f"{' (calibrated)' if scale == 1.0 else ''}"
                         + (f", {preset}" if len(presets) > 1 else "") + f" (n={len(g)})")
                curves = np.cumsum(success_matrix(g), axis=1)
                plot_mean_sem(ax_succ, np.arange(1, curves.shape[1] + 1), curves,
                              label=label, color=color, linestyle=ls)
                first = np.sort(first_success_steps(g))
                done = np.isfinite(first)
                t = np.concatenate([[0], first[done], [int(g["steps"].max())]])
                share = np.concatenate([[0], np.arange(1, done.sum() + 1),
                                        [done.sum()]]) / len(g)
                ax_first.step(t, share, where="post", color=color, ls=ls, label=label)
                per_seed = g["aborted_actions"].to_numpy(np.float64) / g["steps"].to_numpy()
                ax_abort.bar(i + (k - (len(presets) - 1) / 2) * width, per_seed.mean(),
                             width=width, color=color, hatch="//" if ls == "--" else None,
                             edgecolor="0.3" if ls == "--" else color,
                             yerr=per_seed.std(ddof=1) / np.sqrt(len(g)) if len(g) > 1
                             else None, capsize=3)
                near = closest_curves(g)
                if near.size and np.isfinite(near).any():
                    x = np.arange(1, near.shape[1] + 1)
                    with np.errstate(all="ignore"):
                        q = np.nanpercentile(near, [25, 50, 75], axis=0)
                    ax_near.fill_between(x, q[0], q[2], color=color, alpha=0.15, linewidth=0)
                    ax_near.plot(x, q[1], color=color, ls=ls, label=label)
        ax_succ.set_xlabel("episode")
        ax_succ.set_ylabel("cumulative successful episodes")
        ax_succ.set_title("Successes per abort threshold")
        mark_vertical(ax_first, ROBOT_STEPS, f"{ROBOT_STEPS:,} steps (paper)")
        ax_first.set_xlabel("run step")
        ax_first.set_ylabel("share of seeds with both pegs in")
        ax_first.set_ylim(-0.03, 1.03)
        ax_first.set_title("First success (C11)")
        ax_abort.set_xticks(range(len(scales)), [
            f"{runs[runs.abort_scale == s]['force_threshold_n'].iloc[0]:g} N" for s in scales])
        ax_abort.set_xlabel("abort threshold (force; torque scaled alike)"
                            + ("; hatched: literal learner" if len(presets) > 1 else ""))
        ax_abort.set_ylabel("aborted actions (share, mean ± s.e.)")
        ax_abort.set_title("How often the guard aborts")
        if ax_near.lines:
            ax_near.set_yscale("log")
            width = _hole_width(version) * 1e3
            mark_horizontal(ax_near, width, f"one hole width ({width:g} mm)")
            ax_near.set_xlabel("episode")
            ax_near.set_ylabel("closest approach in the episode (mm)")
            ax_near.set_title("How near each seed comes (median, quartiles)")
        else:
            ax_near.text(0.5, 0.5, "closest approach not in this table\n(rows summarised "
                         "before closest_mm existed)", ha="center", va="center",
                         transform=ax_near.transAxes, fontsize=8, color="0.35")
            ax_near.set_axis_off()
        handles, labels = ax_first.get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncol=min(3, len(labels)))
        fig.suptitle("The emulated robot (simulator at robot scale"
                     f"{VERSION_TITLES[version]}) per abort threshold")
    return fig


def plot_robot_log_v1(wb: Workbook, log: pd.DataFrame, source: str) -> Any:
    """:func:`plot_robot_log` of the v1 tasks' emulated log, titled as such."""
    return plot_robot_log(wb, log, source, version="v1")


def plot_robot_log(wb: Workbook, log: pd.DataFrame, source: str, version: str = "v0") -> Any:
    """Visitation of the peg tips over the box with the holes marked (C12), the peak force
    reading of each step (what the guard acts on) against the thresholds, each abort marked
    by the guard that fired, and each episode's closest approach (the farther peg tip's
    distance to its inserted spot, :func:`pegexplore.exploration.visits.closest_approach`) vs step,
    successes starred (C11). ``version``: the tasks' simulator version (the emulated log's)."""
    import matplotlib.pyplot as plt

    raw = log[["x_m", "y_m", "theta_rad"]].to_numpy(np.float64)
    tips = peg_tips(raw).reshape(-1, 2)
    bounds = ((geo.TASKS["robot"].low[0] - 0.02, geo.TASKS["robot"].high[0] + 0.02),
              (-geo.HOLE_DEPTH - 0.01, geo.TASKS["robot"].high[1]))
    hist = visitation_histogram(tips, bounds, bins=(60, 40))
    label = "EMULATED (simulator at robot scale)" if source == "emulated" else source
    with rc_context():
        # two rows at the notebook's width (11.5 in at 100 dpi), legends beside the data
        fig = plt.figure(figsize=(11.5, 7.2), layout="constrained")
        mosaic = fig.subplot_mosaic([["visits", "guard"], ["near", "near"]],
                                    width_ratios=[1, 1.25], height_ratios=[1.15, 0.85])
        axes = [mosaic["visits"], mosaic["guard"], mosaic["near"]]
        heatmap_with_landmarks(axes[0], hist, bounds, holes=geo.hole_mouths(),
                               outline=geo.object_outline(_hole_width(version)), log=True,
                               label="peg-tip visits")
        axes[0].set_title("Peg-tip visitation")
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
            for fired, marker, color, what in (
                    (ab & (rf >= 1), "v", "#D55E00", "aborted: force guard fired"),
                    (ab & (rf < 1) & (rt >= 1), "^", "#CC79A7", "aborted: torque guard fired")):
                axes[1].scatter(t[fired], np.maximum(rf, rt)[fired], s=12, marker=marker,
                                color=color, label=f"{what} ({int(fired.sum())})", zorder=3)
            axes[1].axhline(1.0, color="k", ls=":", lw=0.8,
                            label=f"abort threshold ({f_th:g} N, {t_th:g} N m)")
            axes[1].set_ylim(bottom=min(0.0, axes[1].get_ylim()[0]))
            axes[1].set_ylabel("peak reading within the step / threshold")
        else:
            axes[1].plot(t, log["force_peak_n"], lw=0.6, color="#0072B2",
                         label="peak force reading within the step (N)")
            axes[1].scatter(t[ab], log["force_peak_n"].to_numpy()[ab], s=8, color="#D55E00",
                            label="aborted action", zorder=3)
            axes[1].axhline(geo.ft_thresholds(version)[0], color="k", ls=":", lw=0.8,
                            label="abort threshold")
            axes[1].set_ylabel("force (N)")
        axes[1].set_xlabel("step")
        axes[1].set_title("Force-torque guard: the peak reading of each step")
        axes[1].legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
        approach = closest_approach(raw, log["episode"].to_numpy())
        ends = log.groupby("episode").size().cumsum()
        won = log.groupby("episode")["success"].any().to_numpy()
        dist_mm = np.array([approach[int(e)] for e in ends.index]) * 1e3
        axes[2].step(ends.to_numpy(), dist_mm, where="pre", color="#0072B2",
                     label="closest approach in the episode")
        axes[2].scatter(ends.to_numpy()[won], dist_mm[won], marker="*", s=60,
                        color="#D55E00", zorder=3, label="successful episode")
        width = _hole_width(version) * 1e3
        axes[2].axhline(width, color="k", ls="--", lw=0.8, label=f"one hole width ({width:g} mm)")
        axes[2].axvline(ROBOT_STEPS, color="k", ls=":", lw=0.8,
                        label=f"{ROBOT_STEPS:,} steps (paper)")
        axes[2].set_yscale("log")
        axes[2].set_xlabel("step (episode end)")
        axes[2].set_ylabel("farther peg tip to its inserted spot (mm)")
        axes[2].set_title("How near each episode comes")
        axes[2].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
        fig.suptitle(f"The robot log: one run, {label}{VERSION_TITLES[version]}")
    return fig


def show_robot_v1(wb: Workbook) -> Any:
    """The robot experiment on the calibrated v1 tasks, for the robot notebook: the guard's
    calibration rule recomputed on ``DoublePegRobot-v1``, the emulated log (its summary and
    ``robot_log_v1``) and the abort sensitivity (its table and ``robot_abort_sensitivity_v1``),
    each displayed; a profile that runs no robot experiment on v1 (:func:`robot_versions`)
    gets a sentence saying so, and nothing is run or saved."""
    from IPython.display import Markdown, display

    from ..workbook import view

    if "v1" not in robot_versions(wb):
        return Markdown(f"The {wb.profile.name} profile runs no robot experiment on v1 (its "
                        "`v1_figures` lacks `robot`, or the v1 Fig. 3 table is not written).")
    display(view.table(robot_ft_calibration(wb, "v1")))
    log, source = robot_log(wb, version="v1")
    display(view.summary(robot_summary(wb, log, source, "v1")))
    display(wb.save_figure(plot_robot_log_v1(wb, log, source), "robot_log_v1",
                           notebook="04_robot_log"))
    abort = run_robot_abort(wb, "v1")
    display(view.table(robot_abort_table(abort)))
    return wb.save_figure(plot_robot_abort_v1(abort), "robot_abort_sensitivity_v1",
                          notebook="04_robot_log", runs=abort)
