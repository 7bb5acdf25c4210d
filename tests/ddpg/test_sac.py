"""The SAC reference run kind (:mod:`pegexplore.ddpg.sac`): stable-baselines3's SAC from
scratch, evaluated as our DDPG, in DDPG's run-directory format, deterministic per seed."""

from __future__ import annotations

import io
import json
import subprocess
import sys

import pandas as pd
import pytest

from pegexplore.ddpg.config import DDPGConfig
from pegexplore.ddpg.sac import INSTALL_HINT, SACConfig, import_sb3
from pegexplore.ddpg.train import EPISODE_COLUMNS, EVAL_COLUMNS
from pegexplore.errors import UserError
from pegexplore.paths import ROOT
from pegexplore.workbook.jobs import run_one
from pegexplore.workbook.sweep_spec import RUN_KINDS, job_target

TINY = {"env": "pegexplore/DoublePegA-v1", "total_steps": 200, "eval_every": 1,
        "eval_episodes": 1}
"""One training episode of 200 steps (SB3's 100 warm-up steps, then 100 gradient steps)."""


def _run(root, seed: int) -> dict:
    """One SAC run through the sweep's job entry point; its files' contents."""
    cfg = SACConfig(**TINY, seed=seed)
    res = run_one("sac", job_target("sac"), cfg.to_dict(), str(root), 1)
    assert res["ok"], res.get("traceback")
    path = root / f"sac-{cfg.hash()}"
    assert res["path"] == str(path)
    return {name: (path / name).read_text()
            for name in ("config.json", "eval.csv", "episodes.csv", "complete.json")}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    """Seed 0 twice (separate roots) and seed 1."""
    return [_run(tmp_path_factory.mktemp(name), seed)
            for name, seed in (("a", 0), ("b", 0), ("c", 1))]


def test_the_sac_kind_writes_ddpgs_run_directory(runs, tmp_path) -> None:
    assert RUN_KINDS["sac"][0] is SACConfig
    files = runs[0]
    ev = pd.read_csv(io.StringIO(files["eval.csv"]))
    assert list(ev.columns) == EVAL_COLUMNS
    # before training and after the one training episode, as DDPG evaluates
    assert ev.episode.tolist() == [0, 1] and ev.env_steps.tolist() == [0, 200]
    assert ev.mean_length.tolist() == [200.0, 200.0]  # no insertion: the time limit
    episodes = pd.read_csv(io.StringIO(files["episodes.csv"]))
    assert list(episodes.columns) == EPISODE_COLUMNS and len(episodes) == 1
    done = json.loads(files["complete.json"])
    assert done["env_steps"] == 200 and done["episodes"] == 1 and done["wall_s"] > 0
    assert done["stable_baselines3"] == import_sb3().__version__
    assert json.loads(files["config.json"])["config"]["hidden"] == DDPGConfig().hidden


def test_a_seed_gives_the_same_numbers_and_another_seed_others(runs) -> None:
    same, again, other = runs
    for name in ("eval.csv", "episodes.csv"):
        assert same[name] == again[name], name
    assert same["episodes.csv"] != other["episodes.csv"]


def test_stable_baselines3_is_imported_only_when_a_sac_run_starts() -> None:
    code = ("import sys, pegexplore.workbook.sweep_spec, pegexplore.ddpg.sac; "
            "print('stable_baselines3' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.strip() == "False"


def test_without_stable_baselines3_a_one_line_error_names_the_extra(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import fails
    with pytest.raises(UserError) as err:
        import_sb3()
    assert INSTALL_HINT in str(err.value) and "\n" not in str(err.value)
    assert INSTALL_HINT == 'pip install -e ".[reference]"'
