"""What the results blocks read (:mod:`pegexplore.report.context`): the context keeps the claims
it is given, and a verdict agreeing on every task is said once."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from pegexplore.report.context import ResultsContext, verdict_on_tasks
from pegexplore.stats.verdicts import Verdict
from pegexplore.workbook.session import Workbook
from test_selected_learner_figures import _fig3_runs


def _v(claim: str, verdict: str = "supported", effect: float = 0.0) -> Verdict:
    """A verdict with a degenerate interval at ``effect``."""
    return Verdict(claim, verdict, effect, effect, effect, (5,), "")


def _ctx(wb: Workbook | None = None, verdicts: Sequence[Verdict] = (),
         **tables: Any) -> ResultsContext:
    """A results context on a small literal Fig. 3 table (task A) and ``tables``."""
    return ResultsContext(wb=wb, fig3=_fig3_runs(selected=False),  # type: ignore[arg-type]
                                 verdicts={v.claim: v for v in verdicts}, **tables)


def test_verdict_on_tasks_needs_two_tasks_for_both() -> None:
    """``_verdict_on_tasks``: "on both tasks" only for two agreeing tasks."""
    ctx = _ctx(verdicts=[_v("a"), _v("b"), _v("c", "inconclusive")])
    assert verdict_on_tasks(ctx, {"A": "a", "B": "b"}) == "*supported* on both tasks"
    assert verdict_on_tasks(ctx, {"A": "a"}) == "*supported* on A"
    assert verdict_on_tasks(ctx, {"A": "a", "B": "c", "C": "missing"}) == \
        "*supported* on A, *inconclusive* on B"


def test_load_keeps_the_given_claims(tmp_path: Path) -> None:
    """``ResultsContext.load`` uses the claims it is given instead of judging the tables."""
    wb = Workbook.open("smoke", root=tmp_path)
    wb.write_table("fig3_runs", _fig3_runs(selected=False))
    given = pd.DataFrame({"_verdict": [_v("C99 given")]})
    ctx = ResultsContext.load(wb, given)
    assert list(ctx.verdicts) == ["C99 given"]
    assert ctx.fig4 is None and ctx.fig5 is None and ctx.design is None and ctx.robot is None
