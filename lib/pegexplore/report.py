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

import dataclasses
import json
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from . import experiments as ex
from .experiments.screening import NO_HEALTHY
from .presets import selection_label
from .stats import Verdict, decide, verdict, verdict_table
from .workbook.session import Workbook

__all__ = [
    "HEALTH_NAME",
    "MARGIN",
    "RESULTS_BLOCKS",
    "RESULTS_NAME",
    "VERDICT_RULE",
    "ResultsContext",
    "collapse_table",
    "evaluate_claims",
    "figure_index",
    "health_block",
    "health_markdown",
    "pending_claims",
    "results_markdown",
    "results_path",
    "results_section",
    "screening_markdown",
    "verdicts_for",
    "write_figure_index",
    "write_health_results",
    "write_report",
]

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


def _views(fig3: pd.DataFrame, task: str) -> list[tuple[str, str]]:
    """(learner preset, label tag) of the C1/C12 rows of ``task``: the selected
    configurations labelled as before plus the literal ones "(literal equations)" when the
    task has selected rows; the literal ones alone otherwise (tagged only when another task
    has selected rows, so today's committed table keeps its labels)."""
    lit = " (literal equations)"
    if ex.has_selected(fig3, task):
        return [(ex.SELECTED, ""), (ex.LITERAL, lit)]
    return [(ex.LITERAL, lit if ex.has_selected(fig3) else "")]


def _label_detail(v: Verdict, preset: str, methods: tuple[str, ...],
                  labels: dict[str, str]) -> Verdict:
    """Add the selection labels of ``methods`` to a selected-view verdict's detail (a method
    with no healthy configuration is judged on its literal learner, and says so)."""
    if preset != ex.SELECTED:
        return v
    notes = [f"{m}: {labels[m]} (literal learner)" for m in methods
             if labels.get(m) == NO_HEALTHY]
    return dataclasses.replace(v, detail=v.detail + "".join(f"; {n}" for n in notes)) \
        if notes else v


def _fig3_claims(fig3: pd.DataFrame, labels: dict[str, str] | None = None,
                 version: str = "") -> list[Verdict]:
    """C1 and C12 per task, on the selected configurations where the table has them
    (:func:`_views`); ``labels``: method -> selection label (:mod:`pegexplore.presets`).
    C1 also compares ours with the learner-free ``goal-steer`` control where the table has
    it (the floor of every exploration claim). ``version``: a tag naming the tasks' simulator
    version after the task (empty: the table is the only Fig. 3 table)."""
    labels, best_runs = labels or {}, ex.BestRuns(fig3)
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
                    v = verdict(claim.format(task=task, version=version, tag=tag, base=base),
                                ours, other, direction="greater", threshold=0.0)
                    out.append(_label_detail(v, preset, ("ours", base), labels))
    return out


def control_rate(fig3: pd.DataFrame, task: str, control: str = "goal-steer") -> float | None:
    """The share of ``control``'s episodes on ``task`` that insert (every seed's episodes
    pooled; ``None`` without its rows): how much of the task a learner-free control solves."""
    rows = fig3[(fig3.task == task) & (fig3.method == control)]
    if rows.empty:
        return None
    return float(rows["successes"].sum() / rows["episodes"].sum())


def _v0_tag(fig3: pd.DataFrame) -> str:
    """The v0 rows' tag beside the v1 ones: what steering to the goal solves there."""
    rate = control_rate(fig3, "A")
    return " (v0 tasks)" if rate is None else \
        f" (v0 tasks: steering to the goal solves {rate:.0%} of A)"


def _fig4_claims(fig4: pd.DataFrame, fig3: pd.DataFrame,
                 labels: dict[str, str] | None = None) -> list[Verdict]:
    """C2-C4 on Fig. 4's table: on the selected learner's rows where the table has them
    (labelled as before) and on the literal ones, tagged "(literal equations)" then;
    ``labels`` as for :func:`_fig3_claims`."""
    presets = ex.fig4_presets(fig4)
    tag = {ex.SELECTED: "", ex.LITERAL: " (literal equations)" if len(presets) > 1 else ""}
    out, base = [], ex.best_baseline(fig3)
    for preset in presets:
        rows = fig4[ex.with_preset(fig4).learner_preset == preset]
        out += [_label_detail(v, preset, ("ours", base), labels or {})
                if v.claim.startswith("C4") else v
                for v in _fig4_preset_claims(rows, fig3, preset, tag[preset])]
    return out


def _fig4_preset_claims(fig4: pd.DataFrame, fig3: pd.DataFrame, preset: str,
                        tag: str) -> list[Verdict]:
    ref = _succ(fig4[fig4.condition == "undisturbed"])
    margin = MARGIN * float(ref.mean())
    base = ex.best_baseline(fig3)
    base_succ = _succ(ex.best_runs(fig3, "A", base, preset))
    out = []
    conds = [c for c in fig4.condition.unique() if c != "undisturbed"]
    for c in conds:
        x = _succ(fig4[fig4.condition == c])
        if c.startswith("normal"):
            out.append(verdict(f"C2 {c}{tag} does not hurt (vs undisturbed)", x, ref,
                               direction="greater", threshold=-margin))
    for c in conds:
        x = _succ(fig4[fig4.condition == c])
        deg = re.match(r"([\d.]+) deg (\dD)", c)
        if deg and deg.group(2) == "1D" and float(deg.group(1)) <= 10:
            out.append(verdict(f"C3 {c}{tag} is tolerated (vs undisturbed)", x, ref,
                               direction="greater", threshold=-margin))
        elif deg:
            out.append(verdict(f"C3 {c}{tag} lowers performance (vs undisturbed)", x, ref,
                               direction="less", threshold=0.0))
    for c in conds:
        if c == "30 deg 3D":
            continue
        x = _succ(fig4[fig4.condition == c])
        v = verdict(f"C4 {c}{tag} beats the best baseline ({base})", x, base_succ,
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


def _design_views(design: pd.DataFrame) -> list[tuple[str, str, pd.DataFrame, pd.Series]]:
    """Per learner preset of the design table: (preset, the claims' "(task A...)" label,
    its rows, their sweep names without the preset suffix)."""
    design = ex.with_preset(design)
    presets = ex.table_presets(design)
    out = []
    for preset in presets:
        tag = _preset_tags(presets)[preset]
        rows = design[design.learner_preset == preset]
        out.append((preset, f"(task A{', ' + tag if tag else ''})", rows,
                    rows.sweep.map(lambda n: ex.split_preset(n)[0])))
    return out


def _design_claims(fig3: pd.DataFrame, design: pd.DataFrame) -> list[Verdict]:
    """C9 and C10 per learner preset of the design table (selected first, labelled as
    before; the literal rows tagged "literal equations" beside them)."""
    if design is None or design.empty:
        return []
    out = []
    for preset, where, rows, names in _design_views(design):
        ref = _succ(ex.best_runs(fig3, "A", "ours", preset))
        same = rows[names == "c9-bhat-same"]
        if len(same):
            out.append(verdict(f"C9 bhat = b lowers performance {where}", _succ(same), ref,
                               direction="less", threshold=0.0))
        for name, g in rows[names.str.startswith("c10")].groupby(names, sort=True):
            n = str(name).rsplit("-", 1)[-1]
            out.append(verdict(f"C10 {n} sampled actions do not improve on 100 {where}",
                               _succ(g), ref, direction="less",
                               threshold=MARGIN * float(ref.mean())))
    return out


def _auc(runs: pd.DataFrame, horizon: int) -> np.ndarray:
    return np.array([ex.success_auc(r, horizon) for _, r in runs.iterrows()])


def _fig5_claims(fig5: pd.DataFrame) -> list[Verdict]:
    """C5-C8 per learner preset of the exploration data (:func:`~.experiments.fig5_view`:
    DDPG from scratch is the same runs in each view), the selected one labelled as before."""
    presets = ex.fig5_presets(fig5)
    return [v for preset in presets
            for v in _fig5_view_claims(ex.fig5_view(fig5, preset), _preset_tags(presets)[preset])]


def _fig5_view_claims(fig5: pd.DataFrame, tag: str) -> list[Verdict]:
    out: list[Verdict] = []
    best_scratch: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    t6, tt = (f" ({tag})", f" ({tag})") if tag else ("", "")
    for task in sorted(fig5.task.unique()):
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


def _robot_claims(summary: dict[str, Any]) -> list[Verdict]:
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
    return [Verdict(f"C11 ({label}) both pegs in within {ex.ROBOT_STEPS} steps", outcome,
                    value, value, value, (1,), detail, unmeasured=never)]


def _robot_abort_claims(runs: pd.DataFrame) -> list[Verdict]:
    """C11 over seeds, per learner preset and abort threshold: the share of emulated runs
    with both pegs in within 1200 steps exceeds one half (the median run does it)."""
    runs = ex.with_preset(runs)
    presets = ex.table_presets(runs)
    out = []
    for preset in presets:
        tag = _preset_tags(presets)[preset]
        for scale, g in runs[runs.learner_preset == preset].groupby("abort_scale"):
            within = (ex.first_success_steps(g) <= ex.ROBOT_STEPS).astype(np.float64)
            force = float(g["force_threshold_n"].iloc[0])
            name = (f"abort at {force:g} N" + (" = calibrated" if scale == 1.0 else "")
                    + (f", {tag}" if tag else ""))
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
    labels = {m: selection_label(m) for m in ex.PAPER_METHODS}
    if (data / "fig3_v1_runs.csv").is_file():  # v1 first (the headline), v0 beside it
        verdicts = (_fig3_claims(wb.read_table("fig3_v1_runs"), labels, " (v1 tasks)")
                    + _fig3_claims(fig3, labels, _v0_tag(fig3)))
    else:
        verdicts = _fig3_claims(fig3, labels)
    if (data / "fig3_design.csv").is_file():
        verdicts += _design_claims(fig3, wb.read_table("fig3_design"))
    if (data / "fig4_runs.csv").is_file():
        verdicts += _fig4_claims(ex.read_fig4(wb), fig3,
                                 {m: selection_label(m) for m in ex.PAPER_METHODS})
    if (data / "fig5_runs.csv").is_file():
        verdicts += _fig5_claims(wb.read_table("fig5_runs"))
    if (data / "robot_log_summary.json").is_file():
        verdicts += _robot_claims(json.loads((data / "robot_log_summary.json").read_text()))
    if (data / "robot_abort_runs.csv").is_file():
        verdicts += _robot_abort_claims(wb.read_table("robot_abort_runs"))
    order = {f"C{i}": i for i in range(1, 13)}
    verdicts.sort(key=lambda v: order.get(v.claim.split()[0], 99))
    return pd.DataFrame([{**v.to_row(), "_verdict": v} for v in verdicts])


def verdicts_for(wb: Workbook, claims: Sequence[str]) -> pd.DataFrame:
    """The verdicts of the claims ``claims`` (ids such as ``"C1"``), as :func:`evaluate_claims`
    computes them from ``wb``'s tables: one row per verdict (claim, verdict, effect, 95% CI,
    n, detail), in claim order; an id with no verdict yet (its table is not written) gets
    one row saying so. What each notebook ends with."""
    ids = list(dict.fromkeys(claims))
    table = evaluate_claims(wb).drop(columns="_verdict")
    first = table["claim"].str.split().str[0]
    rows = [table[first == c] for c in ids]
    missing = [c for c, r in zip(ids, rows, strict=True) if r.empty]
    pending = pd.DataFrame([{"claim": c, "verdict": "not yet judged",
                             "detail": "the table it is judged on is not written yet"}
                            for c in missing])
    out = pd.concat([r for r in rows if not r.empty] + [pending], ignore_index=True)
    out = out.reindex(columns=table.columns)  # the same columns, judged or not
    gaps = [c for c in out.columns if out[c].isna().any()]  # "": not judged
    return (out.astype({c: object for c in gaps if not pd.api.types.is_string_dtype(out[c])})
            .fillna({c: "" for c in gaps}))


def write_report(wb: Workbook, claims: pd.DataFrame, notebook: str) -> str:
    """Write ``figures/replication_report.md`` (and, for the default profile, ``RESULTS.md``:
    :func:`results_markdown`); return the report's markdown. Claims whose tables are missing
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
    path = results_path(wb)
    if path is not None:
        from .io import atomic_write_text

        atomic_write_text(path, results_markdown(wb, table, claims))
    return md


# ---- RESULTS.md: the results section and the claims table, generated from the tables -------
RESULTS_NAME = "RESULTS.md"
"""The default profile's results file, in the workbook's top folder (beside ``figures/``)."""


def results_path(wb: Workbook) -> Path | None:
    """Where :func:`write_report` writes :func:`results_markdown`: ``RESULTS.md`` in the top
    folder of the default profile's workbook (its links are relative to that folder); None for
    the other profiles, whose report is ``replication_report.md`` in their figures folder."""
    return wb.paths.root / RESULTS_NAME if wb.profile.name == "default" else None


def results_markdown(wb: Workbook, table: str, claims: pd.DataFrame | None = None) -> str:
    """The whole of ``RESULTS.md``: a title, the results section (:func:`results_section`) and
    the claims table ``table`` (the report's, "Not yet judged" list included) under the
    verdict rule."""
    name = wb.profile.name
    return (f"# Results ({name} profile)\n\n"
            f"*Generated by `pegexplore.report.write_report` (notebook `05_replication_report`,"
            f" `make figures`) from the {name} profile's tables in `data/`; do not edit.*\n\n"
            + results_section(wb, claims) + "\n## Claims\n\n" + VERDICT_RULE + "\n" + table)


CORES = 2
"""Cores of the machine the default profile ran on (for "h on the 2 cores")."""

METHOD_LABELS = {
    "qnet": "qnet (same planner, parameter-matched Q ensemble)",
    "ucb-greedy": "ucb-greedy (our network, no planner)",
}
VARIANT_LABELS = {
    "scratch normal_0.2": "DDPG from scratch, normal 0.2",
    "scratch ou_0.2": "DDPG from scratch, OU 0.2",
    "scratch adaptive-param_0.2": "DDPG from scratch, adaptive parameter noise 0.2",
    "ddpgfd": "DDPGfD on our exploration data",
    "ddpgfd no-success": "DDPGfD on the same data, successful episodes removed",
    "bc": "behaviour cloning on the data",
}


@dataclasses.dataclass
class ResultsContext:
    """What the results blocks read: the workbook, its tables (``None`` when not written)
    and the claims' verdicts by name."""

    wb: Workbook
    fig3: pd.DataFrame
    verdicts: dict[str, Verdict]
    fig4: pd.DataFrame | None = None
    fig5: pd.DataFrame | None = None
    design: pd.DataFrame | None = None
    robot: pd.DataFrame | None = None
    best_runs: ex.BestRuns = dataclasses.field(init=False, repr=False)
    """Fig. 3's best runs per (task, method, preset), its best configurations computed once."""

    _fig5_views: dict[str, tuple[pd.DataFrame, pd.DataFrame]] = dataclasses.field(
        init=False, repr=False, default_factory=dict)

    def __post_init__(self) -> None:
        self.best_runs = ex.BestRuns(self.fig3)

    def fig5_view(self, preset: str) -> tuple[pd.DataFrame, pd.DataFrame]:
        """Fig. 5's table as ``preset``'s exploration data makes it and its summary
        (:func:`~.experiments.fig5_view`, :func:`~.experiments.fig5_summary`), computed once."""
        assert self.fig5 is not None  # the callers return early without Fig. 5's table
        if preset not in self._fig5_views:
            view = ex.fig5_view(self.fig5, preset)
            self._fig5_views[preset] = (view, ex.fig5_summary(view))
        return self._fig5_views[preset]

    @classmethod
    def load(cls, wb: Workbook, claims: pd.DataFrame | None = None) -> ResultsContext:
        claims = evaluate_claims(wb) if claims is None else claims
        data = wb.paths.data

        def table(name: str) -> pd.DataFrame | None:
            return wb.read_table(name) if (data / f"{name}.csv").is_file() else None

        fig4 = ex.read_fig4(wb) if (data / "fig4_runs.csv").is_file() else None
        return cls(wb, wb.fig3_runs(), {v.claim: v for v in claims["_verdict"]}, fig4,
                   table("fig5_runs"), table("fig3_design"), table("robot_abort_runs"))

    def claim(self, name: str) -> Verdict | None:
        return self.verdicts.get(name)


def _n(x: float, digits: int = 1) -> str:
    """A number with ``digits`` decimals and thousands separators ("-" for NaN)."""
    return "-" if not np.isfinite(x) else f"{x:,.{digits}f}"


def _signed(x: float, digits: int = 1) -> str:
    return ("+" if x > 0 else "") + _n(x, digits)


def _ci(v: Verdict, digits: int = 1) -> str:
    return f"[{_n(v.ci_low, digits)}, {_n(v.ci_high, digits)}]"


def _mean_se(x: pd.Series | np.ndarray, digits: int = 1) -> str:
    x = pd.Series(np.asarray(x, np.float64))
    if (x == 0).all():
        return "0"
    return f"{_n(x.mean(), digits)} +- {_n(x.sem(), digits)}"


def _rate(value: float) -> str:
    """A learning rate in the results' short form: 0.001 -> 1e-3."""
    return re.sub(r"e([+-])0*(\d)", r"e\1\2", f"{value:.0e}").replace("e+", "e")


def _median(x: float) -> str:
    return f"{x:g}" if np.isfinite(x) else "-"


def _plural(n: int, word: str) -> str:
    """``n`` and ``word``, with an "s" unless ``n`` is 1."""
    return f"{n} {word}{'' if n == 1 else 's'}"


def _seeds(runs: pd.DataFrame) -> str:
    s = sorted(runs["seed"].unique())
    if len(s) == 1:
        return f"seed {s[0]}"
    return f"seeds {s[0]}-{s[-1]}" if s == list(range(s[0], s[-1] + 1)) else \
        "seeds " + ", ".join(map(str, s))


def _verdict_on_tasks(ctx: ResultsContext, names: dict[str, str]) -> str:
    """``*v* on both tasks`` when the verdicts of ``{task: claim}`` agree, else per task."""
    got = {t: ctx.verdicts[c].verdict for t, c in names.items() if ctx.claim(c)}
    if len(set(got.values())) == 1 and len(got) > 1:
        return f"*{next(iter(got.values()))}* on both tasks"
    return ", ".join(f"*{v}* on {t}" for t, v in got.items())


def _ordered(values: list[str], first: tuple[str, ...]) -> list[str]:
    """``values`` with the known ones in ``first``'s order, extra ones after them."""
    return [v for v in first if v in values] + [v for v in values if v not in first]


def results_status(ctx: ResultsContext) -> str:
    """The status paragraph: what is run, with the core-seconds of each table's runs."""
    fig3, n_seeds = ctx.fig3, ctx.fig3["seed"].nunique()
    parts = [f"Fig. 3 took {_n(fig3.wall_s.sum(), 0)} core-seconds of runs "
             f"({fig3.wall_s.sum() / CORES / 3600:.1f} h on the {CORES} cores)"]
    done = ["Fig. 3"]
    if ctx.fig5 is not None:
        done.append("Fig. 5")
        parts.append(f"Fig. 5 {_n(ctx.fig5.wall_s.sum(), 0)} "
                     f"({ctx.fig5.wall_s.sum() / CORES / 3600:.1f} h)")
    if ctx.fig4 is not None:
        done.append("Fig. 4")
        own = ctx.fig4[~ctx.fig4.hash.isin(fig3.hash)]
        parts.append(f"Fig. 4 {_n(own.wall_s.sum(), 0)} more (its undisturbed rows are "
                     "Fig. 3's)")
    if ctx.design is not None:
        done.append("C9/C10")
        parts.append(f"C9/C10 {_n(ctx.design.wall_s.sum(), 0)}")
    if ctx.robot is not None:
        done.append("the emulated robot experiment")
        parts.append(f"the robot runs {_n(ctx.robot.wall_s.sum(), 0)}")
    figs = [d for d in done if d.startswith("Fig.")]
    what = [f"Figs. {', '.join(f[5:] for f in sorted(figs))}"] + \
        [d for d in done if not d.startswith("Fig.")]
    what_text = ", ".join(what[:-1]) + " and " + what[-1] if len(what) > 1 else what[0]
    shape = "the paper's protocol shape: " if ctx.wb.profile.name == "default" else ""
    return (f"**Status.** The **{ctx.wb.profile.name} profile** ({shape}{n_seeds} seeds per "
            f"configuration, every method and condition) is run for **{what_text}**; their "
            "figures, tables (`data/`) and provenance (`figures/manifest.json`: commit, config "
            "hashes, seeds, wall time) are committed, and the claims table below is judged on "
            "them. Compute: " + ", ".join(parts) + ".\n")


def _preset(fig3: pd.DataFrame, task: str) -> str:
    """The learner preset C1/C12 are judged on for ``task``: selected where the table has
    those rows (methods without a selection fall back to their literal rows)."""
    return ex.SELECTED if ex.has_selected(fig3, task) else ex.LITERAL


def _fig3_table(ctx: ResultsContext) -> str:
    fig3 = ex.with_preset(ctx.fig3)
    tasks = sorted(fig3.task.unique())
    grid = sorted({v for p in fig3.point for v in json.loads(p).values()})
    head = ("Successful episodes (mean +- s.e. over " + _seeds(fig3) +
            (", best learning rate of the grid {" + ", ".join(map(_rate, grid)) + "}"
             if grid else "") + "):\n\n")
    cols = [f"task {t} (of {int(fig3[fig3.task == t].episodes.max())})" for t in tasks]
    lines = ["| method | " + " | ".join(cols) + " | first success, median episode (" +
             " / ".join(tasks) + ") |", "|---" * (len(tasks) + 2) + "|"]
    for m in _ordered(list(fig3.method.unique()), ex.PAPER_METHODS):
        presets = [p for p in (ex.SELECTED, ex.LITERAL)
                   if ((fig3.method == m) & (fig3.learner_preset == p)).any()]
        for preset in presets:
            label = METHOD_LABELS.get(m, m) + (
                {ex.SELECTED: ", selected learner", ex.LITERAL: ", literal equations"}[preset]
                if len(presets) > 1 else "")
            lines.append(_fig3_row(fig3, ctx.best_runs, tasks, m, preset, label))
    return head + "\n".join(lines) + "\n"


def _fig3_row(fig3: pd.DataFrame, best_runs: ex.BestRuns, tasks: list[str], m: str,
              preset: str, label: str) -> str:
    cells, medians, never, best = [], [], [], best_runs.best
    for t in tasks:
        mine = best[(best.task == t) & (best.method == m) & (best.learner_preset == preset)]
        if mine.empty:
            cells.append("-")
            medians.append("-")
            continue
        runs = best_runs(t, m, preset)
        cell = _mean_se(runs.successes)
        point = json.loads(runs.iloc[0].point)
        n_points = fig3[(fig3.task == t) & (fig3.method == m)
                        & (fig3.learner_preset == preset)].point.nunique()
        if "learner.lr" in point and n_points > 1:
            cell += f" (lr {_rate(point['learner.lr'])})"
        cells.append(cell)
        medians.append(_first_success_median(runs))
        first = runs.first_success_episode.to_numpy(np.float64)
        k = int((first < 0).sum())
        if 0 < k < len(first):
            never.append(f"{'one seed' if k == 1 else f'{k} seeds'} never, on {t}")
    med = " / ".join(medians) if set(medians) != {"-"} else "-"
    med += f" ({'; '.join(never)})" if never else ""
    return f"| {label} | " + " | ".join(cells) + f" | {med} |"


def _quarters(runs: pd.DataFrame) -> list[int]:
    """Percent of successful episodes per quarter of the run (mean over seeds)."""
    m = ex.success_matrix(runs)
    return [round(100 * m[:, q].mean()) for q in np.array_split(np.arange(m.shape[1]), 4)]


def _fig3_bullets(ctx: ResultsContext) -> str:
    fig3, out = ctx.fig3, []
    tasks = sorted(fig3.task.unique())
    c1 = "C1 task {}: ours > {} (successful episodes)"
    greedy = {t: c1.format(t, "ucb-greedy") for t in tasks if ctx.claim(c1.format(t, "ucb-greedy"))}
    if greedy:
        vs = [ctx.verdicts[c] for c in greedy.values()]
        lead = ("**Trajectory optimisation over the UCB is what helps**: "
                if all(v.verdict == "supported" for v in vs) else "")
        effects = " and ".join(
            f"{_signed(v.effect)} on {t}" + (f" (95% BCa CI {_ci(v)})" if i == 0 else
                                              f" ({_ci(v)})")
            for i, (t, v) in enumerate(zip(greedy, vs, strict=True)))
        paper = ", as in the paper" if all(v.verdict == "supported" for v in vs) else ""
        out.append(f"{lead}ours - UCB-greedy = {effects} successful episodes: C1 vs UCB-greedy "
                   f"{_verdict_on_tasks(ctx, greedy)}{paper}.")
    qnet = {t: c1.format(t, "qnet") for t in tasks if ctx.claim(c1.format(t, "qnet"))}
    if qnet:
        out.append(_qnet_bullet(ctx, qnet))
    out += _literal_bullets(ctx)
    out += _design_bullets(ctx)
    c12 = "C12 task {}: ours visits near the holes more than {} (share of visited states)"
    parts = []
    for base in ("ucb-greedy", "qnet"):
        names = {t: c12.format(t, base) for t in tasks if ctx.claim(c12.format(t, base))}
        if names:
            signs = {np.sign(ctx.verdicts[c].effect) for c in names.values()}
            how = {1.0: "more often than", -1.0: "less often than"}.get(
                signs.pop(), "as often as") if len(signs) == 1 else "vs"
            parts.append(f"{how} {METHOD_LABELS.get(base, base).split(' (')[0]} "
                         f"({_verdict_on_tasks(ctx, names)})")
    if parts:
        out.append("C12: ours puts a peg tip near a hole " + ", ".join(parts) + ".")
    return "".join(f"- {b}\n" for b in out)


def _first_success_median(runs: pd.DataFrame) -> str:
    """Median episode of the first success over the seeds that have one ("-" for none)."""
    first = runs.first_success_episode.to_numpy(np.float64)
    return _median(float(np.median(first[first >= 0]))) if (first >= 0).any() else "-"


def _same_ordering(ctx: ResultsContext, tasks: Sequence[str]) -> bool:
    """Whether ours and qnet are ordered as their best configurations at every grid point of
    ``tasks``, each method on the learner its best runs come from (:class:`~.experiments.
    BestRuns`: the selected one where it has rows, else the literal one)."""
    rows, best_runs = ctx.best_runs.runs, ctx.best_runs
    for t in tasks:
        p = _preset(ctx.fig3, t)
        learner = {m: best_runs.preset_of(t, m, p) for m in ("ours", "qnet")}
        best = np.sign(best_runs(t, "ours", p).successes.mean()
                       - best_runs(t, "qnet", p).successes.mean())
        for _, g in rows[rows.task == t].groupby("point"):
            ours, other = (float(g[(g.method == m) & (g.learner_preset == learner[m])]
                                 .successes.mean()) for m in ("ours", "qnet"))
            if np.isfinite(ours) and np.isfinite(other) and np.sign(ours - other) != best:
                return False
    return True


def _qnet_bullet(ctx: ResultsContext, qnet: dict[str, str]) -> str:
    """C1 against the Q-net ({task: claim}): first successes, effects, quarters, whether the
    learning-rate grid explains the ordering."""
    fig3 = ctx.fig3
    vs = [ctx.verdicts[c] for c in qnet.values()]
    worse = all(v.verdict == "not supported" for v in vs)
    lead = "**The advantage split does not beat a Q ensemble here**: w" if worse else "W"
    med = [f"{_first_success_median(ctx.best_runs(t, 'qnet', _preset(fig3, t)))} vs "
           f"{_first_success_median(ctx.best_runs(t, 'ours', _preset(fig3, t)))} on {t}"
           for t in qnet]
    effects = " and ".join(f"{_signed(v.effect)} on {t} ({_ci(v)})"
                           for t, v in zip(qnet, vs, strict=True))

    def q(t: str, m: str) -> str:
        return ", ".join(f"{x}%" for x in _quarters(ctx.best_runs(t, m, _preset(fig3, t))))

    quarters = "; ".join(f"on {t} ours {q(t, 'ours')} (Q-net: {q(t, 'qnet')})" for t in qnet)
    grid = ("The learning-rate grid does not explain it (every rate gives the same "
            "ordering)." if _same_ordering(ctx, list(qnet)) else
            "The ordering changes with the learning rate.")
    paper = ", the opposite of the paper's Fig. 3" if worse else ""
    return (f"{lead}ith the same planner, the parameter-matched Q-net finds its first success "
            f"at median episode {', '.join(med)} (Q-net vs ours); ours - qnet = {effects}. Per "
            f"quarter of the run, the share of successful episodes is {quarters}. "
            f"C1 vs Q-net {_verdict_on_tasks(ctx, qnet)}{paper}. {grid} How the two UCBs "
            "differ over a run: `figures/ucb_landscape.png` and \"Why ours collapsed\" "
            "in `docs/learner-health.md`.")


def _literal_bullets(ctx: ResultsContext) -> list[str]:
    """The C1 verdicts on the paper's literal equations, where the selected ones lead."""
    fig3 = ctx.fig3
    tasks = [t for t in sorted(fig3.task.unique()) if ex.has_selected(fig3, t)]
    if not tasks:
        return []
    parts = []
    for base in ("qnet", "ucb-greedy"):
        names = {t: f"C1 task {t} (literal equations): ours > {base} (successful episodes)"
                 for t in tasks}
        names = {t: c for t, c in names.items() if ctx.claim(c)}
        if names:
            parts.append(f"vs {base} {_verdict_on_tasks(ctx, names)}")
    got = " and ".join(
        f"{_n(ctx.best_runs(t, 'ours', ex.LITERAL).successes.mean())} on {t}"
        for t in tasks)
    sel = " and ".join(
        f"{_n(ctx.best_runs(t, 'ours', ex.SELECTED).successes.mean())} on {t}"
        for t in tasks)
    return [f"With the paper's literal equations ours finds {got} successful episodes "
            f"(its selected learner: {sel}); C1 on the literal rows: " + "; ".join(parts)
            + "."] if parts else []


def _design_bullets(ctx: ResultsContext) -> list[str]:
    """C9 and C10 on the design table's leading learner (selected where it is there), and a
    line for the literal equations beside it."""
    if ctx.design is None:
        return []
    presets = ex.table_presets(ctx.design)
    out = []
    for preset, where, rows, names in _design_views(ctx.design):
        ref = ctx.best_runs("A", "ours", preset).successes.mean()
        c9 = ctx.claim(f"C9 bhat = b lowers performance {where}")
        lit = (" (literal equations, as C9 and C10 are run)"
               if ex.has_selected(ctx.fig3) and len(presets) == 1 else
               f" ({preset} learner)" if len(presets) > 1 else "")
        if c9:
            same = rows[names == "c9-bhat-same"].successes.mean()
            out.append(f"C9 *{c9.verdict}*: with bhat = b ours{lit} finds {_n(same)} "
                       f"successful episodes instead of {_n(ref)} ({_signed(c9.effect)}, "
                       f"{_ci(c9)}).")
        for sweep, g in rows[names.str.startswith("c10")].groupby(names, sort=True):
            n = str(sweep).rsplit("-", 1)[-1]
            v = ctx.claim(f"C10 {n} sampled actions do not improve on 100 {where}")
            if v:
                out.append(f"C10{lit if len(presets) > 1 else ''} *{v.verdict}* ({n} sampled "
                           f"actions: {_n(g.successes.mean())}, difference {_signed(v.effect)} "
                           f"{_ci(v)}; the {MARGIN:.0%} no-gain margin is {_n(MARGIN * ref)} "
                           "episodes).")
    return out


def results_fig3(ctx: ResultsContext) -> str:
    """Fig. 3: the figure, the best configuration of each method and the C1/C9/C10/C12
    bullets."""
    n = ctx.fig3["seed"].nunique()
    return (f"| Fig. 3 ({ctx.wb.profile.name}, {n} seeds): cumulative successful episodes, best "
            "configuration per method |\n|---|\n| ![Fig. 3](figures/fig3_ablation.png) |\n\n"
            + _fig3_table(ctx) + "\n" + _fig3_bullets(ctx))


HEALTH_CHECK_SEEDS = (0, 1, 2, 3, 4)
"""Issue 10's acceptance check: ours' selected learner on task A, these seeds."""


def results_health(ctx: ResultsContext) -> str:
    """The learner health of Fig. 3's runs that carry it (runs made after the probes
    existed: the selected learner's), per configuration, with the screening's thresholds;
    and issue 10's check (ours selected, task A, seeds 0-4, every learning rate)."""
    from .experiments import screening

    fig3 = ex.with_preset(ctx.fig3)
    if "health_dead_heads" not in fig3 or not fig3["health_dead_heads"].notna().any():
        return ""
    probed = fig3[fig3["health_dead_heads"].notna()]
    table = screening.screening_table(probed.assign(
        method=probed.method + " (" + probed.learner_preset + ")"))
    lines = ["| task | method (learner) | configuration | seeds | successes (mean +- s.e.) | "
             "dead heads | UCB range | novelty ratio | healthy |", "|---" * 9 + "|"]
    for r in table.itertuples():
        point = ", ".join(f"{k.split('.')[-1]}={_rate(v) if 'lr' in k else v}"
                          for k, v in json.loads(r.point).items()) or "-"
        lines.append(f"| {r.task} | {r.method} | {point} | {r.seeds} | {r.mean_successes:.1f} "
                     f"+- {r.sem:.1f} | {r.dead_heads:.3g} | {r.ucb_range:.3g} | "
                     f"{r.novelty_ratio:.4g} | {'yes' if r.healthy else 'no'} |")
    check = probed[(probed.task == "A") & (probed.method == "ours")
                   & (probed.learner_preset == ex.SELECTED)
                   & probed.seed.isin(HEALTH_CHECK_SEEDS)]
    verdicts = []
    for row in screening.screening_table(check).itertuples():
        lr = json.loads(row.point).get("learner.lr")
        where = f"lr {_rate(lr)}: " if lr is not None else ""
        verdicts.append(f"{where}{'healthy' if row.healthy else 'not healthy'} "
                        f"(dead heads {row.dead_heads:.3g}, UCB range {row.ucb_range:.3g}, "
                        f"novelty ratio {row.novelty_ratio:.4g})")
    unprobed = sorted(set(fig3.loc[fig3["health_dead_heads"].isna(), "learner_preset"]))
    return ("Learner health of Fig. 3's runs that carry the probes (medians over seeds of the "
            "per-run medians after the random episodes; healthy: dead heads <= "
            f"{screening.DEAD_HEADS_MAX}, UCB range >= {screening.UCB_RANGE_MIN:g}, novelty "
            f"ratio > {screening.NOVELTY_RATIO_MIN:g}, the screening's thresholds)"
            + (f"; the {', '.join(unprobed)} rows were run before the probes existed" if
               unprobed else "") + ":\n\n" + "\n".join(lines) + "\n\n"
            + f"Issue 10's check, ours' selected learner on task A, seeds "
            f"{HEALTH_CHECK_SEEDS[0]}-{HEALTH_CHECK_SEEDS[-1]}: "
            + ("; ".join(verdicts) if verdicts else "not run yet") + ".\n")


def results_robot(ctx: ResultsContext) -> str:
    """The emulated robot: the two figures and C11 per abort threshold."""
    if ctx.robot is None:
        return ""
    every = ex.with_preset(ctx.robot)
    presets = ex.table_presets(every)
    runs = every[every.learner_preset == presets[0]]
    n = runs["seed"].nunique()
    table = ex.robot_abort_table(runs)
    share = table[f"share with both pegs in by {ex.ROBOT_STEPS} steps"]
    lines = []
    for (scale, g), (_, row) in zip(runs.groupby("abort_scale"), table.iterrows(), strict=True):
        first = ex.first_success_steps(g)
        ok = np.isfinite(first)
        guard = (f"{row['force threshold (N)']:g} N / {row['torque threshold (N m)']:g} N m"
                 + (" (our default)" if scale == 1.0 else ""))
        span = (_n(first[ok].min(), 0) if ok.sum() == 1 else
                f"{_n(first[ok].min(), 0)}-{_n(first[ok].max(), 0)}") if ok.any() else ""
        got = (f"{int(ok.sum())} of {len(g)} seed{'s' if len(g) > 1 else ''} insert"
               f"{'' if ok.sum() > 1 else 's'} both pegs, first after {span} steps" if ok.any() else
               f"no seed of {len(g)} inserts both pegs in {int(g.episodes.max())} episodes "
               f"({_n(g.steps.max(), 0)} steps)")
        lines.append(f"at {guard}: {got} ({row['aborted actions (share)']:.0%} of the actions "
                     "aborted)")
    c11 = [v for c, v in ctx.verdicts.items() if c.startswith("C11 (emulated, abort at")
           and ("literal equations" not in c or len(presets) == 1)]
    verdicts = sorted({v.verdict for v in c11})
    judged = f"*{' / '.join(verdicts)}*" if verdicts else "not judged yet"
    within = ("0 at every threshold" if (share == 0).all() else
              ", ".join(f"{s:.0%} at {f:g} N" for f, s in
                        zip(table["force threshold (N)"], share, strict=True)))
    return (f"| Robot experiment, **emulated** ({ctx.wb.profile.name}): one run, seed 0 | "
            f"C11's sensitivity to the abort threshold, {n} seeds each |\n|---|---|\n"
            "| ![robot log](figures/robot_log.png) | "
            "![abort sensitivity](figures/robot_abort_sensitivity.png) |\n\n"
            f"- C11 {judged} on the emulation, per force-torque guard: "
            + "; ".join(lines) + f". The share of seeds within the paper's "
            f"{_n(ex.ROBOT_STEPS, 0)} steps is {within}. The paper's threshold is not given."
            + (f" Learner: {presets[0]}." if len(presets) > 1 else "") + "\n"
            + (_robot_literal_bullet(ctx, every[every.learner_preset == presets[1]])
               if len(presets) > 1 else ""))


def _robot_literal_bullet(ctx: ResultsContext, runs: pd.DataFrame) -> str:
    """One line: the robot runs on the paper's literal equations, beside the selected ones."""
    table = ex.robot_abort_table(runs)
    verdicts = sorted({v.verdict for c, v in ctx.verdicts.items()
                       if c.startswith("C11 (emulated, abort at") and "literal equations" in c})
    cells = ", ".join(f"{r['successful episodes (mean)']:.1f} successful episodes at "
                      f"{r['force threshold (N)']:g} N" for _, r in table.iterrows())
    return (f"- On the paper's literal equations ({runs.seed.nunique()} seeds each): {cells}; "
            f"C11 *{' / '.join(verdicts)}*.\n")


def _fig5_table(ctx: ResultsContext) -> str:
    """Success AUC per variant and task on the leading learner's exploration data (selected
    where it is there), the literal learner's data-driven variants as extra rows."""
    assert ctx.fig5 is not None  # the caller returns early without Fig. 5's table
    presets = ex.fig5_presets(ctx.fig5)
    fig5, summary = ctx.fig5_view(presets[0])
    tasks = sorted(fig5.task.unique())
    horizon = {t: int(summary[summary.task == t].horizon_episodes.iloc[0]) for t in tasks}
    lines = ["| variant | " + " | ".join(f"task {t}, over {horizon[t]} episodes" for t in tasks)
             + " | policies succeeding at the end (" + " / ".join(tasks) + ") |",
             "|---" * (len(tasks) + 2) + "|"]
    views = [(presets[0], fig5, summary, list(fig5.variant.unique()))]
    if len(presets) > 1:
        lit, lit_summary = ctx.fig5_view(presets[1])
        views.append((presets[1], lit, lit_summary,
                      [v for v in lit.variant.unique() if ex.uses_demos(v)]))
    for preset, view, summ, variants in views:
        own = preset != presets[0]
        for variant in _ordered(variants, tuple(VARIANT_LABELS)):
            cells, ends, note = [], [], ""
            for t in tasks:
                row = summ[(summ.task == t) & (summ.variant == variant)]
                runs = view[(view.task == t) & (view.variant == variant)]
                if row.empty:
                    cells.append("-")
                    ends.append("-")
                    continue
                r = row.iloc[0]
                cell = "-" if variant == "bc" else f"{r.auc_mean:.2f} +- {r.auc_sem:.2f}"
                if own and variant != "bc" and int(r.horizon_episodes) != horizon[t]:
                    cell += f" (over {int(r.horizon_episodes)})"
                cells.append(f"**{cell}**" if variant == "ddpgfd" and not own else cell)
                ends.append(str(int((runs.final_success_rate >= 0.5).sum())))
                top = runs.final_success_rate.max()
                if variant == "bc" and 0 < top < 0.5:
                    note = f" (best seed's final success rate: {top:g} on {t})"
            label = VARIANT_LABELS.get(variant, variant)
            if len(presets) > 1 and ex.uses_demos(variant):
                label += f" ({preset} learner's data)"
            lines.append(f"| {label} | " + " | ".join(cells) +
                         f" | {' / '.join(ends)} of {view.seed.nunique()}{note} |")
    fd = fig5[fig5.variant == "ddpgfd"].groupby("task").offset_episodes.max()
    offsets = ", ".join(f"{int(k)} on {t}" for t, k in fd.items())
    p = ctx.wb.profile
    evals = _plural(p.ddpg_eval_episodes, "evaluation episode")
    return ("\"Learns faster\" is the mean over episodes of the 0/1 \"this seed's policy "
            f"succeeds\" step function ({evals}, success rate >= 0.5), over the range every "
            "variant covers, with DDPGfD charged its "
            f"exploration episodes ({offsets}):\n\n" + "\n".join(lines) + "\n")


def _fig5_bullets(ctx: ResultsContext) -> str:
    assert ctx.fig5 is not None  # the caller returns early without Fig. 5's table
    presets = ex.fig5_presets(ctx.fig5)
    (fig5, summary), p, out = ctx.fig5_view(presets[0]), ctx.wb.profile, []
    untagged = {c: v for c, v in ctx.verdicts.items() if "(literal equations)" not in c
                or len(presets) == 1}
    tasks = sorted(fig5.task.unique())
    for t in tasks:
        c5 = [v for c, v in ctx.verdicts.items() if c.startswith(f"C5 task {t}:")]
        if not c5:
            continue
        eff = sorted(v.effect for v in c5)
        scratch = fig5[(fig5.task == t) & fig5.variant.str.startswith("scratch")]
        ends = scratch.groupby("variant").final_success_rate.apply(lambda s: int((s >= .5).sum()))
        steps = p.ddpg_steps.get(t)
        out.append(f"C5 task {t}: DDPGfD - DDPG from scratch = {_signed(eff[0], 2)} to "
                   f"{_signed(eff[-1], 2)} over the {_plural(len(c5), 'noise')}, "
                   + ", ".join(sorted({f"*{v.verdict}*" for v in c5})) + "; DDPG from scratch "
                   f"ends with a successful policy in {ends.min()}-{ends.max()} of "
                   f"{scratch.seed.nunique()} seeds"
                   + (f" within {steps / 1000:g}k steps" if steps else "") + ".")
    by_steps = _fig5_steps_bullet(summary)
    if by_steps:
        out.append(by_steps)
    c6 = next((v for c, v in untagged.items() if c.startswith("C6")), None)
    if c6:
        out.append(f"C6 *{c6.verdict}*: the gain over the best DDPG is "
                   f"{'larger' if c6.effect > 0 else 'smaller'} on B than on A "
                   f"({_signed(c6.effect, 2)}, {_ci(c6, 2)}); the paper reports a larger gain "
                   "on B.")
    c7 = {c.split(":")[0][3:]: v for c, v in untagged.items() if c.startswith("C7")}
    if c7:
        auc = summary.set_index(["task", "variant"]).auc_mean
        out.append("C7 (DDPGfD on the data without a single successful episode vs the best "
                   "DDPG): " + "; ".join(f"{k} {_signed(v.effect, 2)}, {_ci(v, 2)}, "
                                         f"*{v.verdict}*" for k, v in c7.items()) +
                   ". Success AUC without / with the successes: " + ", ".join(
                       f"{auc[(t, 'ddpgfd no-success')]:.2f} vs {auc[(t, 'ddpgfd')]:.2f} on {t}"
                       for t in tasks if (t, "ddpgfd no-success") in auc.index) + ".")
    for t in tasks:
        v = ctx.claim(f"C8 task {t}: behaviour cloning fails (final success rate < 0.1)")
        if v:
            bc = fig5[(fig5.task == t) & (fig5.variant == "bc")].final_success_rate
            out.append(f"C8 task {t} *{v.verdict}*: behaviour cloning's mean final success "
                       f"rate {v.effect:.2f} (best seed {bc.max():g}), CI {_ci(v, 2)} against "
                       "the 0.1 bound.")
    fd = fig5[fig5.variant == "ddpgfd"]
    if len(fd):
        ends = fd.groupby("task").final_success_rate.apply(lambda s: int((s >= .5).sum()))
        demos = ctx.wb.read_table("fig5_demos") if (ctx.wb.paths.data /
                                                    "fig5_demos.csv").is_file() else None
        if demos is not None:
            demos = ex.with_preset(demos)
            demos = demos[demos.learner_preset == presets[0]]
        same = (demos is not None and not demos.empty
                and demos.hash.isin(ctx.fig3.hash).all())
        out.append("DDPGfD ends with a successful policy in " + " / ".join(
            f"{k} of {fd[fd.task == t].seed.nunique()} seeds on {t}" for t, k in ends.items())
            + ("; its exploration data are Fig. 3's runs of the same config hash ("
               + ", ".join(f"seed {r.seed} on {r.task}" for r in demos.itertuples()) + ")"
               if demos is not None and same else "") + ".")
    if len(presets) > 1:
        out.append(_fig5_literal_bullet(ctx, presets[1]))
    return "".join(f"- {b}\n" for b in out)


def _fig5_steps_bullet(summ: pd.DataFrame) -> str:
    """One line, descriptive: Fig. 5's success AUC over env steps (samples) instead of
    episodes, DDPGfD against DDPG from scratch, from one view's
    :func:`~.experiments.fig5_summary`; empty when the table lacks the env steps."""
    if "auc_steps_mean" not in summ:
        return ""
    parts = []
    for t, g in summ.groupby("task"):
        scratch = g[g.variant.str.startswith("scratch")]
        fd = g[g.variant == "ddpgfd"]
        if scratch.empty or fd.empty:
            continue
        parts.append(f"on {t} over {int(g.horizon_env_steps.iloc[0]):,} steps DDPGfD "
                     f"{fd.auc_steps_mean.iloc[0]:.2f} vs DDPG from scratch "
                     f"{scratch.auc_steps_mean.min():.2f}-{scratch.auc_steps_mean.max():.2f} "
                     f"(over episodes {fd.auc_mean.iloc[0]:.2f} vs "
                     f"{scratch.auc_mean.min():.2f}-{scratch.auc_mean.max():.2f})")
    if not parts:
        return ""
    return ("Counted in env steps (samples, the exploration data's steps charged to DDPGfD) "
            "instead of episodes, descriptive only (C5-C7 are judged on episodes, as the "
            "paper's plot): success AUC " + "; ".join(parts) + ".")


def _fig5_literal_bullet(ctx: ResultsContext, preset: str) -> str:
    """One line: C5-C8 on the literal learner's exploration data, beside the selected one."""
    got: dict[str, list[str]] = {}
    for c, v in ctx.verdicts.items():
        if c[:2] in ("C5", "C6", "C7", "C8") and "(literal equations)" in c:
            got.setdefault(c[:2], []).append(v.verdict)
    parts = [f"{k} " + " / ".join(f"*{x}*" for x in sorted(set(vs)))
             for k, vs in sorted(got.items())]
    view, summary = ctx.fig5_view(preset)
    summ = summary.set_index(["task", "variant"]).auc_mean
    auc = ", ".join(f"{summ[(t, 'ddpgfd')]:.2f} on {t}" for t in sorted(view.task.unique())
                    if (t, "ddpgfd") in summ.index)
    return (f"On the paper's literal equations' exploration data (the {preset} rows), DDPGfD's "
            f"success AUC is {auc}; " + "; ".join(parts) + ".")


def results_fig5(ctx: ResultsContext) -> str:
    """Fig. 5: the figure, the success-AUC table and the C5-C8 bullets."""
    if ctx.fig5 is None:
        return ""
    n = ctx.fig5.seed.nunique()
    return (f"| Fig. 5 ({ctx.wb.profile.name}, {n} seeds): ratio of seeds whose DDPG policy "
            "succeeds |\n|---|\n| ![Fig. 5](figures/fig5_policy_learning.png) |\n\n"
            + _fig5_table(ctx) + "\n" + _fig5_bullets(ctx))


def results_fig4(ctx: ResultsContext) -> str:
    """Fig. 4: the figure and the successful episodes per steering condition."""
    if ctx.fig4 is None:
        return ""
    fig4, n = ctx.fig4, ctx.fig4.seed.nunique()
    presets = ex.fig4_presets(fig4)
    view = ex.with_preset(fig4)
    conds = list(dict.fromkeys(view.condition))
    base = ex.best_baseline(ctx.fig3)
    head = " | ".join(f"{p} learner" for p in presets) if len(presets) > 1 else \
        "successful episodes"
    rows = [f"| {c} | " + " | ".join(
        _mean_se(view[(view.condition == c) & (view.learner_preset == p)].successes)
        for p in presets) + " |" for c in conds]
    rows.append(f"| best Fig. 3 baseline ({base}) | " + " | ".join(
        _mean_se(ctx.best_runs("A", base, p).successes) for p in presets) + " |")
    which = ("ours' best task-A configuration with each learner (selected: the screening's "
             "choice; literal: the paper's equations)" if len(presets) > 1
             else "ours' best task-A configuration")
    return (f"| Fig. 4 ({ctx.wb.profile.name}, {n} seeds): corrupted steering on task A |\n"
            "|---|\n| ![Fig. 4](figures/fig4_steering.png) |\n\n"
            f"Successful episodes of {int(fig4.episodes.max())} (mean +- s.e. over "
            f"{_seeds(fig4)}), {which} under each steering "
            "perturbation; verdicts C2-C4 in the claims table below:\n\n"
            f"| condition | {head} |\n|---|" + "---|" * len(presets) + "\n"
            + "\n".join(rows) + "\n")


RESULTS_BLOCKS = (results_status, results_fig3, results_health, results_robot, results_fig5,
                  results_fig4)
"""The results section of ``RESULTS.md``, block by block (each ``ResultsContext -> markdown``,
empty when its table is missing); add a block by adding a function here."""


def results_section(wb: Workbook, claims: pd.DataFrame | None = None) -> str:
    """The results section of ``RESULTS.md`` (above its claims table), from the tables in
    ``data/``."""
    ctx = ResultsContext.load(wb, claims)
    blocks = [b for b in (block(ctx) for block in RESULTS_BLOCKS) if b]
    return "\n".join(blocks) + (f"\nThe claims table below is written by `05_replication_report`"
                                f" from the {wb.profile.name} profile's tables.\n")


# ---- the figure index ------------------------------------------------------------------------
INDEX_NAME = "README.md"
"""The figure index's file name in each profile's figures folder."""

THUMB_WIDTH = 360
"""Thumbnail width in the index, in pixels."""


def _link(target: Path, start: Path, text: str) -> str:
    """A markdown link from the folder ``start`` to ``target`` (relative, POSIX)."""
    return f"[{text}]({Path(os.path.relpath(target, start)).as_posix()})"


def _seeds_text(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return "seeds " + ", ".join(map(str, seeds)) if seeds else ""


def _provenance(entry: dict[str, Any] | None) -> list[str]:
    """The manifest's record of a figure as index lines: commit, runs, their config hashes."""
    if not entry:
        return ["- provenance: not recorded in `manifest.json`"]
    hashes = list(entry.get("config_hashes", []))
    c = str(entry.get("commit", ""))
    commit = f"recorded by commit `{c[:12]}{'+dirty' if c.endswith('+dirty') else ''}`" \
        if c else ""
    if not hashes:
        return [f"- provenance: {commit or 'no commit recorded'} (no sweep behind it)"]
    parts = [_plural(len(hashes), "run")]
    if entry.get("seeds"):
        parts.append(_seeds_text(list(entry["seeds"])))
    if entry.get("runs_wall_s") is not None:
        parts.append(f"{float(entry['runs_wall_s']):,.0f} core-seconds of runs")
    lines = ["- runs: " + ", ".join(parts) + (f"; {commit}" if commit else "")]
    if hashes:
        lines += ["", "  <details><summary>config hashes (run directories "
                  "<code>data/runs/&lt;kind&gt;-&lt;hash&gt;/</code>)</summary>", "",
                  "  " + " ".join(f"`{h}`" for h in hashes), "", "  </details>"]
    return lines


def figure_index(wb: Workbook) -> str:
    """The figure index of ``wb``'s profile as markdown (see :func:`write_figure_index`)."""
    from .paths import ROOT
    from .workbook.figures import FIGURES, claims_line

    figs, data = wb.paths.figures, wb.paths.data
    manifest_path = figs / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    name = wb.profile.name
    verdicts = figs / "replication_report.md"
    verdicts_ref = _link(verdicts, figs, verdicts.name) if verdicts.is_file() else \
        f"`{verdicts.name}` (not written yet)"
    out = [f"# Figures ({name} profile)", "",
           "Every figure of this folder: what to look at, which claims it judges, the notebook "
           "that draws it, the tables it is drawn from and the runs behind it (config hashes "
           "from `manifest.json`). Written by `notebooks/05_replication_report.ipynb` "
           "(`pegexplore.report.write_figure_index`) from the figure registry "
           f"`lib/pegexplore/workbook/figures.py`; the verdicts are in {verdicts_ref}. "
           f"Executed notebooks, as HTML: `build/{name}/html/` after `make figures"
           f"{'' if name == 'default' else ' PROFILE=' + name}`.", ""]
    missing = []
    for fig in FIGURES:
        if not fig.drawn_for(name):
            continue
        thumb = figs / fig.files()[0]
        if not thumb.is_file():
            missing.append(fig)
            continue
        rel = thumb.name
        files = " · ".join(_link(figs / f, figs, f.rsplit(".", 1)[1]) for f in fig.files()
                           if (figs / f).is_file())
        out += [f"## {fig.title}", "",
                f'<a href="{rel}"><img src="{rel}" width="{THUMB_WIDTH}" alt="{fig.stem}"></a>',
                "", f"{fig.caption}  ", claims_line(fig), ""]
        if fig.notebook:
            nb = ROOT / "notebooks" / f"{fig.notebook}.ipynb"
            out.append(f"- notebook: {_link(nb, figs, f'notebooks/{fig.notebook}.ipynb')} "
                       f"(`{fig.plot}`)")
        else:
            out.append(f"- drawn by `{fig.made_by}` (`{fig.plot}`)")
        tables = [(_link(data / t, figs, t) if (data / t).is_file() else f"`{t}` (not written "
                   "yet)") for t in fig.tables]
        out.append("- tables: " + (", ".join(tables) if tables else "none (drawn from a fresh "
                                   "run, not from a table)"))
        out.append(f"- files: {files}")
        if fig.notebook:
            out += _provenance(manifest.get(fig.stem))
        out.append("")
    if missing:
        out += ["## Not drawn yet", ""] + \
            [f"- {f.title} (`{f.stem}`, notebook `{f.notebook or f.made_by}`)" for f in missing]
        out.append("")
    return "\n".join(out)


def write_figure_index(wb: Workbook) -> Path:
    """Write ``figures/README.md`` (``figures/<profile>/README.md``): every figure of the
    profile as a thumbnail link with its two-line caption (what to look at; which claims it
    judges), its notebook, its tables and its runs' config hashes from the manifest, so a
    reader goes from a picture to the runs behind it. Deterministic: the same figures,
    tables and manifest give the same bytes."""
    return wb.write_text(INDEX_NAME, figure_index(wb))


# ---- data/screening.md: the collapse table and the screening's tables -----------------------
HEALTH_NAME = "screening.md"
"""The file :func:`write_health_results` writes in the profile's data folder, beside
``screening_runs.csv``."""
COLLAPSE_EPISODES = (20, 40, 60, 80, 100)
"""Episodes (done) of :func:`collapse_table`'s rows (issue 10's first table)."""


def _md(df: pd.DataFrame) -> str:
    """A DataFrame as a GitHub markdown table (strings as they are, floats to 3 digits)."""
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return "NaN" if not np.isfinite(v) else f"{v:.3g}"
        return str(v).replace("|", "\\|")
    lines = ["| " + " | ".join(map(str, df.columns)) + " |",
             "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |"
              for row in df.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def collapse_table(runs: pd.DataFrame, method: str = "ours",
                   episodes: tuple[int, ...] | None = None) -> pd.DataFrame:
    """Issue 10's first table from the literal runs of ``method`` (``changes == 0`` of the
    screening's table) and their ``health_series``: per episode (done), the mean successes so
    far and the medians over seeds of dead heads, max_a mean range (``mean_range``) and
    kappa * spread at the UCB's argmax (``ucb_spread``). ``episodes``: default
    :data:`COLLAPSE_EPISODES`, or every probed episode when the runs reach none of them (the
    smoke profile's)."""
    from .experiments.screening_plot import series_matrix

    rows = runs[(runs.method == method) & (runs["changes"] == 0)]
    out = []
    cols = {}
    for m in ("dead_heads", "mean_range", "ucb_spread", "ucb_range"):
        x, v = series_matrix(rows, m)
        cols[m] = dict(zip(x.tolist(), v.T, strict=True)) if x.size else {}
    if episodes is None:
        episodes = tuple(e for e in COLLAPSE_EPISODES if e in cols["dead_heads"]) or \
            tuple(cols["dead_heads"])
    for e in episodes:
        if e not in cols["dead_heads"]:
            continue
        so_far = [str(s)[:e].count("1") for s in rows["success"]]
        out.append({"episode": e, "seeds": len(rows),
                    "successes so far (mean)": float(np.mean(so_far)),
                    **{label: float(np.nanmedian(cols[m][e])) if e in cols[m] else np.nan
                       for m, label in (("dead_heads", "dead heads (median)"),
                                        ("mean_range", "max_a mean range (median)"),
                                        ("ucb_spread", "kappa * spread at argmax (median)"),
                                        ("ucb_range", "UCB range (median)"))}})
    return pd.DataFrame(out)


def screening_markdown(runs: pd.DataFrame) -> str:
    """The screening's per-configuration table and each method's selection as markdown."""
    from .experiments.screening import screening_table, select_configs

    table = screening_table(runs)
    sel = select_configs(runs)

    def point(p: str) -> str:
        d = json.loads(p) if p else {}
        return ", ".join(f"{k.removeprefix('learner.')}={v}" for k, v in d.items()) or "-"

    per = pd.DataFrame({
        "method": table["method"], "configuration": [point(p) for p in table["point"]],
        "seeds": table["seeds"],
        "successes (mean ± s.e.)": [f"{m:.1f} ± {e:.1f}" if np.isfinite(e) else f"{m:.1f}"
                                    for m, e in zip(table["mean_successes"], table["sem"],
                                                    strict=True)],
        "dead heads": table["dead_heads"], "UCB range": table["ucb_range"],
        "novelty ratio": table["novelty_ratio"],
        "healthy": ["yes" if h else "no" for h in table["healthy"]]})
    chosen = pd.DataFrame({
        "method": sel["method"], "selected configuration": [point(p) for p in sel["point"]],
        "selection": sel["selection"], "successes (mean)": sel["mean_successes"]})
    return ("Per configuration (medians over seeds of the per-run medians after the random "
            "episodes):\n\n" + _md(per) + "\nSelection:\n\n" + _md(chosen))


def health_block(runs: pd.DataFrame, source: str = "data/screening_runs.csv") -> str:
    """The generated tables of ``data/screening.md``: issue 10's collapse table reproduced
    from the literal ``ours`` runs of the screening, then the screening's table and
    selection."""
    seeds = ", ".join(str(s) for s in sorted(runs["seed"].unique()))
    return (f"*Generated by `pegexplore.report.health_block` from `{source}` ({len(runs)} "
            f"runs; seeds {seeds}); do not edit.*\n\n"
            "Literal `ours` (the paper's equations) over its episodes:\n\n" +
            _md(collapse_table(runs)) + "\n" + screening_markdown(runs))


def health_markdown(wb: Workbook, runs: pd.DataFrame) -> str:
    """The whole of ``data/screening.md`` (``data/<profile>/screening.md``): a title, a link
    to the protocol and :func:`health_block` of ``runs``."""
    root = wb.paths.root
    doc = Path(os.path.relpath(root / "docs" / "learner-health.md", wb.paths.data)).as_posix()
    return (f"# Learner health: the screening's tables ({wb.profile.name} profile)\n\n"
            f"The protocol, the measures and the selection rule: [`docs/learner-health.md`]"
            f"({doc}).\n\n" + health_block(runs, _screening_source(wb)))


def _screening_source(wb: Workbook) -> str:
    """The screening table's path from the workbook's top folder (``data/screening_runs.csv``
    for the default profile)."""
    return (wb.paths.data / "screening_runs.csv").relative_to(wb.paths.root).as_posix()


def write_health_results(wb: Workbook) -> str | None:
    """Write ``screening.md`` (:data:`HEALTH_NAME`) in the profile's data folder from its
    ``screening_runs.csv``, whole; return :func:`health_block` (None without the table)."""
    from .io import atomic_write_text

    path = wb.paths.data / "screening_runs.csv"
    if not path.is_file():
        return None
    runs = wb.read_table("screening_runs")
    atomic_write_text(wb.paths.data / HEALTH_NAME, health_markdown(wb, runs))
    return health_block(runs, _screening_source(wb))
