"""``pegexplore ddpg`` (and ``pegexplore bc``): one DDPG / behaviour-cloning run into a run
directory.

``pegexplore ddpg --set env=Pendulum-v1 --set noise=ou_0.2 --set seed=0 --out DIR
[--demos RUN_DIR ...]`` writes ``DIR/ddpg-<hash>/`` (``config.json``, ``eval.csv``,
``episodes.csv``, ``complete.json``); a complete run directory is left as it is.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..ddpg.bc import BCConfig, train_bc
from ..ddpg.config import DDPGConfig
from ..ddpg.train import RUN_KIND, train_ddpg
from ..errors import UserError
from ..rundir import is_complete, run_dir
from .command import command

__all__ = ["bc", "ddpg"]


def _run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, metavar="DIR",
                   help="root folder; the run goes to DIR/<kind>-<config hash>/")
    p.add_argument("--demos", nargs="+", default=[], metavar="RUN_DIR",
                   help="exploration run directories (added to the config's demos)")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="per-episode progress bar (default: when stderr is a terminal)")


def _start(cfg: Any, args: argparse.Namespace, kind: str) -> tuple[Any, Path | None]:
    """``cfg`` with ``--demos`` added (each an existing directory) and its run directory, or
    ``None`` for the directory when that run is complete already (said on stdout)."""
    cfg = cfg.replace(demos=[*cfg.demos, *args.demos]) if args.demos else cfg
    for d in cfg.demos:
        if not Path(d).is_dir():
            raise UserError(f"exploration run directory {d} does not exist")
    directory = run_dir(args.out, kind, cfg)
    if is_complete(directory):
        print(f"{directory} is complete; nothing to do")
        return cfg, None
    return cfg, directory


@command("ddpg", DDPGConfig, add_arguments=_run_arguments,
         help="train DDPG (openai-baselines defaults), optionally from exploration data",
         description="Train DDPG with the openai-baselines defaults into OUT/ddpg-<hash>/ "
         "(from scratch, or fed with exploration data via --demos); a complete run is left alone.")
def ddpg(cfg: DDPGConfig, args: argparse.Namespace) -> int:
    cfg, directory = _start(cfg, args, RUN_KIND)
    if directory is None:
        return 0
    res = train_ddpg(cfg, out=args.out, progress=args.progress)
    last = res.eval_rows[-1] if res.eval_rows else {}
    print(f"{directory}: {res.env_steps} env steps, {len(res.episode_rows)} episodes, "
          f"final mean return {last.get('mean_return', float('nan')):.2f}, "
          f"success rate {last.get('success_rate', float('nan')):.2f}")
    return 0


@command("bc", BCConfig, add_arguments=_run_arguments,
         help="behaviour cloning on exploration data (claim C8)",
         description="Fit the DDPG actor to exploration actions (no env interaction) into "
                     "OUT/bc-<hash>/, evaluated like DDPG.")
def bc(cfg: BCConfig, args: argparse.Namespace) -> int:
    cfg, directory = _start(cfg, args, "bc")
    if directory is None:
        return 0
    res = train_bc(cfg, out=args.out)
    last = res.eval_rows[-1]
    print(f"{directory}: final mean return {last['mean_return']:.2f}, "
          f"success rate {last['success_rate']:.2f}")
    return 0

