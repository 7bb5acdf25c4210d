"""``numerics.*``: what portable numerics costs (:mod:`pegexplore.numerics`).

One ``ours`` run on task A (``numerics_episodes`` episodes, default 100, the literal learner)
in each mode, each in its own fresh process (the mode is fixed when numpy and torch load), one
after the other on this machine. ``<mode>_total_s`` is the run's wall time, ``<mode>_cpu_s``
its process CPU time (on a shared machine closer to what the run costs alone);
``portable_cost_cpu`` / ``portable_cost_total`` are portable / native. The rule for the
default mode: portable when it costs at most 25% (``portable_cost_cpu <= 1.25``).
``<mode>_successes`` and ``<mode>_capability`` show that the two modes computed differently
(or not, on a machine whose own paths are the baseline ones).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import Any

from ..numerics import PORTABLE_ENV

MODES = ("native", "portable")
"""Measured in this order."""

_CHILD = """
import json, sys, time
from pegexplore import numerics
from pegexplore.exploration.config import ExplorationConfig
from pegexplore.exploration.runner import run_exploration
from pegexplore.learner.config import LearnerConfig
import torch
episodes, seed = int(sys.argv[1]), int(sys.argv[2])
warm = ExplorationConfig(task="A", method="ours", seed=seed, episodes=2, random_episodes=1,
                         episode_steps=30, planner_max_evals=10, learner_preset="literal")
run_exploration(warm)  # lazy imports and first calls, outside the clock
cfg = ExplorationConfig(task="A", method="ours", seed=seed, episodes=episodes,
                        random_episodes=min(10, episodes - 1), learner_preset="literal")
t0, c0 = time.perf_counter(), time.process_time()
res = run_exploration(cfg)
print(json.dumps({"total_s": round(time.perf_counter() - t0, 2),
                  "cpu_s": round(time.process_time() - c0, 2),
                  "successes": res.successes, "steps": len(res.transitions["episode"]),
                  "capability": torch.backends.cpu.get_cpu_capability(),
                  "mode": numerics.mode()}))
"""


def _measure_mode(mode: str, episodes: int, seed: int) -> dict[str, Any]:
    env = {k: v for k, v in os.environ.items() if k not in PORTABLE_ENV}
    env["PEGEXPLORE_NUMERICS"] = mode
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(episodes), str(seed)], env=env,
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"the {mode} run failed: {proc.stderr.strip().splitlines()[-1:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run(cfg: Any) -> dict[str, Any]:
    """Both modes' runs; keys come out under ``numerics.``."""
    episodes = cfg.numerics_episodes
    out: dict[str, Any] = {"episodes": episodes}
    for mode in MODES:
        res = _measure_mode(mode, episodes, cfg.seed)
        print(f"[bench] numerics ({mode}): {res['total_s']:.1f} s (cpu {res['cpu_s']:.1f} s), "
              f"{res['successes']} successes, ATen {res['capability']}", file=sys.stderr,
              flush=True)
        out.update({f"{mode}_{k}": v for k, v in res.items() if k != "mode"})
    for k in ("total_s", "cpu_s"):
        out[f"portable_cost_{k[:-2]}"] = round(out[f"portable_{k}"]
                                               / max(out[f"native_{k}"], 1e-9), 3)
    out["load_average_1min"] = round(os.getloadavg()[0], 2)
    out["target_portable_cost"] = 1.25
    return out
