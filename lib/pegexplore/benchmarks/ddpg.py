"""``ddpg.*``: our DDPG against stable-baselines3's on a standard task (``make bench-ddpg``).

Both learn Pendulum-v1 over the same seeds, side by side in this process (our run and the
reference's alternate per seed, so load drifts hit both), with the same network sizes (two
hidden layers of 64), the same noise (normal_0.1, SB3's ``NormalActionNoise``), the same
update ratio (rollouts of 100 env steps, then 50 gradient steps of batch 64, tau 0.01 soft
updates), gamma 0.99, a replay of 1e6. Everything else is each implementation's own: ours keeps
the openai-baselines defaults of Fig. 5 (layer norm, observation normalisation, critic L2,
actor/critic learning rates 1e-4/1e-3, no warm-up); SB3 keeps its DDPG's (one learning rate
1e-3, 100 uniform warm-up steps, no normalisation). Both are evaluated by the same
:class:`~pegexplore.ddpg.evaluation.Evaluator` (deterministic policy, the same initial states
per seed), outside the timed training time.

Targets: our final return within the seeds' spread (one std) of the reference's;
our training time per env step at most the reference's. A third line runs ours with
critic_l2_reg = 0 (else the defaults): the baselines critic L2 is the default that decides
whether a Pendulum seed swings up. Final return = mean of the last 3 evaluations (10 episodes
each). Also writes the learning curves to ``figures/bench_ddpg.png``. ``quick``: 2 seeds,
3000 steps (a smoke run).
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np

ENV = "Pendulum-v1"
NOISE = "normal_0.1"
HIDDEN = [64, 64]


def _ours(seed: int, steps: int, eval_every: int, eval_episodes: int,
          **fields: Any) -> dict[str, Any]:
    from ..ddpg import DDPGConfig, train_ddpg

    cfg = DDPGConfig(env=ENV, noise=NOISE, seed=seed, total_steps=steps, hidden=HIDDEN,
                     eval_every=eval_every, eval_episodes=eval_episodes, **fields)
    res = train_ddpg(cfg, progress=False)
    return {"steps": [r["env_steps"] for r in res.eval_rows],
            "returns": [r["mean_return"] for r in res.eval_rows],
            "train_s": res.train_seconds, "env_steps": res.env_steps}


def _ours_no_l2(seed: int, steps: int, eval_every: int, eval_episodes: int) -> dict[str, Any]:
    return _ours(seed, steps, eval_every, eval_episodes, critic_l2_reg=0.0)


def _reference(seed: int, steps: int, eval_every: int, eval_episodes: int) -> dict[str, Any]:
    import gymnasium as gym
    import torch
    from stable_baselines3 import DDPG
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    from ..ddpg.evaluation import Evaluator
    from ..envs import space_dims

    torch.set_num_threads(1)
    env = gym.make(ENV)
    n_act = space_dims(env)[1]
    std = float(NOISE.split("_")[1])
    model = DDPG("MlpPolicy", env, buffer_size=1_000_000, batch_size=64, tau=0.01, gamma=0.99,
                 train_freq=(100, "step"), gradient_steps=50,
                 action_noise=NormalActionNoise(np.zeros(n_act), std * np.ones(n_act)),
                 policy_kwargs={"net_arch": list(HIDDEN)}, seed=seed, device="cpu")
    evaluator = Evaluator(ENV, seed, eval_episodes, 0.5)
    curve: dict[str, list] = {"steps": [], "returns": []}

    def policy(obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(obs, deterministic=True)
        return model.policy.scale_action(action)

    def record(t: int) -> None:
        curve["steps"].append(t)
        curve["returns"].append(evaluator(policy)["mean_return"])

    class EvalEvery(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.episodes = 0

        def _on_step(self) -> bool:
            self.episodes += int(np.sum(self.locals["dones"]))
            if self.locals["dones"].any() and self.episodes % eval_every == 0:
                record(self.num_timesteps)
            return True

    record(0)
    t0 = time.perf_counter()
    model.learn(steps, callback=EvalEvery())
    wall = time.perf_counter() - t0
    evaluator.close()
    return {**curve, "train_s": wall - evaluator.seconds, "env_steps": steps}


def _final(run: dict[str, Any], last: int) -> float:
    return float(np.mean(run["returns"][-last:]))


VARIANTS = {"ours": _ours, "ours_no_l2": _ours_no_l2, "ref": _reference}
"""Our DDPG with the baselines defaults, the same with critic_l2_reg = 0 (the one default
that makes a Pendulum seed fail), and stable-baselines3's DDPG."""

LABELS = {"ours": "ours (baselines defaults)", "ours_no_l2": "ours, critic_l2_reg = 0",
          "ref": "stable-baselines3 2.9.2"}


def run(cfg: Any) -> dict[str, Any]:
    """Run the comparison; keys come out under ``ddpg.``."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)  # both implementations run with the same float settings
    seeds = [cfg.seed + i for i in range(2 if cfg.quick else 5)]
    steps = 3000 if cfg.quick else 20_000
    eval_every, eval_episodes, last = 5, (2 if cfg.quick else 10), 3
    runs: dict[str, list[dict[str, Any]]] = {k: [] for k in VARIANTS}
    names = list(VARIANTS)
    try:
        for fn in VARIANTS.values():  # warm-up (imports, first-call costs), untimed
            fn(seeds[0], 300, 10, 1)
        for i, seed in enumerate(seeds):
            for name in names[i % len(names):] + names[:i % len(names)]:  # rotate the order
                runs[name].append(VARIANTS[name](seed, steps, eval_every, eval_episodes))
            print(f"[bench] ddpg seed {seed}: " + ", ".join(
                f"{k} {_final(r[-1], last):.1f} ({1e3 * r[-1]['train_s'] / steps:.3f} ms/step)"
                for k, r in runs.items()), file=sys.stderr, flush=True)
    finally:
        torch.set_num_threads(threads)
    out: dict[str, Any] = {"env": ENV, "noise": NOISE, "seeds": len(seeds),
                           "env_steps_per_run": steps, "final_evals_averaged": last,
                           "eval_episodes": eval_episodes}
    final = {k: np.array([_final(r, last) for r in v]) for k, v in runs.items()}
    ms = {k: np.array([1e3 * r["train_s"] / r["env_steps"] for r in v]) for k, v in runs.items()}
    for k in VARIANTS:
        out[f"{k}_final_return_mean"] = round(float(final[k].mean()), 2)
        out[f"{k}_final_return_std"] = round(float(final[k].std(ddof=1)), 2)
        out[f"{k}_final_returns"] = [round(float(v), 1) for v in final[k]]
        out[f"{k}_ms_per_env_step"] = round(float(ms[k].mean()), 4)
    for k in ("ours", "ours_no_l2"):
        out[f"{k}_return_within_ref_spread"] = bool(
            abs(final[k].mean() - final["ref"].mean()) <= final["ref"].std(ddof=1))
        out[f"{k}_time_ratio_over_ref"] = round(float(ms[k].sum() / ms["ref"].sum()), 3)
        out[f"{k}_time_target_met"] = bool(ms[k].sum() <= ms["ref"].sum())
    out["figure"] = _plot(runs, seeds)
    return out


def _plot(runs: dict[str, list[dict]], seeds: list[int]) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..paths import ROOT
    from ..plotting import plot_mean_sem, rc_context, savefig_atomic

    colors = {"ours": "#0072B2", "ours_no_l2": "#56B4E9", "ref": "#D55E00"}
    with rc_context():
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for k, v in runs.items():
            n = min(len(r["returns"]) for r in v)
            plot_mean_sem(ax, np.array(v[0]["steps"][:n]),
                          np.array([r["returns"][:n] for r in v]), label=LABELS[k],
                          color=colors[k])
        ax.set_xlabel("env steps")
        ax.set_ylabel("mean evaluation return")
        ax.set_title(f"DDPG on {ENV}, {NOISE}, {len(seeds)} seeds (mean ± s.e.)")
        ax.legend(loc="lower right")
        fig.tight_layout()
        stem = ROOT / "figures" / "bench_ddpg"
        savefig_atomic(fig, stem, formats=("png",))
        plt.close(fig)
    return str(stem.with_suffix(".png").relative_to(ROOT))
