"""The robot experiment on the calibrated v1 tasks (Sec. V-C, emulated): run only where the
profile lists ``robot`` in ``v1_figures`` and the v1 Fig. 3 table exists; at ours' best task-B
configuration of that table with v1's calibrated guard; its tables, figures and C11 verdicts
under their own names; and its learner's first gradient step before step 400 on every seed."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

from pegexplore import experiments as ex
from pegexplore.config import ConfigError, from_mapping
from pegexplore.envs import geometry as geo
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.learner.presets import load_selection
from pegexplore.learner.update_start import first_update_step, resolve_update_start
from pegexplore.paths import ROOT
from pegexplore.workbook.profiles import Profile
from pegexplore.workbook.session import Workbook
from pegexplore.workbook.sweep_spec import expand

V1_BEST_LR = 1e-3
"""The learning rate the hand-made v1 Fig. 3 table makes best (v0's best on B is 3e-4)."""


def _fig3_v1(lrs: tuple[float, ...] = (3e-4, 1e-3), seeds: range = range(10)) -> pd.DataFrame:
    """A v1 Fig. 3 table of ours on task B, literal and selected rows, best at V1_BEST_LR."""
    rows = []
    for preset in ("literal", "selected"):
        for lr in lrs:
            for s in seeds:
                rows.append({
                    "hash": f"{preset[0]}{lr}{s}", "task": "B", "method": "ours", "seed": s,
                    "episodes": 4, "successes": 3 if lr == V1_BEST_LR else 1,
                    "hole_focus": 0.1, "wall_s": 1.0, "success": "0101",
                    "sweep": "fig3v1-B-ours" + ("-selected" if preset == "selected" else ""),
                    "point": json.dumps({"learner.lr": lr}), "learner_preset": preset})
    return pd.DataFrame(rows)


def _v1_workbook(tmp_path, name: str = "default", table: pd.DataFrame | None = None,
                 **changes) -> Workbook:
    """``name``'s workbook under ``tmp_path`` with ``robot`` in ``v1_figures`` and a v1 Fig. 3
    table (``table``, default :func:`_fig3_v1`; ``None`` written when empty)."""
    wb = Workbook.open(name, root=tmp_path)
    wb = dataclasses.replace(wb, profile=dataclasses.replace(
        wb.profile, v1_figures=["fig3", "robot"], **changes))
    table = _fig3_v1() if table is None else table
    if not table.empty:
        wb.write_table("fig3_v1_runs", table)
    return wb


def _plant_committed_selection(plant_selection) -> None:
    """The committed selection of ours (lib/pegexplore/selected.toml), whose learner the
    default profile's robot runs (``selected_figures`` lists ``robot``)."""
    committed = load_selection(ROOT / "lib" / "pegexplore" / "selected.toml")
    plant_selection({"ours": committed["methods"]["ours"]["overrides"]})


def _hashes(specs) -> set[str]:
    return {c.hash() for s in specs for c in expand(s)}


def test_a_profile_lists_robot_on_v1_only_with_fig3() -> None:
    with pytest.raises(ConfigError, match="v1_figures"):
        from_mapping(Profile, {"v1_figures": ["robot"]})
    assert from_mapping(Profile, {"v1_figures": ["fig3", "robot"]}).v1_figures == ["fig3", "robot"]


def test_nothing_runs_on_v1_without_the_v1_fig3_table(tmp_path) -> None:
    """The committed default profile (robot not in v1_figures), and a profile that lists it
    while the v1 Fig. 3 table is missing: no v1 sweep, table, partial table or figure."""
    from pegexplore.experiments.partial import partial_tables

    for wb in (Workbook.open("default"), _v1_workbook(tmp_path, table=pd.DataFrame())):
        assert ex.robot_versions(wb) == ["v0"]
        assert ex.robot_abort_specs(wb, "v1") == []
        assert ex.run_robot_abort(wb, "v1").empty
        assert "robot_abort_runs_v1" not in partial_tables(wb)
        assert "runs no robot experiment on v1" in ex.show_robot_v1(wb).data
        with pytest.raises(ValueError, match="no robot experiment on v1"):
            ex.robot_spec(wb, "v1")
    assert not any(wb.paths.data.glob("robot_*_v1*"))


def test_the_v1_robot_runs_ours_best_v1_task_b_configuration_with_the_v1_guard(
        tmp_path, plant_selection) -> None:
    """Per preset and abort factor one ``robotv1-`` sweep of every seed on DoublePegRobot-v1:
    the v1 table's best point (not v0's), the profile's v1_base, v1's thresholds times the
    factor; the emulated run is the selected learner's calibrated-guard run of seed 0; no
    config is one of the committed v0 robot table's."""
    _plant_committed_selection(plant_selection)
    wb = _v1_workbook(tmp_path)
    assert ex.robot_versions(wb) == ["v0", "v1"]
    specs = ex.robot_abort_specs(wb, "v1")
    scales = wb.profile.robot_abort_scales
    assert [s.name for s in specs] == [f"robotv1-abort-x{f:g}{suffix}" for suffix in
                                       ("", "-selected") for f in scales]
    force, torque = geo.ft_thresholds("v1")
    for spec in specs:
        assert spec.seeds == wb.profile.seeds == list(range(10))
        scale = float(spec.name.split("-x")[1].removesuffix("-selected"))
        for cfg in expand(spec):
            assert isinstance(cfg, ExplorationConfig)
            assert (cfg.task, cfg.method, cfg.env_version) == ("robot", "ours", "v1")
            assert (cfg.episodes, cfg.random_episodes) == (wb.profile.robot_episodes, 2)
            assert cfg.env_kwargs == {"ft_force_threshold": round(force * scale, 6),
                                      "ft_torque_threshold": round(torque * scale, 6),
                                      "ft_filter_tau": geo.FT_FILTER_TAU}
            assert cfg.learner.lr == V1_BEST_LR
            assert cfg.learner.update_impl == "fused"  # the default profile's v1_base
            assert cfg.learner_preset == ("selected" if spec.name.endswith("-selected")
                                          else "literal")
    (single,) = expand(ex.robot_spec(wb, "v1"))
    x1 = next(s for s in specs if s.name == "robotv1-abort-x1-selected")
    assert single.hash() == expand(x1)[0].hash() and single.seed == 0
    committed = set(pd.read_csv(ROOT / "data" / "robot_abort_runs.csv")["hash"])
    assert not _hashes(specs) & committed


def _v1_robot_configs(tmp_path) -> list[ExplorationConfig]:
    """The default profile's v1 robot runs at the calibrated guard, every seed, both
    presets (the configurations whose first gradient step the v1 tables record)."""
    wb = _v1_workbook(tmp_path)
    specs = [s for s in ex.robot_abort_specs(wb, "v1") if "-abort-x1" in s.name]
    cfgs = [c for s in specs for c in expand(s)]
    assert all(isinstance(c, ExplorationConfig) for c in cfgs)
    return cfgs  # type: ignore[return-value]


def test_the_v1_robots_first_gradient_step_comes_before_step_400_on_every_seed(
        tmp_path, plant_selection) -> None:
    """On every seed 0-9 of the v1 robot configuration (both learners) the learner updates
    per head and its first gradient step comes before step 400 (the end of the 2 random
    episodes): with full 200-step episodes, and with every episode cut short to 1-10 steps
    (aborted or early-ending episodes: the fewest transitions a run can hold)."""
    from pegexplore.exploration.explorer import Explorer

    _plant_committed_selection(plant_selection)
    cfgs = _v1_robot_configs(tmp_path)
    assert sorted({c.seed for c in cfgs}) == list(range(10))
    assert {c.learner_preset for c in cfgs} == {"literal", "selected"}
    rng = np.random.default_rng(0)
    for cfg in cfgs:
        rule = resolve_update_start(cfg.learner.update_start, cfg.env_version)
        assert rule == "per_head", cfg.seed
        full = [cfg.episode_steps] * cfg.episodes
        short = [[k] * cfg.episodes for k in range(1, 11)]
        mixed = [rng.integers(1, 11, cfg.episodes).tolist() for _ in range(5)]
        for lengths in (full, *short, *mixed):
            step = first_update_step(cfg.learner, cfg.seed, lengths, rule)
            assert step is not None and step < 400, (cfg.seed, lengths[:3], step)
    explorer = Explorer(cfgs[0])  # the loop builds the learner with the same rule
    try:
        assert explorer.learner.update_rule == "per_head"
    finally:
        explorer.close()


def test_on_v0_the_robots_first_gradient_step_comes_after_1200_steps() -> None:
    """What the per-head rule fixes: the committed v0 robot run (all memories must hold a
    batch) takes its first gradient step only after the paper's 1,200 steps (seed 0)."""
    (cfg,) = expand(ex.robot_spec(Workbook.open("default")))
    assert isinstance(cfg, ExplorationConfig) and cfg.seed == 0
    rule = resolve_update_start(cfg.learner.update_start, cfg.env_version)
    assert rule == "all_memories"
    step = first_update_step(cfg.learner, 0, [cfg.episode_steps] * cfg.episodes, rule)
    assert step is not None and step >= 1200


def test_the_committed_v0_robot_table_has_no_first_update_column() -> None:
    """No run directories here: the committed v0 table is not refreshed, so it records no
    first gradient step, and its table view has no such column."""
    runs = Workbook.open("default").read_table("robot_abort_runs")
    assert "first_update_step" not in runs
    assert "first gradient step (max over seeds)" not in ex.robot_abort_table(runs)


def test_a_tiny_v1_robot_run_end_to_end(tmp_path) -> None:
    """The smoke profile's v1 robot path on one 3-episode, 10-step-episode run: the table
    ``robot_abort_runs_v1`` with v1's thresholds and the run's first gradient step, the
    emulated log and summary ``*_v1``, both v1 figures redrawn from them, and C11's v1
    verdicts labelled as such."""
    from pegexplore.experiments.redraw import redraw
    from pegexplore.report.claims import robot_verdicts

    base = {"episode_steps": 10, "learner.batch_size": 4}
    wb = Workbook.open("smoke", root=tmp_path)
    wb = _v1_workbook(tmp_path, "smoke", _fig3_v1(lrs=(1e-3,), seeds=range(1)), seeds=[0],
                      robot_abort_scales=[1.0], robot_episodes=3,
                      base={**wb.profile.base, **base})
    runs = ex.run_robot_abort(wb, "v1")
    assert (wb.paths.data / "robot_abort_runs_v1.csv").is_file()
    assert not (wb.paths.data / "robot_abort_runs.csv").exists()
    (row,) = runs.to_dict("records")
    assert (row["abort_scale"], row["force_threshold_n"], row["torque_threshold_nm"]) == (
        1.0, *geo.ft_thresholds("v1"))
    (cfg,) = expand(ex.robot_spec(wb, "v1"))
    assert isinstance(cfg, ExplorationConfig)
    lengths = [int(n) for n in pd.read_csv(next(wb.paths.runs.glob("explore-*"))
                                           / "episodes.csv")["length"]]
    assert row["first_update_step"] == first_update_step(cfg.learner, 0, lengths, "per_head")
    assert 0 < row["first_update_step"] <= 4
    view = ex.robot_abort_table(runs)
    assert view["first gradient step (max over seeds)"].tolist() == [row["first_update_step"]]
    log, source = ex.robot_log(wb, version="v1")
    assert set(log["config_hash"]) == {cfg.hash()}
    assert float(log["force_threshold_n"].iloc[0]) == geo.ft_thresholds("v1")[0]
    summary = ex.robot_summary(wb, log, source, "v1")
    saved = json.loads((wb.paths.data / "robot_log_summary_v1.json").read_text())
    assert saved["env_version"] == "v1" and saved == json.loads(json.dumps(summary))
    figures = redraw(wb, tour=False)
    assert {"robot_log_v1", "robot_abort_sensitivity_v1"} <= set(figures)
    assert not {"robot_log", "robot_abort_sensitivity"} & set(figures)
    assert "v1: calibrated tasks" in figures["robot_abort_sensitivity_v1"].texts[0].get_text()
    claims = [v.claim for v in robot_verdicts(wb)]
    assert claims and all(c.startswith("C11 (emulated, v1 tasks") for c in claims)
