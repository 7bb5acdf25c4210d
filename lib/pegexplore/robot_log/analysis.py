"""Analysis of a robot log (Sec. V-C, claim C11): steps to the first success, per-episode
table, the force-torque guard's aborts; the C12 measure and the visitation histogram live in
:mod:`pegexplore.visits`."""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["abort_summary", "episode_table", "steps_to_success", "summary_line"]


def steps_to_success(df: pd.DataFrame) -> int | None:
    """Environment steps (rows, counted over all episodes, aborted actions included) up to and
    including the first step after which both pegs are in; ``None`` if that never happens.

    Claim C11 (Sec. V-C): "both tangling pegs are inserted after less than 1200 steps".
    """
    hits = np.flatnonzero(df["success"].to_numpy(dtype=bool))
    return int(hits[0]) + 1 if hits.size else None


def episode_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per episode: steps, aborts, success, the largest peak force reading (N) and peak |torque|
    reading (N m) of its steps."""
    g = df.groupby("episode", sort=True)
    return pd.DataFrame({
        "steps": g.size(),
        "aborts": g["aborted"].sum().astype(np.int64),
        "success": g["success"].any(),
        "max_force_peak_n": g["force_peak_n"].max(),
        "max_torque_peak_nm": g["torque_peak_nm"].max(),
    }).reset_index()


def abort_summary(df: pd.DataFrame) -> dict[str, float | int]:
    """How often the force-torque guard aborted an action (Sec. V-C) and the readings involved.

    Keys: ``steps``, ``aborts``, ``abort_rate`` (aborts per step), ``episodes``,
    ``episodes_with_abort``; over all steps ``max_force_peak_n``, ``max_torque_peak_nm`` (the
    largest peak readings) and ``max_force_rest_n``; over the aborted steps
    ``median_force_peak_at_abort_n``, ``median_torque_peak_at_abort_nm`` and
    ``median_force_rest_at_abort_n`` (``nan`` without aborts); with the thresholds logged,
    ``force_threshold_n``, ``torque_threshold_nm`` and ``aborts_over_threshold`` (the share
    of aborted steps whose peak reading exceeds a threshold: 1 for a consistent log).
    """
    aborted = df["aborted"].to_numpy(dtype=bool)
    per_ep = df.groupby("episode")["aborted"].any()
    nan = float("nan")
    peak, tpeak = df["force_peak_n"].to_numpy(), df["torque_peak_nm"].to_numpy()
    rest = df["force_rest_n"].to_numpy()

    def largest(v: np.ndarray) -> float:
        return float(v.max()) if len(v) else nan

    def median_at_abort(v: np.ndarray) -> float:
        return float(np.median(v[aborted])) if aborted.any() else nan

    out: dict[str, float | int] = {
        "steps": len(df),
        "aborts": int(aborted.sum()),
        "abort_rate": float(aborted.mean()) if len(df) else nan,
        "episodes": int(per_ep.size),
        "episodes_with_abort": int(per_ep.sum()),
        "max_force_peak_n": largest(peak),
        "max_torque_peak_nm": largest(tpeak),
        "max_force_rest_n": largest(rest),
        "median_force_peak_at_abort_n": median_at_abort(peak),
        "median_torque_peak_at_abort_nm": median_at_abort(tpeak),
        "median_force_rest_at_abort_n": median_at_abort(rest),
    }
    if "force_threshold_n" in df and "torque_threshold_nm" in df:
        f_max, t_max = df["force_threshold_n"].to_numpy(), df["torque_threshold_nm"].to_numpy()
        over = (peak > f_max) | (tpeak > t_max)
        out["force_threshold_n"] = float(f_max[0]) if len(df) else nan
        out["torque_threshold_nm"] = float(t_max[0]) if len(df) else nan
        out["aborts_over_threshold"] = float(over[aborted].mean()) if aborted.any() else nan
    return out


def summary_line(df: pd.DataFrame) -> str:
    """One line: rows, episodes, successful episodes, steps to the first success, aborts,
    source."""
    first = steps_to_success(df)
    src = ("unlabelled" if "source" not in df.columns
           else "/".join(sorted(df["source"].unique())))
    return (f"{len(df)} rows, {df['episode'].nunique()} episodes, "
            f"{int(df.groupby('episode')['success'].any().sum())} successes "
            f"({f'first after {first} steps' if first is not None else 'none'}), "
            f"{int(df['aborted'].sum())} aborts, source {src}")

