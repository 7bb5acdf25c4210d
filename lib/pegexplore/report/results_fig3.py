"""``RESULTS.md``'s Fig. 3 block: the figure, the best configuration of each method and the
C1/C9/C10/C12 bullets."""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np
import pandas as pd

from .. import experiments as ex
from .claims_fig3 import control_rate
from .claims_later import design_views
from .context import METHOD_LABELS, ResultsContext, verdict_on_tasks
from .formatting import ci, lr_text, mean_se, median_text, num, ordered, seeds_text, signed
from .rule import MARGIN


def task_preset(fig3: pd.DataFrame, task: str) -> str:
    """The learner preset C1/C12 are judged on for ``task``: selected where the table has
    those rows (methods without a selection fall back to their literal rows)."""
    return ex.SELECTED if ex.has_selected(fig3, task) else ex.LITERAL


def fig3_table(ctx: ResultsContext) -> str:
    fig3 = ex.with_preset(ctx.fig3)
    tasks = sorted(fig3.task.unique())
    grid = sorted({v for p in fig3.point for v in json.loads(p).values()})
    head = ("Successful episodes (mean +- s.e. over " + seeds_text(fig3) +
            (", best learning rate of the grid {" + ", ".join(map(lr_text, grid)) + "}"
             if grid else "") + "):\n\n")
    cols = [f"task {t} (of {int(fig3[fig3.task == t].episodes.max())})" for t in tasks]
    lines = ["| method | " + " | ".join(cols) + " | first success, median episode (" +
             " / ".join(tasks) + ") |", "|---" * (len(tasks) + 2) + "|"]
    for m in ordered(list(fig3.method.unique()), ex.PAPER_METHODS):
        presets = [p for p in (ex.SELECTED, ex.LITERAL)
                   if ((fig3.method == m) & (fig3.learner_preset == p)).any()]
        for preset in presets:
            label = METHOD_LABELS.get(m, m) + (
                {ex.SELECTED: ", selected learner", ex.LITERAL: ", literal equations"}[preset]
                if len(presets) > 1 else "")
            lines.append(_fig3_row(fig3, ctx.best_runs, tasks, m, preset, label))
    return head + "\n".join(lines + _v0_selection_rows(ctx, tasks)) + "\n"


def _v0_selection_rows(ctx: ResultsContext, tasks: list[str]) -> list[str]:
    """On v1, where the v1 screening chose another selection: a row per method of its runs
    at the v0 screening's selection (:data:`~pegexplore.experiments.V0_SELECTION_TABLE`),
    the rows made before that screening; none elsewhere."""
    path = ctx.wb.paths.data / f"{ex.V0_SELECTION_TABLE}.csv"
    if ctx.version != "v1" or not path.is_file():
        return []
    table = ex.with_preset(ctx.wb.read_table(ex.V0_SELECTION_TABLE))
    best = ex.BestRuns(table)
    return [_fig3_row(table, best, tasks, m, ex.SELECTED,
                      f"{METHOD_LABELS.get(m, m)}, the v0 screening's selection (run before "
                      "the v1 screening chose another)")
            for m in ordered(list(table.method.unique()), ex.PAPER_METHODS)]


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
        cell = mean_se(runs.successes)
        point = json.loads(runs.iloc[0].point)
        n_points = fig3[(fig3.task == t) & (fig3.method == m)
                        & (fig3.learner_preset == preset)].point.nunique()
        if "learner.lr" in point and n_points > 1:
            cell += f" (lr {lr_text(point['learner.lr'])})"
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


def fig3_bullets(ctx: ResultsContext) -> str:
    fig3, out = ctx.fig3, []
    tasks = sorted(fig3.task.unique())
    c1 = "C1 task {}{}: ours > {} (successful episodes)"
    greedy = {t: c1.format(t, ctx.fig3_tag(t), "ucb-greedy") for t in tasks
              if ctx.claim(c1.format(t, ctx.fig3_tag(t), "ucb-greedy"))}
    if greedy:
        vs = [ctx.verdicts[c] for c in greedy.values()]
        lead = ("**Trajectory optimisation over the UCB is what helps**: "
                if all(v.verdict == "supported" for v in vs) else "")
        effects = " and ".join(
            f"{signed(v.effect)} on {t}" + (f" (95% BCa CI {ci(v)})" if i == 0 else
                                              f" ({ci(v)})")
            for i, (t, v) in enumerate(zip(greedy, vs, strict=True)))
        paper = ", as in the paper" if all(v.verdict == "supported" for v in vs) else ""
        out.append(f"{lead}ours - UCB-greedy = {effects} successful episodes: C1 vs UCB-greedy "
                   f"{verdict_on_tasks(ctx, greedy)}{paper}.")
    qnet = {t: c1.format(t, ctx.fig3_tag(t), "qnet") for t in tasks
            if ctx.claim(c1.format(t, ctx.fig3_tag(t), "qnet"))}
    if qnet:
        out.append(_qnet_bullet(ctx, qnet))
    out += literal_bullets(ctx)
    out += design_bullets(ctx)
    c12 = "C12 task {}{}: ours visits near the holes more than {} (share of visited states)"
    parts = []
    for base in ("ucb-greedy", "qnet"):
        names = {t: c12.format(t, ctx.fig3_tag(t), base) for t in tasks
                 if ctx.claim(c12.format(t, ctx.fig3_tag(t), base))}
        if names:
            signs = {np.sign(ctx.verdicts[c].effect) for c in names.values()}
            how = {1.0: "more often than", -1.0: "less often than"}.get(
                signs.pop(), "as often as") if len(signs) == 1 else "vs"
            parts.append(f"{how} {METHOD_LABELS.get(base, base).split(' (')[0]} "
                         f"({verdict_on_tasks(ctx, names)})")
    if parts:
        out.append("C12: ours puts a peg tip near a hole " + ", ".join(parts) + ".")
    return "".join(f"- {b}\n" for b in out)


def _first_success_median(runs: pd.DataFrame) -> str:
    """Median episode of the first success over the seeds that have one ("-" for none)."""
    first = runs.first_success_episode.to_numpy(np.float64)
    return median_text(float(np.median(first[first >= 0]))) if (first >= 0).any() else "-"


def _same_ordering(ctx: ResultsContext, tasks: Sequence[str]) -> bool:
    """Whether ours and qnet are ordered as their best configurations at every grid point of
    ``tasks``, each method on the learner its best runs come from (:class:`~.experiments.
    BestRuns`: the selected one where it has rows, else the literal one)."""
    rows, best_runs = ctx.best_runs.runs, ctx.best_runs
    for t in tasks:
        p = task_preset(ctx.fig3, t)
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
    med = [f"{_first_success_median(ctx.best_runs(t, 'qnet', task_preset(fig3, t)))} vs "
           f"{_first_success_median(ctx.best_runs(t, 'ours', task_preset(fig3, t)))} on {t}"
           for t in qnet]
    effects = " and ".join(f"{signed(v.effect)} on {t} ({ci(v)})"
                           for t, v in zip(qnet, vs, strict=True))

    def q(t: str, m: str) -> str:
        return ", ".join(f"{x}%" for x in _quarters(ctx.best_runs(t, m, task_preset(fig3, t))))

    quarters = "; ".join(f"on {t} ours {q(t, 'ours')} (Q-net: {q(t, 'qnet')})" for t in qnet)
    grid = ("The learning-rate grid does not explain it (every rate gives the same "
            "ordering)." if _same_ordering(ctx, list(qnet)) else
            "The ordering changes with the learning rate.")
    landscape = (" How the two UCBs differ over a run: `figures/ucb_landscape.png` and \"Why "
                 "ours collapsed\" in `docs/learner-health.md`." if ctx.version == "v0" else "")
    paper = ", the opposite of the paper's Fig. 3" if worse else ""
    return (f"{lead}ith the same planner, the parameter-matched Q-net finds its first success "
            f"at median episode {', '.join(med)} (Q-net vs ours); ours - qnet = {effects}. Per "
            f"quarter of the run, the share of successful episodes is {quarters}. "
            f"C1 vs Q-net {verdict_on_tasks(ctx, qnet)}{paper}. {grid}{landscape}")


def literal_bullets(ctx: ResultsContext) -> list[str]:
    """The C1 verdicts on the paper's literal equations, where the selected ones lead."""
    fig3 = ctx.fig3
    tasks = [t for t in sorted(fig3.task.unique()) if ex.has_selected(fig3, t)]
    if not tasks:
        return []
    parts = []
    for base in ("qnet", "ucb-greedy"):
        names = {t: f"C1 task {t}{ctx.fig3_tag(t)} (literal equations): ours > {base} "
                    "(successful episodes)" for t in tasks}
        names = {t: c for t, c in names.items() if ctx.claim(c)}
        if names:
            parts.append(f"vs {base} {verdict_on_tasks(ctx, names)}")
    got = " and ".join(
        f"{num(ctx.best_runs(t, 'ours', ex.LITERAL).successes.mean())} on {t}"
        for t in tasks)
    sel = " and ".join(
        f"{num(ctx.best_runs(t, 'ours', ex.SELECTED).successes.mean())} on {t}"
        for t in tasks)
    return [f"With the paper's literal equations ours finds {got} successful episodes "
            f"(its selected learner: {sel}); C1 on the literal rows: " + "; ".join(parts)
            + "."] if parts else []


def design_bullets(ctx: ResultsContext) -> list[str]:
    """C9 and C10 on the design table's leading learner (selected where it is there), and a
    line for the literal equations beside it."""
    if ctx.design is None:
        return []
    presets = ex.table_presets(ctx.design)
    out = []
    for preset, where, rows, names in design_views(ctx.design, ctx.design_tag):
        ref = ctx.best_runs("A", "ours", preset).successes.mean()
        c9 = ctx.claim(f"C9 bhat = b lowers performance {where}")
        lit = (" (literal equations, as C9 and C10 are run)"
               if ex.has_selected(ctx.fig3) and len(presets) == 1 else
               f" ({preset} learner)" if len(presets) > 1 else "")
        if c9:
            same = rows[names == "c9-bhat-same"].successes.mean()
            out.append(f"C9 *{c9.verdict}*: with bhat = b ours{lit} finds {num(same)} "
                       f"successful episodes instead of {num(ref)} ({signed(c9.effect)}, "
                       f"{ci(c9)}).")
        for sweep, g in rows[names.str.startswith("c10")].groupby(names, sort=True):
            n = str(sweep).rsplit("-", 1)[-1]
            v = ctx.claim(f"C10 {n} sampled actions do not improve on 100 {where}")
            if v:
                out.append(f"C10{lit if len(presets) > 1 else ''} *{v.verdict}* ({n} sampled "
                           f"actions: {num(g.successes.mean())}, difference {signed(v.effect)} "
                           f"{ci(v)}; the {MARGIN:.0%} no-gain margin is {num(MARGIN * ref)} "
                           "episodes).")
    return out


def results_fig3(ctx: ResultsContext) -> str:
    """Fig. 3: the figure, the best configuration of each method and the C1/C9/C10/C12
    bullets; with Fig. 3's v1 table, the v1 tasks' block first (the headline), then the v0
    tasks' block, titled with what steering to the goal solves there."""
    v1 = ctx.v1_context()
    if v1 is None:
        return _fig3_block(ctx, "Fig. 3", "fig3_ablation")
    rates = ", ".join(f"{rate:.0%} of {t}" for t in sorted(ctx.fig3.task.unique())
                      if (rate := control_rate(ctx.fig3, t)) is not None)
    return (_fig3_block(v1, "Fig. 3 on the calibrated v1 tasks, the headline",
                        "fig3_ablation_v1") + "\n"
            + _fig3_block(ctx, "Fig. 3 on the v0 tasks", "fig3_ablation",
                          f"; steering to the goal solves {rates}" if rates else ""))


def _fig3_block(ctx: ResultsContext, title: str, stem: str, note: str = "") -> str:
    n = ctx.fig3["seed"].nunique()
    return (f"| {title} ({ctx.wb.profile.name}, {n} seeds{note}): cumulative successful "
            f"episodes, best configuration per method |\n|---|\n| ![Fig. 3](figures/{stem}.png)"
            " |\n\n" + fig3_table(ctx) + "\n" + fig3_bullets(ctx))
