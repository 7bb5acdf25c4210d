"""The DDPG baseline's configuration, defaults of openai/baselines (REPLICATION_SPEC §5).

Field names follow the reference implementations where they have one (stable-baselines3's
``gamma``, ``tau``, ``batch_size``, ``buffer_size``, ``learning_starts``, ``train_freq``,
``gradient_steps``; baselines' ``actor_lr``, ``critic_lr``, ``critic_l2_reg``,
``normalize_observations``, ``layer_norm``, ``param_noise_adaption_interval``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ..config import Config, config_hash, require
from .noise import parse_noise

__all__ = ["DDPGConfig", "hash_without_data_location"]


@dataclasses.dataclass(frozen=True)
class DDPGConfig(Config):
    """DDPG [Lillicrap et al. 2016] as run in the paper's Fig. 5 ("as implemented in the openAI
    baselines repository", Sec. V-D footnote 6), optionally fed with exploration data
    (DDPGfD-style, Sec. V-D)."""

    env: str = "Pendulum-v1"
    """gymnasium id of the task (any env with a Box action space and a flat Box observation),
    e.g. pegexplore/DoublePegA-v0, Pendulum-v1, MountainCarContinuous-v0."""
    noise: str = "adaptive-param_0.2"
    """Exploration noise as baselines names it: normal_X (Gaussian, std X), ou_X
    (Ornstein-Uhlenbeck, sigma X), adaptive-param_X (parameter noise, initial and desired action
    std X) or none. Baselines' default is adaptive-param_0.2."""
    seed: int = 0
    """Seed of every random draw (networks, noise, replay sampling, env resets)."""
    total_steps: int = 100_000
    """Training env steps (evaluation steps not counted)."""
    gamma: float = 0.99
    """Discount factor."""
    tau: float = 0.01
    """Soft target update rate, applied after every gradient step (baselines: 0.01)."""
    batch_size: int = 64
    """Minibatch size of a gradient step (baselines: 64)."""
    actor_lr: float = 1e-4
    """Adam learning rate of the actor (baselines: 1e-4)."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic (baselines: 1e-3)."""
    critic_l2_reg: float = 1e-2
    """L2 penalty (coef/2 * ||W||^2, TensorFlow's l2_regularizer) on the critic's weight matrices
    except the output layer (baselines: 1e-2); biases and layer-norm parameters are not
    penalised."""
    buffer_size: int = 1_000_000
    """Capacity of the FIFO replay memory of agent transitions (baselines: 1e6). Exploration
    transitions are kept apart and never evicted."""
    learning_starts: int = 0
    """Env steps at the start with uniformly random actions in [-1, 1]; gradient steps begin
    after the first rollout that ends past them (SB3's meaning; baselines: 0)."""
    train_freq: int = 100
    """Env steps per rollout (baselines' nb_rollout_steps = 100)."""
    gradient_steps: int = 50
    """Gradient steps after each rollout (baselines' nb_train_steps = 50)."""
    hidden: list[int] = dataclasses.field(default_factory=lambda: [64, 64])
    """Widths of the hidden layers of actor and critic (baselines: two of 64). The critic takes
    the action at its second layer (needs at least two hidden layers)."""
    layer_norm: bool = True
    """Layer normalisation after every hidden linear layer (baselines 2018: on)."""
    output_init: float = 3e-3
    """Output-layer weights are drawn uniform in +-output_init (biases 0), other layers Glorot
    uniform as TensorFlow's dense layers."""
    normalize_observations: bool = True
    """Normalise observations by their running mean/std (baselines: on)."""
    obs_clip: float = 5.0
    """Normalised observations are clipped to [-obs_clip, obs_clip] (baselines: 5)."""
    reward_scale: float = 1.0
    """Rewards are multiplied by this before storage (baselines: 1)."""
    bootstrap_truncated: bool = True
    """Bootstrap through time-limit truncations (gymnasium's terminated/truncated split). False
    reproduces baselines, which stored done = terminated or truncated as terminal."""
    param_noise_adaption_interval: int = 50
    """Adapt the parameter-noise std every this many gradient steps (baselines: 50)."""
    param_noise_adoption_coefficient: float = 1.01
    """Factor by which the parameter-noise std is adapted (baselines: 1.01)."""
    ou_theta: float = 0.15
    """Mean reversion rate of the Ornstein-Uhlenbeck noise (baselines: 0.15)."""
    ou_dt: float = 1e-2
    """Time step of the Ornstein-Uhlenbeck noise (baselines: 1e-2)."""
    eval_every: int = 1
    """Evaluate the deterministic policy after every k-th training episode (and before
    training)."""
    eval_episodes: int = 1
    """Evaluation episodes per evaluation (N), each from a fresh initial state."""
    success_threshold: float = 0.5
    """An evaluation counts as a successful policy (Fig. 5) when its success rate is at least
    this."""
    demos: list[str] = dataclasses.field(default_factory=list)
    """Exploration run directories whose episodes are injected into the replay memory
    (DDPG from exploration data, Sec. V-D); empty = DDPG from scratch. Only the directory
    names enter the config hash."""
    demo_episodes: int = 0
    """Use only the first this many episodes of each exploration run (counted with its initial
    random episodes, which are then dropped); 0 = all. The paper used 80 (task A) and 160
    (task B)."""
    demo_drop_success: bool = False
    """Also drop the exploration episodes that end in a terminal state (claim C7: the data
    helps even without successful episodes)."""
    demo_episodes_per_train_episode: int = 10
    """Exploration episodes appended to the replay memory after each training episode
    (Sec. V-D: 10)."""
    prioritized: bool = False
    """Proportional prioritised replay [Schaul et al. 2016] over agent and exploration data,
    with a priority bonus for exploration transitions (DDPGfD); off = uniform replay."""
    per_alpha: float = 0.6
    """Priority exponent of prioritised replay."""
    per_beta: float = 0.4
    """Importance-sampling exponent of prioritised replay (constant)."""
    per_eps: float = 1e-3
    """Priority added to every |TD error|."""
    per_demo_eps: float = 0.1
    """Extra priority of exploration transitions (DDPGfD's epsilon_D)."""

    def check(self) -> None:
        require(bool(self.env.strip()), "env", "a gymnasium environment id", self.env)
        parse_noise(self.noise)
        require(self.seed >= 0, "seed", "a non-negative integer", self.seed)
        require(self.total_steps >= 1, "total_steps", "a positive integer", self.total_steps)
        require(0.0 <= self.gamma <= 1.0, "gamma", "in [0, 1]", self.gamma)
        require(0.0 < self.tau <= 1.0, "tau", "in (0, 1]", self.tau)
        require(self.batch_size >= 1, "batch_size", "a positive integer", self.batch_size)
        for name in ("actor_lr", "critic_lr"):
            v = getattr(self, name)
            require(0.0 < v < 1.0, name, "in (0, 1)", v)
        require(self.critic_l2_reg >= 0.0, "critic_l2_reg", "non-negative", self.critic_l2_reg)
        require(self.buffer_size >= self.batch_size, "buffer_size", "at least batch_size",
                self.buffer_size)
        require(self.learning_starts >= 0, "learning_starts", "non-negative",
                self.learning_starts)
        require(self.train_freq >= 1, "train_freq", "a positive integer", self.train_freq)
        require(self.gradient_steps >= 0, "gradient_steps", "non-negative", self.gradient_steps)
        require(len(self.hidden) >= 2 and all(h >= 1 for h in self.hidden), "hidden",
                "a list of at least two positive widths (the critic takes the action at its "
                "second layer)", self.hidden)
        require(0.0 < self.output_init <= 1.0, "output_init", "in (0, 1]", self.output_init)
        require(self.obs_clip > 0.0, "obs_clip", "positive", self.obs_clip)
        require(self.reward_scale > 0.0, "reward_scale", "positive", self.reward_scale)
        require(self.param_noise_adaption_interval >= 1, "param_noise_adaption_interval",
                "a positive integer", self.param_noise_adaption_interval)
        require(self.param_noise_adoption_coefficient > 1.0, "param_noise_adoption_coefficient",
                "greater than 1", self.param_noise_adoption_coefficient)
        require(self.ou_theta >= 0.0, "ou_theta", "non-negative", self.ou_theta)
        require(self.ou_dt > 0.0, "ou_dt", "positive", self.ou_dt)
        require(self.eval_every >= 1, "eval_every", "a positive integer", self.eval_every)
        require(self.eval_episodes >= 0, "eval_episodes", "non-negative (0 = no evaluation)",
                self.eval_episodes)
        require(0.0 < self.success_threshold <= 1.0, "success_threshold", "in (0, 1]",
                self.success_threshold)
        require(all(d.strip() for d in self.demos), "demos", "a list of run directories",
                self.demos)
        names = [Path(d).name for d in self.demos]
        require(len(set(names)) == len(names), "demos", "directories with distinct names",
                self.demos)
        require(self.demo_episodes >= 0, "demo_episodes", "non-negative (0 = all)",
                self.demo_episodes)
        require(self.demo_episodes_per_train_episode >= 1, "demo_episodes_per_train_episode",
                "a positive integer", self.demo_episodes_per_train_episode)
        require(0.0 <= self.per_alpha <= 1.0, "per_alpha", "in [0, 1]", self.per_alpha)
        require(0.0 <= self.per_beta <= 1.0, "per_beta", "in [0, 1]", self.per_beta)
        require(self.per_eps > 0.0, "per_eps", "positive", self.per_eps)
        require(self.per_demo_eps >= 0.0, "per_demo_eps", "non-negative", self.per_demo_eps)

    def hash(self) -> str:
        """See :func:`hash_without_data_location`."""
        return hash_without_data_location(self)


def hash_without_data_location(cfg: Config) -> str:
    """Config hash with each directory of the ``demos`` field reduced to its name (which holds
    the exploration config hash), so moving the data does not change the run's name."""
    # cfg is a DDPGConfig or a BCConfig (both have demos; bc.py imports this module, so the
    # annotation cannot name BCConfig without an import circle)
    names = [Path(d).name for d in cfg.demos]  # type: ignore[attr-defined]
    return config_hash(cfg.replace(demos=names))
