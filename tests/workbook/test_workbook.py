"""The notebook runner, profiles, cached tables and the experiment summaries."""

from __future__ import annotations

import json
import math

import nbformat
import numpy as np
import pandas as pd
import pytest

from pegexplore import experiments as ex
from pegexplore.cli.main import main
from pegexplore.config import ConfigError
from pegexplore.errors import UserError
from pegexplore.experiments.redraw import redraw
from pegexplore.rundir import run_hash
from pegexplore.workbook.notebook import NotebookConfig, execute, strip_outputs
from pegexplore.workbook.profiles import PROFILE_NAMES, load_profile
from pegexplore.workbook.session import Workbook
from pegexplore.workbook.sweep_spec import expand


def test_every_profile_loads_and_unknown_lists_valid() -> None:
    assert set(PROFILE_NAMES) == {"smoke", "quick", "default", "paper"}
    for name in PROFILE_NAMES:
        assert load_profile(name).name == name
    with pytest.raises(ConfigError, match="valid profiles: default, paper, quick, smoke"):
        load_profile("huge")
    default = load_profile("default")
    assert len(default.seeds) == 10  # the paper's protocol: ten seeds per configuration
    assert default.demo_episodes == {"A": 80, "B": 160}


def test_bad_parameters_fail_before_any_cell(tmp_path, capsys) -> None:
    with pytest.raises(ConfigError, match="profile"):
        NotebookConfig(profile="nope")
    with pytest.raises(ConfigError, match="workers"):
        Workbook.open("smoke", workers=0, root=tmp_path)
    with pytest.raises(ConfigError, match="wrong type"):
        Workbook.open(3, root=tmp_path)  # type: ignore[arg-type]
    assert main(["notebook", "x.ipynb", "--set", "workers=two"]) == 2
    assert "workers" in capsys.readouterr().err


def _notebook(path, *sources: str,
              parameters: str = 'profile = "smoke"\nworkers = 1\nray_address = ""') -> None:
    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell(parameters)
    params.metadata["tags"] = ["parameters"]
    nb.cells = [params] + [nbformat.v4.new_code_cell(s) for s in sources]
    nb.metadata["kernelspec"] = {"name": "pegexplore", "display_name": "pegexplore",
                                 "language": "python"}
    nbformat.write(nb, path)


def test_failing_cell_is_named(tmp_path) -> None:
    nb = tmp_path / "nb" / "broken.ipynb"
    nb.parent.mkdir()
    _notebook(nb, "x = 1", "raise ValueError('the planner exploded')")
    with pytest.raises(UserError) as e:
        execute(nb, NotebookConfig(profile="smoke", out=str(tmp_path / "out.ipynb")))
    msg = str(e.value)
    assert "broken.ipynb failed in cell" in msg and "the planner exploded" in msg
    assert "\n" not in msg


def test_cell_timeout_is_reported(tmp_path) -> None:
    nb = tmp_path / "slow.ipynb"
    _notebook(nb, "import time\ntime.sleep(30)")
    with pytest.raises(UserError, match="exceeded timeout_s=2"):
        execute(nb, NotebookConfig(profile="smoke", timeout_s=2,
                                   out=str(tmp_path / "out.ipynb")))


def test_notebook_gets_only_the_parameters_it_declares(tmp_path) -> None:
    from pegexplore.workbook.notebook import declared_parameters

    nb = tmp_path / "profile_only.ipynb"
    _notebook(nb, 'assert profile == "smoke"\n'
                  'assert "workers" not in dir() and "ray_address" not in dir()',
              parameters='profile = "default"  # the only parameter')
    assert declared_parameters(nb) == {"profile"}
    out = execute(nb, NotebookConfig(profile="smoke", workers=3, ray_address="ray://x:1",
                                     out=str(tmp_path / "out.ipynb")))
    injected = [c for c in nbformat.read(out, as_version=4).cells
                if "injected-parameters" in c.metadata.get("tags", [])]
    assert len(injected) == 1 and 'profile = "smoke"' in injected[0].source
    assert "workers" not in injected[0].source and "ray_address" not in injected[0].source
    bare = tmp_path / "no_parameters.ipynb"
    nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1")]), bare)
    assert declared_parameters(bare) == set()


def test_strip_outputs(tmp_path) -> None:
    nb = tmp_path / "a.ipynb"
    _notebook(nb, "1 + 1")
    data = json.loads(nb.read_text())
    data["cells"][1]["outputs"] = [{"output_type": "stream", "name": "stdout", "text": "2"}]
    data["cells"][1]["execution_count"] = 3
    data["metadata"]["papermill"] = {"duration": 1.0}
    language = {"name": "python", "version": "3.11.7"}
    data["metadata"]["language_info"] = language
    nb.write_text(json.dumps(data))
    assert strip_outputs(nb)
    clean = json.loads(nb.read_text())
    assert all(c.get("outputs", []) == [] for c in clean["cells"])
    assert "papermill" not in clean["metadata"]
    # kept: JupyterLab writes it when the kernel starts, a notebook without it opens unsaved
    assert clean["metadata"]["language_info"] == language
    assert not strip_outputs(nb)


def test_committed_notebooks_are_stripped_and_parameterised() -> None:
    from pegexplore.paths import ROOT

    names = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    assert names == ["00_tour", "01_ablation", "02_steering_robustness", "03_policy_learning",
                     "04_robot_log", "05_replication_report", "06_learner_health"]
    for name in names:
        nb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
        tagged = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
        assert len(tagged) == 1, name
        assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), name
        assert nb.metadata.language_info.name == "python", name  # see notebook.STRIP_KEYS


def test_hole_focus_known_answers() -> None:
    from pegexplore.envs import geometry as geo

    gx, gy, _ = geo.goal_raw()
    inserted = np.array([[gx, gy + geo.HOLE_DEPTH, 0.0]])  # tips exactly at the mouths
    far = np.array([[0.0, 0.05, 0.0]])
    assert ex.hole_focus(inserted) == 1.0
    assert ex.hole_focus(far) == 0.0
    assert ex.hole_focus(np.concatenate([inserted, far, far, far])) == 0.25
    assert math.isnan(ex.hole_focus(np.zeros((0, 3))))


def _table(rows):
    return pd.DataFrame(rows)


def test_best_configs_picks_best_mean_first_on_ties() -> None:
    runs = _table([
        {"task": "A", "method": "ours", "sweep": "s", "point": p, "seed": s, "successes": v,
         "hole_focus": 0.0, "wall_s": 1.0, "hash": f"{p}{s}", "success": "0"}
        for p, vals in (('{"lr": 1}', [1, 3]), ('{"lr": 2}', [4, 4]), ('{"lr": 3}', [4, 4]))
        for s, v in enumerate(vals)])
    best = ex.best_configs(runs)
    assert best.iloc[0].point == '{"lr": 2}' and best.iloc[0].mean_successes == 4
    assert list(ex.best_runs(runs, "A", "ours").seed) == [0, 1]
    assert ex.best_point(runs, "A", "ours") == {"lr": 2}


def test_success_auc_charges_the_exploration_offset() -> None:
    scratch = pd.Series({"eval_episode": "0 10 20", "eval_success": "001", "offset_episodes": 0})
    fd = pd.Series({"eval_episode": "0 10", "eval_success": "11", "offset_episodes": 10})
    assert ex.success_auc(scratch, 30) == pytest.approx(10 / 30)
    assert ex.success_auc(fd, 30) == pytest.approx(20 / 30)  # nothing before its 10 episodes
    assert ex.success_matrix(pd.DataFrame({"success": ["010", "111"]})).sum() == 4


def test_table_is_reused_only_for_the_same_runs(tmp_path) -> None:
    import shutil

    from pegexplore.workbook.sweep_spec import SweepSpec

    wb = Workbook.open("smoke", workers=1, root=tmp_path)
    wb.progress = False
    spec = SweepSpec("toy", "explore", {"task": "A", "method": "random", "episodes": 2,
                                        "random_episodes": 1}, {}, [0])
    calls = []

    def summarise(paths):
        calls.append(len(paths))
        return pd.DataFrame({"hash": [run_hash(p) for p in paths]})

    first = wb.table("toy", [spec], summarise)
    assert calls == [1]
    wb.table("toy", [spec], summarise)  # runs are here: summarised anew, not rerun
    assert calls == [1, 1]
    shutil.rmtree(wb.paths.runs)  # a fresh clone: only the committed table
    again = wb.table("toy", [spec], summarise)
    assert calls == [1, 1] and list(first.hash) == list(again.hash)
    other = SweepSpec("toy", "explore", {**spec.base, "episodes": 3}, {}, [0])
    wb.table("toy", [other], summarise)  # another config: it must run
    assert calls == [1, 1, 1] and (wb.paths.runs / f"explore-{expand_hash(other)}").is_dir()


def test_refresh_resummarises_the_local_runs_of_a_complete_committed_table(tmp_path) -> None:
    """With ``refresh``, the rows of the runs that are here come from the runs (new summary
    columns included), the others stay as committed; without it the table is kept as is."""
    import shutil

    from pegexplore.workbook.sweep_spec import SweepSpec

    wb = Workbook.open("smoke", workers=1, root=tmp_path)
    wb.progress = False
    spec = SweepSpec("toy", "explore", {"task": "A", "method": "random", "episodes": 2,
                                        "random_episodes": 1}, {}, [0, 1])
    wb.table("toy", [spec], lambda ps: pd.DataFrame({"hash": [run_hash(p) for p in ps],
                                                     "v": 1}))
    h = list(wb.read_table("toy").hash)
    shutil.rmtree(wb.paths.runs / f"explore-{h[1]}")  # seed 1's run is gone, seed 0's here

    def newer(ps):
        return pd.DataFrame({"hash": [run_hash(p) for p in ps], "v": 2, "extra": "x"})

    kept = wb.table("toy", [spec], newer)
    assert list(kept.v) == [1, 1] and "extra" not in kept
    df = wb.table("toy", [spec], newer, refresh=True)
    assert list(df.hash) == h and list(df.v) == [2, 1]
    assert df.extra.iloc[0] == "x" and pd.isna(df.extra.iloc[1])
    assert list(wb.read_table("toy").v) == [2, 1]
    assert not (wb.paths.runs / f"explore-{h[1]}").exists()  # nothing rerun


def test_table_runs_only_what_no_partial_or_reused_row_holds(tmp_path) -> None:
    import shutil

    from pegexplore.workbook.sweep_spec import SweepSpec

    wb = Workbook.open("smoke", workers=1, root=tmp_path)
    wb.progress = False
    base = {"task": "A", "method": "random", "episodes": 2, "random_episodes": 1}
    spec = SweepSpec("toy", "explore", base, {}, [0, 1, 2])
    h = [expand_hash(SweepSpec("toy", "explore", base, {}, [s])) for s in range(3)]
    ran: list[list[str]] = []

    def summarise(paths):
        ran.append([p.name for p in paths])
        return pd.DataFrame({"hash": [run_hash(p) for p in paths],
                             "sweep": "toy", "point": ""})

    wb.run([SweepSpec("toy", "explore", base, {}, [0])])  # a session finished seed 0 only
    assert wb.save_partial("toy", [spec], summarise) == wb.paths.data / "toy.partial.csv"
    shutil.rmtree(wb.paths.runs)  # ... and its machine is gone
    wb.write_table("other", pd.DataFrame({"hash": [h[1]], "sweep": ["other"], "point": ["x"]}))
    with pytest.raises(ValueError, match="relabel"):
        wb.table("toy", [spec], summarise, reuse=["other"])
    ran.clear()
    df = wb.table("toy", [spec], summarise, reuse=["other"],
                  relabel=lambda rows: rows.assign(sweep="toy", point=""))
    assert ran == [[f"explore-{h[2]}"]]  # seed 0 from the partial rows, seed 1 reused
    assert list(df.hash) == h and set(df.sweep) == {"toy"}
    assert not (wb.paths.data / "toy.partial.csv").exists()


def test_partial_rows_keep_their_integers_when_no_run_is_here(tmp_path) -> None:
    """A partial saved again on a machine without the run directories (every row known, no
    fresh one) writes the rows as they were: integer columns stay integers (``100``, not
    ``100.0``), so the committed partial does not churn and the final table's bytes do not
    depend on which machine ran which row."""
    import shutil

    from pegexplore.workbook.sweep_spec import SweepSpec

    wb = Workbook.open("smoke", workers=1, root=tmp_path)
    wb.progress = False
    base = {"task": "A", "method": "random", "episodes": 2, "random_episodes": 1}
    spec = SweepSpec("toy", "explore", base, {}, [0, 1])

    def summarise(paths):
        return pd.DataFrame({"hash": [run_hash(p) for p in paths], "sweep": "toy",
                             "episodes": 100, "successes": 3})

    wb.run([SweepSpec("toy", "explore", base, {}, [0])])
    path = wb.save_partial("toy", [spec], summarise)
    first = path.read_bytes()
    assert b",100,3" in first
    shutil.rmtree(wb.paths.runs)  # the machine that ran it is gone
    assert wb.save_partial("toy", [spec], summarise).read_bytes() == first


def test_partial_command_checks_its_profile_and_saves_nothing_unrun(tmp_path, capsys) -> None:
    assert main(["partial", "--set", "profile=nope"]) == 2
    assert "profile" in capsys.readouterr().err
    wb = Workbook.open("smoke", workers=1, root=tmp_path)
    assert ex.save_partial_tables(wb) == {}  # no run finished: no file
    assert not list(wb.paths.data.glob("*.partial.csv"))


def expand_hash(spec) -> str:
    (cfg,) = expand(spec)
    return cfg.hash()


def _committed_profiles():
    from pegexplore.paths import ROOT, for_profile

    out = []
    for name in PROFILE_NAMES:
        paths = for_profile(name, ROOT)
        if name != "smoke" and (paths.figures / "manifest.json").is_file() and \
                (paths.data / "fig3_runs.csv").is_file():
            out.append(name)
    return out


@pytest.mark.parametrize("profile", _committed_profiles())
def test_committed_figures_regenerate_from_committed_tables(profile, tmp_path) -> None:
    """Each committed figure, drawn again from the committed tables only, gives the committed
    PNG byte for byte (savefig_atomic strips timestamps); so do the tour's figure and its GIF
    (drawn from the tour's rollout table). Nothing is computed (``tests/test_tour.py``), so
    this holds on any CPU."""
    from pegexplore.plotting import savefig_atomic

    wb = Workbook.open(profile)
    figures = redraw(wb)
    assert {"fig3_ablation", "tour_rollout", "ucb_landscape"} <= set(figures)
    for stem, fig in figures.items():
        if isinstance(fig, bytes):  # the tour's GIF
            assert fig == (wb.paths.figures / f"{stem}.gif").read_bytes(), f"{stem} differs"
            continue
        out = savefig_atomic(fig, tmp_path / stem, formats=("png",))
        committed = wb.paths.figures / f"{stem}.png"
        assert committed.is_file(), stem
        assert out[0].read_bytes() == committed.read_bytes(), f"{stem} differs from its tables"


def test_robot_abort_specs_scale_both_thresholds(tmp_path) -> None:
    from pegexplore.envs import geometry as geo

    wb = Workbook.open("smoke", root=tmp_path)
    wb.write_table("fig3_runs", _table([
        {"task": "B", "method": "ours", "sweep": "s", "point": '{"learner.lr": 0.001}',
         "seed": s, "successes": 1, "hole_focus": 0.1, "wall_s": 1.0, "hash": f"h{s}",
         "success": "1"} for s in (0, 1)]))
    specs = ex.robot_abort_specs(wb)
    assert [s.name for s in specs] == ["robot-abort-x0.5", "robot-abort-x1"]
    assert all(s.seeds == wb.profile.seeds for s in specs)
    # factor 1 is the emulated robot run itself (same config hash: cached once)
    (single,) = expand(ex.robot_spec(wb))
    assert expand(specs[1])[0].hash() == single.hash()
    # the calibrated guard and the sensor model are explicit in every robot config
    assert single.env_kwargs == {"ft_force_threshold": geo.FT_FORCE_THRESHOLD,
                                 "ft_torque_threshold": geo.FT_TORQUE_THRESHOLD,
                                 "ft_filter_tau": geo.FT_FILTER_TAU}
    scaled = expand(specs[0])[0]
    assert scaled.env_kwargs == {"ft_force_threshold": 0.5 * geo.FT_FORCE_THRESHOLD,
                                 "ft_torque_threshold": 0.5 * geo.FT_TORQUE_THRESHOLD,
                                 "ft_filter_tau": geo.FT_FILTER_TAU}
    assert scaled.learner.lr == 0.001 and scaled.task == "robot"


@pytest.mark.parametrize("bad", [[], [0.0], [1.0, 1.0], ["x"], [True]])
def test_bad_robot_abort_scales_are_rejected(bad) -> None:
    from pegexplore.workbook.profiles import Profile

    with pytest.raises(ConfigError, match="robot_abort_scales"):
        Profile(name="t", robot_abort_scales=bad)


@pytest.mark.slow
def test_fig4_on_a_fresh_machine_reuses_fig3_rows_and_reproduces_its_table(tmp_path) -> None:
    """Fig. 4's undisturbed condition is Fig. 3's best configuration: without run directories
    its rows come from fig3_runs, the other conditions rerun, and the table is the same as
    the one summarised from local runs (same seeds, same numbers; timings aside)."""
    import shutil

    wb = Workbook.open("smoke", workers=1, root=tmp_path)
    wb.progress = False
    fig3 = ex.run_fig3(wb)
    first = ex.run_fig4(wb)
    shutil.rmtree(wb.paths.runs)
    (wb.paths.data / "fig4_runs.csv").unlink()
    again = ex.run_fig4(wb)
    timing = ["wall_s", "sim_s", "update_s", "plan_s", "act_s", "health_s"]
    pd.testing.assert_frame_equal(first.drop(columns=timing), again.drop(columns=timing))
    und = again[again.condition == "undisturbed"]
    assert set(und.hash) == set(ex.best_runs(fig3, "A", "ours").hash)
    assert not any((wb.paths.runs / f"explore-{h}").exists() for h in und.hash)


# ---- Fig. 5's curves, its env-steps view and the HTML copies of executed notebooks -------------
def _fig5_rows(task: str, variant: str, successes: list[str], offset: int = 0,
               steps: bool = True) -> list[dict]:
    rows = []
    for seed, s in enumerate(successes):
        row = {"hash": f"{task}{variant}{seed}", "task": task, "variant": variant,
               "seed": seed, "offset_episodes": offset,
               "eval_episode": " ".join(str(10 * i) for i in range(len(s))),
               "eval_success": s, "final_success_rate": float(s[-1])}
        if steps:  # 200 env steps per episode, the exploration data 50 per episode
            row["eval_env_steps"] = " ".join(str(2000 * i) for i in range(len(s)))
            row["offset_env_steps"] = 50 * offset
        rows.append(row)
    return rows


def test_success_ratio_counts_seeds_still_running_with_a_wilson_band() -> None:
    from scipy.stats import binomtest

    runs = pd.DataFrame(_fig5_rows("A", "scratch normal_0.2", ["0011", "01", "0000"]))
    cur = ex.success_ratio(runs, [0, 5, 10, 30, 31])
    assert list(cur.seeds) == [3, 3, 3, 2, 0]  # the second run ends at episode 10
    assert cur.ratio.iloc[2] == pytest.approx(1 / 3)  # at 10 only seed 1 succeeds
    assert cur.ratio.iloc[3] == pytest.approx(1 / 2) and math.isnan(cur.ratio.iloc[4])
    ci = binomtest(1, 3).proportion_ci(0.95, method="wilson")
    assert (cur.low.iloc[2], cur.high.iloc[2]) == pytest.approx((ci.low, ci.high))
    fd = pd.DataFrame(_fig5_rows("A", "ddpgfd", ["11"], offset=10))
    steps = ex.success_ratio(fd, [0, 499, 500, 2500], view="env_steps")
    assert list(steps.ratio) == [0.0, 0.0, 1.0, 1.0]  # charged 10 x 50 exploration steps
    assert ex.fig5_horizon(pd.concat([runs, fd]), "A", "env_steps") == 2000
    assert ex.fig5_horizon(pd.concat([runs, fd]), "A") == 10
    with pytest.raises(ValueError, match="eval_env_steps"):
        ex.success_curve(pd.Series(_fig5_rows("A", "ddpgfd", ["1"], steps=False)[0]),
                         "env_steps")
    with pytest.raises(ValueError, match="view"):
        ex.success_curve(fd.iloc[0], "seconds")


def test_success_auc_over_env_steps_integrates_the_step_function() -> None:
    """The env-steps AUC is the exact integral of the 0/1 step function over [0, horizon)
    divided by horizon, DDPGfD charged its exploration steps; it agrees with a fine grid."""
    fd = pd.Series(_fig5_rows("A", "ddpgfd", ["0110"], offset=10)[0])  # x = 500 + 2000 i
    # success from 2500 to 6500, then failure: over [0, 7000) that is 4000 of 7000 steps
    assert ex.success_auc(fd, 7000, "env_steps") == pytest.approx(4000 / 7000)
    assert ex.success_auc(fd, 2500, "env_steps") == 0.0
    assert ex.success_auc(fd, 3000, "env_steps") == pytest.approx(500 / 3000)
    grid = np.arange(7000)
    x, s = ex.success_curve(fd, "env_steps")
    fine = s[np.clip(np.searchsorted(x, grid, side="right") - 1, 0, None)]
    fine[grid < x[0]] = 0
    assert ex.success_auc(fd, 7000, "env_steps") == pytest.approx(fine.mean())
    assert ex.success_auc(fd, 40, "episodes") == pytest.approx(0.5)  # episodes 20-39 of 40


def test_fig5_summary_adds_the_env_steps_auc_only_when_every_row_has_it() -> None:
    rows = _fig5_rows("A", "scratch normal_0.2", ["0011", "0001"]) + \
        _fig5_rows("A", "ddpgfd", ["0111", "0011"], offset=10)
    summ = ex.fig5_summary(pd.DataFrame(rows)).set_index("variant")
    assert (summ.horizon_env_steps == 6000).all()  # scratch ends at 6000, ddpgfd at 6500
    # scratch: successes from 4000 and 6000 -> (2000 + 0) / 6000 per seed
    assert summ.auc_steps_mean["scratch normal_0.2"] == pytest.approx(1000 / 6000)
    # ddpgfd: x = 500, 2500, 4500, 6500: successes from 2500 (3500 steps) and 4500 (1500)
    assert summ.auc_steps_mean["ddpgfd"] == pytest.approx(2500 / 6000)
    old = ex.fig5_summary(pd.DataFrame(_fig5_rows("A", "ddpgfd", ["01"], steps=False)))
    assert "auc_steps_mean" not in old and "horizon_env_steps" not in old


def test_report_gives_the_env_steps_view_as_a_descriptive_line() -> None:
    from pegexplore.report.results_fig5 import fig5_steps_bullet

    rows = _fig5_rows("A", "scratch normal_0.2", ["0011", "0001"]) + \
        _fig5_rows("A", "ddpgfd", ["0111", "0011"], offset=10)
    line = fig5_steps_bullet(ex.fig5_summary(pd.DataFrame(rows)))
    assert "on A over 6,000 steps DDPGfD 0.42 vs DDPG from scratch 0.17-0.17" in line
    assert "descriptive only" in line and "judged on episodes" in line
    old = [r | {"eval_env_steps": ""} for r in rows]
    assert fig5_steps_bullet(ex.fig5_summary(pd.DataFrame(old))) == ""


@pytest.mark.parametrize("steps", [True, False])
def test_plot_fig5_shows_the_comparison_range_first(steps) -> None:
    import matplotlib.pyplot as plt

    rows = []
    for task in ("A", "B"):
        rows += _fig5_rows(task, "scratch normal_0.2", ["0001", "0011"], steps=steps)
        rows += _fig5_rows(task, "scratch ou_0.2", ["0000", "0111"], steps=steps)
        rows += _fig5_rows(task, "ddpgfd", ["0111111", "011111"], offset=5, steps=steps)
        rows += _fig5_rows(task, "ddpgfd no-success", ["011111", "0011111"], offset=5,
                           steps=steps)
        rows += [{**r, "eval_episode": "0", "eval_success": "0", "final_success_rate": 0.0}
                 for r in _fig5_rows(task, "bc", ["0", "0"], steps=steps)]
    runs = pd.DataFrame(rows)
    demos = pd.DataFrame({"task": ["A", "B"], "demo_episodes": [5, 5]})
    fig = ex.plot_fig5(runs, demos)
    try:
        titled = [(ax.get_title(), ax) for ax in fig.axes]
        comparison = [ax for t, ax in titled if t.startswith(("C5", "C7"))]
        assert len(comparison) == 2 * 3  # per task: 2 noises + the data without successes
        assert all(ax.get_xlim() == (0, 30) for ax in comparison)  # every variant covers 30
        beyond = [ax for t, ax in titled if t.startswith("beyond episode 30")]
        assert len(beyond) == 2 and beyond[0].get_xlim() == (30, 65)
        env = [ax for t, ax in titled if "env steps" in t]
        assert len(env) == 2
        assert all((ax.get_xlim()[1] == 6 * 2000 + 250) == steps for ax in env)
    finally:
        plt.close(fig)


def test_fig5_summary_records_env_steps_per_evaluation(tmp_path) -> None:
    """The summary of a DDPGfD run keeps each evaluation's env steps and what its
    exploration data cost in env steps (the first demo_episodes episodes, random included)."""
    from pegexplore.io import atomic_savez, atomic_write_csv
    from pegexplore.rundir import mark_complete, prepare, run_dir
    from pegexplore.workbook.sweep_spec import SweepSpec

    explore = tmp_path / "explore-x"
    explore.mkdir()
    atomic_savez(explore / "transitions.npz", episode=np.repeat([0, 1, 2], [200, 30, 7]))
    spec = SweepSpec(name="fig5-A-ddpgfd", kind="ddpg", grid={}, seeds=[0], base={
        "env": "pegexplore/DoublePegA-v0", "total_steps": 400, "noise": "normal_0.2",
        "demos": [str(explore)], "demo_episodes": 2})
    (cfg,) = expand(spec)
    d = prepare(run_dir(tmp_path, "ddpg", cfg), cfg)
    atomic_write_csv(d / "eval.csv", [
        {"episode": 0, "env_steps": 0, "success_rate": 0.0, "success": False},
        {"episode": 10, "env_steps": 345, "success_rate": 1.0, "success": True}],
        ["episode", "env_steps", "success_rate", "success"])
    mark_complete(d, wall_s=1.0)
    demos = pd.DataFrame({"task": ["A"], "demo_episodes": [2]})
    (row,) = ex._summarise_ddpg([spec], demos)([d]).to_dict("records")
    assert row["eval_env_steps"] == "0 345" and row["offset_env_steps"] == 230
    assert row["offset_episodes"] == 2 and row["eval_success"] == "01"
    assert ex.success_curve(pd.Series(row), "env_steps")[0].tolist() == [230, 575]


def test_executed_notebooks_are_exported_to_html(tmp_path) -> None:
    from pegexplore.workbook.notebook import export_html, html_path

    executed = tmp_path / "build" / "quick" / "notebooks" / "03_policy_learning.ipynb"
    executed.parent.mkdir(parents=True)
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("# Fig. 5 here"),
                nbformat.v4.new_code_cell("1 + 1", outputs=[nbformat.v4.new_output(
                    "execute_result", data={"text/plain": "4242"}, execution_count=1)])]
    nbformat.write(nb, executed)
    target = html_path(executed)
    assert target == tmp_path / "build" / "quick" / "html" / "03_policy_learning.html"
    assert html_path(tmp_path / "x" / "out.ipynb", custom=True) == tmp_path / "x" / "out.html"
    html = export_html(executed, target).read_text()
    assert "Fig. 5 here" in html and "4242" in html
    (tmp_path / "bad.ipynb").write_text("{not json")
    with pytest.raises(UserError, match=r"cannot export .*bad\.ipynb to HTML"):
        export_html(tmp_path / "bad.ipynb", tmp_path / "bad.html")
