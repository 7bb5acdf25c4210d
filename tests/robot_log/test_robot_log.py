"""The robot-log schema, loader, writer, converter, CLI and analysis (claims C11, C12)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import pegexplore.cli.main as cli
from pegexplore.io import atomic_savez
from pegexplore.robot_log import analysis, emulation, schema
from pegexplore.robot_log import io as rlio

SAMPLE = Path(__file__).parents[1] / "data" / "robot_log_sample.csv"
FIRST_SUCCESS = 36  # rows of sample_records() up to and including its first success


def sample_records() -> list[dict]:
    """The committed sample log: 3 episodes (random; steering with an abort; success at the end
    of the third), 36 rows, with the guard's thresholds, deterministic."""
    rng = np.random.default_rng(7)
    rows, t = [], 0.0
    plans = [
        ["random"] * 10,
        ["steer"] * 4 + ["waypoint-argmax"] + ["random-step"] * 5 + ["steer"] * 2 + ["greedy"] * 2,
        ["steer"] * 3 + ["waypoint-argmax"] + ["random-step"] * 5 + ["greedy"] * 3,
    ]
    for ep, phases in enumerate(plans):
        waypoint = -1
        for step, phase in enumerate(phases):
            if phase == "steer" and (step == 0 or phases[step - 1] != "steer"):
                waypoint += 1
            t += 0.5
            aborted = ep == 1 and step == 3
            rows.append({
                "episode": ep, "step": step, "time": round(t, 3),
                "x_m": round(float(rng.uniform(-0.04, 0.04)), 5),
                "y_m": round(float(rng.uniform(0.0, 0.05)), 5),
                "theta_rad": round(float(rng.uniform(-0.5, 0.5)), 5),
                "ax": round(float(rng.uniform(-1, 1)), 4),
                "ay": round(float(rng.uniform(-1, 1)), 4),
                "atheta": round(float(rng.uniform(-1, 1)), 4),
                "force_peak_n": 12.5 if aborted else round(float(rng.uniform(0, 2)), 3),
                "torque_peak_nm": 0.31 if aborted else round(float(rng.uniform(0, 0.05)), 4),
                "force_rest_n": 1.25 if aborted else round(float(rng.uniform(0, 1)), 3),
                "torque_rest_nm": round(float(rng.uniform(-0.02, 0.02)), 4),
                "aborted": aborted,
                "phase": phase,
                "waypoint": waypoint if phase != "random" and phase != "greedy" else -1,
                "success": ep == 2 and step == len(phases) - 1,
                "source": "emulated",
                "force_threshold_n": 10.0,
                "torque_threshold_nm": 0.25,
            })
    return rows


def _lines() -> list[str]:
    return SAMPLE.read_text().splitlines(keepends=True)


def _write(tmp_path: Path, text: str, name: str = "log.csv") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _edit(lines: list[str], row: int, column: str, value: str) -> str:
    """The sample CSV text with data ``row``'s ``column`` set to ``value``."""
    header = lines[0].strip().split(",")
    cells = lines[row + 1].rstrip("\n").split(",")
    cells[header.index(column)] = value
    out = list(lines)
    out[row + 1] = ",".join(cells) + "\n"
    return "".join(out)


def _error(path: Path) -> str:
    with pytest.raises(schema.RobotLogError) as e:
        rlio.load_robot_log(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(str(path) + ": ")
    return msg


# --- the committed sample and the schema --------------------------------------------------------
def test_sample_file_is_the_generated_one(tmp_path):
    rlio.write_robot_log(sample_records(), tmp_path / "s.csv")
    assert (tmp_path / "s.csv").read_bytes() == SAMPLE.read_bytes()


def test_sample_loads_with_schema_dtypes():
    df = rlio.load_robot_log(SAMPLE)
    assert len(df) == 36 and df["episode"].nunique() == 3
    assert list(df.columns[: len(schema.COLUMNS)]) == [c.name for c in schema.COLUMNS]
    assert df["step"].dtype == np.int64 and df["x_m"].dtype == np.float64
    assert df["aborted"].dtype == bool and df["success"].dtype == bool
    assert set(df["source"]) == {"emulated"}
    assert df["aborted"].sum() == 1 and df["success"].sum() == 1


def test_docstring_table_lists_every_column():
    table = re.findall(r"^``(\w+)``\s+(\w+)\s", schema.__doc__, flags=re.M)
    expected = [(c.name, c.kind)
                for c in (*schema.COLUMNS, schema.SOURCE_COLUMN, *schema.THRESHOLD_COLUMNS)]
    assert table == expected


# --- round trips ---------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_write_load_round_trip(tmp_path, suffix):
    df = rlio.load_robot_log(SAMPLE)
    df.loc[3, "x_m"] = 0.1 + 0.2  # a float that needs full precision
    out = tmp_path / f"log{suffix}"
    rlio.write_robot_log(df, out)
    back = rlio.load_robot_log(out)
    pd.testing.assert_frame_equal(back, df, check_dtype=True)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_extra_columns_are_kept_and_source_is_optional(tmp_path):
    df = rlio.load_robot_log(SAMPLE).drop(columns="source")
    df["operator_note"] = "x"
    rlio.write_robot_log(df, tmp_path / "log.csv")
    back = rlio.load_robot_log(tmp_path / "log.csv")
    assert "source" not in back.columns and list(back["operator_note"].unique()) == ["x"]
    assert "source unlabelled" in analysis.summary_line(back)


def test_true_false_booleans_are_read(tmp_path):
    text = _edit(_lines(), 0, "success", "True")
    df = rlio.load_robot_log(_write(tmp_path, text))
    assert bool(df.loc[0, "success"])


def test_write_refuses_an_invalid_log_and_writes_nothing(tmp_path):
    df = rlio.load_robot_log(SAMPLE)
    df.loc[5, "ax"] = 2.0
    with pytest.raises(schema.RobotLogError, match="column 'ax' has 2 at row 5, must be in"):
        rlio.write_robot_log(df, tmp_path / "log.csv")
    assert list(tmp_path.iterdir()) == []


# --- malformed logs: one line naming the problem ---------------------------------------------
CASES = {
    "missing column": (lambda ls: "".join(
        ",".join(c for i, c in enumerate(line.rstrip("\n").split(",")) if i != 9) + "\n"
        for line in ls), "missing column(s) 'force_peak_n'"),
    "wrong type": (lambda ls: _edit(ls, 3, "step", "abc"),
                   "column 'step' has a non-numeric value 'abc' at row 3 (line 5)"),
    "non-integer": (lambda ls: _edit(ls, 4, "episode", "0.5"),
                    "column 'episode' has a non-integer value 0.5 at row 4 (line 6)"),
    "NaN": (lambda ls: _edit(ls, 7, "x_m", "nan"),
            "column 'x_m' has a NaN/inf value ('nan') at row 7 (line 9)"),
    "inf": (lambda ls: _edit(ls, 2, "force_rest_n", "inf"),
            "column 'force_rest_n' has a NaN/inf value ('inf') at row 2 (line 4)"),
    "empty cell": (lambda ls: _edit(ls, 6, "theta_rad", ""),
                   "column 'theta_rad' has an empty value at row 6 (line 8)"),
    "non-monotonic steps": (lambda ls: _edit(ls, 4, "step", "3"),
                            "episode 0: column 'step' is not strictly increasing at row 4 "
                            "(line 6): 3 after 3"),
    "episode decreases": (lambda ls: _edit(ls, 12, "episode", "0"),
                          "column 'episode' decreases at row 12 (line 14): 0 after 1"),
    "time decreases": (lambda ls: _edit(ls, 20, "time", "1.0"),
                       "episode 1: column 'time' decreases at row 20 (line 22): 1 after 10"),
    "action out of range": (lambda ls: _edit(ls, 5, "ay", "-1.5"),
                            "column 'ay' has -1.5 at row 5 (line 7), must be in [-1, 1]"),
    "negative force": (lambda ls: _edit(ls, 5, "force_peak_n", "-0.1"),
                       "column 'force_peak_n' has -0.1 at row 5 (line 7), must be >= 0"),
    "negative peak torque": (lambda ls: _edit(ls, 5, "torque_peak_nm", "-0.1"),
                             "column 'torque_peak_nm' has -0.1 at row 5 (line 7), must be >= 0"),
    "aborted within the thresholds": (
        lambda ls: _edit(_edit(ls, 13, "force_peak_n", "9.5").splitlines(keepends=True), 13,
                         "torque_peak_nm", "0.2"),
        "row 13 (line 15) is aborted but its peak reading (9.5 N, 0.2 N m) is within the "
        "thresholds (10 N, 0.25 N m)"),
    "torque over its threshold without abort": (
        lambda ls: _edit(ls, 3, "torque_peak_nm", "0.3"),
        "row 3 (line 5) is not aborted but its peak reading"),
    "one threshold column": (lambda ls: "".join(
        ",".join(line.rstrip("\n").split(",")[:-1]) + "\n" for line in ls),
        "column 'force_threshold_n' needs column 'torque_threshold_nm' too"),
    "bool out of range": (lambda ls: _edit(ls, 1, "success", "2"),
                          "column 'success' value '2' at row 1 (line 3) is not 0 or 1"),
    "unknown phase": (lambda ls: _edit(ls, 1, "phase", "flying"),
                      "column 'phase' has unknown value 'flying' at row 1 (line 3) (valid: "),
    "unknown source": (lambda ls: _edit(ls, 1, "source", "sim"),
                       "column 'source' has unknown value 'sim'"),
    "truncated last line": (lambda ls: "".join(ls[:-1]) + ",".join(ls[-1].split(",")[:5]) + "\n",
                            "line 37 has 5 fields, the header has 20 (truncated"),
    "cut mid-line": (lambda ls: "".join(ls)[:-7], "does not end with a newline (truncated?)"),
    "extra field": (lambda ls: _edit(ls, 2, "phase", "steer,extra"),
                    "line 4 has 21 fields, the header has 20"),
    "empty": (lambda ls: "", "the file is empty"),
    "only whitespace": (lambda ls: "\n\n", "the file is empty"),
    "header only": (lambda ls: ls[0], "no data rows (only a header)"),
    "duplicate column": (lambda ls: ls[0].replace("ay,", "ax,") + "".join(ls[1:]),
                         "duplicate column(s) 'ax'"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_malformed_csv_is_one_line_error(tmp_path, case):
    make, expected = CASES[case]
    msg = _error(_write(tmp_path, make(_lines())))
    assert expected in msg, msg


def test_truncated_at_a_field_boundary_without_newline(tmp_path):
    lines = _lines()
    text = "".join(lines[:-1]) + ",".join(lines[-1].split(",")[:5])
    assert "does not end with a newline" in _error(_write(tmp_path, text))


def test_missing_file_and_unknown_extension(tmp_path):
    assert _error(tmp_path / "nope.csv").endswith("file not found")
    assert "unknown extension '.txt' (expected .csv or .parquet)" in _error(
        _write(tmp_path, SAMPLE.read_text(), "log.txt"))


def test_corrupt_and_nan_parquet(tmp_path):
    df = rlio.load_robot_log(SAMPLE)
    good = tmp_path / "log.parquet"
    rlio.write_robot_log(df, good)
    cut = tmp_path / "cut.parquet"
    cut.write_bytes(good.read_bytes()[:200])
    assert "not a readable Parquet file" in _error(cut)
    bad = df.copy()
    bad.loc[4, "torque_rest_nm"] = math.nan
    nan_file = tmp_path / "nan.parquet"
    bad.to_parquet(nan_file)
    assert "column 'torque_rest_nm' has a NaN/inf value (nan) at row 4" in _error(nan_file)
    (tmp_path / "empty.parquet").write_bytes(b"")
    assert _error(tmp_path / "empty.parquet").endswith("the file is empty")


# --- the CLI ---------------------------------------------------------------------------------
@pytest.fixture(autouse=True)
def only_robot_log_subcommand(monkeypatch):
    """``cli.main`` with just this subcommand, so other modules' imports do not matter here."""
    monkeypatch.setattr(cli, "SUBCOMMANDS", {"robot-log": cli.SUBCOMMANDS["robot-log"]})


def test_cli_validate_ok(capsys):
    assert cli.main(["robot-log", "validate", str(SAMPLE)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith(f"OK {SAMPLE}: 36 rows, 3 episodes, 1 successes")
    assert f"first after {FIRST_SUCCESS} steps" in out[0]


@pytest.mark.parametrize("case", ["NaN", "truncated last line", "missing column"])
def test_cli_validate_bad_log_exits_2(tmp_path, capsys, case):
    make, expected = CASES[case]
    path = _write(tmp_path, make(_lines()))
    assert cli.main(["robot-log", "validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"pegexplore robot-log: error: {path}: ")
    assert expected in err


def test_cli_missing_file_exits_2(tmp_path, capsys):
    assert cli.main(["robot-log", "validate", str(tmp_path / "x.csv")]) == 2
    assert "file not found" in capsys.readouterr().err


# --- the converter from an exploration run -------------------------------------------------
PHASE_NAMES = ("random", "steer", "waypoint_argmax", "random_step", "greedy")


def fake_transitions(n_random: int = 4, n_explore: int = 6, **drop: bool) -> dict:
    """A synthetic ``transitions.npz`` content: one random episode, one exploring episode that
    ends with success, with the extras of DESIGN.md."""
    n = n_random + n_explore
    rng = np.random.default_rng(3)
    d = {
        "episode": np.array([0] * n_random + [1] * n_explore, np.int32),
        "step": np.concatenate([np.arange(n_random), np.arange(n_explore)]).astype(np.int32),
        "obs": rng.uniform(-1, 1, (n, 3)).astype(np.float32),
        "action": rng.uniform(-1, 1, (n, 3)).astype(np.float32),
        "reward": rng.uniform(-1, 0, n).astype(np.float32),
        "next_obs": rng.uniform(-1, 1, (n, 3)).astype(np.float32),
        "terminated": np.arange(n) == n - 1,
        "truncated": np.zeros(n, bool),
        "phase": np.array([0] * n_random + [1, 1, 2, 3, 3, 4][:n_explore], np.int8),
        "random_episode": np.array([True] * n_random + [False] * n_explore),
        "raw_state": np.column_stack([rng.uniform(-0.04, 0.04, n), rng.uniform(0, 0.05, n),
                                      rng.uniform(-0.5, 0.5, n)]),
        "contact_force": rng.uniform(0, 3, n).astype(np.float32),
        "contact_torque": rng.uniform(0, 0.1, n).astype(np.float32),
        "ft_force_peak": np.where(np.arange(n) == 5, 5.0, rng.uniform(0, 3, n)),
        "ft_torque_peak": rng.uniform(0, 0.05, n),
        "aborted": np.arange(n) == 5,
        "waypoint": np.array([-1] * n_random + [0, 0, 0, 0, 0, -1][:n_explore], np.int32),
    }
    return {k: v for k, v in d.items() if not drop.get(k)}


def _npz(tmp_path: Path, **drop: bool) -> Path:
    run = tmp_path / "explore-abc"
    atomic_savez(run / "transitions.npz", **fake_transitions(**drop))
    return run


def test_from_exploration_rows(tmp_path):
    run = _npz(tmp_path)
    data = fake_transitions()
    df = emulation.from_exploration(run, phase_names=PHASE_NAMES, seconds_per_step=2.0)
    assert len(df) == 10 and set(df["source"]) == {"emulated"}
    assert list(df["phase"]) == ["random"] * 4 + ["steer", "steer", "waypoint-argmax",
                                                  "random-step", "random-step", "greedy"]
    np.testing.assert_array_equal(df[["x_m", "y_m", "theta_rad"]].to_numpy(), data["raw_state"])
    np.testing.assert_array_equal(df[["ax", "ay", "atheta"]].to_numpy(), data["action"])
    np.testing.assert_array_equal(df["time"], 2.0 * np.arange(1, 11))
    assert df["aborted"].tolist() == [i == 5 for i in range(10)]
    assert analysis.steps_to_success(df) == 10
    rlio.write_robot_log(df, tmp_path / "log.csv")  # what the notebook commits
    pd.testing.assert_frame_equal(rlio.load_robot_log(tmp_path / "log.csv"), df)


def test_from_exploration_names_peak_and_resting_forces(tmp_path):
    run = _npz(tmp_path)
    data = fake_transitions()
    df = emulation.from_exploration(run, phase_names=PHASE_NAMES)
    np.testing.assert_array_equal(df["force_peak_n"], data["ft_force_peak"])
    np.testing.assert_array_equal(df["torque_peak_nm"], data["ft_torque_peak"])
    np.testing.assert_array_equal(df["force_rest_n"], data["contact_force"].astype(np.float64))
    np.testing.assert_array_equal(df["torque_rest_nm"], data["contact_torque"].astype(np.float64))
    assert "force_threshold_n" not in df  # no config.json: thresholds unknown


def test_from_exploration_of_a_robot_run_logs_its_thresholds_and_checks_the_aborts(tmp_path):
    import json

    run = _npz(tmp_path)
    (run / "config.json").write_text(json.dumps({"config": {
        "task": "robot", "env_kwargs": {"ft_force_threshold": 4.0, "ft_torque_threshold": 0.06}}}))
    df = emulation.from_exploration(run, phase_names=PHASE_NAMES)
    assert set(df["force_threshold_n"]) == {4.0} and set(df["torque_threshold_nm"]) == {0.06}
    assert analysis.abort_summary(df)["aborts_over_threshold"] == 1.0
    # a guard that would not have aborted at 5 N: the log is inconsistent, and says so
    with pytest.raises(schema.RobotLogError, match="row 5 is aborted but its peak reading"):
        emulation.from_exploration(run, phase_names=PHASE_NAMES, thresholds=(6.0, 0.06))


def test_from_exploration_treats_all_nan_peaks_as_absent(tmp_path):
    data = fake_transitions()
    data["ft_force_peak"][:] = np.nan  # a task-A/B run: no force-torque sensor
    atomic_savez(tmp_path / "t.npz", **data)
    with pytest.raises(schema.RobotLogError, match="missing optional key\\(s\\) ft_force_peak"):
        emulation.from_exploration(tmp_path / "t.npz", phase_names=PHASE_NAMES)
    df = emulation.from_exploration(tmp_path / "t.npz", phase_names=PHASE_NAMES, fill_missing=True)
    assert (df["force_peak_n"] == 0).all()


def test_from_exploration_random_episode_flag_wins(tmp_path):
    data = fake_transitions()
    data["phase"][:4] = 1  # coded "steer", but the run says these are random episodes
    atomic_savez(tmp_path / "t.npz", **data)
    df = emulation.from_exploration(tmp_path / "t.npz", phase_names=PHASE_NAMES)
    assert list(df["phase"][:4]) == ["random"] * 4


def test_from_exploration_errors(tmp_path):
    with pytest.raises(schema.RobotLogError, match="missing key\\(s\\) raw_state"):
        emulation.from_exploration(_npz(tmp_path / "a", raw_state=True), phase_names=PHASE_NAMES)
    run = _npz(tmp_path / "b", contact_force=True, waypoint=True)
    with pytest.raises(schema.RobotLogError,
                       match="missing optional key\\(s\\) contact_force, waypoint; pass fill"):
        emulation.from_exploration(run, phase_names=PHASE_NAMES)
    df = emulation.from_exploration(run, phase_names=PHASE_NAMES, fill_missing=True)
    assert (df["force_rest_n"] == 0).all() and (df["waypoint"] == -1).all()
    with pytest.raises(schema.RobotLogError, match="phase code\\(s\\) \\[4\\] have no name"):
        emulation.from_exploration(run, phase_names=PHASE_NAMES[:4], fill_missing=True)
    with pytest.raises(schema.RobotLogError, match="phase 'hover' \\(code 2\\) has no robot-log"):
        emulation.from_exploration(run, phase_names=("random", "steer", "hover"), fill_missing=True)
    with pytest.raises(schema.RobotLogError, match="file not found"):
        emulation.from_exploration(tmp_path / "none", phase_names=PHASE_NAMES)


def test_from_exploration_phase_mapping_either_way(tmp_path):
    run = _npz(tmp_path)
    by_name = {n: i for i, n in enumerate(PHASE_NAMES)}
    by_code = dict(enumerate(PHASE_NAMES))
    a = emulation.from_exploration(run, phase_names=by_name)
    b = emulation.from_exploration(run, phase_names=by_code)
    pd.testing.assert_frame_equal(a, b)


def test_from_exploration_default_phase_names(tmp_path):
    from pegexplore.exploration import follower

    data = fake_transitions()
    data["phase"] = np.array([follower.PHASES[k] for k in (
        "random_episode", "random_episode", "random_episode", "random_episode",
        "steer", "steer", "argmax", "random_step", "random_step", "greedy")], np.int8)
    atomic_savez(tmp_path / "t.npz", **data)
    df = emulation.from_exploration(tmp_path / "t.npz")
    assert list(df["phase"]) == ["random"] * 4 + ["steer", "steer", "waypoint-argmax",
                                                  "random-step", "random-step", "greedy"]


def test_cli_convert(tmp_path, capsys):
    run = _npz(tmp_path)
    out = tmp_path / "robot_log_emulated.csv"
    phases = "[" + ",".join(f'"{p}"' for p in PHASE_NAMES) + "]"
    argv = ["robot-log", "convert", str(run), "--out", str(out), "--set", f"phase_names={phases}"]
    assert cli.main(argv) == 0
    assert capsys.readouterr().out.startswith(f"wrote {out}: 10 rows, 2 episodes, 1 successes")
    assert cli.main(["robot-log", "validate", str(out)]) == 0
    assert cli.main(["robot-log", "convert", str(run)]) == 2
    assert "convert needs --out" in capsys.readouterr().err
    assert cli.main([*argv, "--set", "seconds_per_step=0"]) == 2


# --- analysis ------------------------------------------------------------------------------------
def test_steps_to_success():
    df = rlio.load_robot_log(SAMPLE)
    assert analysis.steps_to_success(df) == FIRST_SUCCESS
    assert analysis.steps_to_success(df.assign(success=False)) is None
    late = df.assign(success=False)
    late.loc[len(df) - 1, "success"] = True
    assert analysis.steps_to_success(late) == len(df)


def test_abort_summary_and_episode_table():
    df = rlio.load_robot_log(SAMPLE)
    s = analysis.abort_summary(df)
    assert s["steps"] == 36 and s["aborts"] == 1 and s["episodes_with_abort"] == 1
    assert s["abort_rate"] == pytest.approx(1 / 36)
    assert s["median_force_peak_at_abort_n"] == 12.5 and s["max_force_peak_n"] == 12.5
    assert s["median_force_rest_at_abort_n"] == 1.25
    assert s["max_torque_peak_nm"] == pytest.approx(0.31)
    assert s["median_torque_peak_at_abort_nm"] == pytest.approx(0.31)
    assert s["force_threshold_n"] == 10.0 and s["aborts_over_threshold"] == 1.0
    no_abort = df.assign(aborted=False).drop(columns=["force_threshold_n", "torque_threshold_nm"])
    assert math.isnan(analysis.abort_summary(no_abort)["median_force_peak_at_abort_n"])
    assert "aborts_over_threshold" not in analysis.abort_summary(no_abort)
    t = analysis.episode_table(df)
    assert t["steps"].tolist() == [10, 14, 12]
    assert t["aborts"].tolist() == [0, 1, 0] and t["success"].tolist() == [False, False, True]
