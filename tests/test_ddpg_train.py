"""DDPG training runs: determinism, evaluation without noise, success signals, DDPG from
exploration data end to end, run directories, the CLI, bad configs, behaviour cloning; the
agent's training phase (batches, prioritised replay, parameter-noise adaptation)."""

from __future__ import annotations

import copy
import math
import warnings

import numpy as np
import pandas as pd
import pytest
import torch
from gymnasium import Env, register, registry, spaces

from pegexplore.cli.main import main
from pegexplore.config import ConfigError
from pegexplore.ddpg import DDPGConfig, run_in, train_ddpg
from pegexplore.ddpg import train as train_module
from pegexplore.ddpg.agent import DDPGAgent
from pegexplore.ddpg.bc import BCConfig, run_bc_in, train_bc
from pegexplore.ddpg.evaluation import (
    ActionScaler,
    Evaluator,
    SuccessSignal,
    eval_success_ratio,
    make_checked_env,
    run_episode,
)
from pegexplore.ddpg.networks import ActorSnapshot
from pegexplore.ddpg.replay import ReplayMemory
from pegexplore.rundir import is_complete, read_config
from test_ddpg_demos import write_exploration_run


class LineEnv(Env):
    """A point on a line moves by 0.05 a per step; terminates within 0.05 of the goal 0.6
    (a success); 40 steps at most (truncation). ``report`` adds ``info["is_success"]``."""

    def __init__(self, report: bool = True) -> None:
        self.observation_space = spaces.Box(-2.0, 2.0, (2,), np.float32)
        self.action_space = spaces.Box(-2.0, 2.0, (1,), np.float32)
        self.report = report

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = float(self.np_random.uniform(-1.0, 0.0)), 0
        return self._obs(), {}

    def _obs(self):
        return np.array([self.x, 0.6 - self.x], dtype=np.float32)

    def step(self, action):
        self.x = float(np.clip(self.x + 0.05 * float(action[0]), -1.0, 1.0))
        self.t += 1
        done = abs(self.x - 0.6) < 0.05
        info = {"is_success": done} if self.report else {}
        return self._obs(), -abs(self.x - 0.6), done, self.t >= 40 and not done, info


for _name, _report in (("Line-v0", True), ("LineQuiet-v0", False)):
    if f"pegexplore_test/{_name}" not in registry:
        register(f"pegexplore_test/{_name}", entry_point=LineEnv, kwargs={"report": _report})

FAST = {"total_steps": 600, "eval_every": 1, "eval_episodes": 1}


@pytest.mark.parametrize("noise", ["normal_0.1", "ou_0.2", "adaptive-param_0.2"])
def test_training_twice_with_one_seed_gives_identical_eval_csv(tmp_path, noise):
    cfg = DDPGConfig(env="Pendulum-v1", noise=noise, seed=4, **FAST)
    a = train_ddpg(cfg, out=tmp_path / "a").run_dir
    b = train_ddpg(cfg, out=tmp_path / "b").run_dir
    assert a.name == b.name == f"ddpg-{cfg.hash()}"
    for f in ("eval.csv", "episodes.csv"):
        assert (a / f).read_bytes() == (b / f).read_bytes()
    other = train_ddpg(cfg.replace(seed=5), out=tmp_path / "c").run_dir
    assert (other / "eval.csv").read_bytes() != (a / "eval.csv").read_bytes()
    ev = pd.read_csv(a / "eval.csv")
    assert list(ev.episode) == [0, 1, 2, 3]
    assert list(ev.env_steps) == [0, 200, 400, 600]
    assert ev.success.sum() == 0  # Pendulum never terminates nor reports is_success
    if noise.startswith("adaptive"):
        assert ev.param_noise_std.notna().all() and ev.param_noise_std.iloc[-1] != 0.2
    assert read_config(a)["noise"] == noise and is_complete(a)


def test_evaluation_uses_no_noise():
    agent = DDPGAgent(DDPGConfig(noise="ou_1.0", seed=0), 3, 1)
    agent.reset()
    for _ in range(3):
        agent.act(np.zeros(3))  # OU has moved away from 0
    state = agent.action_noise.rng.bit_generator.state
    x = agent.action_noise.x.copy()
    rows = [Evaluator("Pendulum-v1", 7, 3, 0.5)(lambda o: agent.act(o, False)) for _ in range(2)]
    assert rows[0] == rows[1]
    assert agent.action_noise.rng.bit_generator.state == state
    np.testing.assert_array_equal(agent.action_noise.x, x)


def test_evaluation_uses_the_unperturbed_actor():
    agent = DDPGAgent(DDPGConfig(noise="adaptive-param_0.2", seed=0), 3, 2)
    agent.param_noise.current_std = 1.0
    agent.reset()
    obs = np.array([0.3, -0.2, 0.5])
    plain = ActorSnapshot(agent.actor)(agent.obs_rms.normalize(obs))
    np.testing.assert_array_equal(agent.act(obs, explore=False), plain)
    assert not np.allclose(agent.act(obs, explore=True), plain)


def test_success_signal_prefers_is_success_and_falls_back_on_terminated():
    s = SuccessSignal()
    s.update({"is_success": False}, False)
    s.update({"is_success": True}, False)
    s.update({"is_success": False}, True)
    assert s.success
    quiet = SuccessSignal()
    quiet.update({}, False)
    assert not quiet.success
    quiet.update({}, True)
    assert quiet.success
    for report in (True, False):
        env = LineEnv(report)
        scaler = ActionScaler(env.action_space)
        ret, n, ok = run_episode(env, lambda o: np.ones(1), scaler, seed=0)  # full speed right
        assert ok and n < 40 and ret < 0
        ret, n, ok = run_episode(env, lambda o: -np.ones(1), scaler, seed=0)
        assert not ok and n == 40


def test_action_scaler_maps_the_unit_box_onto_the_bounds():
    s = ActionScaler(spaces.Box(np.array([-2, 0], np.float32), np.array([2, 1], np.float32)))
    np.testing.assert_allclose(s(np.array([-1.0, -1.0])), [-2.0, 0.0])
    np.testing.assert_allclose(s(np.array([1.0, 0.0])), [2.0, 0.5])


def test_success_ratio_is_the_fraction_of_seeds():
    t = [pd.DataFrame({"episode": [0, 5, 10], "success": [0, 1, 1]}),
         pd.DataFrame({"episode": [0, 5, 10], "success": [0, 0, 1]}),
         pd.DataFrame({"episode": [0, 5], "success": [1, 0]})]
    r = eval_success_ratio(t)
    assert list(r.index) == [0, 5] and list(r) == pytest.approx([1 / 3, 1 / 3])
    assert list(eval_success_ratio(t[:2])) == pytest.approx([0, 0.5, 1])


def test_ddpg_learns_a_synthetic_task_and_reports_success():
    cfg = DDPGConfig(env="pegexplore_test/Line-v0", noise="normal_0.3", seed=0,
                     total_steps=3000, eval_every=10, eval_episodes=5)
    res = train_ddpg(cfg)
    assert res.eval_rows[0]["success_rate"] < 0.5
    assert res.eval_rows[-1]["success_rate"] >= 0.8
    assert any(r["success"] for r in res.episode_rows)


def test_ddpg_from_exploration_data_end_to_end(tmp_path):
    demo = write_exploration_run(tmp_path / "runs", episodes=40, random_episodes=3, length=20,
                                 obs_dim=3, act_dim=1)
    cfg = DDPGConfig(env="Pendulum-v1", noise="normal_0.1", seed=0, total_steps=1000,
                     eval_every=1, eval_episodes=1, buffer_size=300, demos=[str(demo)],
                     demo_episodes=30)
    res = train_ddpg(cfg, out=tmp_path / "out")
    ev = pd.read_csv(res.run_dir / "eval.csv")
    # 27 usable episodes (30 minus 3 random): 10 per training episode, then the rest
    assert list(ev.demo_episodes) == [0, 10, 20, 27, 27, 27]
    m = res.memory
    assert m.n_agent == 300 and m.n_demo == sum(20 + e % 3 for e in range(3, 30))
    stored_episode = np.round(m.obs[:m.n_demo, 0] * 100).astype(int)
    assert list(np.unique(stored_episode)) == list(range(3, 30))  # never evicted
    moved = train_ddpg(cfg.replace(demos=[str(demo.rename(tmp_path / demo.name))]),
                       out=tmp_path / "out2")
    assert moved.run_dir.name == res.run_dir.name
    assert (moved.run_dir / "eval.csv").read_bytes() == (res.run_dir / "eval.csv").read_bytes()


def test_demos_must_match_the_env(tmp_path):
    demo = write_exploration_run(tmp_path, obs_dim=3, act_dim=3)
    with pytest.raises(ConfigError, match="obs/action sizes"):
        train_ddpg(DDPGConfig(env="Pendulum-v1", demos=[str(demo)], **FAST))
    with pytest.raises(ConfigError, match="does not exist"):
        train_ddpg(DDPGConfig(env="Pendulum-v1", demos=[str(tmp_path / "x")], **FAST))


def test_options_prioritized_warmup_and_truncation():
    cfg = DDPGConfig(env="pegexplore_test/LineQuiet-v0", noise="ou_0.2", total_steps=300,
                     eval_every=2, eval_episodes=1, prioritized=True)
    a, b = train_ddpg(cfg), train_ddpg(cfg)
    assert a.eval_rows == b.eval_rows and a.agent.n_updates == 150
    warm = train_ddpg(cfg.replace(learning_starts=300, prioritized=False))
    assert warm.agent.n_updates == 0
    ends = np.cumsum([r["length"] for r in warm.episode_rows]) - 1
    trunc = [r["length"] == 40 for r in warm.episode_rows]
    assert all(warm.memory.discount[e] == np.float32(0.99)
               for e, t in zip(ends, trunc, strict=True) if t)
    hard = train_ddpg(cfg.replace(learning_starts=300, prioritized=False,
                                  bootstrap_truncated=False))
    assert np.all(hard.memory.discount[ends] == 0.0)


def test_mountain_car_runs_with_success_from_terminated():
    res = train_ddpg(DDPGConfig(env="MountainCarContinuous-v0", noise="ou_0.5",
                                total_steps=1000, eval_episodes=0))
    assert res.eval_rows == [] and res.env_steps == 1000
    assert res.agent.n_updates == 500


def test_run_in_skips_a_complete_run(tmp_path, monkeypatch):
    cfg = DDPGConfig(env="Pendulum-v1", noise="normal_0.1", **FAST)
    d = run_in(tmp_path, cfg)
    assert is_complete(d) and d == tmp_path / f"ddpg-{cfg.hash()}"

    def fail(*a, **k):
        raise AssertionError("trained again")

    monkeypatch.setattr(train_module, "train_ddpg", fail)
    assert run_in(tmp_path, cfg) == d


def test_cli_writes_the_run_directory(tmp_path, capsys):
    demo = write_exploration_run(tmp_path / "runs", episodes=6, random_episodes=2)
    args = ["ddpg", "--set", "env=Pendulum-v1", "--set", "noise=ou_0.2", "--set", "seed=0",
            "--set", "total_steps=400", "--out", str(tmp_path / "out"), "--demos", str(demo)]
    assert main(args) == 0
    (d,) = (tmp_path / "out").iterdir()
    assert {p.name for p in d.iterdir()} == {"config.json", "eval.csv", "episodes.csv",
                                             "complete.json"}
    assert read_config(d)["demos"] == [str(demo)]
    assert main(args) == 0
    assert "nothing to do" in capsys.readouterr().out
    assert main([*args[:-1], str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.parametrize("field,value,match", [
    ("noise", "ou_x", "noise="), ("noise", "gaussian_0.1", "noise="),
    ("tau", 0.0, "tau="), ("gamma", 1.5, "gamma="), ("batch_size", 0, "batch_size="),
    ("hidden", [64], "hidden="), ("hidden", [64, 0], "hidden="), ("actor_lr", -1e-4, "actor_lr="),
    ("buffer_size", 10, "buffer_size="), ("total_steps", 0, "total_steps="),
    ("eval_every", 0, "eval_every="), ("demo_episodes_per_train_episode", 0, "demo_episodes_"),
    ("demos", ["a/explore-1", "b/explore-1"], "distinct"), ("seed", -1, "seed="),
    ("critic_l2_reg", -1.0, "critic_l2_reg="), ("train_freq", 0, "train_freq="),
])
def test_bad_configs_fail_with_clear_errors(field, value, match):
    with pytest.raises(ConfigError, match=match):
        DDPGConfig(**{field: value})


def test_bad_envs_fail_with_clear_errors(capsys):
    with pytest.raises(ConfigError, match="Box action space"):
        make_checked_env("CartPole-v1")
    assert main(["ddpg", "--set", "env=NoSuchEnv-v0", "--out", "/nonexistent"]) == 2
    assert "env='NoSuchEnv-v0' is invalid" in capsys.readouterr().err
    assert main(["ddpg", "--set", "noise=ou_-1", "--out", "/nonexistent"]) == 2


def test_behaviour_cloning_fits_the_data_and_is_evaluated(tmp_path):
    demo = write_exploration_run(tmp_path / "runs", episodes=8, random_episodes=2, obs_dim=3,
                                 act_dim=1)
    cfg = BCConfig(env="Pendulum-v1", demos=[str(demo)], gradient_steps=300, eval_every=100,
                   eval_episodes=1, actor_lr=1e-3)
    d = run_bc_in(tmp_path / "out", cfg)
    ev = pd.read_csv(d / "eval.csv")
    assert list(ev.gradient_step) == [0, 100, 200, 300]
    assert ev.loss.iloc[-1] < ev.loss.iloc[1]
    again = train_bc(cfg)
    assert [r["mean_return"] for r in again.eval_rows] == list(ev.mean_return)
    with pytest.raises(ConfigError, match="demos="):
        train_bc(BCConfig(env="Pendulum-v1"))
    assert main(["bc", "--set", "env=Pendulum-v1", "--set", "gradient_steps=10",
                 "--set", "eval_every=10", "--set", "eval_episodes=1", "--out",
                 str(tmp_path / "cli"), "--demos", str(demo)]) == 0


def test_training_leaves_torch_with_one_thread():
    train_ddpg(DDPGConfig(env="Pendulum-v1", noise="none", total_steps=100, eval_episodes=0))
    assert torch.get_num_threads() == 1


def test_ddpg_learns_pendulum():
    res = train_ddpg(DDPGConfig(env="Pendulum-v1", noise="normal_0.1", seed=0,
                                total_steps=12_000, eval_every=20, eval_episodes=5))
    assert res.eval_rows[0]["mean_return"] < -900
    assert res.eval_rows[-1]["mean_return"] > -400


SMALL = {"hidden": [8, 8], "batch_size": 8}


def _filled_memory(prioritized: bool = False, n: int = 100) -> ReplayMemory:
    """``n`` random transitions (obs 3, action 2) in a replay memory."""
    rng = np.random.default_rng(3)
    m = ReplayMemory(3, 2, 200, prioritized=prioritized)
    for _ in range(n):
        m.add(rng.normal(size=3), rng.uniform(-1, 1, 2), rng.normal(), rng.normal(size=3),
              0.99 * float(rng.random() < 0.9))
    return m


def test_train_takes_consecutive_batches_of_one_uniform_sample():
    """Uniform replay: ``steps`` gradient steps on consecutive ``batch_size`` slices of one
    draw of ``steps * batch_size`` transitions; the mean losses come back under their names
    and the policy acts with the trained actor."""
    cfg = DDPGConfig(noise="normal_0.1", seed=1, **SMALL)
    agent, ref, memory = DDPGAgent(cfg, 3, 2), DDPGAgent(cfg, 3, 2), _filled_memory()
    whole = ref._tensors(memory.sample(np.random.default_rng(5), 3 * 8))
    losses = np.array([ref._gradient_step(*(t[i * 8:(i + 1) * 8] for t in whole), None)[1:]
                       for i in range(3)])
    out = agent.train(memory, np.random.default_rng(5), 3)
    assert out == {"critic_loss": pytest.approx(losses[:, 0].mean(), rel=1e-12),
                   "actor_loss": pytest.approx(losses[:, 1].mean(), rel=1e-12)}
    assert out["critic_loss"] > 0 and out["critic_loss"] != pytest.approx(out["actor_loss"])
    assert torch.equal(agent._online, ref._online) and agent.n_updates == 3
    x = np.array([0.2, -0.1, 0.4])
    np.testing.assert_allclose(agent.act(x, explore=False), ActorSnapshot(ref.actor)(x))


def test_train_under_prioritised_replay_weights_losses_and_updates_priorities():
    """Prioritised replay: one prioritised batch per step, its importance weights in the
    critic loss, the batch's priorities updated from its TD errors."""
    cfg = DDPGConfig(noise="normal_0.1", seed=1, **SMALL)
    agent, ref = DDPGAgent(cfg, 3, 2), DDPGAgent(cfg, 3, 2)
    memory = _filled_memory(prioritized=True)
    memory.update_priorities(np.arange(100), np.random.default_rng(4).exponential(size=100))
    ref_memory = copy.deepcopy(memory)
    rng, losses = np.random.default_rng(5), []
    for _ in range(3):
        b = ref_memory.sample(rng, 8)
        assert not np.all(b.weights == 1.0)
        td, c, a = ref._gradient_step(*ref._tensors(b), torch.from_numpy(b.weights)[:, None])
        ref_memory.update_priorities(b.indices, td.numpy()[:, 0])
        losses.append((c, a))
    out = agent.train(memory, np.random.default_rng(5), 3)
    assert out["critic_loss"] == pytest.approx(np.mean([c for c, _ in losses]), rel=1e-12)
    assert out["actor_loss"] == pytest.approx(np.mean([a for _, a in losses]), rel=1e-12)
    np.testing.assert_array_equal(memory.tree.tree, ref_memory.tree.tree)
    assert memory.max_priority == ref_memory.max_priority


def test_train_with_no_steps_returns_nan_losses_quietly():
    """``gradient_steps=0`` is a valid config: no update, NaN losses, no numpy warning."""
    agent = DDPGAgent(DDPGConfig(noise="normal_0.1", **SMALL), 3, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = agent.train(_filled_memory(), np.random.default_rng(0), 0)
    assert set(out) == {"critic_loss", "actor_loss"}
    assert all(math.isnan(v) for v in out.values()) and agent.n_updates == 0


def test_train_adapts_parameter_noise_every_interval_steps():
    """With ``param_noise_adaption_interval=2``, 5 steps adapt at steps 0, 2 and 4: a tiny
    perturbation (distance below the desired std) grows sigma by the coefficient each time."""
    cfg = DDPGConfig(noise="adaptive-param_0.2", param_noise_adaption_interval=2,
                     param_noise_adoption_coefficient=2.0, **SMALL)
    agent = DDPGAgent(cfg, 3, 2)
    agent.param_noise.current_std = 1e-6
    agent.train(_filled_memory(), np.random.default_rng(0), 5)
    assert agent.param_noise_std == pytest.approx(8e-6)
    assert 0 < agent.last_distance < 0.2


def test_rewards_are_scaled_by_reward_scale():
    """A batch's rewards enter the critic target multiplied by ``reward_scale``; states are
    normalised with the current statistics; the discount is a column."""
    agent = DDPGAgent(DDPGConfig(noise="normal_0.1", reward_scale=2.0, **SMALL), 3, 2)
    memory = _filled_memory()
    agent.obs_rms.update(memory.obs[:100])
    b = memory.sample(np.random.default_rng(0), 8)
    t = agent._tensors(b)
    np.testing.assert_allclose(t.rew.numpy(), 2.0 * b.reward[:, None])
    np.testing.assert_allclose(t.obs0.numpy(), agent.obs_rms.normalize(b.obs), rtol=1e-6)
    np.testing.assert_allclose(t.obs1.numpy(), agent.obs_rms.normalize(b.next_obs), rtol=1e-6)
    np.testing.assert_array_equal(t.disc.numpy(), b.discount[:, None])
