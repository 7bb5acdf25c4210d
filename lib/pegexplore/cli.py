"""The ``pegexplore`` command line.

Each subcommand is a :class:`Command` defined next to the code it runs and listed in
:data:`SUBCOMMANDS`. Every subcommand takes ``--config FILE.toml`` and repeated
``--set field=value`` overrides of its dataclass config, and its ``--help`` lists the config's
fields with their docstrings. Bad input ends with a one-line ``pegexplore: error: ...`` and
exit status 2, before anything is written.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
from collections.abc import Callable, Sequence
from typing import Any

from . import numerics
from .config import Config, ConfigError, describe_fields, resolve

__all__ = ["SUBCOMMANDS", "Command", "UserError", "main"]


class UserError(Exception):
    """Bad input found while running (a missing run directory, a malformed log file...).

    Raised by subcommands; :func:`main` prints its message on one line and exits with 2.
    """


@dataclasses.dataclass(frozen=True)
class Command:
    """A subcommand: its config class and what it runs.

    :param name: the subcommand's name on the command line.
    :param help: one line for the top-level ``--help``.
    :param config_cls: the dataclass that ``--config``/``--set`` build.
    :param run: ``run(config, args) -> exit status`` (``None`` means 0).
    :param add_arguments: adds positional/extra options to the subparser.
    """

    name: str
    help: str
    config_cls: type[Config]
    run: Callable[[Any, argparse.Namespace], int | None]
    add_arguments: Callable[[argparse.ArgumentParser], None] | None = None
    description: str = ""


SUBCOMMANDS: dict[str, str] = {
    "bench": "pegexplore.benchmarks:COMMAND",
    "render": "pegexplore.envs.render:COMMAND",
    "explore": "pegexplore.exploration.runner:COMMAND",
    "sweep": "pegexplore.workbook.sweep:COMMAND",
    "ddpg": "pegexplore.ddpg.cli:COMMAND",
    "bc": "pegexplore.ddpg.cli:BC_COMMAND",
    "robot-log": "pegexplore.robot_log_cli:COMMAND",
    "ft-calibrate": "pegexplore.envs.calibration:COMMAND",
    "calibrate": "pegexplore.experiments.sim_calibration:COMMAND",
    "notebook": "pegexplore.workbook.notebook:COMMAND",
    "partial": "pegexplore.experiments.partial:COMMAND",
    "screen": "pegexplore.experiments.screening:COMMAND",
    "verify": "pegexplore.experiments.verify:COMMAND",
}
"""Subcommand name -> ``module:attribute`` of its :class:`Command`."""


def _load(spec: str) -> Command | None:
    module, _, attr = spec.partition(":")
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as e:  # a subcommand whose module is not part of this build
        if e.name and module.startswith(e.name):
            return None
        raise
    return getattr(mod, attr)


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="pegexplore",
        description="Replication workbook for Hoppe et al., 'Planning Approximate Exploration "
        "Trajectories for Model-Free RL in Contact-Rich Manipulation'.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for spec in SUBCOMMANDS.values():
        cmd = _load(spec)
        if cmd is None:
            continue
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


if __name__ == "__main__":
    sys.exit(main())
