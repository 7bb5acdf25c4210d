"""The config framework: type checks, range checks, nested configs, overrides, hashing."""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import pytest

from pegexplore.config import (
    Config,
    ConfigError,
    config_hash,
    describe_fields,
    field_docs,
    parse_overrides,
    require,
    resolve,
)


@dataclasses.dataclass(frozen=True)
class Inner(Config):
    """A nested config."""

    width: int = 64
    """Hidden width."""
    kappa: float = 1.96
    """UCB weight."""

    def check(self) -> None:
        require(self.width > 0, "width", "a positive integer", self.width)


@dataclasses.dataclass(frozen=True)
class Outer(Config):
    """A config with a nested one."""

    task: Literal["A", "B"] = "A"
    """Which task."""
    episodes: int = 10
    """How many episodes."""
    hidden: tuple[int, ...] = (64, 64)
    """Layer widths."""
    inner: Inner = dataclasses.field(default_factory=Inner)
    """The nested part."""


def test_field_docs_and_help_list_every_field() -> None:
    docs = field_docs(Outer)
    assert docs["task"] == "Which task."
    assert docs["inner"] == "The nested part."
    text = describe_fields(Outer)
    for name in ("task", "episodes", "hidden", "inner.width", "inner.kappa", "UCB weight."):
        assert name in text


def test_types_are_checked_and_ints_become_floats() -> None:
    assert Outer(inner=Inner(kappa=2)).inner.kappa == 2.0
    assert isinstance(Outer(inner=Inner(kappa=2)).inner.kappa, float)
    with pytest.raises(ConfigError, match="episodes"):
        Outer(episodes="3")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="one of 'A', 'B'"):
        Outer(task="C")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="finite"):
        Inner(kappa=math.nan)
    with pytest.raises(ConfigError, match="width=0 is invalid: must be a positive integer"):
        Inner(width=0)


def test_overrides_dotted_and_toml_values(tmp_path) -> None:
    assert parse_overrides(["a=1", "b.c=x", "d=[1, 2]", "e=true"]) == {
        "a": 1, "b": {"c": "x"}, "d": [1, 2], "e": True,
    }
    f = tmp_path / "c.toml"
    f.write_text('episodes = 5\n[inner]\nwidth = 32\n')
    cfg = resolve(Outer, f, ["inner.kappa=1.0", "hidden=[32]"])
    assert cfg == Outer(episodes=5, hidden=(32,), inner=Inner(width=32, kappa=1.0))
    with pytest.raises(ConfigError, match=r"unknown field\(s\) inner.depth"):
        resolve(Outer, None, ["inner.depth=3"])
    with pytest.raises(ConfigError, match=r"inner\.width=-1 is invalid"):
        resolve(Outer, None, ["inner.width=-1"])
    with pytest.raises(ConfigError, match="not of the form"):
        parse_overrides(["episodes"])
    bad = tmp_path / "bad.toml"
    bad.write_text("episodes = = 3")
    with pytest.raises(ConfigError, match="not valid TOML"):
        resolve(Outer, bad)
    with pytest.raises(ConfigError, match="does not exist"):
        resolve(Outer, tmp_path / "missing.toml")


def test_hash_is_stable_and_sensitive() -> None:
    a, b = Outer(), Outer(inner=Inner(kappa=1.0))
    assert config_hash(a) == config_hash(Outer()) == a.hash()
    assert config_hash(a) != config_hash(b)
    assert len(a.hash()) == 12


def test_replace_validates() -> None:
    with pytest.raises(ConfigError, match="unknown field"):
        Outer().replace(nope=1)
    with pytest.raises(ConfigError):
        Outer().replace(episodes=-0.5)

