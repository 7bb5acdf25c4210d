"""Every figure drawn again from its tables only (no run): what CI compares with the committed
figures (``tests/workbook/test_workbook.py``). Which figures there are, their tables and the
function that draws each come from the registry (:data:`pegexplore.workbook.figures.FIGURES`);
this module only says how each plot function's arguments are read from those tables.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pandas as pd

from .. import experiments as ex
from ..exploration import landscape
from ..robot_log.io import load_robot_log
from ..workbook.figures import FIGURES, plot_function
from ..workbook.session import Workbook, gif_bytes
from ..workbook.tables import read_csv_table
from . import screening

__all__ = ["TOUR", "plot_arguments", "redraw"]

TOUR = ("tour_tasks", "tour_rollout")
"""The tour's figures: ``tour_tasks`` draws the tasks at fixed poses (no table, no step),
``tour_rollout`` the GIF from the tour's rollout table
(:data:`~pegexplore.experiments.TOUR_ROLLOUT`)."""


def plot_arguments(wb: Workbook) -> dict[str, Callable[[], tuple[Any, ...]]]:
    """Stem -> the arguments of the figure's plot function, read from its tables (every
    table-backed figure of the registry drawn by a notebook)."""
    def health(name: str = "screening_runs") -> tuple[Any, ...]:
        runs = wb.read_table(name)
        return runs, screening.select_configs(runs)

    def optional(name: str) -> pd.DataFrame | None:
        return wb.read_table(name) if (wb.paths.data / f"{name}.csv").is_file() else None

    return {
        "tour_rollout": lambda: (read_csv_table(wb.paths.data / ex.TOUR_ROLLOUT),),
        "fig3_ablation": lambda: (wb.fig3_runs(),),
        "fig3_ablation_v1": lambda: (wb.read_table("fig3_v1_runs"),
                                     optional(ex.V0_SELECTION_TABLE)),
        "ucb_landscape": lambda: (landscape.load_grids(wb.paths.data / ex.LANDSCAPE_GRIDS),),
        "fig4_steering": lambda: (ex.read_fig4(wb), wb.fig3_runs()),
        "fig4_steering_v1": lambda: (ex.read_fig4(wb, "v1"), wb.read_table("fig3_v1_runs")),
        "fig5_policy_learning": lambda: (wb.read_table("fig5_runs"), wb.read_table("fig5_demos")),
        "fig5_policy_learning_v1": lambda: (wb.read_table("fig5_v1_runs"),
                                            wb.read_table("fig5_demos_v1")),
        "robot_log": lambda: (wb, load_robot_log(wb.paths.data / "robot_log_emulated.csv"),
                              "emulated"),
        "robot_abort_sensitivity": lambda: (wb.read_table("robot_abort_runs"),),
        "robot_log_v1": lambda: (wb, load_robot_log(wb.paths.data / "robot_log_emulated_v1.csv"),
                                 "emulated"),
        "robot_abort_sensitivity_v1": lambda: (wb.read_table("robot_abort_runs_v1"),),
        "learner_health": health,
        "screening": lambda: (wb.read_table("screening_runs"),),
        "learner_health_v1": lambda: health("screening_v1_runs"),
        "screening_v1": lambda: (wb.read_table("screening_v1_runs"),),
    }


def redraw(wb: Workbook, tour: bool = True) -> dict[str, Any]:
    """Every figure of ``wb``'s profile whose tables are here, drawn again from those tables
    only: no run, no learner, no simulator step (what CI compares with the committed
    figures). A profile whose later notebooks have not run yet (their tables absent)
    redraws the figures it has. ``tour``: also the tour's figures (:data:`TOUR`); a GIF
    (``tour_rollout``) is given as its bytes."""
    data = wb.paths.data
    args = plot_arguments(wb)
    out: dict[str, Any] = {}
    for fig in FIGURES:
        if not fig.notebook or not fig.drawn_for(wb.profile.name):
            continue  # drawn by a make target (benchmarks), not from the workbook's tables
        if fig.stem in TOUR and not tour:
            continue
        draw = plot_function(fig)
        if not fig.tables:  # the tasks at fixed poses
            out[fig.stem] = draw(wb)
        elif all((data / name).is_file() for name in fig.tables):
            drawn = draw(*args[fig.stem]())
            out[fig.stem] = gif_bytes(drawn) if fig.formats == ("gif",) else drawn
    return out
