"""``pegexplore sweep`` (:mod:`pegexplore.workbook.sweep`) and ``pegexplore notebook``
(:mod:`pegexplore.workbook.notebook`)."""

from __future__ import annotations

import argparse
import os

from ..workbook.notebook import NotebookConfig, execute
from ..workbook.sweep import SweepConfig, run_sweep
from ..workbook.sweep_spec import load_sweep
from .command import command

__all__ = ["notebook", "sweep"]


def _sweep_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep_file", metavar="FILE.toml", help="the sweep: kind, [base], [grid], seeds")
    p.add_argument("--out", required=True, metavar="DIR", help="root folder of the run dirs")
    p.add_argument("--backend", choices=["joblib", "ray"], help="same as --set backend=...")
    p.add_argument("--address", metavar="ADDR", help="Ray address (same as --set address=...)")
    p.add_argument("--workers", type=int, metavar="N", help="same as --set workers=N")


@command("sweep", SweepConfig, add_arguments=_sweep_arguments,
         help="run a grid of experiments (resumable; joblib processes or Ray)",
         description="Run a grid of experiments from FILE.toml (kind, [base], [grid], seeds) into "
                     "DIR/<kind>-<hash>/, skipping complete runs; joblib processes or Ray.")
def sweep(cfg: SweepConfig, args: argparse.Namespace) -> int:
    given = {k: getattr(args, k) for k in ("backend", "address", "workers")
             if getattr(args, k) is not None}
    if args.address is not None and "backend" not in given:
        given["backend"] = "ray"
    cfg = cfg.replace(**given)
    os.environ.setdefault("OMP_NUM_THREADS", str(cfg.torch_threads))
    result = run_sweep(load_sweep(args.sweep_file), args.out, cfg)
    return 1 if result.failures else 0


def _notebook_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("notebook", help="the .ipynb to run (its parameters cell gets the profile)")


@command("notebook", NotebookConfig, add_arguments=_notebook_arguments,
         help="run one workbook notebook headless with papermill (what `make figures` calls)")
def notebook(cfg: NotebookConfig, args: argparse.Namespace) -> int:
    execute(args.notebook, cfg)
    return 0

