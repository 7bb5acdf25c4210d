"""Profile of seeds in lockstep: per-run cost of one gradient step and one action
selection for K stacked runs (:class:`pegexplore.learner.lockstep.StackedLearners`) against K
separate fused learners, at the figures' settings (``ours``'s selected learner, Sec. IV:
hidden 32, 10 heads, batch 2 per head, 100 sampled actions, fused update, neg_softplus,
tau 0.01).

Run: ``python -m pegexplore.benchmarks.lockstep_profile [repeats] [episodes]``. One thread;
both forms measured side by side in this process, interleaved, as process CPU time (the
machine's load matters less than for wall time); the best of two rounds is kept. Also:

- ``floor``: the part of a stacked step that does not shrink with K: the targets' grid
  (every head x every next state of every head's batch x 100 candidates, 20,000 head-rows
  per run), and within it the matmuls alone (the rest are its element-wise passes);
- ``whole_run``: one short ``ours`` run on task A per path (autograd, fused), its parts, and
  the lockstep estimate per K (its update and act parts scaled by the measured ratios; plan,
  simulation and health unchanged: Powell's line searches are sequential per run).

Prints one JSON object.

Measured (2-core machine under a background sweep, load 1.3-3.6; two runs of this script,
``150 20`` and ``150 0``; ms of process CPU per run):

====  =============  ============  ======  ==========  =========  =====  =====
K     update sep     update stk    ratio   act sep     act stk    ratio  grid
====  =============  ============  ======  ==========  =========  =====  =====
1     2.87-2.89      5.19-5.33     0.55    0.45-0.47   0.72-0.80  0.6    1.33-1.42
2     2.93-2.94      2.78-2.82     1.05    0.49        0.42-0.43  1.13   1.37-1.44
4     3.02-3.17      2.48-2.90     1.1-1.2 0.48-0.50   0.34       1.43   1.29-1.40
8     3.18-3.20      2.55-2.90     1.1-1.25 0.45-0.47  0.30-0.31  1.5    1.35-1.40
====  =============  ============  ======  ==========  =========  =====  =====

(K = 1 stacks a ghost run, hence twice the cost.) The targets' grid costs 1.3-1.4 ms per run
per update whatever K (about 0.65 ms of it matmuls at ~150 GFLOP/s, 0.7 ms the add and leaky
ReLU passes over 640k floats per run): it is bound by arithmetic and memory passes, not by
per-op overhead, so stacking cannot shrink it. Even if every other op of the update and of
``act`` were free, a 100-episode ``ours`` run would keep about 25 s of grid, 11 s of planning
(Powell per run), 4 s of simulation and 1-2 s of health probes: at best about 2.2x the
autograd per-run path's 91.5 s, short of the 3x target; the measured ratios give about
1.2-1.3x (``whole_run_*``; 20-episode runs: autograd 11.05, fused 10.36 core-s, K = 8
lockstep estimate 8.54 core-s). The stacked Adam (per-element factor vectors over a flat
vector that leaves the L2 cache at K = 8) costs 0.5-0.65 ms per run against 0.13 ms per run
separately: fixable, but worth at most another ~0.5 ms per update.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import torch

from ..exploration.explorer import TIMERS
from ..learner.config import LearnerConfig
from ..learner.fused_ops import augmented_transposed, work_buffers
from ..learner.lockstep import StackedLearners
from ..learner.presets import resolve_preset
from .nets import STATE_DIM, filled_learner


def figures_config() -> LearnerConfig:
    """``ours``'s learner at the figures' settings (the ``selected`` preset)."""
    return resolve_preset("ours", LearnerConfig(), "selected")[0]


def cpu_seconds(fn: Callable[[], Any], repeats: int) -> float:
    """Process CPU seconds per call of ``fn`` (after one warm-up call)."""
    fn()
    c0 = time.process_time()
    for _ in range(repeats):
        fn()
    return (time.process_time() - c0) / repeats


def measure_k(cfg: LearnerConfig, k: int, repeats: int) -> dict[str, float]:
    """Per-run ms of one update and one act for K separate learners and K stacked ones."""
    sep = [filled_learner(cfg, s, 50) for s in range(k)]
    stk = StackedLearners([filled_learner(cfg, s, 50) for s in range(k)])
    active = np.ones(k, bool)
    states = np.random.default_rng(k).uniform(-1, 1, (k, STATE_DIM)).astype(np.float32)
    calls: dict[str, Callable[[], Any]] = {
        "sep_update": lambda: [ln.update() for ln in sep],
        "stk_update": lambda: stk.update(active),
        "sep_act": lambda: [ln.act(states[r]) for r, ln in enumerate(sep)],
        "stk_act": lambda: stk.act(states, active),
    }
    best = dict.fromkeys(calls, np.inf)
    for _ in range(2):  # interleaved twice: the load drifts
        for key, fn in calls.items():
            best[key] = min(best[key], cpu_seconds(fn, repeats) / k)
    out = {f"{key}_ms_per_run": round(1000 * v, 3) for key, v in best.items()}
    out["update_speedup"] = round(best["sep_update"] / best["stk_update"], 2)
    out["act_speedup"] = round(best["sep_act"] / best["stk_act"], 2)
    return out


def floor(cfg: LearnerConfig, k: int, repeats: int) -> dict[str, float]:
    """Per stacked run, ms of the stacked targets' grid at K runs and of its matmuls alone
    (a lone run is stacked with an idle ghost, :data:`pegexplore.learner.lockstep.MIN_STACK`)."""
    stk = StackedLearners([filled_learner(cfg, s, 50) for s in range(k)])
    k = stk.k
    h, m = cfg.n_heads, cfg.n_samples
    rows = h * cfg.batch_size
    g = torch.Generator().manual_seed(0)
    fs = torch.randn(k, rows, cfg.hidden, generator=g)
    pa = torch.randn(k * h, cfg.hidden, m, generator=g)
    grid = cpu_seconds(lambda: stk.grid(stk.target, fs, pa), repeats) / k
    weights = augmented_transposed(stk.target.layers["head"][1:])
    x, y1 = work_buffers(2, cfg.hidden, rows * m)
    out = torch.empty(2, 1, rows * m)

    def matmuls() -> None:  # the grid loop's bmm calls only, chunks of 2 heads
        for i in range(0, k * h, 2):
            for w in weights[:-1]:
                torch.bmm(w[i:i + 2], y1, out=x)
            torch.bmm(weights[-1][i:i + 2], y1, out=out)

    mm = cpu_seconds(matmuls, repeats) / k
    return {"grid_ms_per_run": round(1000 * grid, 3), "grid_matmul_ms_per_run":
            round(1000 * mm, 3), "grid_elementwise_ms_per_run": round(1000 * (grid - mm), 3)}


def whole_run(episodes: int, impl: Literal["autograd", "fused"]) -> dict[str, float]:
    """Core-seconds and parts of one ``ours`` run on task A with ``impl`` (literal learner
    otherwise, as ``explore.*`` of ``make bench``), ``episodes`` episodes (10 random)."""
    from ..exploration.config import ExplorationConfig
    from ..exploration.runner import run_exploration

    cfg = ExplorationConfig(task="A", method="ours", seed=0, episodes=episodes,
                            learner=LearnerConfig(update_impl=impl), learner_preset="literal")
    c0 = time.process_time()
    res = run_exploration(cfg)
    out = {k: round(sum(float(t[k]) for t in res.timings), 2) for k in TIMERS}
    out["cpu_s"] = round(time.process_time() - c0, 2)
    out["steps"] = sum(int(r["length"]) for r in res.episodes)
    return out


def profile(ks: tuple[int, ...] = (1, 2, 4, 8), repeats: int = 200,
            episodes: int = 20) -> dict[str, Any]:
    """Everything in the module docstring, as one dict."""
    torch.set_num_threads(1)
    cfg = figures_config()
    out: dict[str, Any] = {"learner": cfg.to_dict()}
    for k in ks:
        out[f"K{k}"] = {**measure_k(cfg, k, repeats), **floor(cfg, k, max(1, repeats // 2))}
        print(f"[lockstep] K={k}: {out[f'K{k}']}", file=sys.stderr, flush=True)
    if episodes:
        whole_run(2, "fused")  # lazy imports outside the clock
        runs = {impl: whole_run(episodes, impl) for impl in ("autograd", "fused")}
        out["whole_run"] = runs
        fused = runs["fused"]
        for k in ks:
            r = out[f"K{k}"]
            est = (fused["cpu_s"] - fused["update_s"] - fused["act_s"]
                   + fused["update_s"] / r["update_speedup"] + fused["act_s"] / r["act_speedup"])
            out[f"K{k}"]["whole_run_estimate_cpu_s"] = round(est, 2)
            out[f"K{k}"]["whole_run_vs_autograd"] = round(runs["autograd"]["cpu_s"] / est, 2)
            out[f"K{k}"]["whole_run_vs_fused"] = round(fused["cpu_s"] / est, 2)
        print(f"[lockstep] whole runs ({episodes} episodes): {runs}", file=sys.stderr)
    return out


def main(args: list[str]) -> int:
    """``[repeats] [episodes]``: both positive integers (200 and 20 by default)."""
    try:
        vals = [int(a) for a in args]
        if len(vals) > 2 or any(v < 1 for v in vals):
            raise ValueError
    except ValueError:
        print(f"error: expected [repeats] [episodes], positive integers; got {' '.join(args)!r}",
              file=sys.stderr)
        return 2
    print(json.dumps(profile(repeats=vals[0] if vals else 200,
                             episodes=vals[1] if len(vals) > 1 else 20), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
