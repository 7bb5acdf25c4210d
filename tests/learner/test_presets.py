"""Learner presets (:mod:`pegexplore.learner.presets`): the screened selection becomes each
method's default, the literal learner keeps its hash, and the selection file is written from
the screening's table only."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from pegexplore.config import ConfigError, from_mapping, resolve
from pegexplore.experiments.screening import selection_entries, write_selection
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.learner import presets
from pegexplore.learner.config import LearnerConfig
from pegexplore.workbook.session import Workbook

OURS = {"advantage_output": "neg_softplus", "tau": 0.01, "update_impl": "fused"}


def test_the_default_runs_the_selection_and_literal_runs_the_paper(plant_selection) -> None:
    literal = ExplorationConfig(method="ours", learner_preset="literal")
    plant_selection({"ours": OURS})
    cfg = resolve(ExplorationConfig, overrides=["method=ours"])  # `pegexplore explore`
    assert cfg.learner_preset == "selected"
    assert (cfg.learner.advantage_output, cfg.learner.tau, cfg.learner.update_impl) == \
        ("neg_softplus", 0.01, "fused")
    assert cfg.hash() != literal.hash()
    again = ExplorationConfig(method="ours", learner_preset="literal")
    assert again.learner == LearnerConfig() and again.hash() == literal.hash()
    # config.json read back resolves to itself
    assert from_mapping(ExplorationConfig, cfg.to_dict()).hash() == cfg.hash()


def test_an_explicit_field_wins_over_the_selection(plant_selection) -> None:
    plant_selection({"ours": OURS})
    cfg = ExplorationConfig(method="ours", learner={"tau": 0.02, "lr": 3e-4})
    assert cfg.learner.tau == 0.02 and cfg.learner.advantage_output == "neg_softplus"
    assert cfg.learner.lr == 3e-4


def test_no_selection_resolves_to_literal_with_the_literal_hash(plant_selection) -> None:
    literal = {m: ExplorationConfig(method=m, learner_preset="literal").hash()
               for m in ("qnet", "random", "ours")}
    plant_selection({"qnet": {}, "ours": {"tau": 0.05}})  # empty; equal to the default
    for m, h in literal.items():
        cfg = ExplorationConfig(method=m)
        assert cfg.learner_preset == "literal" and cfg.hash() == h


def test_an_unknown_field_in_the_selection_is_an_error(plant_selection) -> None:
    plant_selection({"ours": {"no_such_field": 1}})
    with pytest.raises(ConfigError, match="no_such_field"):
        ExplorationConfig(method="ours")


def test_the_committed_selection_file_is_valid() -> None:
    data = tomllib.loads((Path(presets.__file__).parents[1] / "selected.toml").read_text())
    fields = set(LearnerConfig.__dataclass_fields__)
    for entry in data.get("methods", {}).values():
        assert set(entry.get("overrides", {})) <= fields


def _selection(changes: int, label: str = "healthy") -> pd.DataFrame:
    point = {"learner.advantage_output": "neg_softplus" if changes else "neg_relu",
             "learner.tau": 0.05}
    return pd.DataFrame([{"task": "A", "method": "ours", "point": json.dumps(point),
                          "seeds": 5, "mean_successes": 20.0, "dead_heads": 0.0,
                          "ucb_range": 1.0, "novelty_ratio": 2.0, "changes": changes,
                          "selection": label}])


def test_selection_entries_carry_the_fused_path_and_keep_the_grid() -> None:
    base = {"learner.lr": 1e-3, "learner.batch_size": 2, "learner.update_impl": "fused"}
    (entry,) = selection_entries(_selection(1), base, {"learner.lr"}).values()
    assert entry["overrides"] == {"advantage_output": "neg_softplus", "batch_size": 2,
                                  "tau": 0.05, "update_impl": "fused"}
    for sel in (_selection(0), _selection(1, "no healthy configuration")):
        (entry,) = selection_entries(sel, base, {"learner.lr"}).values()
        assert entry["overrides"] == {}


def test_write_selection_from_a_screening_table(tmp_path, monkeypatch) -> None:
    wb = Workbook.open("smoke", root=tmp_path)
    runs = []
    for seed in (100, 101):
        for adv, succ in (("neg_relu", 1), ("neg_softplus", 3)):
            runs.append({"task": "A", "method": "ours", "seed": seed, "successes": succ,
                         "point": json.dumps({"learner.advantage_output": adv}),
                         "changes": int(adv != "neg_relu"), "health_dead_heads": 0,
                         "health_ucb_range": 1.0, "health_novelty_ratio": 2.0})
    wb.write_table("screening_runs", pd.DataFrame(runs))
    path = write_selection(wb, pd.DataFrame(runs))
    assert path == wb.paths.data / "screening_selected.toml"  # not the library's file
    data = tomllib.loads(path.read_text())
    assert data["provenance"]["profile"] == "smoke" and data["provenance"]["table_sha256"]
    # the screening base's learner fields come along, the figures' grid (lr) does not
    assert data["methods"]["ours"]["overrides"] == {"advantage_output": "neg_softplus",
                                                    "batch_size": 2}
    monkeypatch.setattr(presets, "SELECTION_FILE", path)
    monkeypatch.setenv(presets.SELECTION_ENV, str(path))
    assert ExplorationConfig(method="ours").learner.advantage_output == "neg_softplus"


def test_the_hash_is_the_learner_run_not_how_it_was_asked_for(plant_selection) -> None:
    plant_selection({"ours": OURS})
    cfg = ExplorationConfig(method="ours")
    explicit = ExplorationConfig(method="ours", learner=OURS, learner_preset="literal")
    assert cfg.hash() == explicit.hash()
    plant_selection({})  # e.g. a sweep's worker, or config.json read after a new selection
    rebuilt = from_mapping(ExplorationConfig, cfg.to_dict())
    assert rebuilt.learner == cfg.learner and rebuilt.hash() == cfg.hash()
