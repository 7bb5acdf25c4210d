"""``pegexplore partial``: carry the finished runs of an unfinished profile to another
machine as rows of ``data/<table>.partial.csv``."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from ..config import Config, require
from ..workbook.profiles import PROFILE_NAMES
from ..workbook.session import Workbook
from ..workbook.sweep_spec import SweepSpec
from .common import summarise_runs
from .fig3 import (
    DESIGN_TABLES,
    V0_SELECTION_TABLE,
    design_specs,
    fig3_specs,
    summarise_v0_selection,
    v0_selection_reuse,
    v0_selection_specs,
)
from .fig4 import fig4_specs
from .fig5 import _summarise_ddpg, fig5_specs
from .robot import robot_abort_specs, summarise_robot_abort
from .screening import screening_specs, summarise_screening


# ---- carrying finished runs to another machine ----------------------------------------------
class PartialTable(NamedTuple):
    """How one big sweep's table is saved: its runs, how they are summarised, and (for a
    table whose rows another table may already hold) which tables to reuse rows from and
    how to relabel them (:meth:`Workbook.save_partial`)."""

    specs: list[SweepSpec]
    summarise: Callable[..., Any]
    reuse: Sequence[str] = ()
    relabel: Callable[..., Any] | None = None


def partial_tables(wb: Workbook) -> dict[str, PartialTable]:
    """Table name -> :class:`PartialTable` of the big sweeps (Figs. 3-5, C9/C10, the robot's
    abort sensitivity, the screening on v1) whose inputs are here."""
    out: dict[str, PartialTable] = {}
    specs = fig3_specs(wb)
    out["fig3_runs"] = PartialTable(specs, summarise_runs(specs))
    specs = v0_selection_specs(wb)  # before fig3_v1_runs, whose partial holds its rows
    if specs:
        out[V0_SELECTION_TABLE] = PartialTable(specs, summarise_v0_selection(specs),
                                               *v0_selection_reuse(specs))
    specs = fig3_specs(wb, "v1")
    if specs:
        out["fig3_v1_runs"] = PartialTable(specs, summarise_runs(specs))
    if wb.profile.screening:  # run by hand on its trigger, possibly over several sessions
        specs = screening_specs(wb, "v1")
        out["screening_v1_runs"] = PartialTable(specs, summarise_screening(specs))
    data = wb.paths.data
    if (data / "fig3_v1_runs.csv").is_file():  # Fig. 4 and C9/C10 at its best configuration
        fig3_v1 = wb.read_table("fig3_v1_runs")
        v1 = {"fig4_v1_runs": fig4_specs(wb, fig3_v1, "v1")}
        if wb.profile.design_ablations and "A" in wb.profile.tasks:
            v1[DESIGN_TABLES["v1"]] = design_specs(wb, fig3_v1, "v1")
        out.update({name: PartialTable(s, summarise_runs(s)) for name, s in v1.items() if s})
    if (data / "fig3_runs.csv").is_file():
        fig3 = wb.fig3_runs()
        specs = fig4_specs(wb, fig3)
        out["fig4_runs"] = PartialTable(specs, summarise_runs(specs))
        if wb.profile.design_ablations and "A" in wb.profile.tasks:
            specs = design_specs(wb, fig3)
            out["fig3_design"] = PartialTable(specs, summarise_runs(specs))
        specs = robot_abort_specs(wb)
        out["robot_abort_runs"] = PartialTable(specs, summarise_robot_abort(specs))
    specs = robot_abort_specs(wb, "v1")  # empty without the v1 Fig. 3 table
    if specs:
        out["robot_abort_runs_v1"] = PartialTable(specs, summarise_robot_abort(specs, "v1"))
    if (data / "fig5_demos.csv").is_file():
        demos = wb.read_table("fig5_demos")
        specs = fig5_specs(wb, demos)
        out["fig5_runs"] = PartialTable(specs, _summarise_ddpg(specs, demos))
    if (data / "fig5_demos_v1.csv").is_file():
        demos = wb.read_table("fig5_demos_v1")
        specs = fig5_specs(wb, demos, "v1")
        if specs:
            out["fig5_v1_runs"] = PartialTable(specs, _summarise_ddpg(specs, demos))
    return out


def save_partial_tables(wb: Workbook) -> dict[str, Path]:
    """For each of Figs. 3-5 whose table does not exist yet, save the rows of its finished
    runs into ``data/<table>.partial.csv`` (:meth:`Workbook.save_partial`): committed, they
    let another machine, without this one's ``data/runs/``, run only the rest."""
    out = {}
    for name, table in partial_tables(wb).items():
        if (wb.paths.data / f"{name}.csv").is_file():
            continue
        path = wb.save_partial(name, *table)
        if path is not None:
            out[name] = path
    return out


@dataclasses.dataclass(frozen=True)
class PartialConfig(Config):
    """How ``pegexplore partial`` saves finished runs of an unfinished profile."""

    profile: str = "default"
    """Experiment scale: smoke, quick, default or paper."""

    def check(self) -> None:
        require(self.profile in PROFILE_NAMES, "profile", "one of " + ", ".join(PROFILE_NAMES),
                self.profile)
