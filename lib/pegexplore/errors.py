"""The error of bad input met while running, shared by the domain code that raises it and the
command line (:mod:`pegexplore.cli.main`) that reports it."""

from __future__ import annotations

__all__ = ["UserError"]


class UserError(Exception):
    """Bad input found while running (a missing run directory, a malformed log file...).

    Raised by subcommands; :func:`pegexplore.cli.main.main` prints its message on one line and
    exits with 2.
    """
