"""Config hashes are the run cache's keys and the committed tables' join keys: new config
fields (:func:`pegexplore.config.legacy_field`) must not change the hash of any config that
leaves them at their legacy value, so every committed table keeps matching its configs."""

from __future__ import annotations

import dataclasses

import pandas as pd
import pytest

from pegexplore import experiments
from pegexplore.config import Config, config_hash, legacy_field
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.methods import CONTROLS
from pegexplore.paths import ROOT
from pegexplore.workbook.session import Workbook
from pegexplore.workbook.sweep_spec import expand
from pegexplore.workbook.tables import TEXT_COLUMNS

PINNED = {
    # (task, method, seed, learner.lr) -> hash, as committed in data/fig3_runs.csv
    ("A", "ours", 0, 3e-4): "d92ab823484f",
    ("A", "ours", 1, 3e-4): "84d41bd6f41b",
}


SELECTION = {"ours": {"advantage_output": "neg_softplus", "tau": 0.01, "update_impl": "fused"},
             "ucb-greedy": {"value_target": "greedy", "update_impl": "fused"},
             "qnet": {"tau": 0.01, "update_impl": "fused"}}
"""A planted selection: the literal configs must keep their hashes whatever is selected."""


@pytest.mark.parametrize("planted", [False, True])
@pytest.mark.parametrize(("key", "expected"), sorted(PINNED.items()))
def test_pinned_hashes_of_the_committed_fig3_table(key, expected, planted,
                                                   plant_selection) -> None:
    task, method, seed, lr = key
    if planted:
        plant_selection(SELECTION)
    cfg = ExplorationConfig(task=task, method=method, seed=seed, episodes=100,
                            learner={"lr": lr}, learner_preset="literal")
    assert cfg.hash() == expected
    default = ExplorationConfig(task=task, method=method, seed=seed, episodes=100,
                                learner={"lr": lr})
    assert (default.hash() == expected) is not planted  # the default runs the selection


@pytest.mark.parametrize("planted", [False, True])
def test_every_committed_fig3_hash_is_a_config_of_the_default_profile(
        planted, plant_selection) -> None:
    if planted:
        plant_selection(SELECTION)
    table = pd.read_csv(ROOT / "data" / "fig3_runs.csv", dtype={"hash": str})
    wb = Workbook.open("default")
    specs = experiments.fig3_specs(wb)
    literal = {cfg.hash() for spec in specs if not spec.name.endswith("-selected")
               for cfg in expand(spec)}
    selected = {cfg.hash() for spec in specs if spec.name.endswith("-selected")
                for cfg in expand(spec)}
    preset = experiments.with_preset(table)["learner_preset"]
    # the learner-free controls joined Fig. 3 after the table was committed: their rows come
    # with the next Fig. 3 run; every other configuration is in the table
    controls = {cfg.hash() for spec in specs if spec.base.get("method") in CONTROLS
                for cfg in expand(spec)}
    committed = set(table.loc[preset == "literal", "hash"])
    assert committed - controls == literal - controls
    assert committed <= literal
    assert len(table) == len(set(table["hash"]))
    # the selected sweeps: the profile's selected_tasks, each method with a selection
    names = sorted(s.name for s in specs if s.name.endswith("-selected"))
    assert names == ([f"fig3-{t}-{m}-selected" for t in sorted(wb.profile.selected_tasks)
                      for m in ("ours", "qnet", "ucb-greedy")] if planted else [])
    assert not selected & literal


def _with_selected_rows(table: pd.DataFrame) -> pd.DataFrame:
    """Fig. 3's committed table plus selected rows for every paper method on both tasks, far
    better than the literal ones (a later figure that picked them would change hashes)."""
    table = experiments.with_preset(table)
    sel = table[table.method.isin(["ours", "qnet", "ucb-greedy"])
                & (table.learner_preset == "literal")]
    sel = sel.assign(hash=sel["hash"] + "s", sweep=sel["sweep"] + "-selected",
                     learner_preset="selected", successes=sel["successes"] + 50)
    return pd.concat([table[table.learner_preset == "literal"], sel], ignore_index=True)


def test_the_later_figures_keep_their_committed_tables(plant_selection, monkeypatch) -> None:
    """With a selection and Fig. 3's selected rows, Fig. 4, C9/C10, Fig. 5's demonstrations
    and the emulated robot resolve to exactly their committed tables' configs, so `make
    figures` reuses those tables and starts no run for them."""
    plant_selection(SELECTION)
    data = ROOT / "data"
    read = {n: pd.read_csv(data / f"{n}.csv", dtype=TEXT_COLUMNS)
            for n in ("fig3_runs", "fig4_runs", "fig3_design", "fig5_demos", "fig5_runs",
                      "robot_abort_runs", "robot_log_emulated")}
    fig3 = _with_selected_rows(read["fig3_runs"])
    wb = Workbook.open("default")
    monkeypatch.setattr(wb, "fig3_runs", lambda: fig3)
    written: dict[str, pd.DataFrame] = {}
    monkeypatch.setattr(wb, "write_table", lambda name, df: written.setdefault(name, df))

    def hashes(specs) -> set[str]:
        return {cfg.hash() for spec in specs for cfg in expand(spec)}

    def literal_of(specs):
        return [s for s in specs if not s.name.endswith("-selected")]

    def committed_literal(name: str, column: str = "hash") -> set[str]:
        return set(experiments.with_preset(read[name]).query(
            "learner_preset == 'literal'")[column])

    for figure, specs, table in (
            ("fig4", experiments.fig4_specs(wb, fig3), "fig4_runs"),
            ("design", experiments.design_specs(wb, fig3), "fig3_design"),
            ("robot", experiments.robot_abort_specs(wb), "robot_abort_runs")):
        literal = literal_of(specs)
        assert hashes(literal) == committed_literal(table), figure
        if figure in wb.profile.selected_figures:  # the selected runs are new configs
            assert len(literal) < len(specs), figure
            assert not hashes([s for s in specs if s not in literal]) & hashes(literal), figure
    robot = experiments.robot_spec(wb)
    if "robot" not in wb.profile.selected_figures:
        assert hashes([robot]) == set(read["robot_log_emulated"]["config_hash"])
    else:  # the emulated log is the selected learner's calibrated-guard run of seed 0
        sel = [s for s in experiments.robot_abort_specs(wb) if s.name.endswith("-selected")]
        assert len(hashes([robot])) == 1 and hashes([robot]) <= hashes(sel)
        assert not hashes([robot]) & committed_literal("robot_abort_runs")
    demos = experiments.with_preset(experiments.fig5_demos(wb))
    cols = ["task", "seed", "hash", "demo_episodes"]
    committed = experiments.with_preset(read["fig5_demos"])
    pd.testing.assert_frame_equal(
        demos[demos.learner_preset == "literal"][cols].reset_index(drop=True),
        committed[committed.learner_preset == "literal"][cols].reset_index(drop=True),
        check_dtype=False)
    fig5 = experiments.fig5_specs(wb, demos)
    assert hashes(literal_of(fig5)) == committed_literal("fig5_runs")
    if "fig5" in wb.profile.selected_figures:
        assert set(demos.learner_preset) == {"literal", "selected"}
        selected = [s for s in fig5 if s.name.endswith("-selected")]
        # only what learns from the exploration data: DDPG from scratch is shared
        assert sorted(s.name for s in selected) == sorted(
            f"fig5-{t}-{v}-selected" for t in wb.profile.tasks
            for v in ("ddpgfd", "ddpgfd-no-success", "bc"))
        assert not hashes(selected) & hashes(literal_of(fig5))


class _Stop(Exception):
    pass


def test_the_later_figures_rerun_only_their_selected_runs(plant_selection, monkeypatch,
                                                            tmp_path) -> None:
    """Without any run directory (a fresh clone), C9/C10, the robot's abort sensitivity and
    Fig. 5 reuse every committed literal row and start only the selected runs (of a
    selection other than the committed one, so that there are some to start)."""
    import dataclasses as dc

    plant_selection({**SELECTION, "ours": {**SELECTION["ours"], "tau": 0.02}})
    data = ROOT / "data"
    fig3 = _with_selected_rows(pd.read_csv(data / "fig3_runs.csv", dtype=TEXT_COLUMNS))
    wb = Workbook.open("default")
    monkeypatch.setattr(wb, "paths", dc.replace(wb.paths, runs=tmp_path / "runs"))
    monkeypatch.setattr(wb, "fig3_runs", lambda: fig3)
    started: dict[str, set[str]] = {}

    def run(specs, skip=()):
        todo = {c.hash() for s in specs for c in expand(s)} - set(skip)
        started["todo"] = todo
        started["names"] = {s.name for s in specs for c in expand(s) if c.hash() in todo}
        raise _Stop

    monkeypatch.setattr(wb, "run", run)
    demos = pd.read_csv(data / "fig5_demos.csv", dtype=TEXT_COLUMNS)
    literal_demos = experiments.with_preset(demos).query("learner_preset == 'literal'")
    selected_demos = pd.concat([literal_demos, literal_demos.assign(
        learner_preset="selected", run=literal_demos["run"] + "s")], ignore_index=True)
    for name, call in (("fig3_design", lambda: experiments.run_design_ablations(wb, fig3)),
                       ("robot_abort_runs", lambda: experiments.run_robot_abort(wb)),
                       ("fig5_runs", lambda: experiments.run_fig5(wb, selected_demos))):
        with pytest.raises(_Stop):
            call()
        table = experiments.with_preset(pd.read_csv(data / f"{name}.csv", dtype=TEXT_COLUMNS))
        committed = set(table.loc[table.learner_preset == "literal", "hash"])
        assert started["todo"] and not started["todo"] & committed, name
        assert all(n.endswith("-selected") for n in started["names"]), name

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


def test_the_committed_selected_rows_are_the_committed_selection(monkeypatch) -> None:
    """Fig. 3's selected rows (and Fig. 4's, when run) are exactly the configs the committed
    ``selected.toml`` gives the default profile: `make figures` reuses them, runs nothing."""
    from pathlib import Path

    from pegexplore.learner import presets

    committed = Path(presets.__file__).parents[1] / "selected.toml"  # not the session's empty one
    monkeypatch.setattr(presets, "SELECTION_FILE", committed)
    monkeypatch.setenv(presets.SELECTION_ENV, str(committed))
    wb = Workbook.open("default")
    data = ROOT / "data"
    fig3 = pd.read_csv(data / "fig3_runs.csv", dtype=TEXT_COLUMNS)
    specs = experiments.fig3_specs(wb)
    got = {cfg.hash() for spec in specs if spec.name.endswith("-selected")
           for cfg in expand(spec)}
    rows = experiments.with_preset(fig3)
    assert got == set(rows.loc[rows.learner_preset == "selected", "hash"])
    fig4 = experiments.with_preset(pd.read_csv(data / "fig4_runs.csv", dtype=TEXT_COLUMNS))
    if (fig4.learner_preset == "selected").any():
        got4 = {cfg.hash() for spec in experiments.fig4_specs(wb, fig3)
                if spec.name.endswith("-selected") for cfg in expand(spec)}
        assert got4 == set(fig4.loc[fig4.learner_preset == "selected", "hash"])
