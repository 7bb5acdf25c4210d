"""Config hashes are the run cache's keys and the committed tables' join keys: new config
fields (:func:`pegexplore.config.legacy_field`) must not change the hash of any config that
leaves them at their legacy value, so every committed table keeps matching its configs."""

from __future__ import annotations

import dataclasses

import pandas as pd
import pytest

from pegexplore import experiments
from pegexplore.config import Config, config_hash, legacy_field
from pegexplore.paths import ROOT
from pegexplore.runner import ExplorationConfig
from pegexplore.sweep import expand
from pegexplore.workbook import Workbook

PINNED = {
    # (task, method, seed, learner.lr) -> hash, as committed in data/fig3_runs.csv
    ("A", "ours", 0, 3e-4): "d92ab823484f",
    ("A", "ours", 1, 3e-4): "84d41bd6f41b",
}


@pytest.mark.parametrize(("key", "expected"), sorted(PINNED.items()))
def test_pinned_hashes_of_the_committed_fig3_table(key, expected) -> None:
    task, method, seed, lr = key
    cfg = ExplorationConfig(task=task, method=method, seed=seed, episodes=100,
                            learner={"lr": lr})
    assert cfg.hash() == expected


def test_every_committed_fig3_hash_is_a_config_of_the_default_profile() -> None:
    table = pd.read_csv(ROOT / "data" / "fig3_runs.csv", dtype={"hash": str})
    wb = Workbook.open("default")
    hashes = {cfg.hash() for spec in experiments.fig3_specs(wb)
              for cfg in expand(spec)}
    assert set(table["hash"]) <= hashes
    assert len(table) == len(set(table["hash"]))


@dataclasses.dataclass(frozen=True)
class _Old(Config):
    a: int = 1


@dataclasses.dataclass(frozen=True)
class _Inner(Config):
    a: int = 1
    b: str = legacy_field("new", legacy="old")


def test_a_legacy_field_at_its_legacy_value_is_left_out_of_the_hash() -> None:
    # same class name as what was hashed before the field was added
    old = config_hash(_Old())
    _Inner.__name__ = "_Old"
    try:
        assert config_hash(_Inner(b="old")) == old
        assert config_hash(_Inner()) != old  # the new default is hashed
        assert config_hash(_Inner(b="other")) != config_hash(_Inner())
    finally:
        _Inner.__name__ = "_Inner"
