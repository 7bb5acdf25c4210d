"""The ``pegexplore robot-log`` subcommand: ``validate`` and ``convert``
(:mod:`pegexplore.robot_log.io`, :mod:`pegexplore.robot_log.emulation`), ``import``
(:mod:`pegexplore.robot_log.bag_import`) and ``export-bag``
(:mod:`pegexplore.robot_log.bag_export`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UserError
from ..robot_log.analysis import summary_line
from ..robot_log.bag_export import export_bag
from ..robot_log.bag_import import BagConfig, import_bag
from ..robot_log.emulation import from_exploration
from ..robot_log.io import load_robot_log, write_robot_log
from ..robot_log.schema import EXTENSIONS, RobotLogError
from .command import command

__all__ = ["robot_log"]


def _robot_log_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("validate", "convert", "import", "export-bag"),
                   help="validate FILE (a log); convert FILE (an exploration run) to --out; "
                   "import FILE (a ROS bag) to --out; export-bag FILE (an emulated robot "
                   "run) to --out (a .bag: ROS 1, else a ROS 2 bag folder)")
    p.add_argument("file", metavar="FILE", help="robot log, exploration run or ROS bag")
    p.add_argument("--out", metavar="OUT", help="convert/import: the log to write (.csv or "
                   ".parquet); export-bag: the bag to write")


def _validate_or_convert(cfg: BagConfig, args: argparse.Namespace) -> int:
    """``validate FILE`` (a log) or ``convert FILE`` (an exploration run) ``--out LOG``."""
    if args.action == "validate":
        df = load_robot_log(args.file)
        print(f"OK {args.file}: {summary_line(df)}")
        return 0
    if not args.out:
        raise UserError("convert needs --out LOG.csv (or .parquet)")
    df = from_exploration(args.file, phase_names=cfg.phase_names or None,
                          seconds_per_step=cfg.seconds_per_step,
                          fill_missing=cfg.fill_missing)
    write_robot_log(df, args.out)
    print(f"wrote {args.out}: {summary_line(df)}")
    return 0


@command("robot-log", BagConfig, add_arguments=_robot_log_arguments,
         help="validate a robot log, convert an exploration run or import a ROS bag into one",
         description="pegexplore robot-log validate FILE: check a robot log against the schema of "
                     "pegexplore.robot_log.schema and print a one-line summary. pegexplore "
                     "robot-log convert RUN --out LOG.csv: write an exploration run as a log "
                     "labelled 'emulated'. pegexplore robot-log import BAG --out LOG.csv: a ROS 1 "
                     ".bag or ROS 2 bag as a log labelled 'robot' (docs/robot-bags.md). "
                     "pegexplore robot-log export-bag RUN --out BAG: an emulated robot run as a "
                     "bag.")
def robot_log(cfg: BagConfig, args: argparse.Namespace) -> int | None:
    try:
        if args.action in ("validate", "convert"):
            return _validate_or_convert(cfg, args)
        if not args.out:
            raise UserError(f"{args.action} needs --out")
        if args.action == "import":
            if Path(args.out).suffix.lower() not in EXTENSIONS:
                raise RobotLogError(f"{args.out}: --out must end in {' or '.join(EXTENSIONS)}")
            df = import_bag(args.file, cfg)
            write_robot_log(df, args.out)
            print(f"wrote {args.out}: {summary_line(df)}")
            return 0
        counts = export_bag(args.file, args.out, cfg)
        print(f"wrote {args.out}: " + ", ".join(f"{n} on {t}" for t, n in counts.items()))
        return 0
    except RobotLogError as e:
        raise UserError(str(e)) from None

