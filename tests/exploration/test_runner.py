"""Exploration runs: config validation, run directories, determinism, caching, the CLI."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pegexplore.cli.main import main
from pegexplore.config import ConfigError, from_mapping, resolve
from pegexplore.exploration import runner
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.exploration.explorer import STEP_KEYS
from pegexplore.exploration.follower import PHASES
from pegexplore.exploration.runner import load_exploration_run, run_exploration, run_in
from pegexplore.io import load_npz
from pegexplore.rundir import is_complete

TINY: dict[str, Any] = {
    "task": "A", "method": "ours", "seed": 3, "episodes": 5, "random_episodes": 2,
    "episode_steps": 40, "planner_max_evals": 40,
    "learner": {"n_heads": 3, "hidden": 16, "batch_size": 2, "n_samples": 20,
                "act_samples": 20},
}
"""A run of a few seconds that still exercises every phase."""

DESIGN_KEYS = {"episode": np.int32, "step": np.int32, "obs": np.float32,
               "action": np.float32, "reward": np.float32, "next_obs": np.float32,
               "terminated": np.bool_, "truncated": np.bool_, "phase": np.int8,
               "random_episode": np.bool_}


def tiny(**changes: Any) -> ExplorationConfig:
    return from_mapping(ExplorationConfig, {**TINY, **changes})


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The same config run twice into two roots."""
    a, b = tmp_path_factory.mktemp("a"), tmp_path_factory.mktemp("b")
    return run_in(a, tiny()), run_in(b, tiny())


# -- config -----------------------------------------------------------------------------------


@pytest.mark.parametrize(("overrides", "message"), [
    (["episodes=-1"], "episodes=-1 is invalid: must be an integer >= 1"),
    (["method=greedy"], "method='greedy' is invalid: must be one of 'random'"),
    (["task=C"], "task='C' is invalid"),
    (["learner.kappa=nan"], "learner.kappa=nan is invalid: must be a finite number"),
    (["learner.kappa=-1.0"], "learner.kappa=-1.0 is invalid"),
    (["random_episodes=-2"], "random_episodes=-2 is invalid: must be an integer >= 0"),
    (["random_steps=-1"], "random_steps=-1 is invalid"),
    (["n_waypoints=0"], "n_waypoints=0 is invalid"),
    (["waypoint_tolerance=0"], "waypoint_tolerance=0.0 is invalid: must be a number > 0"),
    (["progress_patience=0"], "progress_patience=0 is invalid"),
    (["planner_max_evals=0"], "planner_max_evals=0 is invalid"),
    (["steer_noise_std=-0.1"], "steer_noise_std=-0.1 is invalid"),
    (["steer_rotation_deg=400"], "steer_rotation_deg=400.0 is invalid: must be a number of "
                                 "degrees in [-180, 180]"),
    (["steer_rotation_axes=2d"], "steer_rotation_axes='2d' is invalid"),
    (["method=ours", "learner.network=q"],
     "learner.network='q' is invalid: must be 'advantage' for method 'ours'"),
    (["colour=1"], "unknown field"),
])
def test_bad_values_fail_naming_the_field(overrides: list[str], message: str,
                                          tmp_path: Path, capsys: pytest.CaptureFixture
                                          ) -> None:
    with pytest.raises(ConfigError) as e:
        resolve(ExplorationConfig, None, overrides)
    assert message in str(e.value)
    args = ["explore", "--out", str(tmp_path), "--quiet"]
    for o in overrides:
        args += ["--set", o]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pegexplore explore: error:") and len(err.splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_the_method_sets_the_network() -> None:
    assert ExplorationConfig(method="ours").learner.network == "advantage"
    assert ExplorationConfig(method="ucb-greedy").learner.network == "advantage"
    q = resolve(ExplorationConfig, None, ["method=qnet"])
    assert q.learner.network == "q"
    assert resolve(ExplorationConfig, None, ["method=qnet-greedy"]).learner.network == "q"
    explicit = resolve(ExplorationConfig, None, ["method=qnet", "learner.network=q"])
    assert explicit.hash() == q.hash()
    # the resolved config round-trips through config.json unchanged
    assert from_mapping(ExplorationConfig, q.to_dict()).hash() == q.hash()


def test_random_episodes_default_depends_on_the_task() -> None:
    assert ExplorationConfig(task="A").random_episodes == 10
    assert ExplorationConfig(task="B").random_episodes == 10
    assert ExplorationConfig(task="robot").random_episodes == 2
    assert ExplorationConfig(task="robot", random_episodes=4).random_episodes == 4
    assert ExplorationConfig(task="A").hash() == ExplorationConfig(random_episodes=10).hash()


# -- run directories --------------------------------------------------------------------------


def test_run_directory_holds_every_file(two_runs: tuple[Path, Path]) -> None:
    path, _ = two_runs
    cfg = tiny()
    assert path.name == f"explore-{cfg.hash()}" and is_complete(path)
    names = {p.name for p in path.iterdir()}
    assert names == {"config.json", "episodes.csv", "timings.csv", "transitions.npz",
                     "waypoints.npz", "health.csv", "complete.json"}
    assert json.loads((path / "config.json").read_text())["hash"] == cfg.hash()
    res = load_exploration_run(path)
    tr = res.transitions
    assert set(tr) == set(STEP_KEYS) and set(DESIGN_KEYS) <= set(tr)
    n = len(tr["episode"])
    for k, dtype in STEP_KEYS.items():
        assert tr[k].dtype == dtype and len(tr[k]) == n, k
    assert tr["obs"].shape == tr["next_obs"].shape == tr["action"].shape == (n, 3)
    assert tr["raw_state"].shape == (n, 3) and np.isfinite(tr["raw_state"]).all()
    assert np.abs(tr["action"]).max() <= 1
    # next_obs of a step is obs of the next step within an episode
    same = tr["episode"][1:] == tr["episode"][:-1]
    assert np.array_equal(tr["obs"][1:][same], tr["next_obs"][:-1][same])
    assert np.array_equal(tr["random_episode"], tr["episode"] < cfg.random_episodes)
    ep = res.frame()
    assert list(ep["episode"]) == list(range(cfg.episodes))
    assert ep["length"].astype(int).sum() == n
    phase_cols = [f"n_{p}" for p in PHASES]
    assert (ep[phase_cols].astype(int).sum(axis=1) == ep["length"].astype(int)).all()
    tm = res.frame("timings")
    assert {"sim_s", "update_s", "plan_s", "act_s", "health_s", "total_s"} <= set(tm.columns)
    wp = res.waypoints
    planned = list(range(cfg.random_episodes, cfg.episodes))
    assert list(wp["episode"]) == planned
    assert wp["waypoints"].shape == (len(planned), cfg.n_waypoints, 3)
    assert np.abs(wp["waypoints"]).max() <= 1
    assert (wp["objective"] >= wp["objective_start"]).all()
    assert (wp["n_evals"] <= cfg.planner_max_evals).all()


def test_same_config_and_seed_give_identical_files(two_runs: tuple[Path, Path],
                                                   tmp_path: Path) -> None:
    a, b = two_runs
    for name in ("episodes.csv", "transitions.npz", "waypoints.npz"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    other = run_in(tmp_path, tiny(seed=4, episodes=3))
    assert not np.array_equal(load_npz(other / "transitions.npz")["obs"][:40],
                              load_npz(a / "transitions.npz")["obs"][:40])


def test_a_complete_run_is_loaded_not_rerun(two_runs: tuple[Path, Path],
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    path, _ = two_runs
    stamp = (path / "complete.json").stat().st_mtime_ns

    def refuse(*_: Any) -> None:
        raise AssertionError("a complete run was rerun")

    monkeypatch.setattr(runner, "Explorer", refuse)
    res = run_exploration(tiny(), path.parent)
    assert res.path == path and len(res.episodes) == tiny().episodes
    assert (path / "complete.json").stat().st_mtime_ns == stamp


def test_an_unfinished_run_is_redone(tmp_path: Path) -> None:
    cfg = tiny(episodes=3)
    path = run_in(tmp_path, cfg)
    reference = (path / "transitions.npz").read_bytes()
    (path / "complete.json").unlink()
    (path / "transitions.npz").write_bytes(b"half a file")
    assert run_in(tmp_path, cfg) == path
    assert is_complete(path) and (path / "transitions.npz").read_bytes() == reference


def test_in_memory_run_matches_the_directory(two_runs: tuple[Path, Path]) -> None:
    res = run_exploration(tiny())
    assert res.path is None
    disk = load_npz(two_runs[0] / "transitions.npz")
    for k in STEP_KEYS:  # NaN == NaN here (the robot's peak readings are NaN on task A)
        np.testing.assert_array_equal(res.transitions[k], disk[k], err_msg=k)


def test_explore_command(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    args = ["explore", "--out", str(tmp_path), "--quiet", "--set", "method=random",
            "--set", "episodes=2", "--set", "episode_steps=10", "--set", "seed=1"]
    assert main(args) == 0
    out = capsys.readouterr().out
    cfg = resolve(ExplorationConfig, None, ["method=random", "episodes=2", "episode_steps=10",
                                            "seed=1"])
    assert f"explore-{cfg.hash()}" in out and "successful episodes" in out
    assert is_complete(tmp_path / f"explore-{cfg.hash()}")
