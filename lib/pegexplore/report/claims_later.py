"""The later figures' claims: C2-C4 (Fig. 4, steering), C9/C10 (design ablations), C5-C8
(Fig. 5, policy learning) and C11 (the emulated robot), per learner preset where the tables
have several (REPLICATION_SPEC §6)."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from .. import experiments as ex
from ..stats.verdicts import Verdict, decide, verdict
from .claims_fig3 import label_detail, success_counts
from .rule import MARGIN


def fig4_claims(fig4: pd.DataFrame, fig3: pd.DataFrame,
                 labels: dict[str, str] | None = None, version: str = "") -> list[Verdict]:
    """C2-C4 on Fig. 4's table: on the selected learner's rows where the table has them
    (labelled as before) and on the literal ones, tagged "(literal equations)" then;
    ``labels`` as for :func:`fig3_claims`; ``version``: a tag naming the tasks' simulator
    version after the condition (empty: the table is the only Fig. 4 table), ``fig3`` the
    Fig. 3 table of that version."""
    presets = ex.fig4_presets(fig4)
    tag = {ex.SELECTED: "", ex.LITERAL: " (literal equations)" if len(presets) > 1 else ""}
    out, base = [], ex.best_baseline(fig3)
    for preset in presets:
        rows = fig4[ex.with_preset(fig4).learner_preset == preset]
        out += [label_detail(v, preset, ("ours", base), labels or {})
                if v.claim.startswith("C4") else v
                for v in _fig4_preset_claims(rows, fig3, preset, tag[preset], version)]
    return out


def _fig4_preset_claims(fig4: pd.DataFrame, fig3: pd.DataFrame, preset: str,
                        tag: str, version: str = "") -> list[Verdict]:
    ref = success_counts(fig4[fig4.condition == "undisturbed"])
    margin = MARGIN * float(ref.mean())
    base = ex.best_baseline(fig3)
    base_succ = success_counts(ex.best_runs(fig3, "A", base, preset))
    out = []
    conds = [c for c in fig4.condition.unique() if c != "undisturbed"]
    for c in conds:
        x = success_counts(fig4[fig4.condition == c])
        if c.startswith("normal"):
            out.append(verdict(f"C2 {c}{version}{tag} does not hurt (vs undisturbed)", x, ref,
                               direction="greater", threshold=-margin))
    for c in conds:
        x = success_counts(fig4[fig4.condition == c])
        deg = re.match(r"([\d.]+) deg (\dD)", c)
        if deg and deg.group(2) == "1D" and float(deg.group(1)) <= 10:
            out.append(verdict(f"C3 {c}{version}{tag} is tolerated (vs undisturbed)", x, ref,
                               direction="greater", threshold=-margin))
        elif deg:
            out.append(verdict(f"C3 {c}{version}{tag} lowers performance (vs undisturbed)", x, ref,
                               direction="less", threshold=0.0))
    for c in conds:
        if c == "30 deg 3D":
            continue
        x = success_counts(fig4[fig4.condition == c])
        v = verdict(f"C4 {c}{version}{tag} beats the best baseline ({base})", x, base_succ,
                    direction="greater", threshold=0.0)
        if preset == ex.LITERAL and ex.has_selected(fig3, "A") and not tag:
            v = dataclasses.replace(v, detail=v.detail + "; literal learner (ours' and the "
                                    "baseline's): Fig. 4 is not rerun with the selected ones "
                                    "yet")
        out.append(v)
    return out


def _preset_tags(presets: Sequence[str]) -> dict[str, str]:
    """Claim-label tag per learner preset of a later figure's table: the literal rows are
    tagged "literal equations" only when the selected ones are there too (so a table without
    selected rows keeps its labels)."""
    return {ex.SELECTED: "", ex.LITERAL: "literal equations" if len(presets) > 1 else ""}


def design_views(design: pd.DataFrame,
                 version: str = "") -> list[tuple[str, str, pd.DataFrame, pd.Series]]:
    """Per learner preset of the design table: (preset, the claims' "(task A...)" label,
    its rows, their variant names: sweep names without the v1 prefix and the preset suffix).
    ``version``: the simulator version's tag (" (v1 tasks)"), put inside the label."""
    design = ex.with_preset(design)
    presets = ex.table_presets(design)
    sim = version.strip().removeprefix("(").removesuffix(")")
    out = []
    for preset in presets:
        tags = [t for t in (sim, _preset_tags(presets)[preset]) if t]
        rows = design[design.learner_preset == preset]
        out.append((preset, f"(task A{''.join(', ' + t for t in tags)})", rows,
                    rows.sweep.map(lambda n: ex.design_variant(n)[0])))
    return out


def design_claims(fig3: pd.DataFrame, design: pd.DataFrame,
                  version: str = "") -> list[Verdict]:
    """C9 and C10 per learner preset of the design table (selected first, labelled as
    before; the literal rows tagged "literal equations" beside them); ``version`` and
    ``fig3`` as for :func:`fig4_claims`."""
    if design is None or design.empty:
        return []
    out = []
    for preset, where, rows, names in design_views(design, version):
        ref = success_counts(ex.best_runs(fig3, "A", "ours", preset))
        same = rows[names == "c9-bhat-same"]
        if len(same):
            out.append(verdict(f"C9 bhat = b lowers performance {where}", success_counts(same), ref,
                               direction="less", threshold=0.0))
        for name, g in rows[names.str.startswith("c10")].groupby(names, sort=True):
            n = str(name).rsplit("-", 1)[-1]
            out.append(verdict(f"C10 {n} sampled actions do not improve on 100 {where}",
                               success_counts(g), ref, direction="less",
                               threshold=MARGIN * float(ref.mean())))
    return out


def _auc(runs: pd.DataFrame, horizon: int) -> np.ndarray:
    return np.array([ex.success_auc(r, horizon) for _, r in runs.iterrows()])


def fig5_claims(fig5: pd.DataFrame,
                version: str | Callable[[str], str] = "") -> list[Verdict]:
    """C5-C8 per learner preset of the exploration data (:func:`~.experiments.fig5_view`:
    DDPG from scratch is the same runs in each view), the selected one labelled as before.
    ``version``: a tag naming the tasks' simulator version after the task (C6, over both
    tasks: after the claim), or task -> tag (C6 gets the tag of task ``""``); empty: the
    table is the only Fig. 5 table. The reference variants (SAC) get no verdict."""
    presets = ex.fig5_presets(fig5)
    tag_of = version if callable(version) else (lambda _task: version)
    return [v for preset in presets
            for v in _fig5_view_claims(ex.fig5_view(fig5, preset), _preset_tags(presets)[preset],
                                       tag_of)]


def _fig5_view_claims(fig5: pd.DataFrame, tag: str,
                      tag_of: Callable[[str], str]) -> list[Verdict]:
    out: list[Verdict] = []
    best_scratch: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    t = f" ({tag})" if tag else ""
    t6 = tag_of("") + t  # C6: both tasks
    for task in sorted(fig5.task.unique()):
        tt = tag_of(task) + t
        sel = fig5[fig5.task == task]
        h = ex.fig5_horizon(fig5, task)
        fd = _auc(sel[sel.variant == "ddpgfd"], h)
        scratch = {v: _auc(g, h) for v, g in sel.groupby("variant")
                   if v.startswith("scratch")}
        for v, s in scratch.items():
            out.append(verdict(f"C5 task {task}{tt}: DDPGfD learns faster than DDPG {v[8:]} "
                               f"(success AUC over {h} episodes)", fd, s, direction="greater"))
        if scratch:
            best = max(scratch, key=lambda v: scratch[v].mean())
            best_scratch[task] = (fd, scratch[best])
            nos = sel[sel.variant == "ddpgfd no-success"]
            if len(nos):
                out.append(verdict(f"C7 task {task}{tt}: data without successes still beats "
                                   f"DDPG {best[8:]} (success AUC)", _auc(nos, h),
                                   scratch[best], direction="greater"))
        bc = sel[sel.variant == "bc"]
        if len(bc):
            out.append(verdict(f"C8 task {task}{tt}: behaviour cloning fails (final success "
                               "rate < 0.1)", bc["final_success_rate"].to_numpy(np.float64),
                               direction="less", threshold=0.1))
    if {"A", "B"} <= set(best_scratch):
        (fa, sa), (fb, sb) = best_scratch["A"], best_scratch["B"]
        out.append(verdict(f"C6{t6} the gain of DDPGfD over the best DDPG is larger on B than A",
                           fb, sb, fa, sa, weights=(1.0, -1.0, -1.0, 1.0), direction="greater"))
    return out


def robot_claims(summary: dict[str, Any], version: str = "") -> list[Verdict]:
    """C11 on one robot log's summary; ``version`` names the tasks' simulator version in the
    label (``v1``; empty: the only version judged)."""
    steps = summary.get("steps_to_success")
    value = float(steps) if steps is not None else float("inf")
    label = summary.get("source", "")
    outcome = (decide(value, value, "less", float(ex.ROBOT_STEPS)) if steps is not None
               else "not supported")
    learner = summary.get("learner_preset")
    detail = (f"one {label} run"
              + (f" ({learner} learner)" if learner else "")
              + "; steps counted over all episodes incl. aborted actions and the "
              f"2 random episodes; {summary.get('steps')} steps logged")
    never = "" if steps is not None else f"never: no insertion in {summary.get('steps')} steps"
    where = f", {version} tasks" if version else ""
    return [Verdict(f"C11 ({label}{where}) both pegs in within {ex.ROBOT_STEPS} steps", outcome,
                    value, value, value, (1,), detail, unmeasured=never)]


def robot_abort_prefix(version: str = "") -> str:
    """How the labels of :func:`robot_abort_claims` on ``version``'s tasks begin."""
    return f"C11 (emulated, {version + ' tasks, ' if version else ''}abort at"


def robot_abort_claims(runs: pd.DataFrame, version: str = "") -> list[Verdict]:
    """C11 over seeds, per learner preset and abort threshold: the share of emulated runs
    with both pegs in within 1200 steps exceeds one half (the median run does it);
    ``version`` names the tasks' simulator version in the labels (empty: the only one)."""
    runs = ex.with_preset(runs)
    presets = ex.table_presets(runs)
    out = []
    for preset in presets:
        tag = _preset_tags(presets)[preset]
        for scale, g in runs[runs.learner_preset == preset].groupby("abort_scale"):
            within = (ex.first_success_steps(g) <= ex.ROBOT_STEPS).astype(np.float64)
            force = float(g["force_threshold_n"].iloc[0])
            name = (f" {force:g} N" + (" = calibrated" if scale == 1.0 else "")
                    + (f", {tag}" if tag else ""))
            out.append(verdict(f"{robot_abort_prefix(version)}{name}) most seeds have both "
                               "pegs in within "
                               f"{ex.ROBOT_STEPS} steps (share of seeds)", within,
                               direction="greater", threshold=0.5))
    return out
