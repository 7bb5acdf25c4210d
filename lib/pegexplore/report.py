"""The replication report: every claim C1-C12 (REPLICATION_SPEC §6) with a verdict.

Each claim is turned into an effect over seeds with a direction and a threshold fixed here,
before any result is looked at; :func:`pegexplore.stats.verdict` then applies one rule (its
module docstring): supported if the whole 95% bootstrap CI is on the claimed side of the
threshold, not supported if it is wholly on the other side, inconclusive otherwise.

Margins of the "does not hurt" / "no improvement" claims: ``MARGIN`` (10%) of the reference
condition's mean. Fig. 3's best configurations are chosen on the same seeds that the claims
are judged on (as the paper does); the report says so.
"""

from __future__ import annotations

import json
import re
from typing import Any

import numpy as np
import pandas as pd

from . import experiments as ex
from .stats import Verdict, decide, verdict, verdict_table
from .workbook import Workbook

__all__ = ["MARGIN", "VERDICT_RULE", "evaluate_claims", "pending_claims", "write_report"]

MARGIN = 0.10
"""Relative margin for claims of no harm (C2, C3) or no gain (C10)."""

VERDICT_RULE = f"""**Verdict rule (fixed before the runs).** Each claim is an effect over seeds
(a mean, or a difference of means between conditions) with a claimed direction and a threshold:
0 for "better than" / "worse than", and a margin of {MARGIN:.0%} of the reference mean for
"does not hurt" (effect > -margin) and "does not improve" (effect < +margin). With the 95% BCa
bootstrap confidence interval of the effect (seeds resampled independently per group):
**supported** if the whole interval lies on the claimed side of the threshold, **not supported**
if it lies wholly on the other side, **inconclusive** otherwise. Caveat shared with the paper:
Fig. 3's best configuration of each method is chosen on the same seeds the claims are judged on.
"""


def _succ(df: pd.DataFrame) -> np.ndarray:
    return df["successes"].to_numpy(np.float64)


def _fig3_claims(fig3: pd.DataFrame) -> list[Verdict]:
    out = []
    for task in sorted(fig3.task.unique()):
        ours = _succ(ex.best_runs(fig3, task, "ours"))
        for base in ("qnet", "ucb-greedy"):
            if base not in set(fig3[fig3.task == task].method):
                continue
            other = _succ(ex.best_runs(fig3, task, base))
            out.append(verdict(f"C1 task {task}: ours > {base} (successful episodes)", ours,
                               other, direction="greater", threshold=0.0))
    for task in sorted(fig3.task.unique()):
        ours = ex.best_runs(fig3, task, "ours")["hole_focus"].to_numpy(np.float64)
        for base in ("qnet", "ucb-greedy"):
            if base not in set(fig3[fig3.task == task].method):
                continue
            other = ex.best_runs(fig3, task, base)["hole_focus"].to_numpy(np.float64)
            out.append(verdict(f"C12 task {task}: ours visits near the holes more than {base} "
                               "(share of visited states)", ours, other, direction="greater"))
    return out


def _fig4_claims(fig4: pd.DataFrame, fig3: pd.DataFrame) -> list[Verdict]:
    ref = _succ(fig4[fig4.condition == "undisturbed"])
    margin = MARGIN * float(ref.mean())
    base = ex.best_baseline(fig3)
    base_succ = _succ(ex.best_runs(fig3, "A", base))
    out = []
    conds = [c for c in fig4.condition.unique() if c != "undisturbed"]
    for c in conds:
        x = _succ(fig4[fig4.condition == c])
        if c.startswith("normal"):
            out.append(verdict(f"C2 {c} does not hurt (vs undisturbed)", x, ref,
                               direction="greater", threshold=-margin))
    for c in conds:
        x = _succ(fig4[fig4.condition == c])
        deg = re.match(r"([\d.]+) deg (\dD)", c)
        if deg and deg.group(2) == "1D" and float(deg.group(1)) <= 10:
            out.append(verdict(f"C3 {c} is tolerated (vs undisturbed)", x, ref,
                               direction="greater", threshold=-margin))
        elif deg:
            out.append(verdict(f"C3 {c} lowers performance (vs undisturbed)", x, ref,
                               direction="less", threshold=0.0))
    for c in conds:
        if c == "30 deg 3D":
            continue
        x = _succ(fig4[fig4.condition == c])
        out.append(verdict(f"C4 {c} beats the best baseline ({base})", x, base_succ,
                           direction="greater", threshold=0.0))
    return out


def _design_claims(fig3: pd.DataFrame, design: pd.DataFrame) -> list[Verdict]:
    if design is None or design.empty:
        return []
    ref = _succ(ex.best_runs(fig3, "A", "ours"))
    out = []
    same = design[design.sweep == "c9-bhat-same"]
    if len(same):
        out.append(verdict("C9 bhat = b lowers performance (task A)", _succ(same), ref,
                           direction="less", threshold=0.0))
    for name, g in design[design.sweep.str.startswith("c10")].groupby("sweep"):
        n = name.rsplit("-", 1)[-1]
        out.append(verdict(f"C10 {n} sampled actions do not improve on 100 (task A)", _succ(g),
                           ref, direction="less", threshold=MARGIN * float(ref.mean())))
    return out


def _auc(runs: pd.DataFrame, horizon: int) -> np.ndarray:
    return np.array([ex.success_auc(r, horizon) for _, r in runs.iterrows()])


def _fig5_claims(fig5: pd.DataFrame) -> list[Verdict]:
    out: list[Verdict] = []
    best_scratch: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for task in sorted(fig5.task.unique()):
        sel = fig5[fig5.task == task]
        h = ex.fig5_horizon(fig5, task)
        fd = _auc(sel[sel.variant == "ddpgfd"], h)
        scratch = {v: _auc(g, h) for v, g in sel.groupby("variant")
                   if v.startswith("scratch")}
        for v, s in scratch.items():
            out.append(verdict(f"C5 task {task}: DDPGfD learns faster than DDPG {v[8:]} "
                               f"(success AUC over {h} episodes)", fd, s, direction="greater"))
        if scratch:
            best = max(scratch, key=lambda v: scratch[v].mean())
            best_scratch[task] = (fd, scratch[best])
            nos = sel[sel.variant == "ddpgfd no-success"]
            if len(nos):
                out.append(verdict(f"C7 task {task}: data without successes still beats DDPG "
                                   f"{best[8:]} (success AUC)", _auc(nos, h), scratch[best],
                                   direction="greater"))
        bc = sel[sel.variant == "bc"]
        if len(bc):
            out.append(verdict(f"C8 task {task}: behaviour cloning fails (final success rate "
                               "< 0.1)", bc["final_success_rate"].to_numpy(np.float64),
                               direction="less", threshold=0.1))
    if {"A", "B"} <= set(best_scratch):
        (fa, sa), (fb, sb) = best_scratch["A"], best_scratch["B"]
        out.append(verdict("C6 the gain of DDPGfD over the best DDPG is larger on B than A",
                           fb, sb, fa, sa, weights=(1.0, -1.0, -1.0, 1.0), direction="greater"))
    return out


def _robot_claims(summary: dict[str, Any]) -> list[Verdict]:
    steps = summary.get("steps_to_success")
    value = float(steps) if steps is not None else float("inf")
    label = "emulated" if summary.get("source") == "emulated" else summary.get("source", "")
    outcome = (decide(value, value, "less", float(ex.ROBOT_STEPS)) if steps is not None
               else "not supported")
    detail = (f"one {label} run; steps counted over all episodes incl. aborted actions and the "
              f"2 random episodes; {summary.get('steps')} steps logged")
    return [Verdict(f"C11 ({label}) both pegs in within {ex.ROBOT_STEPS} steps", outcome,
                    value, value, value, (1,), detail)]


def _robot_abort_claims(runs: pd.DataFrame) -> list[Verdict]:
    """C11 over seeds, per abort threshold: the share of emulated runs with both pegs in
    within 1200 steps exceeds one half (the median run does it)."""
    out = []
    for scale, g in runs.groupby("abort_scale"):
        within = (ex.first_success_steps(g) <= ex.ROBOT_STEPS).astype(np.float64)
        force = float(g["force_threshold_n"].iloc[0])
        name = f"abort at {force:g} N" + (" = calibrated" if scale == 1.0 else "")
        out.append(verdict(f"C11 (emulated, {name}) most seeds have both pegs in within "
                           f"{ex.ROBOT_STEPS} steps (share of seeds)", within,
                           direction="greater", threshold=0.5))
    return out


_SOURCES = (  # claims, table, notebook that writes it
    ("C9, C10 (design ablations)", "fig3_design.csv", "01_ablation"),
    ("C2-C4 (Fig. 4)", "fig4_runs.csv", "02_steering_robustness"),
    ("C5-C8 (Fig. 5)", "fig5_runs.csv", "03_policy_learning"),
    ("C11 (one emulated run)", "robot_log_summary.json", "04_robot_log"),
    ("C11 over seeds per abort threshold", "robot_abort_runs.csv", "04_robot_log"),
)


def pending_claims(wb: Workbook) -> list[str]:
    """The claims that cannot be judged yet because the table they need is not written (a
    profile whose later notebooks have not run), one line each."""
    skip = set() if wb.profile.design_ablations and "A" in wb.profile.tasks else \
        {"fig3_design.csv"}
    return [f"{claims}: `{name}` not written yet (notebook `{nb}`)"
            for claims, name, nb in _SOURCES
            if name not in skip and not (wb.paths.data / name).is_file()]


def evaluate_claims(wb: Workbook) -> pd.DataFrame:
    """The verdict of every claim whose tables are in ``data/`` (no run is started; Fig. 3's
    table is required, the claims of missing later tables are left out: see
    :func:`pending_claims`)."""
    data = wb.paths.data
    fig3 = wb.fig3_runs()
    verdicts = _fig3_claims(fig3)
    if (data / "fig3_design.csv").is_file():
        verdicts += _design_claims(fig3, wb.read_table("fig3_design"))
    if (data / "fig4_runs.csv").is_file():
        verdicts += _fig4_claims(ex.read_fig4(wb), fig3)
    if (data / "fig5_runs.csv").is_file():
        verdicts += _fig5_claims(wb.read_table("fig5_runs"))
    if (data / "robot_log_summary.json").is_file():
        verdicts += _robot_claims(json.loads((data / "robot_log_summary.json").read_text()))
    if (data / "robot_abort_runs.csv").is_file():
        verdicts += _robot_abort_claims(wb.read_table("robot_abort_runs"))
    order = {f"C{i}": i for i in range(1, 13)}
    verdicts.sort(key=lambda v: order.get(v.claim.split()[0], 99))
    return pd.DataFrame([{**v.to_row(), "_verdict": v} for v in verdicts])


def write_report(wb: Workbook, claims: pd.DataFrame, notebook: str) -> str:
    """Write ``figures/replication_report.md`` (and, for the default profile, the README's
    claims table between its markers); return the markdown. Claims whose tables are missing
    are listed under "Not yet judged"."""
    table = verdict_table(list(claims["_verdict"]))
    pending = pending_claims(wb)
    if pending:
        table += ("\n**Not yet judged** (the profile's runs for them are not made yet):\n\n" +
                  "".join(f"- {line}\n" for line in pending))
    counts = claims["verdict"].value_counts().to_dict()
    head = (f"# Replication report ({wb.profile.name} profile)\n\n"
            f"{len(claims)} verdicts: " + ", ".join(f"{k} {v}" for k, v in counts.items()) +
            (f"; {len(pending)} groups of claims not yet judged" if pending else "") +
            "\n\n" + VERDICT_RULE + "\n")
    md = head + table
    wb.write_text("replication_report.md", md)
    wb.record("replication_report", notebook, None)
    if wb.profile.name == "default":
        _update_readme(wb, table)
    return md


def _update_readme(wb: Workbook, table: str) -> None:
    from .io import atomic_write_text
    from .paths import ROOT

    readme = ROOT / "README.md"
    text = readme.read_text()
    start, end = "<!-- claims:start -->", "<!-- claims:end -->"
    if start in text and end in text:
        pre, rest = text.split(start, 1)
        _, post = rest.split(end, 1)
        atomic_write_text(readme, f"{pre}{start}\n{table}{end}{post}")
