"""DDPG baseline of Fig. 5 (openai/baselines defaults), from scratch with Gaussian,
Ornstein-Uhlenbeck or adaptive parameter noise, or fed with exploration data; behaviour cloning;
on-policy evaluation. See ``train.py`` for the loop and REPLICATION_SPEC §5 for the defaults."""

from __future__ import annotations

from .config import DDPGConfig
from .train import TrainResult, run_in, train_ddpg

__all__ = ["DDPGConfig", "TrainResult", "run_in", "train_ddpg"]
