"""The screening study: its selection rule on hand-made tables, and the smoke
profile's screening end to end."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from pegexplore.cli.main import main
from pegexplore.experiments.screening import (
    NO_HEALTHY,
    run_screening,
    screening_specs,
    screening_table,
    select_configs,
)
from pegexplore.paths import for_profile
from pegexplore.workbook.profiles import load_profile
from pegexplore.workbook.session import Workbook
from pegexplore.workbook.sweep_spec import expand


def _runs(configs: list[dict[str, Any]]) -> pd.DataFrame:
    """Two seeds per configuration: ``successes`` are the per-seed values; health medians
    the same for both seeds."""
    rows = []
    for c in configs:
        for seed, succ in zip((100, 101), c["successes"], strict=True):
            rows.append({"task": "A", "method": c.get("method", "ours"), "seed": seed,
                         "point": json.dumps(c["point"], sort_keys=True),
                         "changes": c["changes"], "successes": succ,
                         "health_dead_heads": c.get("dead", 0),
                         "health_ucb_range": c.get("range", 1.0),
                         "health_novelty_ratio": c.get("novelty", 2.0)})
    return pd.DataFrame(rows)


LIT = {"learner.tau": 0.05, "learner.value_target": "behaviour"}


def test_best_healthy_configuration_wins() -> None:
    runs = _runs([
        {"point": LIT, "changes": 0, "successes": [10, 12]},
        {"point": {**LIT, "learner.tau": 0.01}, "changes": 1, "successes": [30, 30],
         "dead": 5},  # best but dead heads: not healthy
        {"point": {**LIT, "learner.value_target": "greedy"}, "changes": 1,
         "successes": [20, 22]},
    ])
    sel = select_configs(runs)
    assert len(sel) == 1 and sel.iloc[0]["selection"] == "healthy"
    assert json.loads(sel.iloc[0]["point"])["learner.value_target"] == "greedy"
    assert sel.iloc[0]["mean_successes"] == 21.0


@pytest.mark.parametrize(("field", "value"), [
    ("dead", 2), ("range", 0.09), ("novelty", 1.0), ("novelty", np.nan), ("range", np.nan)])
def test_each_threshold_makes_a_configuration_unhealthy(field: str, value: float) -> None:
    runs = _runs([{"point": LIT, "changes": 0, "successes": [1, 1]},
                  {"point": {**LIT, "learner.tau": 0.01}, "changes": 1, "successes": [9, 9],
                   field: value}])
    table = screening_table(runs)
    assert list(table["healthy"]) == [True, False]
    assert select_configs(runs).iloc[0]["changes"] == 0


def test_thresholds_are_inclusive_where_stated() -> None:
    runs = _runs([{"point": LIT, "changes": 0, "successes": [1, 1], "dead": 1,
                   "range": 0.1, "novelty": 1.01}])
    assert bool(screening_table(runs)["healthy"].iloc[0])


def test_ties_go_to_the_literal_then_fewer_changes() -> None:
    two = {"learner.tau": 0.01, "learner.value_target": "greedy"}
    one = {**LIT, "learner.tau": 0.01}
    runs = _runs([{"point": two, "changes": 2, "successes": [5, 5]},
                  {"point": one, "changes": 1, "successes": [5, 5]},
                  {"point": LIT, "changes": 0, "successes": [4, 6]}])
    assert select_configs(runs).iloc[0]["changes"] == 0
    runs = runs[runs["changes"] > 0]
    assert select_configs(runs).iloc[0]["changes"] == 1


def test_no_healthy_configuration_keeps_the_literal_labelled() -> None:
    runs = _runs([
        {"point": {**LIT, "learner.tau": 0.01}, "changes": 1, "successes": [9, 9], "dead": 9},
        {"point": LIT, "changes": 0, "successes": [1, 1], "range": 0.0},
        {"point": LIT, "changes": 0, "successes": [50, 50], "method": "qnet"},
    ])
    sel = select_configs(runs).set_index("method")
    assert sel.loc["ours", "selection"] == NO_HEALTHY and sel.loc["ours", "changes"] == 0
    assert sel.loc["qnet", "selection"] == "healthy"


def test_tables_without_health_columns_are_not_healthy() -> None:
    runs = _runs([{"point": LIT, "changes": 0, "successes": [1, 2]}]).drop(
        columns=["health_dead_heads", "health_ucb_range", "health_novelty_ratio", "changes"])
    table = screening_table(runs)
    assert not table["healthy"].any() and np.isnan(table["ucb_range"].iloc[0])
    assert select_configs(runs).iloc[0]["selection"] == NO_HEALTHY


def test_default_profile_is_the_registered_protocol(tmp_path: Path) -> None:
    wb = Workbook(load_profile("default"), for_profile("default", tmp_path))
    configs = [c for s in screening_specs(wb) for c in expand(s)]
    assert len(configs) == 90
    assert {c.seed for c in configs} == {100, 101, 102, 103, 104}
    assert {c.task for c in configs} == {"A"} and {c.episodes for c in configs} == {100}
    assert {c.learner.lr for c in configs} == {1e-3}
    assert {c.learner.batch_size for c in configs} == {2}
    by_method: dict[str, int] = {}
    for c in configs:
        by_method[c.method] = by_method.get(c.method, 0) + 1
    assert by_method == {"ours": 40, "ucb-greedy": 40, "qnet": 10}


def test_smoke_screening_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    wb = Workbook.open("smoke", workers=1, root=tmp_path)
    wb.progress = False
    runs = run_screening(wb)
    assert len(runs) == 2 and (wb.paths.data / "screening_runs.csv").is_file()
    assert {"health_dead_heads", "health_ucb_range", "health_novelty_ratio",
            "health_series", "changes"} <= set(runs.columns)
    assert sorted(runs["changes"]) == [0, 1]
    assert runs["health_ucb_range"].notna().all()  # the smoke screening has health rows
    again = wb.read_table("screening_runs")  # reading the table back
    assert len(select_configs(again)) == 1


def test_screen_command_rejects_a_profile_without_screening(capsys: pytest.CaptureFixture) -> None:
    assert main(["screen", "--set", "profile=paper"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["pegexplore screen: error: profile 'paper' has no [screening] section"]
    assert not (Workbook(load_profile("paper"), for_profile("paper")).paths.data
                / "screening_runs.csv").exists()
    assert main(["screen", "--set", "workers=0"]) == 2
