"""The emulated robot's force-torque guard: its calibration rule reproduces the thresholds in
geometry.py, on v0's robot task and on v1's."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pegexplore.envs import calibration as cal
from pegexplore.envs import geometry as G
from pegexplore.paths import ROOT


@pytest.fixture(scope="module")
def calibration() -> dict:
    return cal.calibrate_ft_guard()


def test_the_geometry_thresholds_are_what_the_rule_gives(calibration) -> None:
    cal.check_geometry(calibration)  # raises on a mismatch
    assert calibration["seeds"] == list(range(*G.FT_CALIBRATION_STARTS))
    assert (calibration["quantile"], calibration["multiple"]) == (
        G.FT_CALIBRATION_QUANTILE, G.FT_CALIBRATION_MULTIPLE)
    peaks = [r["force_peak_n"] for r in calibration["episodes_table"] if r["success"]]
    assert calibration["force_threshold_n"] == cal.round_sig(
        G.FT_CALIBRATION_MULTIPLE * float(np.quantile(peaks, G.FT_CALIBRATION_QUANTILE)))
    assert calibration["successes"] >= 18  # the rule stands on correct insertions


def test_check_geometry_refuses_other_values(calibration) -> None:
    with pytest.raises(RuntimeError, match="the calibration rule gives"):
        cal.check_geometry({**calibration, "force_threshold_n": 1.5})


def test_the_calibration_reads_the_filtered_sensor_with_the_guard_off() -> None:
    (raw,) = cal.insertion_peaks([100], ft_filter_tau=0.0)
    (filtered,) = cal.insertion_peaks([100])
    assert raw["success"] and filtered["success"]
    assert raw["force_peak_n"] >= filtered["force_peak_n"] > 0  # the low-pass only smooths


@pytest.mark.parametrize(("x", "digits", "expected"), [
    (4.8475, 3, 4.85), (0.056300149, 3, 0.0563), (123456.0, 2, 120000.0), (0.0, 3, 0.0)])
def test_round_sig(x, digits, expected) -> None:
    assert math.isclose(cal.round_sig(x, digits), expected)


# -- the same rule on v1's robot task ---------------------------------------------------------
@pytest.fixture(scope="module")
def calibration_v1() -> dict:
    return cal.calibrate_ft_guard(version="v1")


def test_the_v1_thresholds_are_what_the_rule_gives_on_robot_v1(calibration_v1) -> None:
    """The rule rerun on DoublePegRobot-v1 (its own contact shift) gives geometry's v1 guard,
    which differs from v0's; the result names its version and shift, v0's keys are kept."""
    from pegexplore.envs.demo_policies import ROBOT_V1_CONTACT_SHIFT

    cal.check_geometry(calibration_v1)  # raises on a mismatch
    assert calibration_v1["env_version"] == "v1"
    assert calibration_v1["contact_shift_m"] == ROBOT_V1_CONTACT_SHIFT
    assert G.ft_thresholds("v1") == (G.FT_FORCE_THRESHOLD_V1, G.FT_TORQUE_THRESHOLD_V1) \
        == (calibration_v1["force_threshold_n"], calibration_v1["torque_threshold_nm"])
    assert G.ft_thresholds("v1") != G.ft_thresholds("v0")
    assert calibration_v1["successes"] >= 18
    ok = [r for r in calibration_v1["episodes_table"] if r["success"]]
    torque = float(np.quantile([r["torque_peak_nm"] for r in ok], G.FT_CALIBRATION_QUANTILE))
    assert calibration_v1["torque_threshold_nm"] == cal.round_sig(
        G.FT_CALIBRATION_MULTIPLE * torque)
    # v0's torque guard would sit within 10% of v1's correct insertions' peaks
    assert G.FT_TORQUE_THRESHOLD < 1.1 * max(r["torque_peak_nm"] for r in ok)
    assert set(calibration_v1) - {"env_version", "contact_shift_m"} == set(
        json.loads((ROOT / "data" / "robot_ft_calibration.json").read_text()))
    with pytest.raises(RuntimeError, match="FT_FORCE_THRESHOLD_V1"):
        cal.check_geometry({**calibration_v1, "force_threshold_n": 4.85})


def test_the_committed_v1_calibration_is_the_rule_on_its_own_peaks() -> None:
    """data/robot_ft_calibration_v1.json (``pegexplore ft-calibrate --env-version v1``): its
    thresholds follow from its per-episode peaks by the rule and are geometry's."""
    saved = json.loads((ROOT / "data" / "robot_ft_calibration_v1.json").read_text())
    assert cal.calibration_version(saved) == "v1"
    cal.check_geometry(saved)
    ok = [r for r in saved["episodes_table"] if r["success"]]
    assert len(ok) == saved["successes"] and saved["seeds"] == list(
        range(*G.FT_CALIBRATION_STARTS))
    for key, col in (("force_threshold_n", "force_peak_n"),
                     ("torque_threshold_nm", "torque_peak_nm")):
        q = float(np.quantile([r[col] for r in ok], saved["quantile"]))
        assert saved[key] == cal.round_sig(saved["multiple"] * q), key


def test_each_robot_version_defaults_to_its_calibrated_guard() -> None:
    from pegexplore.envs import make_env

    for version in ("v0", "v1"):
        env = make_env("robot", version)
        guard = env.unwrapped.guard
        assert (guard.force_threshold, guard.torque_threshold) == G.ft_thresholds(version)
        env.close()
    assert G.ft_thresholds() == (G.FT_FORCE_THRESHOLD, G.FT_TORQUE_THRESHOLD)
    with pytest.raises(ValueError, match="unknown version"):
        G.ft_thresholds("v9")
    assert set(G.FT_THRESHOLDS) == set(G.SIM_VERSIONS)
