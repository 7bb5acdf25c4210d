"""``pegexplore render`` (:mod:`pegexplore.envs.render`) and ``pegexplore ft-calibrate``
(:mod:`pegexplore.envs.calibration`)."""

from __future__ import annotations

import argparse

from ..envs import calibration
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


@command("ft-calibrate", FtCalibrationConfig, add_arguments=_ft_calibrate_arguments,
         help="recompute the emulated robot's force-torque abort thresholds (calibration rule)",
         description="Run the scripted contact strategy in robot mode with the guard off on the "
                     "fixed calibration starts and print the thresholds the calibration rule of "
                     "pegexplore.envs.geometry gives (--json-out FILE also writes them as JSON).")
def ft_calibrate(cfg: FtCalibrationConfig, args: argparse.Namespace) -> int:
    from ..io import atomic_write_json

    cal = calibration.calibrate_ft_guard()  # looked up at run time (tests stub it)
    if args.json_out:
        atomic_write_json(args.json_out, cal)
    print(f"{cal['successes']}/{cal['episodes']} scripted insertions (seeds "
          f"{cal['seeds'][0]}-{cal['seeds'][-1]}, guard off); per-episode peak reading: "
          f"force q{cal['quantile']:g} {cal['force_peak_quantile_n']:.4g} N "
          f"(max {cal['force_peak_max_n']:.4g}), torque q{cal['quantile']:g} "
          f"{cal['torque_peak_quantile_nm']:.4g} N m (max {cal['torque_peak_max_nm']:.4g}); "
          f"x{cal['multiple']:g}: thresholds {cal['force_threshold_n']:g} N, "
          f"{cal['torque_threshold_nm']:g} N m (geometry.py: {G.FT_FORCE_THRESHOLD:g} N, "
          f"{G.FT_TORQUE_THRESHOLD:g} N m)")
    return 0

