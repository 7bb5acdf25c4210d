"""A reference learner beside Fig. 5 (not in the paper): stable-baselines3's SAC from scratch.

The paper (Sec. V-D) compares DDPG from scratch with DDPG from exploration data; SAC
[Haarnoja et al. 2018] is what a user would pick today. It is run as SB3 ships it (its
defaults: learning rate 3e-4, batch 256, tau 0.005, one gradient step per env step, 100
warm-up steps, automatic entropy coefficient) with two changes: policy and Q networks of our
DDPG's hidden widths (:attr:`SACConfig.hidden`), and the CPU with one torch thread, so that one
seed gives the same numbers on every run. It is evaluated exactly as our DDPG
(:class:`~.evaluation.Evaluator`: the deterministic policy, the same schedule, initial states
and success measure), and writes the same run directory (``out/sac-<hash>/``: ``config.json``,
``eval.csv`` with :data:`~.train.EVAL_COLUMNS`, ``episodes.csv``, ``complete.json``), so
Fig. 5's table reads it as a DDPG run. stable-baselines3 seeds the global random state of
python, numpy and torch (:func:`stable_baselines3.common.utils.set_random_seed`): the one
place where a run does; our own draws (the evaluation's initial states) stay on
:func:`pegexplore.seeding.spawn`.

stable-baselines3 is the ``reference`` extra (``pip install -e ".[reference]"``; pinned in
``environment.txt``), imported only when a SAC run starts.
"""

from __future__ import annotations

import dataclasses
import importlib
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..config import Config, require
from ..errors import UserError
from ..io import atomic_write_csv
from ..rundir import is_complete, mark_complete, prepare, run_dir
from .evaluation import Evaluator, SuccessSignal, make_checked_env
from .train import EPISODE_COLUMNS, EVAL_COLUMNS

__all__ = ["RUN_KIND", "SACConfig", "import_sb3", "run_sac_in", "train_sac"]

RUN_KIND = "sac"
"""Run directories are ``ROOT/sac-<config hash>``."""

INSTALL_HINT = 'pip install -e ".[reference]"'
"""How to install stable-baselines3 (the ``reference`` extra)."""


@dataclasses.dataclass(frozen=True)
class SACConfig(Config):
    """stable-baselines3's SAC from scratch with its defaults, our DDPG's network widths and
    our DDPG's evaluation (a reference line of Fig. 5, not in the paper)."""

    env: str = "pegexplore/DoublePegA-v1"
    """gymnasium id of the task (a Box action space and a flat Box observation)."""
    seed: int = 0
    """Seed of SB3's draws (networks, replay, actions, env resets) and of the evaluation."""
    total_steps: int = 100_000
    """Training env steps (evaluation steps not counted)."""
    hidden: list[int] = dataclasses.field(default_factory=lambda: [64, 64])
    """Hidden widths of the policy and of each Q network (our DDPG's, ``DDPGConfig.hidden``;
    SB3's default would be [256, 256])."""
    eval_every: int = 1
    """Evaluate the deterministic policy after every k-th training episode (and before
    training), as ``DDPGConfig.eval_every``."""
    eval_episodes: int = 1
    """Evaluation episodes per evaluation, as ``DDPGConfig.eval_episodes``."""
    success_threshold: float = 0.5
    """An evaluation counts as a successful policy at this success rate, as DDPG's."""

    def check(self) -> None:
        require(bool(self.env.strip()), "env", "a gymnasium environment id", self.env)
        require(self.seed >= 0, "seed", "a non-negative integer", self.seed)
        require(self.total_steps >= 1, "total_steps", "a positive integer", self.total_steps)
        require(len(self.hidden) >= 1 and all(h >= 1 for h in self.hidden), "hidden",
                "a non-empty list of positive widths", self.hidden)
        require(self.eval_every >= 1, "eval_every", "a positive integer", self.eval_every)
        require(self.eval_episodes >= 0, "eval_episodes", "non-negative (0 = no evaluation)",
                self.eval_episodes)
        require(0.0 < self.success_threshold <= 1.0, "success_threshold", "in (0, 1]",
                self.success_threshold)


def import_sb3() -> Any:
    """The ``stable_baselines3`` module; a one-line :class:`UserError` naming the install
    command when it is missing."""
    try:
        return importlib.import_module("stable_baselines3")
    except ImportError:
        raise UserError("the SAC reference needs stable-baselines3, the `reference` extra: "
                        f"{INSTALL_HINT}") from None


def train_sac(cfg: SACConfig, out: str | Path | None = None) -> list[dict[str, Any]]:
    """Train SB3's SAC as configured, evaluating as :func:`~.train.train_ddpg` does; with
    ``out``, write the run directory ``out/sac-<hash>/``. Returns the evaluation rows."""
    sb3 = import_sb3()
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    t_start = time.perf_counter()
    env = make_checked_env(cfg.env)
    model = sb3.SAC("MlpPolicy", env, seed=cfg.seed, device="cpu", verbose=0,
                    policy_kwargs={"net_arch": {"pi": list(cfg.hidden), "qf": list(cfg.hidden)}})
    evaluator = Evaluator(cfg.env, cfg.seed, cfg.eval_episodes, cfg.success_threshold)
    directory = prepare(run_dir(out, RUN_KIND, cfg), cfg) if out is not None else None
    eval_rows: list[dict[str, Any]] = []
    episode_rows: list[dict[str, Any]] = []

    def policy(obs: np.ndarray) -> np.ndarray:  # SB3 acts in the env's box; ours in [-1, 1]
        action, _ = model.predict(obs, deterministic=True)
        return model.policy.scale_action(action)

    def evaluate_now(episode: int, steps: int) -> None:
        if cfg.eval_episodes:
            eval_rows.append({"episode": episode, "env_steps": steps, **evaluator(policy),
                              "train_return": episode_rows[-1]["return"] if episode_rows
                              else None, "demo_episodes": 0, "param_noise_std": None})

    class Schedule(BaseCallback):
        """Per env step: the episode's return and success; at an episode's end, its row and
        every ``eval_every``-th time an evaluation."""

        def __init__(self) -> None:
            super().__init__()
            self.ret, self.len, self.signal = 0.0, 0, SuccessSignal()

        def _on_step(self) -> bool:
            info, done = self.locals["infos"][0], bool(self.locals["dones"][0])
            self.ret += float(self.locals["rewards"][0])
            self.len += 1
            self.signal.update(info, done and not info.get("TimeLimit.truncated", False))
            if done:
                episode_rows.append({"episode": len(episode_rows) + 1,
                                     "env_steps": self.num_timesteps, "return": self.ret,
                                     "length": self.len, "success": self.signal.success})
                if len(episode_rows) % cfg.eval_every == 0:
                    evaluate_now(len(episode_rows), self.num_timesteps)
                self.ret, self.len, self.signal = 0.0, 0, SuccessSignal()
            return True

    evaluate_now(0, 0)
    t_loop, eval_before = time.perf_counter(), evaluator.seconds
    model.learn(cfg.total_steps, callback=Schedule())
    env.close()
    evaluator.close()
    t_end = time.perf_counter()
    train_s = t_end - t_loop - (evaluator.seconds - eval_before)
    if directory is not None:
        atomic_write_csv(directory / "eval.csv", eval_rows, EVAL_COLUMNS)
        atomic_write_csv(directory / "episodes.csv", episode_rows, EPISODE_COLUMNS)
        mark_complete(directory, wall_s=round(t_end - t_start, 3), train_s=round(train_s, 3),
                      eval_s=round(evaluator.seconds, 3), env_steps=int(model.num_timesteps),
                      episodes=len(episode_rows), stable_baselines3=sb3.__version__,
                      us_per_env_step=round(1e6 * train_s / max(model.num_timesteps, 1), 2))
    return eval_rows


def run_sac_in(root: str | Path, cfg: SACConfig) -> Path:
    """The run directory of ``cfg`` under ``root``, training first unless it is complete
    (the sweep runner's entry point, ``workbook.sweep_spec.RUN_KINDS["sac"]``)."""
    directory = run_dir(root, RUN_KIND, cfg)
    if not is_complete(directory):
        train_sac(cfg, out=root)
    return directory

