"""``pegexplore ddpg`` (and ``pegexplore bc``): one DDPG / behaviour-cloning run into a run
directory.

``pegexplore ddpg --set env=Pendulum-v1 --set noise=ou_0.2 --set seed=0 --out DIR
[--demos RUN_DIR ...]`` writes ``DIR/ddpg-<hash>/`` (``config.json``, ``eval.csv``,
``episodes.csv``, ``complete.json``); a complete run directory is left as it is.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..cli import Command, UserError
from ..workbook.rundir import is_complete, run_dir
from .bc import BCConfig, train_bc
from .config import DDPGConfig
from .train import RUN_KIND, train_ddpg

__all__ = ["BC_COMMAND", "COMMAND"]


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, metavar="DIR",
                   help="root folder; the run goes to DIR/<kind>-<config hash>/")
    p.add_argument("--demos", nargs="+", default=[], metavar="RUN_DIR",
                   help="exploration run directories (added to the config's demos)")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="per-episode progress bar (default: when stderr is a terminal)")


def _with_demos(cfg, args: argparse.Namespace):
    cfg = cfg.replace(demos=[*cfg.demos, *args.demos]) if args.demos else cfg
    for d in cfg.demos:
        if not Path(d).is_dir():
            raise UserError(f"exploration run directory {d} does not exist")
    return cfg


def _run_ddpg(cfg: DDPGConfig, args: argparse.Namespace) -> int:
    cfg = _with_demos(cfg, args)
    directory = run_dir(args.out, RUN_KIND, cfg)
    if is_complete(directory):
        print(f"{directory} is complete; nothing to do")
        return 0
    res = train_ddpg(cfg, out=args.out, progress=args.progress)
    last = res.eval_rows[-1] if res.eval_rows else {}
    print(f"{directory}: {res.env_steps} env steps, {len(res.episode_rows)} episodes, "
          f"final mean return {last.get('mean_return', float('nan')):.2f}, "
          f"success rate {last.get('success_rate', float('nan')):.2f}")
    return 0


def _run_bc(cfg: BCConfig, args: argparse.Namespace) -> int:
    cfg = _with_demos(cfg, args)
    directory = run_dir(args.out, "bc", cfg)
    if is_complete(directory):
        print(f"{directory} is complete; nothing to do")
        return 0
    res = train_bc(cfg, out=args.out)
    last = res.eval_rows[-1]
    print(f"{directory}: final mean return {last['mean_return']:.2f}, "
          f"success rate {last['success_rate']:.2f}")
    return 0


COMMAND = Command(
    name="ddpg",
    help="train DDPG (openai-baselines defaults), optionally from exploration data",
    config_cls=DDPGConfig,
    run=_run_ddpg,
    add_arguments=_add_arguments,
    description="Train DDPG with the openai-baselines defaults into OUT/ddpg-<hash>/ (from "
    "scratch, or fed with exploration data via --demos); a complete run is left alone.",
)

BC_COMMAND = Command(
    name="bc",
    help="behaviour cloning on exploration data (claim C8)",
    config_cls=BCConfig,
    run=_run_bc,
    add_arguments=_add_arguments,
    description="Fit the DDPG actor to exploration actions (no env interaction) into "
    "OUT/bc-<hash>/, evaluated like DDPG.",
)
