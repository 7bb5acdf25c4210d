"""``pegexplore explore``: one exploration run (:mod:`pegexplore.exploration.runner`) into a run
directory."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..exploration.explorer import TIMERS
from ..exploration.runner import ExplorationConfig, run_exploration
from .command import command

__all__ = ["explore"]


def _explore_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", metavar="DIR",
                   help="root folder of run directories (default: data/runs of the workbook)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


@command("explore", ExplorationConfig, add_arguments=_explore_arguments,
         help="one exploration run (task, method, seed...) into a run directory")
def explore(cfg: ExplorationConfig, args: argparse.Namespace) -> int:
    from ..paths import for_profile

    out = Path(args.out) if args.out else for_profile("default").runs
    t0 = time.perf_counter()
    result = run_exploration(cfg, out, progress=not args.quiet)
    totals = {k: sum(float(t.get(k, 0.0)) for t in result.timings) for k in TIMERS}
    print(f"{result.path}: {result.successes}/{len(result.episodes)} successful episodes, "
          f"{time.perf_counter() - t0:.1f} s (" +
          ", ".join(f"{k[:-2]} {v:.1f} s" for k, v in totals.items()) + ")")
    return 0

