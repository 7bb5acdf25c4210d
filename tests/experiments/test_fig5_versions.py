"""Fig. 5 per simulator version: the v1 sweeps (DDPG on the v1 env from the v1 Fig. 3 table's
demonstrations, SAC from scratch beside them), nothing without that table, and SAC as a
reference line that the horizon, the claims and the plot's bands leave out."""

from __future__ import annotations

import dataclasses

import pandas as pd
import pytest

from pegexplore import experiments as ex
from pegexplore.config import ConfigError, from_mapping
from pegexplore.ddpg.config import DDPGConfig
from pegexplore.report.claims_later import fig5_claims
from pegexplore.workbook.profiles import Profile
from pegexplore.workbook.session import Workbook
from pegexplore.workbook.sweep_spec import expand


def _wb(tmp_path, **changes) -> Workbook:
    wb = Workbook.open("smoke", root=tmp_path)
    return dataclasses.replace(wb, profile=dataclasses.replace(wb.profile, **changes))


def _fig3(episodes: int = 6) -> pd.DataFrame:
    """ours on A and B, 2 seeds: seed 1 holds the mean's curve closest."""
    rows = []
    for task in ("A", "B"):
        for seed, success in ((0, "000000"), (1, "000011"), (2, "001111")):
            rows.append({"hash": f"h{task}{seed}", "task": task, "method": "ours",
                         "seed": seed, "episodes": episodes, "random_episodes": 2,
                         "successes": success.count("1"), "success": success,
                         "hole_focus": 0.1, "wall_s": 1.0, "sweep": f"fig3-{task}-ours",
                         "point": "{}", "learner_preset": "literal"})
    return pd.DataFrame(rows)


def test_without_the_v1_fig3_table_fig5_on_v1_makes_nothing(tmp_path) -> None:
    wb = _wb(tmp_path)
    assert "fig5" in wb.profile.v1_figures  # smoke runs it once 01 wrote the v1 table
    wb.write_table("fig3_runs", _fig3())
    demos = ex.fig5_demos(wb, "v1")
    assert demos.empty and not (wb.paths.data / "fig5_demos_v1.csv").exists()
    assert ex.fig5_specs(wb, demos, "v1") == [] and ex.run_fig5(wb, demos, "v1").empty
    assert "fig5_v1_runs" not in ex.partial_tables(wb)
    # a profile that does not list fig5 makes nothing from the table either
    wb.write_table("fig3_v1_runs", _fig3())
    off = _wb(tmp_path, v1_figures=["fig3"])
    assert ex.fig5_demos(off, "v1").empty and ex.fig5_specs(off, _fig3(), "v1") == []


def test_the_v1_runs_learn_on_the_v1_env_from_the_v1_demonstrations(tmp_path) -> None:
    wb = _wb(tmp_path)
    wb.write_table("fig3_runs", _fig3())
    v1_table = _fig3().assign(hash=lambda d: "v1" + d.hash)
    wb.write_table("fig3_v1_runs", v1_table)
    v0_demos, v1_demos = ex.fig5_demos(wb), ex.fig5_demos(wb, "v1")
    assert (wb.paths.data / "fig5_demos_v1.csv").is_file()
    assert v1_demos.seed.tolist() == [1, 1] and v1_demos.hash.tolist() == ["v1hA1", "v1hB1"]
    v0, v1 = ex.fig5_specs(wb, v0_demos), ex.fig5_specs(wb, v1_demos, "v1")
    sac = [s for s in v1 if s.kind == "sac"]
    assert [s.name for s in sac] == ["fig5v1-A-sac", "fig5v1-B-sac"]
    # the same sweeps as v0 under their own names, on the v1 env, plus SAC
    assert [s.name.replace("fig5-", "fig5v1-", 1) for s in v0] == \
        [s.name for s in v1 if s.kind != "sac"]
    for spec in v1:
        task = spec.name.split("-")[1]
        for cfg in expand(spec):
            assert cfg.env == f"pegexplore/DoublePeg{task}-v1"
            assert all("explore-v1h" in d for d in getattr(cfg, "demos", []))
    for spec in v0:
        assert all(c.env.endswith("-v0") for c in expand(spec))
    assert {c.hash() for s in v0 for c in expand(s)}.isdisjoint(
        {c.hash() for s in v1 for c in expand(s)})
    # SAC: DDPG's network widths and evaluation, the profile's sac_steps, the seeds
    (a,) = [c for c in expand(sac[0]) if c.seed == 0]
    p = wb.profile
    assert a.hidden == DDPGConfig().hidden and a.total_steps == p.sac_steps["A"]
    assert (a.eval_every, a.eval_episodes) == (p.ddpg_eval_every, p.ddpg_eval_episodes)
    assert sac[0].seeds == p.seeds
    # without sac_steps, SAC trains as long as DDPG from scratch
    full = _wb(tmp_path, sac_steps={})
    (scratch,) = [s for s in ex.fig5_specs(full, v1_demos, "v1") if s.name == "fig5v1-A-scratch-"
                  + p.ddpg_noises[0]]
    assert ex.sac_fields(full, v1_demos, "A", "v1")["total_steps"] == \
        scratch.base["total_steps"]


@pytest.mark.parametrize("changes, field", [
    ({"v1_figures": ["fig5"]}, "v1_figures"),
    ({"v1_figures": ["fig3", "fig5"], "v1_episodes": {"A": 3}}, "demo_episodes"),
    ({"sac_steps": {"A": 0}}, "sac_steps"),
])
def test_bad_fig5_v1_profile_fields_are_refused(changes, field) -> None:
    base = {"episodes": {"A": 5, "B": 5}, "demo_episodes": {"A": 4, "B": 4}}
    with pytest.raises(ConfigError, match=field):
        from_mapping(Profile, {**base, **changes})


def _runs(task: str, variant: str, first: int, last: int = 100, seeds: int = 4) -> list[dict]:
    """Runs evaluated every 10 episodes up to ``last``, succeeding from ``first`` on."""
    eps = list(range(0, last + 1, 10))
    ok = "".join("1" if e >= first else "0" for e in eps)
    return [{"hash": f"{task}{variant}{s}", "task": task, "variant": variant, "seed": s,
             "learner_preset": "literal", "offset_episodes": 0,
             "eval_episode": " ".join(map(str, eps)), "eval_success": ok,
             "final_success_rate": float(ok[-1]), "sweep": f"fig5v1-{task}-{variant}"}
            for s in range(seeds)]


def _v1_table() -> pd.DataFrame:
    rows = []
    for task in ("A", "B"):
        rows += _runs(task, "scratch normal_0.2", 80) + _runs(task, "ddpgfd", 30)
        rows += _runs(task, ex.SAC, 20, last=40)  # a short reference: must not cut the range
    return pd.DataFrame(rows)


def test_sac_is_drawn_but_neither_cuts_the_horizon_nor_gets_a_verdict(tmp_path) -> None:
    runs = _v1_table()
    assert ex.fig5_horizon(runs, "A") == 100
    assert not ex.uses_demos(ex.SAC) and ex.fig5_presets(runs) == ["literal"]
    claims = [v.claim for v in fig5_claims(runs, " (v1 tasks)")]
    assert "C5 task A (v1 tasks): DDPGfD learns faster than DDPG normal_0.2 (success AUC " \
           "over 100 episodes)" in claims
    assert any(c.startswith("C6 (v1 tasks) the gain") for c in claims)
    assert not any("sac" in c.lower() for c in claims)
    summary = ex.fig5_summary(runs)
    assert ex.SAC in set(summary.variant)  # described, beside the judged variants
    demos = pd.DataFrame([{"task": t, "demo_episodes": 20, "learner_preset": "literal"}
                          for t in "AB"])
    fig = ex.plot_fig5_v1(runs, demos)
    lines = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_label() == ex.SAC_LABEL]
    assert lines and all(ln.get_linestyle() == "--" and ln.get_color() == "0.6"
                         for ln in lines)
    assert "v1: calibrated tasks" in fig.subfigs[0]._suptitle.get_text()
    import matplotlib.pyplot as plt

    plt.close(fig)
    wb = _wb(tmp_path)
    assert "runs no Fig. 5 on v1" in ex.show_fig5_v1(wb, runs.iloc[:0], demos).data
    ex.show_fig5_v1(wb, runs, demos)
    assert (wb.paths.figures / "fig5_policy_learning_v1.png").is_file()
