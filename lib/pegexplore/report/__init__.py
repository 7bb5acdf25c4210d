"""The replication report: every claim C1-C12 (REPLICATION_SPEC §6) with a verdict.

Each claim is turned into an effect over seeds with a direction and a threshold fixed before
any result is looked at (:mod:`.rule`, :mod:`.claims_fig3`, :mod:`.claims_later`);
:func:`pegexplore.stats.verdicts.verdict` then applies one rule (its module docstring):
supported if the whole 95% bootstrap CI is on the claimed side of the threshold, not supported
if it is wholly on the other side, inconclusive otherwise.

Margins of the "does not hurt" / "no improvement" claims: ``MARGIN`` (10%) of the reference
condition's mean. Fig. 3's best configurations are chosen on the same seeds that the claims
are judged on (as the paper does); the report says so.

What the notebooks call is re-exported here: the claims (:mod:`.claims`), the written report
and ``RESULTS.md`` (:mod:`.results`, its blocks in :mod:`.results_fig3`, :mod:`.results_fig5`,
:mod:`.results_health`, :mod:`.results_later`), the figure index (:mod:`.index_md`) and
``data/screening.md`` (:mod:`.screening_md`).
"""

from __future__ import annotations

from .claims import evaluate_claims, pending_claims, verdicts_for
from .context import ResultsContext
from .index_md import figure_index, write_figure_index
from .results import (
                      RESULTS_BLOCKS,
                      RESULTS_NAME,
                      results_markdown,
                      results_path,
                      results_section,
                      write_report,
)
from .rule import MARGIN, VERDICT_RULE
from .screening_md import (
                      HEALTH_NAME,
                      collapse_table,
                      health_block,
                      health_markdown,
                      screening_markdown,
                      write_health_results,
)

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
