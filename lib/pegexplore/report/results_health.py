"""``RESULTS.md``'s learner-health block: the probes of Fig. 3's runs per configuration with
the screening's thresholds, and the check of ours' selected learner on task A."""

from __future__ import annotations

import json

from .. import experiments as ex
from ..methods import METHODS
from .context import ResultsContext
from .formatting import lr_text

HEALTH_CHECK_SEEDS = (0, 1, 2, 3, 4)
"""The seeds of the health check of ours' selected learner on task A (the learner the screening
selects must be healthy on them at every learning rate)."""


def results_health(ctx: ResultsContext) -> str:
    """The learner health of Fig. 3's runs that carry it (runs made after the probes
    existed: the selected learner's), per configuration, with the screening's thresholds;
    and the health check of ours' selected learner on task A, seeds 0-4, every learning rate
    (:data:`HEALTH_CHECK_SEEDS`). With Fig. 3's v1 table, its block comes first (the check
    that decides whether the screening is rerun on v1, docs/learner-health.md)."""
    v1 = ctx.v1_context()
    head = _health_block(v1, " on task A of the calibrated v1 tasks") if v1 is not None else ""
    return head + ("\n" if head else "") + _health_block(ctx, "")


def _health_block(ctx: ResultsContext, scope: str) -> str:
    from ..experiments import screening

    fig3 = ex.with_preset(ctx.fig3)
    if "health_dead_heads" not in fig3 or not fig3["health_dead_heads"].notna().any():
        return ""
    probed = fig3[fig3["health_dead_heads"].notna()]
    table = screening.screening_table(probed.assign(
        method=probed.method + " (" + probed.learner_preset + ")"))
    lines = ["| task | method (learner) | configuration | seeds | successes (mean +- s.e.) | "
             "dead heads | UCB range | novelty ratio | healthy |", "|---" * 9 + "|"]
    for r in table.itertuples():
        point = ", ".join(f"{k.split('.')[-1]}={lr_text(v) if 'lr' in k else v}"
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
        where = f"lr {lr_text(lr)}: " if lr is not None else ""
        verdicts.append(f"{where}{'healthy' if row.healthy else 'not healthy'} "
                        f"(dead heads {row.dead_heads:.3g}, UCB range {row.ucb_range:.3g}, "
                        f"novelty ratio {row.novelty_ratio:.4g})")
    learned = fig3[~fig3.method.isin([m for m, spec in METHODS.items() if spec.network is None])]
    unprobed = sorted(set(learned.loc[learned["health_dead_heads"].isna(), "learner_preset"]))
    runs = "Fig. 3's runs on the v1 tasks" if scope else "Fig. 3's runs"
    return (f"Learner health of {runs} that carry the probes (medians over seeds "
            "of the per-run medians after the random episodes; healthy: dead heads <= "
            f"{screening.DEAD_HEADS_MAX}, UCB range >= {screening.UCB_RANGE_MIN:g}, novelty "
            f"ratio > {screening.NOVELTY_RATIO_MIN:g}, the screening's thresholds)"
            + (f"; the {', '.join(unprobed)} rows were run before the probes existed" if
               unprobed else "") + ":\n\n" + "\n".join(lines) + "\n\n"
            + f"Health check of ours' selected learner{scope or ' on task A'}, seeds "
            f"{HEALTH_CHECK_SEEDS[0]}-{HEALTH_CHECK_SEEDS[-1]}: "
            + ("; ".join(verdicts) if verdicts else "not run yet") + ".\n")
