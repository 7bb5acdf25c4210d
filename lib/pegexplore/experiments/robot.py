"""The robot experiment (Sec. V-C), emulated: the force-torque guard's calibration, the
emulated run's log (C11, C12) and the abort-threshold sensitivity (C11), on the v0 tasks and,
where the profile lists ``robot`` in ``v1_figures`` and the v1 Fig. 3 table exists, on the
calibrated v1 tasks (``DoublePegRobot-v1``, its own calibrated guard; outputs ``*_v1``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..envs import geometry as geo
from ..envs.calibration import calibrate_ft_guard, check_geometry
from ..exploration.runner import run_first_update_step
from ..exploration.visits import (
    HOLE_RADIUS,
    closest_approach,
    hole_focus,
)
from ..io import atomic_write_json, load_npz
from ..robot_log.analysis import abort_summary, steps_to_success
from ..robot_log.bag_import import load_log
from ..robot_log.emulation import from_exploration
from ..robot_log.io import load_robot_log, write_robot_log
from ..robot_log.schema import RobotLogError
from ..rundir import run_hash
from ..workbook.session import Workbook
from ..workbook.sweep_spec import SweepSpec, expand
from .common import (
    LITERAL,
    _relabel,
    best_point,
    exploration_spec,
    figure_presets,
    preset_suffix,
    split_preset,
    summarise_runs,
    table_presets,
    with_preset,
)
from .fig3 import FIG3_TABLES

# ---- the robot experiment (Sec. V-C), emulated ------------------------------------------------
ROBOT_STEPS = 1200
"""Claim C11: on the robot both pegs were in "after less than 1200 steps" (Sec. V-C)."""


def robot_output(name: str, version: str = "v0") -> str:
    """The name of a robot output (table or file) on ``version``'s tasks: v0's as it is,
    else with ``_<version>`` before the extension (``robot_abort_runs_v1``)."""
    if version == "v0":
        return name
    stem, dot, ext = name.partition(".")
    return f"{stem}_{version}{dot}{ext}"


def robot_versions(wb: Workbook) -> list[str]:
    """The task versions the robot experiment runs on: v0, and v1 when the profile lists
    ``robot`` in ``v1_figures`` and the v1 Fig. 3 table (whose best task-B configuration it
    runs) is written; without that table nothing is run or written on v1."""
    v1 = ("robot" in wb.profile.v1_figures
          and (wb.paths.data / f"{FIG3_TABLES['v1']}.csv").is_file())
    return ["v0", "v1"] if v1 else ["v0"]


def _fig3_table(wb: Workbook, version: str) -> pd.DataFrame:
    """The Fig. 3 table the robot's configuration is taken from on ``version``."""
    if version not in robot_versions(wb):
        raise ValueError(f"the {wb.profile.name} profile runs no robot experiment on "
                         f"{version} (v1_figures: robot, and data/{FIG3_TABLES['v1']}.csv)")
    return wb.fig3_runs() if version == "v0" else wb.read_table(FIG3_TABLES[version])


def robot_ft_calibration(wb: Workbook, version: str = "v0") -> pd.DataFrame:
    """The force-torque guard's calibration rule recomputed on ``version``'s robot task
    (:func:`pegexplore.envs.calibration.calibrate_ft_guard`), written to
    ``data/robot_ft_calibration.json`` (v1: ``..._v1.json``); raises if the thresholds in
    :mod:`~.envs.geometry` are not the ones it gives. Returns the quantiles, the multiple and
    the thresholds as a table."""
    cal = calibrate_ft_guard(version=version)
    atomic_write_json(wb.paths.data / robot_output("robot_ft_calibration.json", version), cal)
    check_geometry(cal)
    q = f"{cal['quantile']:g} quantile"
    return pd.DataFrame([
        {"reading": "force (N)", "median peak": cal["force_peak_median_n"],
         q: cal["force_peak_quantile_n"], "max": cal["force_peak_max_n"],
         "multiple": cal["multiple"], "threshold": cal["force_threshold_n"]},
        {"reading": "|torque| (N m)", "median peak": cal["torque_peak_median_nm"],
         q: cal["torque_peak_quantile_nm"], "max": cal["torque_peak_max_nm"],
         "multiple": cal["multiple"], "threshold": cal["torque_threshold_nm"]},
    ]).assign(insertions=f"{cal['successes']}/{cal['episodes']}")


def robot_env_kwargs(scale: float = 1.0, version: str = "v0") -> dict[str, float]:
    """The emulated robot's sensor model and guard, explicit in every robot run's config (so
    its hash changes with them): ``version``'s calibrated thresholds
    (:func:`~.envs.geometry.ft_thresholds`) times ``scale`` and the force-torque filter's time
    constant."""
    force, torque = geo.ft_thresholds(version)
    return {"ft_force_threshold": round(force * scale, 6),
            "ft_torque_threshold": round(torque * scale, 6),
            "ft_filter_tau": geo.FT_FILTER_TAU}


def _robot_task(wb: Workbook) -> str:
    """The task whose best configuration the robot runs (Sec. V-C: task B's)."""
    return "B" if "B" in wb.profile.tasks else wb.profile.tasks[0]


def robot_presets(wb: Workbook, version: str = "v0") -> list[str]:
    """The learner presets the robot experiment runs (:func:`~.common.figure_presets`)."""
    return figure_presets(wb, _fig3_table(wb, version), "robot", _robot_task(wb))


def _prefix(version: str) -> str:
    """The robot sweeps' name prefix on ``version`` (``robot``, ``robotv1``)."""
    return "robot" if version == "v0" else f"robot{version}"


def _robot_fields(wb: Workbook, preset: str = LITERAL, version: str = "v0") -> dict[str, Any]:
    point = best_point(_fig3_table(wb, version), _robot_task(wb), "ours", preset)
    extra = {} if version == "v0" else {"env_version": version, **wb.profile.v1_base}
    return {**extra, "task": "robot", "method": "ours", "episodes": wb.profile.robot_episodes,
            "random_episodes": 2, "env_kwargs": robot_env_kwargs(1.0, version), **point,
            "learner_preset": preset}


def robot_spec(wb: Workbook, version: str = "v0") -> SweepSpec:
    """The emulated robot run: ours' best task-B configuration (of ``version``'s Fig. 3
    table) on ``DoublePegRobot-<version>`` with 2 random episodes (Sec. V-C), one seed (the
    first of the profile), with the selected learner when the profile runs it for the robot
    (else the literal one); v1 runs add the profile's ``v1_base``."""
    preset = robot_presets(wb, version)[-1]
    return exploration_spec(wb, f"{_prefix(version)}-emulated{preset_suffix(preset)}",
                            _robot_fields(wb, preset, version), seeds=[wb.profile.seeds[0]])


def robot_abort_specs(wb: Workbook, version: str = "v0") -> list[SweepSpec]:
    """C11's sensitivity to the "manually set threshold" of the force-torque guard (Sec. V-C):
    the emulated robot run over all the profile's seeds, with ``version``'s calibrated abort
    thresholds scaled by each factor of ``robot_abort_scales`` (factor 1 is the calibrated
    guard and shares its config hash with :func:`robot_spec`'s run), per learner preset
    (``-selected`` sweeps). Empty on a version the profile does not run
    (:func:`robot_versions`)."""
    if version not in robot_versions(wb):
        return []
    specs = []
    for preset in robot_presets(wb, version):
        fields = _robot_fields(wb, preset, version)
        specs += [exploration_spec(wb, f"{_prefix(version)}-abort-x{scale:g}"
                                   f"{preset_suffix(preset)}",
                                   {**fields, "env_kwargs": robot_env_kwargs(scale, version)})
                  for scale in wb.profile.robot_abort_scales]
    return specs


def summarise_robot_abort(specs: Sequence[SweepSpec], version: str = "v0"):
    """The abort-sensitivity table's summariser: the exploration rows of ``specs``' runs plus
    each run's first success step, aborted actions, closest approach per episode, run step of
    the learner's first gradient step (``first_update_step``,
    :func:`~pegexplore.exploration.runner.run_first_update_step`; -1: none), abort scale and
    the thresholds (``version``'s calibrated ones) it scaled."""
    base = summarise_runs(specs)
    force, torque = geo.ft_thresholds(version)

    def summarise(paths: list[Path]) -> pd.DataFrame:
        extra = []
        for p in paths:
            ep = pd.read_csv(p / "episodes.csv")
            first = ep["first_success_step"].dropna()
            tr = load_npz(p / "transitions.npz")
            near = closest_approach(tr["raw_state"], tr["episode"])
            extra.append({"hash": run_hash(p),
                          "first_success_step": int(first.iloc[0]) if len(first) else -1,
                          "aborted_actions": int(ep["aborted"].sum()),
                          "closest_mm": " ".join(f"{near[e] * 1e3:.2f}" for e in sorted(near)),
                          "first_update_step": _or_minus_one(run_first_update_step(p))})
        df = base(paths).merge(pd.DataFrame(extra), on="hash")
        scale = (df["sweep"].map(lambda n: split_preset(n)[0])
                 .str.removeprefix(f"{_prefix(version)}-abort-x").astype(float))
        return df.assign(abort_scale=scale,
                         force_threshold_n=(scale * force).round(6),
                         torque_threshold_nm=(scale * torque).round(6))

    return summarise


def _or_minus_one(step: int | None) -> int:
    """A run step for an integer column: -1 for none."""
    return -1 if step is None else int(step)


ROBOT_TABLES = {v: robot_output("robot_abort_runs", v) for v in ("v0", "v1")}
"""The abort-sensitivity table per task version."""


def run_robot_abort(wb: Workbook, version: str = "v0") -> pd.DataFrame:
    """The abort-threshold sensitivity runs summarised into ``data/robot_abort_runs.csv``
    (v1: ``robot_abort_runs_v1.csv``; columns ``abort_scale``, ``force_threshold_n``,
    ``first_success_step`` (-1: none), ``aborted_actions``, ``first_update_step``); empty
    when the profile runs none on ``version``."""
    specs = robot_abort_specs(wb, version)
    if not specs:
        return pd.DataFrame()
    name = ROBOT_TABLES[version]
    # the committed rows of the other preset are reused when their run directories are gone
    return wb.table(name, specs, summarise_robot_abort(specs, version), reuse=[name],
                    relabel=_relabel(specs))


def first_success_steps(runs: pd.DataFrame) -> np.ndarray:
    """Run steps until the first success per run, ``inf`` for runs without one."""
    steps = runs["first_success_step"].to_numpy(np.float64)
    return np.where(steps < 0, np.inf, steps)


def robot_abort_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per abort threshold: successes, share of seeds with both pegs in within 1200 steps
    (C11), median steps to the first success (NaN when most seeds never succeed), the
    share of aborted actions and, where the table records it (``first_update_step``), the
    latest first gradient step over the seeds (NaN if a seed took none); with both learner
    presets in the table, per preset too (column ``learner``, the selected one first)."""
    runs = with_preset(runs)
    presets = table_presets(runs)
    if len(presets) > 1:
        return pd.concat([robot_abort_table(runs[runs.learner_preset == p]).assign(learner=p)
                          for p in presets], ignore_index=True)
    rows = []
    for scale, g in runs.groupby("abort_scale"):
        first = first_success_steps(g)
        med = float(np.median(first))
        rows.append({
            "force threshold (N)": float(g["force_threshold_n"].iloc[0]),
            "torque threshold (N m)": float(g["torque_threshold_nm"].iloc[0])
            if "torque_threshold_nm" in g else round(geo.FT_TORQUE_THRESHOLD * float(scale), 6),
            "seeds": len(g),
            "successful episodes (mean)": float(g["successes"].mean()),
            "s.e.": float(g["successes"].sem()),
            f"share with both pegs in by {ROBOT_STEPS} steps": float(np.mean(first <= ROBOT_STEPS)),
            "median steps to first success": med if math.isfinite(med) else math.nan,
            "aborted actions (share)": float(g["aborted_actions"].sum() / g["steps"].sum()),
            **_first_update_column(g),
        })
    return pd.DataFrame(rows)


def _first_update_column(runs: pd.DataFrame) -> dict[str, float]:
    """``robot_abort_table``'s first-gradient-step column of one threshold's runs: the
    latest over the seeds, NaN if one took none; nothing for a table without the column."""
    if "first_update_step" not in runs or runs["first_update_step"].isna().all():
        return {}
    steps = runs["first_update_step"].to_numpy(np.float64)
    return {"first gradient step (max over seeds)":
            float(steps.max()) if (steps >= 0).all() else math.nan}


def robot_log(wb: Workbook, log_path: str = "",
              version: str = "v0") -> tuple[pd.DataFrame, str]:
    """The log to analyse and its source: a real robot's log at ``log_path`` (a CSV/Parquet
    log, validated, or a ROS bag, imported: :func:`pegexplore.robot_log.bag_import.load_log`),
    or the emulated one on ``version``'s tasks, produced (cached) and written to
    ``data/robot_log_emulated.csv`` (v1: ``robot_log_emulated_v1.csv``)."""
    if log_path:
        df = load_log(log_path)
        src = "/".join(sorted(df["source"].unique())) if "source" in df else "robot"
        return df, src
    out = wb.paths.data / robot_output("robot_log_emulated.csv", version)
    spec = robot_spec(wb, version)
    (cfg,) = expand(spec)
    if out.is_file():
        try:
            cached = load_robot_log(out)
        except RobotLogError:  # another schema (an older version): regenerate it
            cached = pd.DataFrame()
        if "config_hash" in cached and set(cached["config_hash"]) == {cfg.hash()}:
            return cached, "emulated"
    (path,) = wb.run([spec])
    df = from_exploration(path).assign(config_hash=cfg.hash())
    write_robot_log(df, out)
    return load_robot_log(out), "emulated"


def robot_summary(wb: Workbook, log: pd.DataFrame, source: str,
                  version: str = "v0") -> dict[str, Any]:
    """C11 (steps until both pegs are in) and C12 (visits near the holes vs the contour) of a
    robot log, with the abort statistics; written to ``data/robot_log_summary.json`` (the
    emulated log of v1's tasks: ``robot_log_summary_v1.json``, with its ``env_version``)."""
    raw = log[["x_m", "y_m", "theta_rad"]].to_numpy(np.float64)
    explored = (log["phase"] != "random").to_numpy()
    summary = {
        "source": source, "steps": len(log), "episodes": int(log["episode"].nunique()),
        "successful_episodes": int(log.groupby("episode")["success"].any().sum()),
        "steps_to_success": steps_to_success(log),
        "hole_focus": hole_focus(raw[explored]),
        "hole_focus_random_episodes": hole_focus(raw[~explored]),
        "hole_radius_m": HOLE_RADIUS,
        **{f"abort_{k}": v for k, v in abort_summary(log).items()},
    }
    if "config_hash" in log:
        summary["config_hash"] = str(log["config_hash"].iloc[0])
    if source == "emulated":
        summary["learner_preset"] = robot_presets(wb, version)[-1]
        if version != "v0":
            summary["env_version"] = version
    atomic_write_json(wb.paths.data / robot_output("robot_log_summary.json", version), summary)
    return summary
