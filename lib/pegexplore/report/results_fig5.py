"""``RESULTS.md``'s Fig. 5 block: the success-AUC table per variant and task and the C5-C8
bullets."""

from __future__ import annotations

import dataclasses

import pandas as pd

from .. import experiments as ex
from .claims import V1_TAG
from .claims_fig3 import v0_tag
from .context import VARIANT_LABELS, ResultsContext
from .formatting import ci, ordered, plural, signed


def fig5_table(ctx: ResultsContext) -> str:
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
        for variant in ordered(variants, tuple(VARIANT_LABELS)):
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
    evals = plural(p.ddpg_eval_episodes, "evaluation episode")
    return ("\"Learns faster\" is the mean over episodes of the 0/1 \"this seed's policy "
            f"succeeds\" step function ({evals}, success rate >= 0.5), over the range every "
            "variant covers, with DDPGfD charged its "
            f"exploration episodes ({offsets}):\n\n" + "\n".join(lines) + "\n")


def fig5_bullets(ctx: ResultsContext) -> str:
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
        out.append(f"C5 task {t}: DDPGfD - DDPG from scratch = {signed(eff[0], 2)} to "
                   f"{signed(eff[-1], 2)} over the {plural(len(c5), 'noise')}, "
                   + ", ".join(sorted({f"*{v.verdict}*" for v in c5})) + "; DDPG from scratch "
                   f"ends with a successful policy in {ends.min()}-{ends.max()} of "
                   f"{scratch.seed.nunique()} seeds"
                   + (f" within {steps / 1000:g}k steps" if steps else "") + ".")
    by_steps = fig5_steps_bullet(summary)
    if by_steps:
        out.append(by_steps)
    c6 = next((v for c, v in untagged.items() if c.startswith("C6")), None)
    if c6:
        out.append(f"C6 *{c6.verdict}*: the gain over the best DDPG is "
                   f"{'larger' if c6.effect > 0 else 'smaller'} on B than on A "
                   f"({signed(c6.effect, 2)}, {ci(c6, 2)}); the paper reports a larger gain "
                   "on B.")
    c7 = {c.split(":")[0][3:]: v for c, v in untagged.items() if c.startswith("C7")}
    if c7:
        auc = summary.set_index(["task", "variant"]).auc_mean
        out.append("C7 (DDPGfD on the data without a single successful episode vs the best "
                   "DDPG): " + "; ".join(f"{k} {signed(v.effect, 2)}, {ci(v, 2)}, "
                                         f"*{v.verdict}*" for k, v in c7.items()) +
                   ". Success AUC without / with the successes: " + ", ".join(
                       f"{auc[(t, 'ddpgfd no-success')]:.2f} vs {auc[(t, 'ddpgfd')]:.2f} on {t}"
                       for t in tasks if (t, "ddpgfd no-success") in auc.index) + ".")
    for t in tasks:
        v = ctx.claim(f"C8 task {t}: behaviour cloning fails (final success rate < 0.1)")
        if v:
            bc = fig5[(fig5.task == t) & (fig5.variant == "bc")].final_success_rate
            out.append(f"C8 task {t} *{v.verdict}*: behaviour cloning's mean final success "
                       f"rate {v.effect:.2f} (best seed {bc.max():g}), CI {ci(v, 2)} against "
                       "the 0.1 bound.")
    fd = fig5[fig5.variant == "ddpgfd"]
    if len(fd):
        ends = fd.groupby("task").final_success_rate.apply(lambda s: int((s >= .5).sum()))
        demos = ctx.wb.read_table(ctx.fig5_demos) if (ctx.wb.paths.data /
                                                       f"{ctx.fig5_demos}.csv").is_file() else None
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
    out += _reference_bullets(fig5, summary)
    return "".join(f"- {b}\n" for b in out)


def _reference_bullets(fig5: pd.DataFrame, summary: pd.DataFrame) -> list[str]:
    """One line per reference variant (SAC from scratch, not in the paper): per task its
    success AUC beside DDPG from scratch's and its policies succeeding at the end; no
    verdict."""
    out = []
    auc = summary.set_index(["task", "variant"]).auc_mean
    for variant in ex.REFERENCE_VARIANTS:
        parts = []
        for t, g in fig5[fig5.variant == variant].groupby("task"):
            scratch = [a for (task, v), a in auc.items() if task == t and v.startswith("scratch")]
            beside = (f" (DDPG from scratch {min(scratch):.2f}-{max(scratch):.2f})"
                      if scratch else "")
            parts.append(f"on {t} success AUC {auc[(t, variant)]:.2f}{beside}, a successful "
                         f"policy at the end in {int((g.final_success_rate >= 0.5).sum())} of "
                         f"{g.seed.nunique()} seeds")
        if parts:
            out.append(f"{VARIANT_LABELS[variant].removesuffix(' (reference, no verdict)')}"
                       ", as a reference: "
                       + "; ".join(parts) + " (SB3's defaults, our DDPG's network widths and "
                       "evaluation; judged by no claim).")
    return out


def fig5_steps_bullet(summ: pd.DataFrame) -> str:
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
    """Fig. 5: the figure, the success-AUC table and the C5-C8 bullets; with the v1 table,
    that block on the v1 tasks first and the v0 one beside it (:func:`version_context`)."""
    if ctx.fig5_v1 is None:
        return _fig5_block(ctx, "fig5_policy_learning", "Fig. 5")
    blocks = [_fig5_block(version_context(ctx, "v1"), "fig5_policy_learning_v1",
                          "Fig. 5 on the v1 tasks")]
    if ctx.fig5 is not None:
        blocks.append(_fig5_block(version_context(ctx, "v0"), "fig5_policy_learning",
                                  "Fig. 5 on the v0 tasks"))
    return "\n".join(blocks)


def version_context(ctx: ResultsContext, version: str) -> ResultsContext:
    """``ctx`` as Fig. 5's block of one simulator version reads it: that version's tables
    and its C5-C8 verdicts under their labels without the version tag (the labels the
    bullets look up)."""
    tags = [V1_TAG] if version == "v1" else sorted(
        {" (v0 tasks)"} | {v0_tag(ctx.fig3, t) for t in ctx.fig3.task.unique()}, key=len,
        reverse=True)

    def untag(claim: str) -> str:
        for tag in tags:
            claim = claim.replace(tag, "")
        return claim

    mine = {untag(c): v for c, v in ctx.verdicts.items() if c[:2] in ("C5", "C6", "C7", "C8")
            and (V1_TAG in c) == (version == "v1")}
    if version == "v0":
        return dataclasses.replace(ctx, verdicts=mine)
    assert ctx.fig3_v1 is not None  # fig5_v1_runs is made from it
    return dataclasses.replace(ctx, fig3=ctx.fig3_v1, fig5=ctx.fig5_v1, verdicts=mine,
                               fig5_demos="fig5_demos_v1")


def _fig5_block(ctx: ResultsContext, stem: str, title: str) -> str:
    if ctx.fig5 is None:
        return ""
    n = ctx.fig5.seed.nunique()
    return (f"| {title} ({ctx.wb.profile.name}, {n} seeds): ratio of seeds whose DDPG policy "
            f"succeeds |\n|---|\n| ![{title}](figures/{stem}.png) |\n\n"
            + fig5_table(ctx) + "\n" + fig5_bullets(ctx))
