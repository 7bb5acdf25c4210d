"""``pegexplore render`` (:mod:`pegexplore.envs.render`) and ``pegexplore ft-calibrate``
(:mod:`pegexplore.envs.calibration`)."""

from __future__ import annotations

import argparse

from ..envs import VERSIONS, calibration
from ..envs import geometry as G
from ..envs.calibration import FtCalibrationConfig
from ..envs.render import RenderConfig, render_rollout, write_gif
from ..errors import UserError
from .command import command

__all__ = ["ft_calibrate", "render"]


@command("render", RenderConfig, help="draw a rollout of a double peg-in-hole task as a GIF")
def render(cfg: RenderConfig, args: argparse.Namespace) -> int:
    try:
        frames = render_rollout(cfg)
        write_gif(cfg.out, frames, cfg.fps)
    except OSError as e:
        raise UserError(f"cannot write {cfg.out}: {e}") from None
    print(f"wrote {cfg.out} ({len(frames)} frames)")
    return 0


def _ft_calibrate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json-out", metavar="FILE", help="also write the calibration as JSON")
    p.add_argument("--env-version", default="v0", choices=VERSIONS,
                   help="simulator version of the robot task calibrated on (default v0; the "
                        "committed v1 calibration: --env-version v1 --json-out "
                        "data/robot_ft_calibration_v1.json)")


@command("ft-calibrate", FtCalibrationConfig, add_arguments=_ft_calibrate_arguments,
         help="recompute the emulated robot's force-torque abort thresholds (calibration rule)",
         description="Run the scripted contact strategy in robot mode with the guard off on the "
                     "fixed calibration starts and print the thresholds the calibration rule of "
                     "pegexplore.envs.geometry gives (--json-out FILE also writes them as JSON; "
                     "--env-version v1: on DoublePegRobot-v1).")
def ft_calibrate(cfg: FtCalibrationConfig, args: argparse.Namespace) -> int:
    from ..io import atomic_write_json

    version = args.env_version
    cal = calibration.calibrate_ft_guard(version=version)  # looked up at run time (tests stub it)
    force, torque = G.ft_thresholds(version)
    if args.json_out:
        atomic_write_json(args.json_out, cal)
    where = "" if version == "v0" else f" on {version}"
    print(f"{cal['successes']}/{cal['episodes']} scripted insertions{where} (seeds "
          f"{cal['seeds'][0]}-{cal['seeds'][-1]}, guard off); per-episode peak reading: "
          f"force q{cal['quantile']:g} {cal['force_peak_quantile_n']:.4g} N "
          f"(max {cal['force_peak_max_n']:.4g}), torque q{cal['quantile']:g} "
          f"{cal['torque_peak_quantile_nm']:.4g} N m (max {cal['torque_peak_max_nm']:.4g}); "
          f"x{cal['multiple']:g}: thresholds {cal['force_threshold_n']:g} N, "
          f"{cal['torque_threshold_nm']:g} N m (geometry.py: {force:g} N, {torque:g} N m)")
    return 0

