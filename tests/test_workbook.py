"""The notebook runner, profiles, cached tables and the experiment summaries."""

from __future__ import annotations

import json
import math

import nbformat
import numpy as np
import pandas as pd
import pytest

from pegexplore import experiments as ex
from pegexplore.cli import UserError, main
from pegexplore.config import ConfigError
from pegexplore.notebook import NotebookConfig, execute, strip_outputs
from pegexplore.profiles import PROFILE_NAMES, load_profile
from pegexplore.sweep import expand
from pegexplore.workbook import Workbook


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


def _notebook(path, *sources: str) -> None:
    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell('profile = "smoke"\nworkers = 1\nray_address = ""')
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


def test_strip_outputs(tmp_path) -> None:
    nb = tmp_path / "a.ipynb"
    _notebook(nb, "1 + 1")
    data = json.loads(nb.read_text())
    data["cells"][1]["outputs"] = [{"output_type": "stream", "name": "stdout", "text": "2"}]
    data["cells"][1]["execution_count"] = 3
    data["metadata"]["papermill"] = {"duration": 1.0}
    nb.write_text(json.dumps(data))
    assert strip_outputs(nb)
    clean = json.loads(nb.read_text())
    assert all(c.get("outputs", []) == [] for c in clean["cells"])
    assert "papermill" not in clean["metadata"]
    assert not strip_outputs(nb)


def test_committed_notebooks_are_stripped_and_parameterised() -> None:
    from pegexplore.paths import ROOT

    names = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    assert names == ["00_tour", "01_ablation", "02_steering_robustness", "03_policy_learning",
                     "04_robot_log", "05_replication_report"]
    for name in names:
        nb = nbformat.read(ROOT / "notebooks" / f"{name}.ipynb", as_version=4)
        tagged = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
        assert len(tagged) == 1, name
        assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), name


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

    from pegexplore.sweep import SweepSpec

    wb = Workbook.open("smoke", workers=1, root=tmp_path)
    wb.progress = False
    spec = SweepSpec("toy", "explore", {"task": "A", "method": "random", "episodes": 2,
                                        "random_episodes": 1}, {}, [0])
    calls = []

    def summarise(paths):
        calls.append(len(paths))
        return pd.DataFrame({"hash": [p.name.rsplit("-", 1)[-1] for p in paths]})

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


def test_table_runs_only_what_no_partial_or_reused_row_holds(tmp_path) -> None:
    import shutil

    from pegexplore.sweep import SweepSpec

    wb = Workbook.open("smoke", workers=1, root=tmp_path)
    wb.progress = False
    base = {"task": "A", "method": "random", "episodes": 2, "random_episodes": 1}
    spec = SweepSpec("toy", "explore", base, {}, [0, 1, 2])
    h = [expand_hash(SweepSpec("toy", "explore", base, {}, [s])) for s in range(3)]
    ran: list[list[str]] = []

    def summarise(paths):
        ran.append([p.name for p in paths])
        return pd.DataFrame({"hash": [p.name.rsplit("-", 1)[-1] for p in paths],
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
    """Each committed table-backed figure, drawn again from the committed tables only, gives
    the committed PNG byte for byte (savefig_atomic strips timestamps)."""
    from pegexplore.plotting import savefig_atomic

    wb = Workbook.open(profile)
    figures = ex.redraw(wb)
    assert "fig3_ablation" in figures
    for stem, fig in figures.items():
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
    from pegexplore.profiles import Profile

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
    timing = ["wall_s", "sim_s", "update_s", "plan_s", "act_s"]
    pd.testing.assert_frame_equal(first.drop(columns=timing), again.drop(columns=timing))
    und = again[again.condition == "undisturbed"]
    assert set(und.hash) == set(ex.best_runs(fig3, "A", "ours").hash)
    assert not any((wb.paths.runs / f"explore-{h}").exists() for h in und.hash)
