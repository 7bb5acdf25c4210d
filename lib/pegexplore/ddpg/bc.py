"""Behaviour cloning on the exploration data (paper Sec. V-D, claim C8).

"Training an actor from the exploration data in a supervised setting without any further
environment interaction failed completely". Here: the DDPG actor (same network, same
observation normalisation, its statistics taken from the whole data set) regresses the
exploration actions, mean squared error, Adam, minibatches drawn uniformly with replacement;
every ``eval_every`` gradient steps it is evaluated exactly as DDPG is
(:class:`~.evaluation.Evaluator`). The data are the same as DDPG's from exploration data:
the first ``demo_episodes`` episodes of each run, initial random episodes dropped.

Output ``out/bc-<hash>/``: ``config.json``, ``eval.csv`` (gradient step, the evaluation's
columns, mean training loss since the last evaluation), ``complete.json``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..config import Config, ConfigError, require
from ..envs import space_dims
from ..io import atomic_write_csv
from ..optim import FlatAdam, flatten
from ..rundir import is_complete, mark_complete, prepare, run_dir
from ..seeding import spawn, torch_generator
from .config import hash_without_data_location
from .demos import load_demos
from .evaluation import Evaluator, make_checked_env
from .networks import Actor, ActorSnapshot
from .normalization import RunningMeanStd

__all__ = ["BC_COLUMNS", "BCConfig", "BCResult", "run_bc_in", "train_bc"]

RUN_KIND = "bc"
"""Run directories are ``ROOT/bc-<config hash>``."""

BC_COLUMNS = ["gradient_step", "mean_return", "std_return", "mean_length", "success_rate",
              "success", "loss"]
"""Columns of a behaviour-cloning ``eval.csv``."""


@dataclasses.dataclass(frozen=True)
class BCConfig(Config):
    """Behaviour cloning of the exploration actions (claim C8)."""

    env: str = "pegexplore/DoublePegA-v0"
    """gymnasium id of the task the policy is evaluated on."""
    demos: list[str] = dataclasses.field(default_factory=list)
    """Exploration run directories (at least one, checked when training starts); only their
    names enter the config hash."""
    demo_episodes: int = 0
    """Use only the first this many episodes of each run (random ones counted, then
    dropped); 0 = all."""
    seed: int = 0
    """Seed of the initialisation, the minibatches and the evaluation."""
    gradient_steps: int = 20_000
    """Total gradient steps."""
    batch_size: int = 64
    """Minibatch size."""
    actor_lr: float = 1e-4
    """Adam learning rate (DDPG's actor learning rate)."""
    hidden: list[int] = dataclasses.field(default_factory=lambda: [64, 64])
    """Hidden widths of the actor (as DDPG's)."""
    layer_norm: bool = True
    """Layer normalisation in the actor (as DDPG's)."""
    output_init: float = 3e-3
    """Output-layer weights uniform in +-output_init (as DDPG's)."""
    normalize_observations: bool = True
    """Normalise observations by the data set's mean/std (as DDPG's running statistics)."""
    obs_clip: float = 5.0
    """Clip normalised observations to +-obs_clip."""
    eval_every: int = 1000
    """Evaluate after every this many gradient steps (and before training)."""
    eval_episodes: int = 5
    """Evaluation episodes per evaluation."""
    success_threshold: float = 0.5
    """An evaluation counts as a successful policy when its success rate is at least this."""

    def check(self) -> None:
        require(bool(self.env.strip()), "env", "a gymnasium environment id", self.env)
        require(all(d.strip() for d in self.demos), "demos",
                "a list of exploration run directories", self.demos)
        require(self.demo_episodes >= 0, "demo_episodes", "non-negative (0 = all)",
                self.demo_episodes)
        require(self.seed >= 0, "seed", "a non-negative integer", self.seed)
        require(self.gradient_steps >= 1, "gradient_steps", "a positive integer",
                self.gradient_steps)
        require(self.batch_size >= 1, "batch_size", "a positive integer", self.batch_size)
        require(0.0 < self.actor_lr < 1.0, "actor_lr", "in (0, 1)", self.actor_lr)
        require(len(self.hidden) >= 1 and all(h >= 1 for h in self.hidden), "hidden",
                "a non-empty list of positive widths", self.hidden)
        require(0.0 < self.output_init <= 1.0, "output_init", "in (0, 1]", self.output_init)
        require(self.obs_clip > 0.0, "obs_clip", "positive", self.obs_clip)
        require(self.eval_every >= 1, "eval_every", "a positive integer", self.eval_every)
        require(self.eval_episodes >= 1, "eval_episodes", "a positive integer",
                self.eval_episodes)
        require(0.0 < self.success_threshold <= 1.0, "success_threshold", "in (0, 1]",
                self.success_threshold)

    def hash(self) -> str:
        """See :func:`~.config.hash_without_data_location`."""
        return hash_without_data_location(self)


@dataclass
class BCResult:
    """What :func:`train_bc` returns."""

    eval_rows: list[dict]
    actor: Actor
    obs_rms: RunningMeanStd
    run_dir: Path | None


def train_bc(cfg: BCConfig, out: str | Path | None = None) -> BCResult:
    """Fit the actor to the exploration actions; with ``out``, write ``out/bc-<hash>/``."""
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    t_start = time.perf_counter()
    if not cfg.demos:
        raise ConfigError("demos=[] is invalid: behaviour cloning needs exploration runs")
    try:
        episodes = load_demos(cfg.demos, cfg.demo_episodes)
    except ValueError as e:
        raise ConfigError(f"demos: {e}") from None
    if not episodes:
        raise ConfigError("demos: no exploration episodes left after dropping the random ones")
    obs = np.concatenate([ep.obs for ep in episodes])
    act = np.concatenate([ep.action for ep in episodes])
    env = make_checked_env(cfg.env)
    obs_dim, act_dim = space_dims(env)
    if obs.shape[1] != obs_dim or act.shape[1] != act_dim:
        raise ConfigError(f"demos: exploration data has obs/action sizes {obs.shape[1]}/"
                          f"{act.shape[1]}, {cfg.env} has {obs_dim}/{act_dim}")
    env.close()
    rms = RunningMeanStd(obs.shape[1], cfg.normalize_observations, cfg.obs_clip)
    rms.update(obs)
    x = torch.from_numpy(rms.normalize(obs).astype(np.float32))
    y = torch.from_numpy(act.astype(np.float32))
    actor = Actor(obs.shape[1], act.shape[1], cfg.hidden, cfg.layer_norm, cfg.output_init,
                  torch_generator(cfg.seed, "bc-init"))
    flat, grad = flatten(list(actor.parameters()))
    actor.refresh()
    opt = FlatAdam(flat, grad, torch.full_like(flat, cfg.actor_lr), torch.zeros_like(flat))
    batch_rng = spawn(cfg.seed, "bc-batches")
    evaluator = Evaluator(cfg.env, cfg.seed, cfg.eval_episodes, cfg.success_threshold)
    directory = prepare(run_dir(out, RUN_KIND, cfg), cfg) if out is not None else None

    def evaluate(step: int, loss: float | None) -> dict:
        policy = ActorSnapshot(actor)
        return {"gradient_step": step, **evaluator(lambda o: policy(rms.normalize(o))),
                "loss": loss}

    rows = [evaluate(0, None)]
    losses: list[float] = []
    for step in range(1, cfg.gradient_steps + 1):
        idx = torch.from_numpy(batch_rng.integers(0, len(x), size=cfg.batch_size))
        loss = ((actor(x[idx]) - y[idx]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
        if step % cfg.eval_every == 0 or step == cfg.gradient_steps:
            rows.append(evaluate(step, float(np.mean(losses))))
            losses = []
    evaluator.close()
    if directory is not None:
        atomic_write_csv(directory / "eval.csv", rows, BC_COLUMNS)
        mark_complete(directory, wall_s=round(time.perf_counter() - t_start, 3),
                      eval_s=round(evaluator.seconds, 3), transitions=len(x),
                      episodes=len(episodes))
    return BCResult(rows, actor, rms, directory)


def run_bc_in(root: str | Path, cfg: BCConfig) -> Path:
    """The run directory of ``cfg`` under ``root``, training first unless it is complete
    (for ``workbook.sweep_spec.RUN_KINDS["bc"]``)."""
    directory = run_dir(root, RUN_KIND, cfg)
    if not is_complete(directory):
        train_bc(cfg, out=root)
    return directory
