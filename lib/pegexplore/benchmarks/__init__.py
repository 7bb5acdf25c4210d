"""``pegexplore bench``: the workbook's benchmarks, one JSON object.

Each suite lives in ``pegexplore.benchmarks.<suite>`` and exposes ``run(cfg) -> dict``; its keys
appear under ``<suite>.`` in the output. Timings are reported as ratios measured within one
process wherever a target is a ratio, so they do not depend on the machine's speed.
"""

from __future__ import annotations

import dataclasses
import importlib
import sys
import time
from typing import Literal

from ..config import Config, require

SUITES = ("env", "nets", "explore", "sweep", "numerics", "ddpg")
"""Benchmark suites; ``all`` runs every one except ``ddpg`` (minutes, see ``make bench-ddpg``)."""


@dataclasses.dataclass(frozen=True)
class BenchConfig(Config):
    """What ``pegexplore bench`` measures."""

    suite: Literal["all", "env", "nets", "explore", "sweep", "numerics", "ddpg"] = "all"
    """Which suite to run; ``all`` = env, nets, explore, sweep, numerics."""
    quick: bool = False
    """Shorter measurements (for smoke tests); numbers are noisier."""
    seed: int = 0
    """Seed of every random input the benchmarks use."""
    numerics_episodes: int = 100
    """``numerics``: episodes of each mode's ``ours`` run (portable vs native numerics)."""

    def check(self) -> None:
        require(self.seed >= 0, "seed", "a non-negative integer", self.seed)
        require(self.numerics_episodes >= 2, "numerics_episodes", "an integer >= 2",
                self.numerics_episodes)


def run_bench(cfg: BenchConfig) -> dict:
    """Run the selected suites; return ``{"suite.key": value, ...}`` plus metadata."""
    suites = [s for s in SUITES if s != "ddpg"] if cfg.suite == "all" else [cfg.suite]
    out: dict = {}
    for suite in suites:
        try:
            mod = importlib.import_module(f"pegexplore.benchmarks.{suite}")
        except ModuleNotFoundError as e:
            if e.name and e.name.startswith("pegexplore.benchmarks"):
                continue
            raise
        t0 = time.perf_counter()
        print(f"[bench] {suite} ...", file=sys.stderr, flush=True)
        res = mod.run(cfg)
        out.update({f"{suite}.{k}": v for k, v in res.items()})
        out[f"{suite}.wall_s"] = round(time.perf_counter() - t0, 2)
    from ..rundir import git_commit

    out["meta.commit"] = git_commit()
    out["meta.quick"] = cfg.quick
    return out
