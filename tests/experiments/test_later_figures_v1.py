"""Fig. 4 and the design ablations (C9, C10) on the calibrated v1 tasks: the sweeps at Fig. 3
v1's best configuration, nothing without the v1 Fig. 3 table, the v0 sweeps as they were, and
the claims judged on v1 first with the v0 rows beside them."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pandas as pd
import pytest

from pegexplore import experiments as ex
from pegexplore.config import ConfigError, from_mapping
from pegexplore.experiments.fig4 import with_condition
from pegexplore.experiments.partial import partial_tables
from pegexplore.experiments.redraw import redraw
from pegexplore.report.claims import evaluate_claims, pending_claims
from pegexplore.report.index_md import figure_index
from pegexplore.workbook.profiles import Profile
from pegexplore.workbook.session import Workbook
from pegexplore.workbook.sweep_spec import expand

LRS = (1e-3, 3e-4)
V1 = {"v1_figures": ["fig3", "fig4", "design"], "v1_episodes": {"A": 9},
      "v1_base": {"planner_max_evals": 7}, "grid": {"ours": {"learner.lr": list(LRS)}}}


def _wb(root: Path, **changes: object) -> Workbook:
    wb = Workbook.open("smoke", root=root)
    return dataclasses.replace(wb, profile=dataclasses.replace(wb.profile, **changes))


def _rows(prefix: str, task: str, method: str, lr: float | None, successes: list[int],
          n_ep: int = 12, sweep: str | None = None) -> list[dict]:
    point = json.dumps({"learner.lr": lr}) if lr is not None else "{}"
    return [{"hash": f"{prefix}{task}{method}{lr}{sweep}{seed}", "task": task, "method": method,
             "seed": seed, "sweep": sweep or f"{prefix}-{task}-{method}", "point": point,
             "learner_preset": "literal", "successes": s, "episodes": n_ep,
             "random_episodes": 2, "hole_focus": 0.1, "wall_s": 1.0,
             "success": "1" * s + "0" * (n_ep - s)} for seed, s in enumerate(successes)]


def _fig3(prefix: str, best_lr: float, control: int, ours: int = 8) -> pd.DataFrame:
    """ours best at ``best_lr`` (``ours`` of 12 episodes), qnet 2, ucb-greedy 4 (the best
    baseline), the goal-steer control ``control`` per seed, on task A."""
    rows = []
    for lr in LRS:
        rows += _rows(prefix, "A", "ours", lr, [ours] * 3 if lr == best_lr else [1, 2, 1])
        rows += _rows(prefix, "A", "qnet", lr, [2, 2, 2])
    rows += _rows(prefix, "A", "ucb-greedy", None, [4, 4, 4])
    rows += _rows(prefix, "A", "goal-steer", None, [control] * 3)
    return pd.DataFrame(rows)


def _hashes(specs) -> set[str]:
    return {c.hash() for s in specs for c in expand(s)}


def test_a_later_v1_figure_needs_fig3_on_v1_too() -> None:
    for figures in (["fig4"], ["design"], ["fig4", "design"]):
        with pytest.raises(ConfigError, match=r"v1_figures=.*fig3"):
            from_mapping(Profile, {"v1_figures": figures})
    assert from_mapping(Profile, {"v1_figures": ["fig3", "fig4", "design"]}).v1_figures


def test_the_v1_sweeps_run_at_fig3_v1s_best_configuration_on_v1(tmp_path) -> None:
    wb = _wb(tmp_path, **V1)
    v0, v1 = _fig3("fig3", 1e-3, 3), _fig3("fig3v1", 3e-4, 0)
    fig4, design = ex.fig4_specs(wb, v1, "v1"), ex.design_specs(wb, v1, "v1")
    assert [s.name for s in fig4] == [s.name.replace("fig4-", "fig4v1-", 1)
                                      for s in ex.fig4_specs(wb, v0)]
    assert [s.name for s in design] == ["designv1-c9-bhat-same", "designv1-c10-samples-200"]
    for spec in fig4 + design:
        assert spec.base["env_version"] == "v1" and spec.base["planner_max_evals"] == 7
        assert spec.base["episodes"] == 9 and spec.base["learner"]["lr"] == 3e-4
        assert spec.seeds == wb.profile.seeds
    assert design[0].base["learner"]["bhat"] == "same"
    assert design[1].base["learner"]["n_samples"] == 200
    # the undisturbed condition is the very runs of Fig. 3 v1's best configuration of ours
    ours = next(s for s in ex.fig3_specs(wb, "v1") if s.name == "fig3v1-A-ours")
    best = {c.hash() for c in expand(ours) if c.learner.lr == 3e-4}
    assert _hashes([s for s in fig4 if s.name == "fig4v1-undisturbed"]) == best
    # and nothing else of v1 is a v0 config
    assert not _hashes(fig4 + design) & _hashes(ex.fig4_specs(wb, v0) + ex.design_specs(wb, v0))
    assert ex.design_variant("designv1-c10-samples-200-selected") == ("c10-samples-200",
                                                                      "selected")
    sweeps = pd.DataFrame({"sweep": ["fig4v1-10 deg 3D-selected", "fig4-normal-0.3"]})
    assert list(with_condition(sweeps).condition) == ["10 deg 3D", "normal-0.3"]


def test_the_v0_sweeps_do_not_depend_on_the_v1_fields(tmp_path) -> None:
    v0 = _fig3("fig3", 1e-3, 3)
    plain, with_v1 = _wb(tmp_path, grid=V1["grid"]), _wb(tmp_path, **V1)
    for make in (ex.fig4_specs, ex.design_specs):
        a, b = make(plain, v0), make(with_v1, v0)
        assert [s.name for s in a] == [s.name for s in b]
        assert _hashes(a) == _hashes(b) == _hashes(make(with_v1, v0, "v0"))
        assert all("env_version" not in s.base and s.base["learner"]["lr"] == 1e-3 for s in b)
    assert ex.design_specs(plain, v0)[0].name == "c9-bhat-same"


def test_nothing_runs_on_v1_without_the_v1_fig3_table(tmp_path, monkeypatch) -> None:
    wb = _wb(tmp_path, **V1)
    monkeypatch.setattr(wb, "run", lambda *a, **k: pytest.fail("a v1 run was started"))
    assert ex.run_fig4(wb, "v1").empty
    assert ex.run_design_ablations(wb, pd.DataFrame(), "v1").empty
    assert {"fig4_v1_runs", "fig3_design_v1"}.isdisjoint(partial_tables(wb))
    v1 = _fig3("fig3v1", 3e-4, 0)
    # a v1 Fig. 3 table without ours on task A, or a profile without the figures: none
    assert ex.fig4_specs(wb, v1[v1.method != "ours"], "v1") == []
    assert ex.design_specs(wb, _fig3("fig3", 1e-3, 3), "v1") == []  # the v0 table
    only3 = _wb(tmp_path, **{**V1, "v1_figures": ["fig3"]})
    assert ex.fig4_specs(only3, v1, "v1") == [] and ex.design_specs(only3, v1, "v1") == []
    wb.write_table("fig3_v1_runs", v1)
    tables = partial_tables(wb)
    assert _hashes(tables["fig4_v1_runs"][0]) == _hashes(ex.fig4_specs(wb, v1, "v1"))
    assert _hashes(tables["fig3_design_v1"][0]) == _hashes(ex.design_specs(wb, v1, "v1"))
    assert "fig4_v1_runs" not in partial_tables(only3)


def _write_tables(wb: Workbook, v1: bool) -> None:
    """v0: ours 8 on A, steering to the goal 3 of 12; v1: ours 6, steering to the goal 0.
    Fig. 4 and C9/C10 of each version: the noise costs nothing, 10 deg 3D halves, bhat = b
    loses 6 (v0) / 5 (v1) episodes, 200 actions change nothing."""
    versions = [("v0", 1e-3, 3, 8)] + ([("v1", 3e-4, 0, 6)] if v1 else [])
    for version, lr, control, ours in versions:
        fig3 = _fig3("fig3" if version == "v0" else "fig3v1", lr, control, ours)
        wb.write_table(ex.FIG3_TABLES[version], fig3)
        pre = "fig4-" if version == "v0" else "fig4v1-"
        fig4 = [r for c, s in (("undisturbed", ours), ("normal-0.3", ours), ("10 deg 3D", 2))
                for r in _rows(version, "A", "ours", lr, [s] * 3, sweep=pre + c)]
        wb.write_table(ex.FIG4_TABLES[version], pd.DataFrame(fig4))
        pre = "" if version == "v0" else "designv1-"
        c9 = ours - (6 if version == "v0" else 5)
        design = [r for n, s in (("c9-bhat-same", c9), ("c10-samples-200", ours))
                  for r in _rows(version, "A", "ours", lr, [s] * 3, sweep=pre + n)]
        wb.write_table(ex.DESIGN_TABLES[version], pd.DataFrame(design))


def test_the_claims_are_judged_on_v1_first_with_the_v0_rows_beside(tmp_path) -> None:
    wb = _wb(tmp_path, **V1)
    _write_tables(wb, v1=True)
    claims = evaluate_claims(wb)
    names = list(claims["claim"])
    v0 = " (v0 tasks: steering to the goal solves 25% of A)"
    c2 = [c for c in names if c.startswith("C2")]
    assert c2 == ["C2 normal-0.3 (v1 tasks) does not hurt (vs undisturbed)",
                  f"C2 normal-0.3{v0} does not hurt (vs undisturbed)"]
    c9 = claims[claims.claim.str.startswith("C9")].set_index("claim")["effect"]
    assert list(c9.index) == [
        "C9 bhat = b lowers performance (task A, v1 tasks)",
        "C9 bhat = b lowers performance (task A, v0 tasks: steering to the goal solves 25% of A)"]
    assert [float(e) for e in c9] == [-5.0, -6.0]
    assert next(c for c in names if c.startswith("C10")) == \
        "C10 200 sampled actions do not improve on 100 (task A, v1 tasks)"
    # C4 against each version's best Fig. 3 baseline (ucb-greedy, 4 episodes): 6 - 4 on v1
    c4 = claims[claims.claim.str.startswith("C4")].set_index("claim")["effect"]
    assert float(c4["C4 normal-0.3 (v1 tasks) beats the best baseline (ucb-greedy)"]) == 2.0
    assert float(c4[f"C4 normal-0.3{v0} beats the best baseline (ucb-greedy)"]) == 4.0
    assert not any("on v1" in p for p in pending_claims(wb))  # both v1 tables are written


def test_without_v1_tables_the_claims_keep_their_labels(tmp_path) -> None:
    wb = _wb(tmp_path, **V1)
    _write_tables(wb, v1=False)
    names = set(evaluate_claims(wb)["claim"])
    assert "C2 normal-0.3 does not hurt (vs undisturbed)" in names
    assert "C9 bhat = b lowers performance (task A)" in names
    assert not any("v1" in c or "v0" in c for c in names)
    assert not any("on v1" in p for p in pending_claims(wb))  # Fig. 3 v1 is not written
    wb.write_table("fig3_v1_runs", _fig3("fig3v1", 3e-4, 0))
    assert [p.split(":")[0] for p in pending_claims(wb) if "on v1" in p] == [
        "C9, C10 on v1 (design ablations)", "C2-C4 on v1 (Fig. 4)"]


def test_fig4_on_v1_is_redrawn_and_indexed_only_where_the_profile_runs_it(tmp_path) -> None:
    wb = _wb(tmp_path, **V1)
    assert "fig4_steering_v1" in figure_index(wb)  # listed as not drawn yet
    assert "fig4_steering_v1" not in figure_index(_wb(tmp_path, v1_figures=["fig3"]))
    _write_tables(wb, v1=True)
    import matplotlib.pyplot as plt

    drawn = redraw(wb, tour=False)
    try:
        assert {"fig4_steering", "fig4_steering_v1"} <= set(drawn)
        assert drawn["fig4_steering_v1"].axes[0].get_title() == \
            "Task A (v1: calibrated tasks): corrupted steering function"
        assert drawn["fig4_steering"].axes[0].get_title() == \
            "Task A: corrupted steering function"
    finally:
        for fig in drawn.values():
            plt.close(fig)
