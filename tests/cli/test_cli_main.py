"""The ``pegexplore`` command line (:mod:`pegexplore.cli`): its subcommands, one-line errors
with exit status 2, ``--help`` listing the config's fields, and no domain module importing it."""

from __future__ import annotations

import pytest

from pegexplore.cli.command import Command, command
from pegexplore.cli.main import SUBCOMMANDS, main
from pegexplore.config import Config
from test_structure import import_graph


def test_every_subcommand_in_help_order() -> None:
    assert list(SUBCOMMANDS) == ["bench", "render", "explore", "sweep", "ddpg", "bc", "robot-log",
                                 "ft-calibrate", "calibrate", "notebook", "partial", "screen",
                                 "verify"]
    assert all(isinstance(c, Command) and c.name == n for n, c in SUBCOMMANDS.items())


def test_command_decorator_makes_a_command() -> None:
    def add(p) -> None:
        p.add_argument("--x")

    @command("demo", Config, "one line", add_arguments=add, description="longer")
    def demo(cfg: Config, args) -> int:
        return 3

    assert demo == Command("demo", "one line", Config, demo.run, add, "longer")
    assert demo.run(Config(), None) == 3


def test_only_the_cli_imports_the_cli() -> None:
    def in_cli(module: str) -> bool:
        return module == "pegexplore.cli" or module.startswith("pegexplore.cli.")

    importers = sorted(m for m, deps in import_graph().items()
                       if not in_cli(m) and any(map(in_cli, deps)))
    assert not importers, importers


def test_cli_bad_override_is_one_line_exit_2(capsys) -> None:
    assert main(["bench", "--set", "quick=maybe"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "quick" in err
    assert main(["bench", "--set", "nonsense=1"]) == 2
    assert "unknown field(s) nonsense" in capsys.readouterr().err


def test_cli_help_lists_fields(capsys) -> None:
    with pytest.raises(SystemExit) as e:
        main(["bench", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "suite" in out and "Which suite to run" in out
