"""Fig. 3's claims (C1, C12) per task and learner preset, each an effect over seeds judged by
:func:`pegexplore.stats.verdicts.verdict` (REPLICATION_SPEC §6); Fig. 3's best configurations are
chosen on the same seeds the claims are judged on (as the paper does)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pandas as pd

from .. import experiments as ex
from ..experiments.screening import NO_HEALTHY
from ..stats.verdicts import Verdict, verdict


def success_counts(df: pd.DataFrame) -> np.ndarray:
    return df["successes"].to_numpy(np.float64)


def _views(fig3: pd.DataFrame, task: str) -> list[tuple[str, str]]:
    """(learner preset, label tag) of the C1/C12 rows of ``task``: the selected
    configurations labelled as before plus the literal ones "(literal equations)" when the
    task has selected rows; the literal ones alone otherwise (tagged only when another task
    has selected rows, so today's committed table keeps its labels)."""
    lit = " (literal equations)"
    if ex.has_selected(fig3, task):
        return [(ex.SELECTED, ""), (ex.LITERAL, lit)]
    return [(ex.LITERAL, lit if ex.has_selected(fig3) else "")]


def label_detail(v: Verdict, preset: str, methods: tuple[str, ...],
                  labels: dict[str, str]) -> Verdict:
    """Add the selection labels of ``methods`` to a selected-view verdict's detail (a method
    with no healthy configuration is judged on its literal learner, and says so)."""
    if preset != ex.SELECTED:
        return v
    notes = [f"{m}: {labels[m]} (literal learner)" for m in methods
             if labels.get(m) == NO_HEALTHY]
    return dataclasses.replace(v, detail=v.detail + "".join(f"; {n}" for n in notes)) \
        if notes else v


def fig3_claims(fig3: pd.DataFrame, labels: dict[str, str] | None = None,
                 version: str | Callable[[str], str] = "") -> list[Verdict]:
    """C1 and C12 per task, on the selected configurations where the table has them
    (:func:`_views`); ``labels``: method -> selection label (:mod:`pegexplore.learner.presets`).
    C1 also compares ours with the learner-free ``goal-steer`` control where the table has
    it (the floor of every exploration claim). ``version``: a tag naming the tasks' simulator
    version after the task, or task -> tag (empty: the table is the only Fig. 3 table)."""
    labels, best_runs = labels or {}, ex.BestRuns(fig3)
    tag_of = version if callable(version) else (lambda _task: version)
    out = []
    for col, claim, bases in (
            ("successes", "C1 task {task}{version}{tag}: ours > {base} (successful episodes)",
             ("qnet", "ucb-greedy", "goal-steer")),
            ("hole_focus", "C12 task {task}{version}{tag}: ours visits near the holes more "
             "than {base} (share of visited states)", ("qnet", "ucb-greedy"))):
        for task in sorted(fig3.task.unique()):
            for preset, tag in _views(fig3, task):
                ours = best_runs(task, "ours", preset)[col].to_numpy(np.float64)
                for base in bases:
                    if base not in set(fig3[fig3.task == task].method):
                        continue
                    other = best_runs(task, base, preset)[col].to_numpy(np.float64)
                    v = verdict(claim.format(task=task, version=tag_of(task), tag=tag,
                                             base=base),
                                ours, other, direction="greater", threshold=0.0)
                    out.append(label_detail(v, preset, ("ours", base), labels))
    return out


def control_rate(fig3: pd.DataFrame, task: str, control: str = "goal-steer") -> float | None:
    """The share of ``control``'s episodes on ``task`` that insert (every seed's episodes
    pooled; ``None`` without its rows): how much of the task a learner-free control solves."""
    rows = fig3[(fig3.task == task) & (fig3.method == control)]
    if rows.empty:
        return None
    return float(rows["successes"].sum() / rows["episodes"].sum())


def v0_tag(fig3: pd.DataFrame, task: str) -> str:
    """The tag of ``task``'s v0 rows beside the v1 ones: what steering to the goal solves of
    that task's episodes there."""
    rate = control_rate(fig3, task)
    return " (v0 tasks)" if rate is None else \
        f" (v0 tasks: steering to the goal solves {rate:.0%} of {task})"
