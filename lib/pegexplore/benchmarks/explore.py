"""``explore.*``: one exploration run of ``ours`` on task A, with its time breakdown.

Target (issue 4): 100 episodes of 200 steps on one core in at most 120 s (aim 60 s), planning
at most 15% of the run. ``quick`` runs 15 episodes (10 of them random) and extrapolates.
``cpu_s`` is the process's CPU time: on a shared machine it stays close to what the run would
take alone while the wall times grow with the load. The first run in a process also pays for
imports torch makes lazily (``other_s``).
"""

from __future__ import annotations

import sys
import time
from typing import Any

from ..exploration import TIMERS
from ..runner import ExplorationConfig, run_exploration


def run(cfg: Any) -> dict[str, Any]:
    """Run the benchmark; keys come out under ``explore.``."""
    episodes = 15 if cfg.quick else 100
    ecfg = ExplorationConfig(task="A", method="ours", seed=cfg.seed, episodes=episodes)
    t0, c0 = time.perf_counter(), time.process_time()
    res = run_exploration(ecfg)  # one torch thread
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    parts = {k: sum(float(t[k]) for t in res.timings) for k in TIMERS}
    steps = sum(int(r["length"]) for r in res.episodes)
    planned = [r for r in res.episodes if not r["random_episode"]]
    out: dict[str, Any] = {
        "ours_A_episodes": episodes,
        "ours_A_steps": steps,
        "ours_A_total_s": round(total, 2),
        "ours_A_cpu_s": round(cpu, 2),
        **{f"ours_A_{k}": round(v, 2) for k, v in parts.items()},
        "ours_A_other_s": round(total - sum(parts.values()), 2),
        "ours_A_plan_fraction": round(parts["plan_s"] / total, 4),
        "ours_A_ms_per_step": round(1000 * total / steps, 3),
        "ours_A_ms_per_plan": round(1000 * parts["plan_s"] / max(1, len(planned)), 2),
        "ours_A_successes": res.successes,
        "target_total_s": 120.0,
        "target_plan_fraction": 0.15,
    }
    if episodes != 100:  # the random episodes are cheaper: extrapolate the planned ones
        per_planned = (total - _random_seconds(res)) / max(1, len(planned))
        out["ours_A_100ep_estimate_s"] = round(_random_seconds(res) + 90 * per_planned, 1)
    print("[bench] explore: " + ", ".join(f"{k[:-2]} {v:.1f} s" for k, v in parts.items())
          + f", total {total:.1f} s for {episodes} episodes ({steps} steps)",
          file=sys.stderr, flush=True)
    return out


def _random_seconds(res: Any) -> float:
    return sum(float(t["total_s"]) for t, r in zip(res.timings, res.episodes, strict=True)
               if r["random_episode"])
