"""The DDPG training loop (openai/baselines ``ddpg.py`` ``learn``; paper Sec. V-D, Fig. 5).

Repeat until ``total_steps`` env steps: a rollout of ``train_freq`` (100) env steps with the
exploring policy, storing every transition and updating the observation statistics; then
``gradient_steps`` (50) gradient steps, each followed by the soft target update. At the end of
each training episode: reset the noise (OU back to 0, parameter noise re-perturbed), append the
next exploration episodes to the replay memory (DDPG from exploration data), and every
``eval_every`` episodes evaluate the deterministic policy (:mod:`.evaluation`).

Output (``out/ddpg-<hash>/``, each file atomic, ``complete.json`` last): ``config.json``,
``eval.csv`` (one row per evaluation), ``episodes.csv`` (one row per training episode).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..config import ConfigError
from ..envs import space_dims
from ..io import atomic_write_csv
from ..rundir import is_complete, mark_complete, prepare, run_dir
from ..seeding import spawn
from .agent import DDPGAgent
from .config import DDPGConfig
from .demos import DemoFeeder, load_demos
from .evaluation import ActionScaler, Evaluator, SuccessSignal, action_box, make_checked_env
from .replay import ReplayMemory

__all__ = ["EPISODE_COLUMNS", "EVAL_COLUMNS", "RUN_KIND", "TrainResult", "run_in", "train_ddpg"]

RUN_KIND = "ddpg"
"""Run directories are ``ROOT/ddpg-<config hash>``."""

EVAL_COLUMNS = ["episode", "env_steps", "mean_return", "std_return", "mean_length",
                "success_rate", "success", "train_return", "demo_episodes", "param_noise_std"]
"""Columns of ``eval.csv``: training episodes done, env steps done, the evaluation's summary
(:meth:`~.evaluation.EvalResult.row`), the last training episode's return, exploration
episodes injected so far, the current parameter-noise std (empty without parameter noise)."""

EPISODE_COLUMNS = ["episode", "env_steps", "return", "length", "success"]
"""Columns of ``episodes.csv``: one row per training episode (with exploration noise)."""


@dataclass
class TrainResult:
    """What :func:`train_ddpg` returns; times in seconds, ``train_seconds`` is the training
    loop's wall time without its evaluations (set-up excluded)."""

    eval_rows: list[dict]
    episode_rows: list[dict]
    agent: DDPGAgent
    memory: ReplayMemory
    env_steps: int
    train_seconds: float
    eval_seconds: float
    run_dir: Path | None


def _num(x: float) -> float | None:
    return None if np.isnan(x) else x


def train_ddpg(cfg: DDPGConfig, out: str | Path | None = None,
               demos: Sequence[str | Path] | None = None,
               progress: bool | None = None) -> TrainResult:
    """Train DDPG as configured; with ``out``, write the run directory ``out/ddpg-<hash>/``.

    :param demos: exploration run directories; replaces ``cfg.demos`` when given.
    :param progress: per-episode progress bar; default: only when stderr is a terminal.
    """
    if demos is not None:
        cfg = cfg.replace(demos=[str(d) for d in demos])
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)  # denormal floats make small-network steps 2-3x slower
    t_start = time.perf_counter()
    env = make_checked_env(cfg.env)
    obs_dim, act_dim = space_dims(env)
    scaler = ActionScaler(action_box(env))
    feeder = None
    if cfg.demos:
        try:
            episodes = load_demos(cfg.demos, cfg.demo_episodes, cfg.demo_drop_success)
        except ValueError as e:
            raise ConfigError(f"demos: {e}") from None
        for ep in episodes[:1]:
            if ep.obs.shape[1] != obs_dim or ep.action.shape[1] != act_dim:
                raise ConfigError(f"demos: exploration data has obs/action sizes "
                                  f"{ep.obs.shape[1]}/{ep.action.shape[1]}, {cfg.env} has "
                                  f"{obs_dim}/{act_dim}")
        feeder = DemoFeeder(episodes, cfg.demo_episodes_per_train_episode, cfg.gamma,
                            cfg.bootstrap_truncated)
    memory = ReplayMemory(obs_dim, act_dim, cfg.buffer_size,
                          feeder.transitions if feeder else 0, cfg.prioritized, cfg.per_alpha,
                          cfg.per_beta, cfg.per_eps, cfg.per_demo_eps)
    agent = DDPGAgent(cfg, obs_dim, act_dim)
    evaluator = Evaluator(cfg.env, cfg.seed, cfg.eval_episodes, cfg.success_threshold)
    replay_rng, warmup_rng = spawn(cfg.seed, "replay"), spawn(cfg.seed, "warmup")
    directory = prepare(run_dir(out, RUN_KIND, cfg), cfg) if out is not None else None

    eval_rows: list[dict] = []
    episode_rows: list[dict] = []
    t = episode = 0
    ep_return, ep_len, signal = 0.0, 0, SuccessSignal()

    def evaluate_now() -> None:
        if cfg.eval_episodes == 0:
            return
        row = {"episode": episode, "env_steps": t, **evaluator(lambda o: agent.act(o, False)),
               "train_return": episode_rows[-1]["return"] if episode_rows else None,
               "demo_episodes": feeder.injected if feeder else 0,
               "param_noise_std": _num(agent.param_noise_std)}
        eval_rows.append(row)

    evaluate_now()
    t_loop = time.perf_counter()  # training time: the loop, less its evaluations
    eval_before_loop = evaluator.seconds
    bar = tqdm(total=cfg.total_steps, unit="step", desc=f"ddpg {cfg.env} {cfg.noise}",
               disable=not (sys.stderr.isatty() if progress is None else progress))
    obs, _ = env.reset(seed=int(spawn(cfg.seed, "env").integers(0, 2**31 - 1)))
    agent.reset()
    while t < cfg.total_steps:
        for _ in range(min(cfg.train_freq, cfg.total_steps - t)):
            if t < cfg.learning_starts:
                action = warmup_rng.uniform(-1.0, 1.0, act_dim)
            else:
                action = agent.act(obs)
            next_obs, reward, terminated, truncated, info = env.step(scaler(action))
            end = terminated or (truncated and not cfg.bootstrap_truncated)
            memory.add(obs, action, reward, next_obs, 0.0 if end else cfg.gamma)
            agent.obs_rms.update(obs)
            t += 1
            ep_return += float(reward)
            ep_len += 1
            signal.update(info, terminated)
            if not (terminated or truncated):
                obs = next_obs
                continue
            episode += 1
            episode_rows.append({"episode": episode, "env_steps": t, "return": ep_return,
                                 "length": ep_len, "success": signal.success})
            bar.update(ep_len)
            bar.set_postfix(ret=f"{ep_return:.1f}")
            agent.reset()
            if feeder is not None:
                feeder.inject(memory, agent.obs_rms)
            if episode % cfg.eval_every == 0:
                evaluate_now()
            ep_return, ep_len, signal = 0.0, 0, SuccessSignal()
            obs, _ = env.reset()
        if t > cfg.learning_starts and len(memory) >= cfg.batch_size:
            agent.train(memory, replay_rng, cfg.gradient_steps)
    bar.close()
    env.close()
    evaluator.close()
    t_end = time.perf_counter()
    wall = t_end - t_start
    train_seconds = t_end - t_loop - (evaluator.seconds - eval_before_loop)
    result = TrainResult(eval_rows, episode_rows, agent, memory, t, train_seconds,
                         evaluator.seconds, directory)
    if directory is not None:
        atomic_write_csv(directory / "eval.csv", eval_rows, EVAL_COLUMNS)
        atomic_write_csv(directory / "episodes.csv", episode_rows, EPISODE_COLUMNS)
        mark_complete(directory, wall_s=round(wall, 3),
                      train_s=round(result.train_seconds, 3),
                      eval_s=round(evaluator.seconds, 3), env_steps=t,
                      gradient_steps=agent.n_updates, episodes=episode,
                      us_per_env_step=round(1e6 * result.train_seconds / max(t, 1), 2))
    return result


def run_in(root: str | Path, cfg: DDPGConfig) -> Path:
    """The run directory of ``cfg`` under ``root``, training first unless it is complete
    (the sweep runner's entry point, ``workbook.sweep_spec.RUN_KINDS["ddpg"]``)."""
    directory = run_dir(root, RUN_KIND, cfg)
    if not is_complete(directory):
        train_ddpg(cfg, out=root, progress=False)
    return directory
