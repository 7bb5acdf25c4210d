"""``pegexplore bench``: the benchmarks of :mod:`pegexplore.benchmarks`, printed as a table or
one JSON object."""

from __future__ import annotations

import argparse
import json

from ..benchmarks import BenchConfig, run_bench
from ..io import atomic_write_json
from .command import command

__all__ = ["bench"]


def _bench_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--json-out", metavar="FILE", help="also write the JSON object to FILE")


@command("bench", BenchConfig, add_arguments=_bench_arguments,
         help="benchmarks of the simulator, the networks and the exploration (JSON with --json)")
def bench(cfg: BenchConfig, args: argparse.Namespace) -> int:
    res = run_bench(cfg)
    if args.json_out:
        atomic_write_json(args.json_out, res)
    if args.json:
        print(json.dumps(res, sort_keys=True))
    else:
        width = max(map(len, res), default=0)
        for k in sorted(res):
            print(f"{k:<{width}}  {res[k]}")
    return 0

