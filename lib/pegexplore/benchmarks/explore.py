"""``explore.*``: one exploration run of ``ours`` on task A, with its time breakdown.

Target: 100 episodes of 200 steps on one core in at most 120 s (aim 60 s), planning
at most 15% of the run. ``quick`` runs 15 episodes (10 of them random) and extrapolates.
``cpu_s`` is the process's CPU time: on a shared machine it stays close to what the run would
take alone while the wall times grow with the load. The first run in a process also pays for
imports torch makes lazily (``other_s``): a short warm-up run of each path comes first.

Both paths: the per-run autograd update (``ours_A_*``) and the fused one
(``learner.update_impl="fused"``, ``fused_ours_A_*``), run one after the other in this
process with the same seed; ``fused_speedup_*`` are the ratios (autograd / fused) of the
totals, the CPU times and each part. Target: ``fused_speedup_cpu >= 3``.

Then the same run on the calibrated v1 task (``env_version="v1"``, fused, ``v1_fused_ours_A_*``)
in the same process: ``v1_cost_ratio_*`` = v1 / v0 (fused) of the CPU time, of the steps (v1's
episodes end early less often) and of the CPU time per step: what a v1 run costs against a
v0 one (docs/calibration.md).
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any, Literal

from ..exploration.config import ExplorationConfig
from ..exploration.explorer import TIMERS
from ..exploration.runner import run_exploration
from ..learner.config import LearnerConfig

IMPLS: dict[str, Literal["autograd", "fused"]] = {"": "autograd", "fused_": "fused"}
"""Key prefix -> ``learner.update_impl``: the per-run (autograd) path and the fused one
(:mod:`pegexplore.learner.fused`), measured one after the other in this process."""
V1_PREFIX = "v1_fused_"
"""Key prefix of the fused run on the v1 task."""


def run(cfg: Any) -> dict[str, Any]:
    """Run the benchmark; keys come out under ``explore.``: ``ours_A_*`` for the autograd
    path, ``fused_ours_A_*`` for the fused path, ``fused_speedup_*`` = autograd / fused."""
    episodes = 15 if cfg.quick else 100
    warm: list[tuple[Literal["autograd", "fused"], Literal["v0", "v1"]]] = [
        *((i, "v0") for i in IMPLS.values()), ("fused", "v1")]
    for impl, version in warm:
        run_exploration(ExplorationConfig(  # lazy imports and first-call costs, unclocked
            task="A", method="ours", seed=cfg.seed, episodes=2, random_episodes=1,
            episode_steps=30, planner_max_evals=10, learner=LearnerConfig(update_impl=impl),
            learner_preset="literal", env_version=version))
    out: dict[str, Any] = {}
    for prefix, impl in IMPLS.items():
        out.update({prefix + k: v for k, v in _one(cfg.seed, episodes, impl).items()})
    out.update({V1_PREFIX + k: v for k, v in _one(cfg.seed, episodes, "fused", "v1").items()})
    v0, v1 = (out[f"{p}ours_A_cpu_s"] for p in ("fused_", V1_PREFIX))
    steps0, steps1 = (out[f"{p}ours_A_steps"] for p in ("fused_", V1_PREFIX))
    out["v1_cost_ratio_cpu"] = round(v1 / max(v0, 1e-9), 2)
    out["v1_cost_ratio_steps"] = round(steps1 / max(steps0, 1), 2)
    out["v1_cost_ratio_cpu_per_step"] = round((v1 / max(steps1, 1)) / max(v0 / max(steps0, 1),
                                                                         1e-12), 2)
    for k in ("total_s", "cpu_s", *(f"{k}" for k in TIMERS)):
        out[f"fused_speedup_{k[:-2]}"] = round(out[f"ours_A_{k}"]
                                               / max(out[f"fused_ours_A_{k}"], 1e-9), 2)
    out["target_total_s"] = 120.0
    out["target_plan_fraction"] = 0.15
    out["target_speedup_cpu"] = 3.0
    return out


def _one(seed: int, episodes: int, impl: Literal["autograd", "fused"],
         version: Literal["v0", "v1"] = "v0") -> dict[str, Any]:
    """One ``ours`` run on task A (simulator ``version``) with ``learner.update_impl=impl``."""
    ecfg = ExplorationConfig(task="A", method="ours", seed=seed, episodes=episodes,
                             learner=LearnerConfig(update_impl=impl), learner_preset="literal",
                             env_version=version)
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
        "ours_A_load_average_1min": round(os.getloadavg()[0], 2),
    }
    if episodes != 100:  # the random episodes are cheaper: extrapolate the planned ones
        per_planned = (total - _random_seconds(res)) / max(1, len(planned))
        out["ours_A_100ep_estimate_s"] = round(_random_seconds(res) + 90 * per_planned, 1)
    print(f"[bench] explore ({impl}, {version}): "
          + ", ".join(f"{k[:-2]} {v:.1f} s" for k, v in parts.items())
          + f", total {total:.1f} s (cpu {cpu:.1f} s) for {episodes} episodes ({steps} steps)",
          file=sys.stderr, flush=True)
    return out


def _random_seconds(res: Any) -> float:
    return sum(float(t["total_s"]) for t, r in zip(res.timings, res.episodes, strict=True)
               if r["random_episode"])
