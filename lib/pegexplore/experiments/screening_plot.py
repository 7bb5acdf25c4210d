"""The screening study's figures (notebook ``06_learner_health``): the health measures over
episodes of the literal and the selected configuration of each method, and every screened
configuration against the selection rule's thresholds (:mod:`.screening`, Sec. IV)."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pandas as pd

from ..methods import PAPER_METHODS
from .screening import (
    DEAD_HEADS_MAX,
    NO_HEALTHY,
    NOVELTY_RATIO_MIN,
    UCB_RANGE_MIN,
    screening_table,
    select_configs,
)

__all__ = ["HEALTH_METHODS", "HEALTH_PLOT_MEASURES", "THRESHOLDS", "plot_learner_health",
           "plot_learner_health_v1", "plot_screening", "plot_screening_v1", "series_matrix"]

HEALTH_PLOT_MEASURES = ("dead_heads", "ucb_range", "ucb_spread", "novelty_ratio", "mean_range",
                        "v_bias")
"""The health measures :func:`plot_learner_health` draws (those the table's series hold)."""
THRESHOLDS = {"dead_heads": DEAD_HEADS_MAX, "ucb_range": UCB_RANGE_MIN,
              "novelty_ratio": NOVELTY_RATIO_MIN}
"""Measure -> the selection rule's threshold."""
HEALTH_METHODS = PAPER_METHODS
"""The methods whose learners the health figure draws (the paper's three)."""


def series_matrix(rows: pd.DataFrame, measure: str) -> tuple[np.ndarray, np.ndarray]:
    """(episodes, values): ``measure`` of the ``health_series`` of each run in ``rows``
    aligned on the episode (1-based: episodes done), shape (runs, episodes); NaN where a
    run has no value."""
    from ..exploration.health import read_series

    per_run = []
    for cell in rows["health_series"]:
        s = read_series(cell)
        if measure in s and len(s["episode"]):
            per_run.append(pd.Series(s[measure], index=s["episode"].astype(int) + 1))
    if not per_run:
        return np.zeros(0), np.zeros((0, 0))
    df = pd.concat(per_run, axis=1).sort_index()
    return df.index.to_numpy(), df.to_numpy(np.float64).T


def _nan_mean_sem(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and s.e. over runs (axis 0) of the finite values; NaN where fewer than 1 / 2."""
    import warnings

    n = np.isfinite(v).sum(axis=0)
    v = np.where(np.isfinite(v), v, np.nan)
    with warnings.catch_warnings():  # all-NaN columns: NaN, as documented
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(v, axis=0)
        sd = np.nanstd(v, axis=0, ddof=1) if v.shape[0] > 1 else np.full(v.shape[1], np.nan)
    return mean, np.where(n > 1, sd / np.sqrt(np.maximum(n, 1)), np.nan)


def _literal_and_selected(runs: pd.DataFrame, selection: pd.DataFrame, method: str
                          ) -> list[tuple[str, pd.DataFrame]]:
    mine = runs[runs.method == method]
    literal = mine[mine["changes"] == 0]
    row = selection[selection.method == method]
    point = row.iloc[0]["point"] if len(row) else None
    label = str(row.iloc[0]["selection"]) if len(row) else ""
    chosen = mine[mine["point"] == point]
    if point is None or (len(literal) and point == literal.iloc[0]["point"]):
        tag = "literal = selection" + (f" ({label})" if label == NO_HEALTHY else "")
        return [(tag, literal)]
    return [("literal", literal), ("selected", chosen)]


def plot_learner_health_v1(runs: pd.DataFrame, selection: pd.DataFrame | None = None) -> Any:
    """:func:`plot_learner_health` of the screening on the v1 tasks, titled as such."""
    return plot_learner_health(runs, selection, version="v1")


def plot_learner_health(runs: pd.DataFrame, selection: pd.DataFrame | None = None,
                        version: str = "v0") -> Any:
    """The health measures over episodes (rows) for ours, qnet and ucb-greedy (columns):
    mean +- s.e. over seeds of the literal configuration (dashed, lighter) and the selected one
    (solid), from the ``health_series`` column of the screening's table only; the selection
    rule's thresholds dotted; ranges and bonuses on a symlog axis, the novelty ratio on a log
    axis. A ``version`` other than v0 is named in a title."""
    import matplotlib.pyplot as plt

    from ..plotting import COLORS, LABELS, rc_context

    runs = runs.copy()
    if "changes" not in runs:
        runs["changes"] = [len(json.loads(p)) if p else 0 for p in runs["point"]]
    selection = select_configs(runs) if selection is None else selection
    methods = [m for m in HEALTH_METHODS if m in set(runs.method)]
    measures = [m for m in HEALTH_PLOT_MEASURES if series_matrix(runs, m)[0].size]
    if not methods or not measures:
        raise ValueError("the table has no health series of ours, qnet or ucb-greedy")
    with rc_context():
        fig, axes = plt.subplots(len(measures), len(methods), squeeze=False, sharex=True,
                                 figsize=(4.2 * len(methods), 2.1 * len(measures)))
        for j, method in enumerate(methods):
            for tag, rows in _literal_and_selected(runs, selection, method):
                dashed = tag == "literal"
                for i, measure in enumerate(measures):
                    ax = axes[i][j]
                    x, v = series_matrix(rows, measure)
                    if not x.size:
                        continue
                    mean, sem = _nan_mean_sem(v)
                    (line,) = ax.plot(x, mean, color=COLORS[method], ls="--" if dashed else "-",
                                      alpha=0.6 if dashed else 1.0,
                                      label=f"{tag} (n={len(rows)})")
                    ax.fill_between(x, mean - sem, mean + sem, color=line.get_color(),
                                    alpha=0.08 if dashed else 0.2, linewidth=0)
            for i, measure in enumerate(measures):
                ax = axes[i][j]
                if measure in THRESHOLDS:
                    ax.axhline(THRESHOLDS[measure], color="k", ls=":", lw=0.8,
                               label="healthy threshold")
                if measure in ("ucb_range", "ucb_spread", "mean_range"):
                    ax.set_yscale("symlog", linthresh=1e-2)
                    ax.set_ylim(bottom=0)  # ranges and bonuses are >= 0
                elif measure == "novelty_ratio":  # > 0 and heavy-tailed: a bonus near 0 on
                    ax.set_yscale("log")  # the close states gives ratios of 1e9
                ax.set_ylabel(measure)
                if i == 0:
                    ax.set_title(LABELS.get(method, method))
                    ax.legend(fontsize=6, loc="best")
            axes[-1][j].set_xlabel("episodes done")
        if version != "v0":
            fig.suptitle(f"Learner health of the screening on the {version} tasks")
        fig.tight_layout()
    return fig


def _config_label(row: pd.Series) -> str:
    point = json.loads(row["point"]) if row["point"] else {}
    return f"{row['method']}: " + "/".join(str(v) for v in point.values())


def plot_screening_v1(runs: pd.DataFrame) -> Any:
    """:func:`plot_screening` of the screening on the v1 tasks, titled as such."""
    return plot_screening(runs, version="v1")


def plot_screening(runs: pd.DataFrame, version: str = "v0") -> Any:
    """Per configuration of the screening: mean +- s.e. successful episodes and the medians
    the selection rule reads (dead heads, UCB range, novelty ratio) with its thresholds;
    filled markers = healthy, hollow = not, a star on each method's selection. A ``version``
    other than v0 is named in the title."""
    import matplotlib.pyplot as plt

    from ..plotting import COLORS, rc_context

    table = screening_table(runs)
    selection = select_configs(runs)
    chosen = set(zip(selection["method"], selection["point"], strict=True))
    panels = [("mean_successes", "successes (mean ± s.e.)"),
              ("dead_heads", "dead heads (median)"), ("ucb_range", "UCB range (median)"),
              ("novelty_ratio", "novelty ratio (median)")]
    x = np.arange(len(table))
    with rc_context():
        fig, axes = plt.subplots(len(panels), 1, sharex=True,
                                 figsize=(max(6.0, 0.45 * len(table) + 2), 2.0 * len(panels)))
        for ax, (col, title) in zip(axes, panels, strict=True):
            for k, row in table.iterrows():
                c = COLORS.get(row["method"], "0.3")
                face = c if bool(row["healthy"]) else "white"
                y = float(row[col])
                if col == "mean_successes" and np.isfinite(row["sem"]):
                    ax.errorbar(x[k], y, yerr=row["sem"], color=c, capsize=2, lw=0.8)
                ax.plot(x[k], y, "o", mec=c, mfc=face, ms=6)
                if (row["method"], row["point"]) in chosen:
                    ax.plot(x[k], y, "*", color="k", ms=9, zorder=3)
            if col in THRESHOLDS:
                ax.axhline(THRESHOLDS[col], color="k", ls=":", lw=0.8)
                ax.annotate(f"threshold {THRESHOLDS[col]:g}", (1.0, THRESHOLDS[col]),
                            xycoords=("axes fraction", "data"), ha="right", va="bottom",
                            fontsize=7)
            if col == "ucb_range":
                ax.set_yscale("symlog", linthresh=1e-2)
                top = float(np.nanmax(table[col])) if table[col].notna().any() else 1.0
                ax.set_ylim(0, max(2.0 * top, 1.0))  # >= 0; room for the top marker
            ax.set_ylabel(title, fontsize=8)
        on = "" if version == "v0" else f" on {version}"
        axes[0].set_title(f"Screening{on}: filled = healthy, hollow = not, star = selection")
        axes[-1].set_xticks(x, [_config_label(r) for _, r in table.iterrows()], rotation=70,
                            ha="right", fontsize=7)
        fig.tight_layout()
    return fig
