"""``pegexplore calibrate`` (:mod:`pegexplore.experiments.sim_calibration`), ``partial``
(:mod:`pegexplore.experiments.partial`), ``screen`` (:mod:`pegexplore.experiments.screening`)
and ``verify`` (:mod:`pegexplore.experiments.verify`)."""

from __future__ import annotations

import argparse
from typing import Any

import pandas as pd

from ..errors import UserError
from ..experiments.partial import PartialConfig, save_partial_tables
from ..experiments.screening import (
    SCREENING_VERSIONS,
    ScreenConfig,
    run_screening,
    screening_stem,
    screening_table,
    select_configs,
    write_selection,
)
from ..experiments.sim_calibration import (
    AMENDMENT_1,
    CalibrateConfig,
    combinations,
    select,
    single_candidates,
    write_rows,
)
from ..experiments.sim_calibration import screen as screen_candidates
from ..experiments.verify import VerifyConfig
from ..experiments.verify import verify as verify_sample
from ..workbook.session import Workbook
from .command import command

__all__ = ["calibrate", "partial", "screen", "verify"]


@command("calibrate", CalibrateConfig,
         help="screen the simulator's candidate parameters on the learner-free controls (v1)",
         description="Measure the calibration criteria of docs/calibration.md (A1, A2, B1, R) on "
                     "each candidate parameter set, write data/sim_calibration.csv (resumable) and "
                     "docs/sim_calibration.png/.pdf, and apply the pre-registered selection rule.")
def calibrate(cfg: CalibrateConfig, args: argparse.Namespace) -> int:
    from ..experiments.sim_calibration_io import plot_calibration, read_rows

    rows = read_rows(cfg.table)
    rows = screen_candidates(single_candidates(), rows, cfg.table, cfg.workers)
    if cfg.stage == "all":
        if not any(r["pass_all"] and r["n_changed"] == 1 for r in rows):
            # a single knob meeting everything beats every combination (fewest changes)
            rows = screen_candidates(combinations(rows), rows, cfg.table, cfg.workers)
        rows = screen_candidates(AMENDMENT_1, rows, cfg.table, cfg.workers)
        try:
            chosen, fallback = select(rows)
        except RuntimeError as e:  # the rule selects nothing: the table says why
            plot_calibration(rows, cfg.figure)
            print(f"no selection: {e}")
            return 1
        for r in rows:
            r["selected"] = r["candidate"] == chosen["candidate"]
        write_rows(cfg.table, rows)
        print(f"selected: {chosen['candidate']} (goal-steer A {chosen['a2_a']}/300, "
              f"B {chosen['a2_b']}/300{'; fallback: A2 not met' if fallback else ''})")
    plot_calibration(rows, cfg.figure)
    return 0


@command("partial", PartialConfig,
         help="save the finished runs of Figs. 3-5 whose tables are unfinished into "
              "data/<table>.partial.csv, so that another machine runs only the rest")
def partial(cfg: PartialConfig, args: Any) -> int:
    wb = Workbook.open(cfg.profile)
    saved = save_partial_tables(wb)
    for name, path in saved.items():
        rows = sum(1 for _ in path.open()) - 1
        print(f"{name}: {rows} finished run(s) saved in {path}")
    if not saved:
        print("nothing to save: every table is complete or no run has finished")
    return 0


def _screen_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env-version", metavar="V", default="v0",
                   help="the tasks' simulator version: v0 (default) or v1, the calibrated "
                        "tasks (data/screening_v1_runs.csv, lib/pegexplore/selected_v1.toml)")


@command("screen", ScreenConfig, add_arguments=_screen_arguments,
         help="the pre-registered screening study (docs/learner-health.md): learner remedies x "
              "tau, health probes, selection -> data/screening_runs.csv")
def screen(cfg: ScreenConfig, args: argparse.Namespace) -> int:
    version = args.env_version
    if version not in SCREENING_VERSIONS:
        raise UserError(f"--env-version {version!r} is invalid: must be one of "
                        f"{', '.join(SCREENING_VERSIONS)}")
    stem = screening_stem(version)
    wb = Workbook.open(cfg.profile, workers=cfg.workers)
    runs = run_screening(wb, version)
    selection = select_configs(runs)
    wb.write_table(f"{stem}_selection", selection)
    written = write_selection(wb, runs, version)
    cols = ["method", "point", "seeds", "mean_successes", "sem", "dead_heads", "ucb_range",
            "novelty_ratio", "healthy"]
    with pd.option_context("display.width", 200, "display.max_colwidth", 90):
        print(screening_table(runs)[cols].to_string(index=False))
        print()
        print(selection[[*cols[:-1], "selection"]].to_string(index=False))
    print(f"{len(runs)} runs, {runs['wall_s'].sum():.0f} s of run time; tables in "
          f"{wb.paths.data}/{stem}_runs.csv and {stem}_selection.csv; selected presets "
          f"in {written}")
    return 0


def _verify_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs", metavar="N", type=int, default=None,
                   help="rerun only the first N runs of the sample (default: all of it)")


@command("verify", VerifyConfig, add_arguments=_verify_arguments,
         help="rerun a sample of the committed runs here: identical numbers, or consistent with "
              "the committed seeds (exit 1 if not)")
def verify(cfg: VerifyConfig, args: argparse.Namespace) -> int:
    if args.runs is not None and args.runs < 1:
        raise UserError(f"--runs {args.runs} is invalid: must be an integer >= 1")
    wb = Workbook.open(cfg.profile, workers=cfg.workers)
    wb.progress = False
    return verify_sample(wb, args.runs)

