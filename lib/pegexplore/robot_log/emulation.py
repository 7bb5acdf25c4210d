"""The emulated robot log (Sec. V-C): an exploration run on ``DoublePegRobot-v0`` as the rows
of :mod:`~pegexplore.robot_log.schema` labelled ``source = "emulated"``
(:func:`from_exploration`, ``pegexplore robot-log convert`` and its options), and a short
scripted emulated run with contact and aborts (:func:`scripted_run`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..config import Config, require
from ..io import load_npz
from .schema import LOG_PHASES, RobotLogError, validate_frame

__all__ = ["RobotLogConfig", "first_reset_seed", "from_exploration", "scripted_run"]


_REQUIRED_KEYS = ("episode", "step", "action", "terminated", "phase")
_EXTRA_DEFAULTS: dict[str, Any] = {"contact_force": 0.0, "contact_torque": 0.0,
                                   "ft_force_peak": 0.0, "ft_torque_peak": 0.0,
                                   "aborted": False, "waypoint": -1}
_PHASE_ALIASES = {
    "random-episode": "random", "steering": "steer", "argmax": "waypoint-argmax",
    "waypoint-ucb": "waypoint-argmax", "random-steps": "random-step",
    "ucb-greedy": "greedy", "greedy-ucb": "greedy",
}


def _phase_table(phase_names: Sequence[str] | Mapping[Any, Any] | None) -> dict[int, str]:
    """Phase code -> log phase name, from ``phase_names`` or ``exploration.PHASES``."""
    if phase_names is None:
        try:
            from ..exploration.follower import PHASES
        except ImportError:
            raise RobotLogError("pegexplore.exploration.PHASES is not available; pass "
                                "phase_names (the name of each phase code)") from None
        phase_names = PHASES
    if isinstance(phase_names, Mapping):
        items = [(v, k) if isinstance(k, str) else (k, v) for k, v in phase_names.items()]
    else:
        items = list(enumerate(phase_names))
    table = {}
    for code, name in items:
        norm = str(name).strip().lower().replace("_", "-")
        norm = _PHASE_ALIASES.get(norm, norm)
        if norm not in LOG_PHASES:
            raise RobotLogError(f"phase {name!r} (code {code}) has no robot-log name "
                                f"(valid: {', '.join(LOG_PHASES)}); pass phase_names")
        table[int(code)] = norm
    return table


def from_exploration(
    run: str | Path,
    *,
    phase_names: Sequence[str] | Mapping[Any, Any] | None = None,
    seconds_per_step: float = 1.0,
    fill_missing: bool = False,
    thresholds: tuple[float, float] | None = None,
) -> pd.DataFrame:
    """Robot-log rows (``source = "emulated"``) from an exploration run's ``transitions.npz``.

    :param run: a run directory holding ``transitions.npz`` (DESIGN.md, "Exploration"), or the
        npz file itself. Needs ``episode``, ``step``, ``action``, ``terminated`` (= both pegs in,
        the only terminal state), ``phase`` (int codes) and ``raw_state`` (T, 3) (metres,
        metres, radians: the state reached by the step); ``random_episode`` marks phase
        ``random``.
    :param phase_names: name of each phase code (a sequence indexed by code, or a mapping);
        default ``pegexplore.exploration.PHASES``. Names are mapped onto :data:`LOG_PHASES`.
    :param seconds_per_step: the ``time`` column when the npz has no ``time`` key: the end of
        step i (0-based, over the whole run) is ``(i + 1) * seconds_per_step`` — nominal.
    :param fill_missing: when the optional extras ``contact_force``, ``contact_torque``
        (-> ``force_rest_n``, ``torque_rest_nm``), ``ft_force_peak``, ``ft_torque_peak``
        (-> ``force_peak_n``, ``torque_peak_nm``), ``aborted``, ``waypoint`` are absent (or all
        NaN: a run without the force-torque sensor), fill 0, 0, 0, 0, False, -1 instead of
        failing.
    :param thresholds: the guard's (force N, torque N m), logged as ``force_threshold_n`` and
        ``torque_threshold_nm``; default: a robot run directory's ``env_kwargs`` (the
        geometry's calibrated values of its version where it sets none); none for other runs.
    """
    p = Path(run)
    npz = p / "transitions.npz" if p.is_dir() else p
    where = str(npz)
    if not npz.is_file():
        raise RobotLogError(f"{where}: file not found")
    try:
        data = load_npz(npz)
    except (OSError, ValueError) as e:
        raise RobotLogError(f"{where}: not a readable npz file: {e}") from None
    if thresholds is None and p.is_dir() and (p / "config.json").is_file():
        thresholds = _run_thresholds(p)
    try:
        df = _rows_from_transitions(data, phase_names, seconds_per_step, fill_missing)
        if thresholds is not None:
            df = validate_frame(df.assign(force_threshold_n=float(thresholds[0]),
                                          torque_threshold_nm=float(thresholds[1])))
        return df
    except RobotLogError as e:
        raise RobotLogError(f"{where}: {e}") from None


def _run_thresholds(run: Path) -> tuple[float, float] | None:
    """The abort thresholds a robot run directory's config gave its environment."""
    from ..envs import geometry as geo
    from ..rundir import read_config

    cfg = read_config(run)
    if cfg.get("task") != "robot":
        return None
    kw = cfg.get("env_kwargs") or {}
    force, torque = geo.ft_thresholds(cfg.get("env_version", "v0"))
    return (float(kw.get("ft_force_threshold", force)),
            float(kw.get("ft_torque_threshold", torque)))


def _rows_from_transitions(
    data: Mapping[str, np.ndarray],
    phase_names: Sequence[str] | Mapping[Any, Any] | None,
    seconds_per_step: float,
    fill_missing: bool,
) -> pd.DataFrame:
    missing = [k for k in (*_REQUIRED_KEYS, "raw_state") if k not in data]
    if missing:
        raise RobotLogError(f"missing key(s) {', '.join(missing)} in the exploration run")
    data = {k: v for k, v in data.items()
            if not (k in _EXTRA_DEFAULTS and np.asarray(v).dtype.kind == "f" and len(v)
                    and np.isnan(v).all())}  # e.g. the peak readings of a run without sensor
    absent = [k for k in _EXTRA_DEFAULTS if k not in data]
    if absent and not fill_missing:
        raise RobotLogError(f"missing optional key(s) {', '.join(absent)}; pass "
                            "fill_missing=True to fill forces/torques 0, aborted 0, waypoint -1")
    if not (math.isfinite(seconds_per_step) and seconds_per_step > 0):
        raise RobotLogError(f"seconds_per_step={seconds_per_step!r} must be a positive number")
    n = len(data["episode"])
    for k, v in data.items():
        if len(v) != n:
            raise RobotLogError(f"key {k!r} has {len(v)} entries, 'episode' has {n}")
    for k, width in (("action", 3), ("raw_state", 3)):
        if data[k].ndim != 2 or data[k].shape[1] != width:
            raise RobotLogError(f"key {k!r} has shape {data[k].shape}, expected ({n}, {width})")
    table = _phase_table(phase_names)
    codes = np.asarray(data["phase"]).astype(np.int64)
    unknown = sorted(set(np.unique(codes).tolist()) - set(table))
    if unknown:
        raise RobotLogError(f"phase code(s) {unknown} have no name (known: {sorted(table)})")
    phase = np.array([table[c] for c in codes], dtype=object)
    if "random_episode" in data:
        phase[np.asarray(data["random_episode"], dtype=bool)] = "random"

    def extra(key: str) -> np.ndarray:
        return np.asarray(data[key]) if key in data else np.full(n, _EXTRA_DEFAULTS[key])

    time = (np.asarray(data["time"], np.float64) if "time" in data
            else (np.arange(n, dtype=np.float64) + 1.0) * seconds_per_step)
    raw, act = np.asarray(data["raw_state"], np.float64), np.asarray(data["action"], np.float64)
    df = pd.DataFrame({
        "episode": np.asarray(data["episode"], np.int64),
        "step": np.asarray(data["step"], np.int64),
        "time": time,
        "x_m": raw[:, 0], "y_m": raw[:, 1], "theta_rad": raw[:, 2],
        "ax": act[:, 0], "ay": act[:, 1], "atheta": act[:, 2],
        "force_peak_n": extra("ft_force_peak").astype(np.float64),
        "torque_peak_nm": extra("ft_torque_peak").astype(np.float64),
        "force_rest_n": extra("contact_force").astype(np.float64),
        "torque_rest_nm": extra("contact_torque").astype(np.float64),
        "aborted": extra("aborted").astype(bool),
        "phase": phase,
        "waypoint": extra("waypoint").astype(np.int64),
        "success": np.asarray(data["terminated"], dtype=bool),
        "source": "emulated",
    })
    return validate_frame(df)


def first_reset_seed(seed: int) -> int:
    """The seed of an exploration run's first reset (the Explorer's ``env`` stream); later
    resets continue the environment's own stream."""
    from ..seeding import spawn

    return int(spawn(seed, "env").integers(0, 2**31 - 1))


def scripted_run(root: str | Path, seed: int = 0, random_steps: int = 10,
                 offsets: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0),
                                                                    (0.1, 0.0, 0.2)),
                 episode_steps: int = 25, guard_scale: float = 0.9) -> Path:
    """A short emulated robot run with contact, in an exploration run's layout
    (``root/config.json``, ``root/transitions.npz``; method ``scripted``): one episode of
    ``random_steps`` uniform random actions (phase ``random``), then per offset one episode
    of the scripted contact strategy (:class:`~pegexplore.envs.demo_policies.
    ContactInsertion`, phase ``steer``, its waypoint index) with its hover and descent
    waypoints moved by that offset (scaled units; a moved hover makes the pegs hit the
    object's top face), on ``DoublePegRobot-v0`` with the calibrated guard's thresholds times
    ``guard_scale`` (0.9: the moved descent's pushes abort; the aligned insertion does not)."""
    from ..envs import geometry as geo
    from ..envs import make_env
    from ..envs.demo_policies import ContactInsertion
    from ..exploration.explorer import STEP_KEYS
    from ..exploration.follower import Phase
    from ..io import atomic_savez, atomic_write_json
    from ..seeding import spawn

    kw: dict[str, Any] = {"ft_force_threshold": round(geo.FT_FORCE_THRESHOLD * guard_scale, 6),
          "ft_torque_threshold": round(geo.FT_TORQUE_THRESHOLD * guard_scale, 6),
          "ft_filter_tau": geo.FT_FILTER_TAU}
    cfg = {"task": "robot", "method": "scripted", "seed": seed, "episode_steps": episode_steps,
           "episodes": 1 + len(offsets), "env_kwargs": kw}
    env = make_env("robot", max_episode_steps=episode_steps, **kw)
    rng = spawn(seed, "random-actions")
    rows: dict[str, list[Any]] = {k: [] for k in STEP_KEYS}
    for ep in range(1 + len(offsets)):
        obs, _ = env.reset(seed=first_reset_seed(seed)) if ep == 0 else env.reset()
        script = None
        if ep > 0:
            script = ContactInsertion(env)
            for k in (0, 1):
                script.waypoints[k] = script.waypoints[k] + np.asarray(offsets[ep - 1])
        done, step = False, 0
        while not done and (script is not None or step < random_steps):
            action = (rng.uniform(-1.0, 1.0, 3) if script is None else script(obs))
            action = np.asarray(action, np.float32)
            phase, wp = (Phase.RANDOM_EPISODE, -1) if script is None else (Phase.STEER,
                                                                             script.k)
            s = obs
            obs, reward, term, trunc, info = env.step(action)
            done = term or trunc
            for key, value in (("episode", ep), ("step", step), ("obs", s), ("action", action),
                               ("reward", reward), ("next_obs", obs), ("terminated", term),
                               ("truncated", trunc), ("phase", int(phase)),
                               ("random_episode", script is None), ("waypoint", wp)):
                rows[key].append(value)
            for key in ("raw_state", "contact_force", "contact_torque", "in_contact",
                        "aborted", "ft_force_peak", "ft_torque_peak"):
                rows[key].append(info[key])
            step += 1
    env.close()
    out = Path(root)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "config.json", {"class": "ScriptedRobotRun", "config": cfg})
    atomic_savez(out / "transitions.npz",
                 **{k: np.asarray(v, dtype=STEP_KEYS[k]) for k, v in rows.items()})
    return out


@dataclasses.dataclass(frozen=True)
class RobotLogConfig(Config):
    """Options of ``pegexplore robot-log`` (they matter for ``convert`` only)."""

    seconds_per_step: float = 1.0
    """convert: nominal seconds per env step for the time column when the run records no time."""
    fill_missing: bool = False
    """convert: fill absent force/torque/aborted/waypoint (0, 0, 0, -1) instead of failing."""
    phase_names: tuple[str, ...] = ()
    """convert: name of each phase code (index = code); empty: pegexplore.exploration.PHASES."""

    def check(self) -> None:
        require(self.seconds_per_step > 0, "seconds_per_step", "a positive number",
                self.seconds_per_step)


