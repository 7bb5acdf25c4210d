"""The emulated robot's force-torque guard: its calibration rule reproduces the thresholds in
geometry.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pegexplore.envs import calibration as cal
from pegexplore.envs import geometry as G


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
