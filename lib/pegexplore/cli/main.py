"""The ``pegexplore`` command line.

Each subcommand is a :class:`~.command.Command` of this package, listed in
:data:`SUBCOMMANDS`. Every subcommand takes ``--config FILE.toml`` and repeated
``--set field=value`` overrides of its dataclass config, and its ``--help`` lists the config's
fields with their docstrings. Bad input ends with a one-line ``pegexplore: error: ...`` and
exit status 2, before anything is written.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .. import numerics
from ..config import ConfigError, describe_fields, resolve
from ..errors import UserError
from . import bench, ddpg, envs, experiments, explore, robot_log, workbook
from .command import Command

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

SUBCOMMANDS: dict[str, Command] = {c.name: c for c in (
    bench.bench,
    envs.render,
    explore.explore,
    workbook.sweep,
    ddpg.ddpg,
    ddpg.bc,
    robot_log.robot_log,
    envs.ft_calibrate,
    experiments.calibrate,
    workbook.notebook,
    experiments.partial,
    experiments.screen,
    experiments.verify,
)}
"""Subcommand name -> its :class:`~.command.Command`, in the order of ``pegexplore --help``."""


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="pegexplore",
        description="Replication workbook for Hoppe et al., 'Planning Approximate Exploration "
        "Trajectories for Model-Free RL in Contact-Rich Manipulation'.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for cmd in SUBCOMMANDS.values():
        p = sub.add_parser(
            cmd.name,
            help=cmd.help,
            description=cmd.description or cmd.help,
            epilog=describe_fields(cmd.config_cls),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        add_config_arguments(p)
        if cmd.add_arguments is not None:
            cmd.add_arguments(p)
        p.set_defaults(_command=cmd)
    return parser


def add_config_arguments(p: argparse.ArgumentParser) -> None:
    """``--config FILE.toml`` and repeated ``--set field=value``."""
    p.add_argument("--config", metavar="FILE.toml", help="TOML file of config fields")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override one config field (repeatable); VALUE is parsed as TOML, else a string",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pegexplore`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    cmd: Command = args._command
    try:
        numerics.check()
        cfg = resolve(cmd.config_cls, args.config, args.overrides)
        status = cmd.run(cfg, args)
    except (ConfigError, UserError) as e:
        print(f"pegexplore {cmd.name}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pegexplore {cmd.name}: interrupted", file=sys.stderr)
        return 130
    return int(status or 0)
