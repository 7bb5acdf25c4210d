"""Fig. 5's figure, drawn from ``fig5_runs`` / ``fig5_demos`` only (:mod:`.fig5_curves`);
on v1 from ``fig5_v1_runs`` / ``fig5_demos_v1``, with SAC as a grey reference line."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from ..plotting import COLORS, LABELS, rc_context, style
from .fig3 import VERSION_LABELS
from .fig5 import demo_row
from .fig5_curves import (
    SAC,
    fig5_horizon,
    fig5_presets,
    fig5_view,
    has_env_steps,
    success_curve,
    success_ratio,
)

SAC_LABEL = "SAC (SB3), not in the paper"
"""The legend label of stable-baselines3's SAC from scratch (a reference line, v1 only)."""

LITERAL_FD = "ddpgfd literal"
"""Plot-only variant name: DDPGfD on the literal learner's data, beside the selected one's."""


def _with_literal_fd(runs: pd.DataFrame) -> tuple[pd.DataFrame, str]:
    """Fig. 5's rows to draw and their learner preset: the leading preset's view
    (:func:`.fig5.fig5_view`), plus the literal learner's DDPGfD rows as :data:`LITERAL_FD`
    when the selected view leads."""
    presets = fig5_presets(runs)
    view = fig5_view(runs, presets[0])
    if len(presets) == 1:
        return view, presets[0]
    lit = fig5_view(runs, presets[1])
    lit = lit[lit.variant == "ddpgfd"].assign(variant=LITERAL_FD)
    return pd.concat([view, lit], ignore_index=True), presets[0]


def _fig5_style(variant: str) -> dict[str, Any]:
    if variant.startswith("scratch"):
        noise = variant.split(" ", 1)[1]
        key, _, sigma = noise.rpartition("_")
        return {**style(key, from_scratch=True),
                "label": f"{LABELS[key]} {sigma}, from scratch"}
    if variant == SAC:
        return {"color": "0.6", "linestyle": (0, (8, 3)), "label": SAC_LABEL}
    if variant == LITERAL_FD:
        return {"color": "0.45", "linestyle": "--",
                "label": LABELS["ddpgfd"] + ", literal learner's data"}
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


def plot_fig5_v1(runs: pd.DataFrame, demos: pd.DataFrame) -> Any:
    """Fig. 5 on the calibrated v1 tasks (docs/calibration.md): :func:`plot_fig5` of the v1
    tables, titled as such, with stable-baselines3's SAC from scratch as a grey dashed
    reference line (not in the paper) in every C5 panel and the lower ones."""
    return plot_fig5(runs, demos, version="v1")


def plot_fig5(runs: pd.DataFrame, demos: pd.DataFrame, version: str = "v0") -> Any:
    """Fig. 5, two rows per task. Top: over the episodes every variant covers (the range
    C5-C7 are judged on), one panel per DDPG-from-scratch noise against DDPG from our
    exploration data (charged its exploration episodes), and one for the data with its
    successes removed (C7) with behaviour cloning's final ratio (C8); each curve is the ratio
    of seeds whose policy succeeds with a Wilson 95% band over seeds. Bottom: lighter, the
    episodes beyond that range over the seeds whose runs go on (DDPGfD's successful episodes
    end early, so its runs cover more episodes in the same env steps); and every variant
    against env steps (the exploration data's + training's), where they cover about the same
    range. Drawn from ``fig5_runs`` / ``fig5_demos`` only; a table without per-evaluation env
    steps leaves the env-steps panel with a note. ``version`` names the tasks' simulator
    version in the titles (v0: none, as before the v1 tasks); reference variants (SAC) are
    drawn grey, dashed, without a band, in the C5 panels and below."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    every = runs
    runs, preset = _with_literal_fd(runs)
    tasks = sorted(runs.task.unique())
    with rc_context():
        fig = plt.figure(figsize=(13.0, 5.6 * len(tasks) + 0.6), layout="constrained")
        for sub, task in zip(fig.subfigures(len(tasks), 1, squeeze=False)[:, 0], tasks,
                             strict=True):
            sel = runs[runs.task == task]
            ddpg = sel[sel.variant != "bc"]
            variants = list(dict.fromkeys(ddpg.variant))
            scratch = [v for v in variants if v.startswith("scratch")]
            fds = [v for v in variants
                   if not v.startswith("scratch") and v not in (LITERAL_FD, SAC)]
            lit = [LITERAL_FD] if LITERAL_FD in variants else []
            ref = [SAC] if SAC in variants else []
            seeds = int(ddpg.groupby("variant").size().min())
            h = fig5_horizon(fig5_view(every, preset), task)
            d = demo_row(demos, task, preset)
            ncol = max(1, len(scratch) + (len(fds) > 1))
            gs = sub.add_gridspec(2, 2 * ncol)
            tops = [sub.add_subplot(gs[0, 2 * i:2 * i + 2]) for i in range(ncol)]
            where = "" if version == "v0" else f", {VERSION_LABELS[version]}"
            sub.suptitle(f"Task {task}{where} ({seeds} seeds per variant"
                         + (f"; exploration data of ours' {preset} learner, grey dashed: the "
                            "literal learner's" if lit else "")
                         + ("; grey long dashes: SAC (SB3), not in the paper" if ref else "")
                         + ")", fontsize=11)
            pairs = [(f"C5: vs {_fig5_style(v)['label'].split(', ', 1)[1]}",
                      [*fds[:1], v, *lit, *ref]) for v in scratch]
            if len(fds) > 1:
                pairs.append(("C7: the data without its successes; C8", fds))
            for i, (ax, (title, names)) in enumerate(zip(tops, pairs, strict=False)):
                _fig5_panel(ax, sel, "episodes", 0, h, band_until=h, variants=names,
                            banded=[n for n in names if n not in (LITERAL_FD, SAC)]
                            if i < len(scratch)
                            else names[1:])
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
            # the literal learner's DDPGfD (a reference line) is drawn only if its rows have
            # the env steps too; every other variant needs them
            has = [has_env_steps(r) for _, r in ddpg.iterrows()]
            own = [h for h, v in zip(has, ddpg.variant, strict=True) if v != LITERAL_FD]
            if own and all(own):
                drawn = [v for v in variants if v != LITERAL_FD or all(has)]
                hs = fig5_horizon(fig5_view(every, preset), task, "env_steps")
                ends = max(success_curve(r, "env_steps")[0][-1]
                           for _, r in ddpg[ddpg.variant.isin(drawn)].iterrows())
                _fig5_panel(steps, sel, "env_steps", 0, ends, band_until=hs, banded=fds[:1],
                            variants=drawn)
                fd = ddpg[ddpg.variant == fds[0]] if fds else ddpg.iloc[:0]
                if len(fd):
                    steps.axvline(int(fd.offset_env_steps.iloc[0]), color="0.5", lw=0.8,
                                  ls=(0, (1, 3)), label="end of the exploration data's steps")
                steps.axvline(hs, color="0.5", lw=0.8, ls="--",
                              label="end of the env steps every variant covers")
                steps.set_title("every variant against env steps (samples)" +
                                ("" if LITERAL_FD in drawn or not lit else
                                 "\n(the literal learner's DDPGfD rows predate env steps)"),
                                fontsize=9)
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


def show_fig5_v1(wb: Any, runs_v1: pd.DataFrame, demos_v1: pd.DataFrame) -> Any:
    """Fig. 5 on v1 drawn from ``runs_v1`` and ``demos_v1``, saved as
    ``fig5_policy_learning_v1`` and returned for display; a profile without them gets a
    sentence saying why, and nothing is saved."""
    if runs_v1.empty:
        from IPython.display import Markdown

        why = ("its `v1_figures` does not list `fig5`" if "fig5" not in wb.profile.v1_figures
               else "the v1 Fig. 3 table (`fig3_v1_runs.csv`) is not written yet")
        return Markdown(f"The {wb.profile.name} profile runs no Fig. 5 on v1 ({why}).")
    return wb.save_figure(plot_fig5_v1(runs_v1, demos_v1), "fig5_policy_learning_v1",
                          notebook="03_policy_learning", runs=runs_v1)
