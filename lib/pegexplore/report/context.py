"""What the results blocks of ``RESULTS.md`` read (:class:`ResultsContext`): the workbook,
its tables and the claims' verdicts, and the labels the blocks print."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import pandas as pd

from .. import experiments as ex
from ..stats.verdicts import Verdict
from ..workbook.session import Workbook
from .claims import V1_TAG, evaluate_claims
from .claims_fig3 import v0_tag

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
    "sac": "SAC (SB3) from scratch, not in the paper (reference, no verdict)",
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
    fig3_v1: pd.DataFrame | None = None
    """Fig. 3 on the calibrated v1 tasks (``None`` when not written)."""
    design_v1: pd.DataFrame | None = None
    """C9/C10 on the v1 tasks (``None`` when not written)."""
    version: str = "v0"
    """The tasks' simulator version of ``fig3`` and ``design``."""
    fig3_tag: Callable[[str], str] = lambda _task: ""
    """Task -> the tag of its Fig. 3 claims' names (:func:`~.claims.evaluate_claims`)."""
    design_tag: str = ""
    """The tag of the C9/C10 claims' names (:func:`~.claims_later.design_claims`)."""
    robot_v1: pd.DataFrame | None = None
    fig5_v1: pd.DataFrame | None = None
    """Fig. 5 on the v1 tasks (``None`` when not written)."""
    fig5_demos: str = "fig5_demos"
    """The demonstrations table of ``fig5`` (``fig5_demos_v1`` in the v1 view of Fig. 5's
    block)."""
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
        fig3, fig3_v1, design_v1 = wb.fig3_runs(), table("fig3_v1_runs"), None
        if fig3_v1 is not None:
            design_v1 = table(ex.DESIGN_TABLES["v1"])
        return cls(wb, fig3, {v.claim: v for v in claims["_verdict"]}, fig4,
                   table("fig5_runs"), table("fig3_design"), table("robot_abort_runs"),
                   fig3_v1, design_v1, robot_v1=table("robot_abort_runs_v1"),
                   fig3_tag=(lambda t: v0_tag(fig3, t)) if fig3_v1 is not None else
                   (lambda _t: ""),
                   design_tag=v0_tag(fig3, "A") if design_v1 is not None else "",
                   fig5_v1=table("fig5_v1_runs"))

    def v1_context(self) -> ResultsContext | None:
        """The context of the v1 tables (Fig. 3 and C9/C10 on the calibrated tasks, their
        claims tagged :data:`~.claims.V1_TAG`); ``None`` without Fig. 3's v1 table."""
        if self.fig3_v1 is None or self.version == "v1":
            return None
        return ResultsContext(self.wb, self.fig3_v1, self.verdicts, design=self.design_v1,
                              version="v1", fig3_tag=lambda _t: V1_TAG, design_tag=V1_TAG)

    def claim(self, name: str) -> Verdict | None:
        return self.verdicts.get(name)


def verdict_on_tasks(ctx: ResultsContext, names: dict[str, str]) -> str:
    """``*v* on both tasks`` when the verdicts of ``{task: claim}`` agree, else per task."""
    got = {t: ctx.verdicts[c].verdict for t, c in names.items() if ctx.claim(c)}
    if len(set(got.values())) == 1 and len(got) > 1:
        return f"*{next(iter(got.values()))}* on both tasks"
    return ", ".join(f"*{v}* on {t}" for t, v in got.items())
