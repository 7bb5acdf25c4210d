"""``sweep.*``: throughput of a local sweep with 2 workers against 1 worker.

The same set of short exploration runs (``ours``, task A) is run with one worker (in this
process) and with two loky worker processes (started and warmed up before the clock starts,
as in a long sweep); target: at least 1.8x the throughput with 2 workers on the
2-core machine. Each measurement writes into its own temporary folder, so nothing is skipped.
``concurrency_2`` and ``run_slowdown_2v1`` tell a sweep that does not run two runs at once from
one whose runs slow down because other processes share the cores (the load average is
reported beside them).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from typing import Any

from ..workbook.sweep import SweepConfig, run_sweep
from ..workbook.sweep_spec import parse_sweep


def _warm() -> int:
    import pegexplore.exploration.runner  # noqa: F401  (imports torch, the env, the learner)

    return 0


def run(cfg: Any) -> dict[str, Any]:
    """Run the benchmark; keys come out under ``sweep.`` (``fused_*``: the same sweep with
    ``learner.update_impl="fused"``)."""
    from joblib import Parallel, delayed

    Parallel(n_jobs=2, backend="loky")(delayed(_warm)() for _ in range(2))
    out = _measure_sweep(cfg, "autograd")
    out.update({f"fused_{k}": v for k, v in _measure_sweep(cfg, "fused").items()
                if k not in ("runs", "episodes_per_run", "target_ratio")})
    out["fused_speedup_workers2"] = round(out["workers2_s"] / out["fused_workers2_s"], 3)
    return out


def _measure_sweep(cfg: Any, impl: str) -> dict[str, Any]:
    """The sweep with 1 and with 2 workers, ``learner.update_impl=impl``."""
    # 14 episodes of 100 steps: the learner's 10 memories are all ready after episode 10, so
    # the last episodes include gradient steps, as the bulk of a real run does.
    n_runs, episodes = (4, 11) if cfg.quick else (6, 14)
    spec = parse_sweep({
        "kind": "explore", "seeds": list(range(cfg.seed, cfg.seed + n_runs)),
        "base": {"task": "A", "method": "ours", "episodes": episodes, "random_episodes": 2,
                 "episode_steps": 100, "learner": {"update_impl": impl}},
    }, name="bench")
    seconds, run_seconds = {}, {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory(prefix="pegexplore-bench-sweep-") as root:
            t0 = time.perf_counter()
            res = run_sweep(spec, root, SweepConfig(workers=workers, progress=False),
                            log=lambda _msg: None)
            seconds[workers] = time.perf_counter() - t0
            run_seconds[workers] = sum(res.seconds.values())
            if res.failures:
                raise RuntimeError(f"benchmark sweep run failed: {res.failures[0]['error']}")
    speedup = seconds[1] / seconds[2]
    print(f"[bench] sweep ({impl}): {n_runs} runs of {episodes} episodes: 1 worker "
          f"{seconds[1]:.1f} s, 2 workers {seconds[2]:.1f} s, speed-up {speedup:.2f}x",
          file=sys.stderr, flush=True)
    return {
        "runs": n_runs,
        "episodes_per_run": episodes,
        "workers1_s": round(seconds[1], 2),
        "workers2_s": round(seconds[2], 2),
        "throughput_ratio_2v1": round(speedup, 3),
        "target_ratio": 1.8,
        # runs in flight on average (2 = both workers always busy) and how much longer one
        # run took with 2 workers than alone (1 = no contention for the cores)
        "concurrency_2": round(run_seconds[2] / seconds[2], 3),
        "run_slowdown_2v1": round(run_seconds[2] / run_seconds[1], 3),
        "load_average_1min": round(os.getloadavg()[0], 2),
    }
