"""Calibration of the emulated robot's force-torque guard (Sec. V-C: "a manually set threshold").

The rule (stated in :mod:`pegexplore.envs.geometry` and the README before it was computed): run
the scripted contact strategy (:class:`~.demo_policies.ContactInsertion`) in robot mode with the
guard off from the fixed starts FT_CALIBRATION_STARTS; over its successful insertions take each
episode's peak force-torque reading (filtered force magnitude, filtered |torque|); each
threshold is FT_CALIBRATION_MULTIPLE x the FT_CALIBRATION_QUANTILE quantile of those peaks,
rounded to 3 significant digits. ``pegexplore ft-calibrate`` prints (and writes) the result.
The same rule runs per simulator version (``version``: v1 on ``DoublePegRobot-v1``, whose
scripted strategy hovers at its own contact shift, :func:`~.demo_policies.contact_shift`);
its thresholds are :data:`~.geometry.FT_THRESHOLDS` of that version.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..config import Config
from . import geometry as G

__all__ = ["calibrate_ft_guard", "insertion_peaks", "round_sig"]

EPISODE_STEPS = 200
"""Steps per calibration episode (the tasks' time limit)."""


def round_sig(x: float, digits: int = 3) -> float:
    """``x`` rounded to ``digits`` significant digits."""
    if x == 0 or not math.isfinite(x):
        return float(x)
    return float(round(x, digits - 1 - math.floor(math.log10(abs(x)))))


def insertion_peaks(
    seeds: range | list[int], ft_filter_tau: float = G.FT_FILTER_TAU, version: str = "v0"
) -> list[dict[str, Any]]:
    """Per start ``reset(seed=s)``: the scripted contact strategy in robot mode (simulator
    ``version``) with the guard off; whether it inserted both pegs, its steps, and the
    episode's peak force-torque reading (``force_peak_n``: the largest filtered force;
    ``torque_peak_nm``: the largest filtered |torque|, over every substep of the episode)."""
    from . import make_env
    from .demo_policies import ContactInsertion

    env = make_env("robot", version, max_episode_steps=EPISODE_STEPS, ft_force_threshold=math.inf,
                   ft_torque_threshold=math.inf, ft_filter_tau=ft_filter_tau)
    policy = ContactInsertion(env)
    rows = []
    for seed in seeds:
        env.reset(seed=int(seed))
        policy.reset()
        f_peak = t_peak = 0.0
        steps, terminated = 0, False
        for steps in range(1, EPISODE_STEPS + 1):  # noqa: B007 (steps is read after the loop)
            _, _, terminated, truncated, info = env.step(policy())
            f_peak = max(f_peak, info["ft_force_peak"])
            t_peak = max(t_peak, info["ft_torque_peak"])
            if terminated or truncated:
                break
        rows.append({"seed": int(seed), "success": bool(terminated), "steps": steps,
                     "force_peak_n": f_peak, "torque_peak_nm": t_peak})
    env.close()
    return rows


def calibrate_ft_guard(
    seeds: range | list[int] = range(*G.FT_CALIBRATION_STARTS),
    quantile: float = G.FT_CALIBRATION_QUANTILE,
    multiple: float = G.FT_CALIBRATION_MULTIPLE,
    ft_filter_tau: float = G.FT_FILTER_TAU,
    version: str = "v0",
) -> dict[str, Any]:
    """The calibration rule (module docstring) on :func:`insertion_peaks` in simulator
    ``version``: the quantile of the successful insertions' peak readings, the multiple, and
    the thresholds it gives (``force_threshold_n``, ``torque_threshold_nm``), with the
    per-episode peaks. Past v0 the result also names its ``env_version`` and the scripted
    strategy's ``contact_shift_m`` (v0's keys are those of the committed v0 calibration)."""
    from .demo_policies import contact_shift

    rows = insertion_peaks(seeds, ft_filter_tau, version)
    ok = [r for r in rows if r["success"]]
    if not ok:
        raise RuntimeError("the scripted contact strategy inserted on none of the calibration "
                           "starts: nothing to calibrate on")
    f = np.array([r["force_peak_n"] for r in ok])
    t = np.array([r["torque_peak_nm"] for r in ok])
    qf, qt = float(np.quantile(f, quantile)), float(np.quantile(t, quantile))
    provenance = {} if version == "v0" else {
        "env_version": version, "contact_shift_m": contact_shift("robot", version)}
    return {
        **provenance,
        "rule": f"threshold = {multiple:g} x the {quantile:g} quantile of the per-episode peak "
                "filtered reading over the successful scripted insertions, guard off, "
                "3 significant digits",
        "seeds": [int(s) for s in seeds], "quantile": quantile, "multiple": multiple,
        "ft_filter_tau_s": ft_filter_tau,
        "episodes": len(rows), "successes": len(ok),
        "median_steps": float(np.median([r["steps"] for r in ok])),
        "force_peak_quantile_n": qf, "torque_peak_quantile_nm": qt,
        "force_peak_max_n": float(f.max()), "torque_peak_max_nm": float(t.max()),
        "force_peak_median_n": float(np.median(f)), "torque_peak_median_nm": float(np.median(t)),
        "force_threshold_n": round_sig(multiple * qf),
        "torque_threshold_nm": round_sig(multiple * qt),
        "episodes_table": rows,
    }


def calibration_version(cal: dict[str, Any]) -> str:
    """The simulator version a calibration of :func:`calibrate_ft_guard` was computed on."""
    return str(cal.get("env_version", "v0"))


def check_geometry(cal: dict[str, Any]) -> None:
    """Raise if the thresholds in :mod:`~.geometry` (:data:`~.geometry.FT_THRESHOLDS` of the
    calibration's version) are not the ones ``cal`` computed."""
    version = calibration_version(cal)
    have = G.ft_thresholds(version)
    want = (cal["force_threshold_n"], cal["torque_threshold_nm"])
    if have != want:
        names = ("FT_FORCE_THRESHOLD/FT_TORQUE_THRESHOLD" if version == "v0" else
                 f"FT_FORCE_THRESHOLD_{version.upper()}/FT_TORQUE_THRESHOLD_{version.upper()}")
        raise RuntimeError(
            f"geometry.{names} are {have}, the calibration rule gives {want} on {version}: "
            "write the calibrated values (and their derivation) into geometry.py")


@dataclasses.dataclass(frozen=True)
class FtCalibrationConfig(Config):
    """``pegexplore ft-calibrate``: the rule's constants live in geometry.py, not here."""
