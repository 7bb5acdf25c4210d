"""``RESULTS.md``'s blocks of the emulated robot (C11 per abort threshold) and of Fig. 4
(successful episodes per steering condition)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import experiments as ex
from .claims_later import robot_abort_prefix
from .context import ResultsContext
from .formatting import mean_se, num, seeds_text


def results_robot(ctx: ResultsContext) -> str:
    """The emulated robot: the two figures and C11 per abort threshold; on the v1 tasks
    first where their table is written, v0's beside them."""
    blocks = []
    if ctx.robot_v1 is not None:
        blocks.append(_robot_block(ctx, ctx.robot_v1, "v1"))
    if ctx.robot is not None:
        blocks.append(_robot_block(ctx, ctx.robot, "" if ctx.robot_v1 is None else "v0"))
    return "\n".join(blocks)


def _robot_block(ctx: ResultsContext, every: pd.DataFrame, version: str) -> str:
    """One task version's robot block (``version`` tags it; empty: the only one)."""
    every = ex.with_preset(every)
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
        span = (num(first[ok].min(), 0) if ok.sum() == 1 else
                f"{num(first[ok].min(), 0)}-{num(first[ok].max(), 0)}") if ok.any() else ""
        got = (f"{int(ok.sum())} of {len(g)} seed{'s' if len(g) > 1 else ''} insert"
               f"{'' if ok.sum() > 1 else 's'} both pegs, first after {span} steps" if ok.any() else
               f"no seed of {len(g)} inserts both pegs in {int(g.episodes.max())} episodes "
               f"({num(g.steps.max(), 0)} steps)")
        lines.append(f"at {guard}: {got} ({row['aborted actions (share)']:.0%} of the actions "
                     "aborted)")
    prefix = robot_abort_prefix(version)
    c11 = [v for c, v in ctx.verdicts.items() if c.startswith(prefix)
           and ("literal equations" not in c or len(presets) == 1)]
    verdicts = sorted({v.verdict for v in c11})
    judged = f"*{' / '.join(verdicts)}*" if verdicts else "not judged yet"
    within = ("0 at every threshold" if (share == 0).all() else
              ", ".join(f"{s:.0%} at {f:g} N" for f, s in
                        zip(table["force threshold (N)"], share, strict=True)))
    first_step = table.get(FIRST_UPDATE)
    started = ("" if first_step is None else
               f" The learner's first gradient step: by run step {num(first_step.max(), 0)} on "
               "every seed." if first_step.notna().all() else
               " The learner took no gradient step on some seed.")
    where, fig = (f", {version} tasks" if version else ""), version or "v0"
    return (f"| Robot experiment, **emulated** ({ctx.wb.profile.name}{where}): one run, seed 0 | "
            f"C11's sensitivity to the abort threshold, {n} seeds each |\n|---|---|\n"
            f"| ![robot log](figures/{ex.robot_output('robot_log.png', fig)}) | "
            "![abort sensitivity]"
            f"(figures/{ex.robot_output('robot_abort_sensitivity.png', fig)}) |\n\n"
            f"- C11 {judged} on the emulation, per force-torque guard: "
            + "; ".join(lines) + f". The share of seeds within the paper's "
            f"{num(ex.ROBOT_STEPS, 0)} steps is {within}. The paper's threshold is not given."
            + started + (f" Learner: {presets[0]}." if len(presets) > 1 else "") + "\n"
            + (robot_literal_bullet(ctx, every[every.learner_preset == presets[1]], prefix)
               if len(presets) > 1 else ""))


FIRST_UPDATE = "first gradient step (max over seeds)"
"""The column of :func:`~pegexplore.experiments.robot_abort_table` the block reads."""


def robot_literal_bullet(ctx: ResultsContext, runs: pd.DataFrame,
                         prefix: str = "C11 (emulated, abort at") -> str:
    """One line: the robot runs on the paper's literal equations, beside the selected ones
    (their verdicts' labels begin with ``prefix``)."""
    table = ex.robot_abort_table(runs)
    verdicts = sorted({v.verdict for c, v in ctx.verdicts.items()
                       if c.startswith(prefix) and "literal equations" in c})
    cells = ", ".join(f"{r['successful episodes (mean)']:.1f} successful episodes at "
                      f"{r['force threshold (N)']:g} N" for _, r in table.iterrows())
    return (f"- On the paper's literal equations ({runs.seed.nunique()} seeds each): {cells}; "
            f"C11 *{' / '.join(verdicts)}*.\n")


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
        mean_se(view[(view.condition == c) & (view.learner_preset == p)].successes)
        for p in presets) + " |" for c in conds]
    rows.append(f"| best Fig. 3 baseline ({base}) | " + " | ".join(
        mean_se(ctx.best_runs("A", base, p).successes) for p in presets) + " |")
    which = ("ours' best task-A configuration with each learner (selected: the screening's "
             "choice; literal: the paper's equations)" if len(presets) > 1
             else "ours' best task-A configuration")
    return (f"| Fig. 4 ({ctx.wb.profile.name}, {n} seeds): corrupted steering on task A |\n"
            "|---|\n| ![Fig. 4](figures/fig4_steering.png) |\n\n"
            f"Successful episodes of {int(fig4.episodes.max())} (mean +- s.e. over "
            f"{seeds_text(fig4)}), {which} under each steering "
            "perturbation; verdicts C2-C4 in the claims table below:\n\n"
            f"| condition | {head} |\n|---|" + "---|" * len(presets) + "\n"
            + "\n".join(rows) + "\n")
