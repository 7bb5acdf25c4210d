"""``pegexplore render`` writes a GIF; ``pegexplore ft-calibrate`` prints (and writes) the
force-torque guard's calibration."""

from __future__ import annotations

import json

import pytest

from pegexplore.cli.main import main
from pegexplore.envs import calibration as cal
from pegexplore.envs import geometry as G


@pytest.fixture(scope="module")
def calibration() -> dict:
    return cal.calibrate_ft_guard()


def test_render_command_writes_a_gif(tmp_path):
    from PIL import Image

    out = tmp_path / "roll.gif"
    status = main(["render", "--set", "steps=2", "--set", "width=96", "--set", "height=72",
                   "--set", f"out={out}", "--set", "policy=random"])
    assert status == 0
    with Image.open(out) as im:
        assert im.n_frames == 3 and im.size == (96, 72)
    assert main(["render", "--set", "out=x.png"]) == 2


def test_cli_writes_the_calibration(tmp_path, capsys, monkeypatch, calibration: dict) -> None:
    monkeypatch.setattr(cal, "calibrate_ft_guard", lambda **kw: calibration)
    out = tmp_path / "cal.json"
    assert main(["ft-calibrate", "--json-out", str(out)]) == 0
    assert json.loads(out.read_text())["force_threshold_n"] == G.FT_FORCE_THRESHOLD
    line = capsys.readouterr().out.strip()
    assert line.count("\n") == 0 and f"thresholds {G.FT_FORCE_THRESHOLD:g} N" in line


def test_cli_calibrates_the_version_it_is_given(tmp_path, capsys, monkeypatch,
                                                calibration: dict) -> None:
    """``--env-version v1`` calibrates on v1 and compares with geometry's v1 guard; the
    default is v0 (the call and the line above); an unknown version is refused."""
    asked: list[str] = []

    def fake(version: str = "v0") -> dict:
        asked.append(version)
        return {**calibration, "env_version": version, "force_threshold_n": 5.01}

    monkeypatch.setattr(cal, "calibrate_ft_guard", fake)
    out = tmp_path / "cal_v1.json"
    assert main(["ft-calibrate", "--env-version", "v1", "--json-out", str(out)]) == 0
    assert asked == ["v1"] and json.loads(out.read_text())["env_version"] == "v1"
    line = capsys.readouterr().out.strip()
    force, torque = G.ft_thresholds("v1")
    assert "scripted insertions on v1 (seeds" in line
    assert line.endswith(f"(geometry.py: {force:g} N, {torque:g} N m)")
    assert main(["ft-calibrate"]) == 0 and asked[-1] == "v0"
    assert " on v0" not in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["ft-calibrate", "--env-version", "v9"])
