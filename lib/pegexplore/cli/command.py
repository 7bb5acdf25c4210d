"""A subcommand of the ``pegexplore`` command line: :class:`Command`, and :func:`command`, the
decorator that turns a ``run(config, args)`` function into one."""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Callable
from typing import Any

from ..config import Config

__all__ = ["AddArguments", "Command", "Run", "command"]

Run = Callable[[Any, argparse.Namespace], int | None]
"""``run(config, args) -> exit status`` (``None`` means 0)."""
AddArguments = Callable[[argparse.ArgumentParser], None]
"""Adds a subcommand's positional/extra options to its subparser."""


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
    run: Run
    add_arguments: AddArguments | None = None
    description: str = ""


def command(name: str, config_cls: type[Config], help: str,
            add_arguments: AddArguments | None = None,
            description: str = "") -> Callable[[Run], Command]:
    """Decorator: the decorated ``run(config, args)`` becomes the :class:`Command` ``name``
    (the parameters are :class:`Command`'s)."""

    def make(run: Run) -> Command:
        return Command(name=name, help=help, config_cls=config_cls, run=run,
                       add_arguments=add_arguments, description=description)

    return make
