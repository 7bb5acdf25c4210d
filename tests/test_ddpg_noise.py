"""DDPG noises, networks and optimiser: OU statistics, parameter-noise adaptation and
perturbation, the baselines network shape, the numpy actor snapshot, flat Adam with L2; the
agent's random streams, config, trainable networks and acting."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch

from float32 import bound32, close32
from pegexplore.config import ConfigError
from pegexplore.ddpg.agent import DDPGAgent
from pegexplore.ddpg.config import DDPGConfig
from pegexplore.ddpg.networks import (
    Actor,
    ActorSnapshot,
    Critic,
    perturb_actor,
    perturbable_mask,
)
from pegexplore.ddpg.noise import (
    AdaptiveParamNoise,
    NormalActionNoise,
    OrnsteinUhlenbeckActionNoise,
    parse_noise,
)
from pegexplore.optim import FlatAdam, flatten
from pegexplore.seeding import spawn, torch_generator


@pytest.mark.parametrize("text,kind,std", [("normal_0.1", "normal", 0.1), ("ou_0.2", "ou", 0.2),
                                           ("adaptive-param_0.05", "adaptive-param", 0.05),
                                           ("ou_1e-1", "ou", 0.1), ("none", "none", 0.0)])
def test_parse_noise(text, kind, std):
    spec = parse_noise(text)
    assert spec.kind == kind and spec.std == pytest.approx(std)


@pytest.mark.parametrize("text", ["ou", "ou_", "ou_-0.2", "ou_0", "gauss_0.1", "OU_0.2",
                                  "normal_0.1,ou_0.2", "adaptive_param_0.2", "ou_11", ""])
def test_parse_noise_rejects(text):
    with pytest.raises(ConfigError, match="noise="):
        parse_noise(text)


def test_ou_mean_reverts_and_reaches_stationary_std():
    """Many independent OU coordinates started at 2: their mean decays as (1 - theta dt)^n,
    their spread grows to the stationary std; reset puts them back."""
    ou = OrnsteinUhlenbeckActionNoise(0.3, 4000, spawn(0, "ou-test"), x0=2.0)
    a = 1.0 - ou.theta * ou.dt
    for _ in range(300):
        x = ou()
    assert x.mean() == pytest.approx(2.0 * a**300, abs=0.02)
    assert x.mean() < 2.0 * 0.7  # it did revert
    for _ in range(6000):  # a^(2n) ~ e^-19: stationary
        x = ou()
    assert abs(x.mean()) < 0.05
    assert x.std() == pytest.approx(ou.stationary_std(), rel=0.05)
    assert ou.stationary_std() == pytest.approx(0.3 / math.sqrt(2 * 0.15), rel=1e-3)
    ou.reset()
    assert np.all(ou.x == 2.0)


def test_ou_is_a_correlated_process_normal_is_not():
    ou = OrnsteinUhlenbeckActionNoise(0.2, 1, spawn(1, "a"))
    normal = NormalActionNoise(0.2, 1, spawn(1, "b"))
    xo = np.array([ou()[0] for _ in range(3000)])
    xn = np.array([normal()[0] for _ in range(3000)])
    assert np.corrcoef(xo[:-1], xo[1:])[0, 1] > 0.9
    assert abs(np.corrcoef(xn[:-1], xn[1:])[0, 1]) < 0.1
    assert xn.std() == pytest.approx(0.2, rel=0.1)


def test_noise_draws_come_from_the_given_generator():
    a = OrnsteinUhlenbeckActionNoise(0.2, 3, spawn(5, "x"))
    b = OrnsteinUhlenbeckActionNoise(0.2, 3, spawn(5, "x"))
    np.random.seed(1)  # noqa: NPY002 (global state must not matter)
    xa = [a() for _ in range(5)]
    np.random.seed(2)  # noqa: NPY002
    xb = [b() for _ in range(5)]
    np.testing.assert_array_equal(np.array(xa), np.array(xb))


def test_adaptive_param_noise_moves_sigma_the_right_way():
    spec = AdaptiveParamNoise(0.2, 0.2, 1.01)
    spec.adapt(0.5)  # too far apart: less noise
    assert spec.current_std == pytest.approx(0.2 / 1.01)
    spec.adapt(0.01)  # too close: more noise
    spec.adapt(0.01)
    assert spec.current_std == pytest.approx(0.2 * 1.01)


def test_param_noise_adaptation_on_the_agent():
    """A huge perturbation gives a distance above the desired std (sigma shrinks); a tiny one
    gives a distance below it (sigma grows)."""
    agent = DDPGAgent(DDPGConfig(noise="adaptive-param_0.2", seed=3), 3, 2)
    obs = torch.randn(64, 3, generator=torch_generator(0, "obs"))
    agent.param_noise.current_std = 5.0
    d = agent.adapt_param_noise(obs)
    assert d > 0.2 and agent.param_noise.current_std == pytest.approx(5.0 / 1.01)
    agent.param_noise.current_std = 1e-6
    d = agent.adapt_param_noise(obs)
    assert d < 0.2 and agent.param_noise.current_std == pytest.approx(1e-6 * 1.01)


def _behaviour_distance(agent: DDPGAgent, obs: np.ndarray) -> float:
    """RMS distance between the acting (perturbed) actor and the deterministic policy."""
    return float(np.sqrt(np.mean([(agent.act(o) - agent.act(o, explore=False)) ** 2
                                  for o in obs])))


def test_the_acting_actor_is_perturbed_with_the_adapted_std():
    """After adaptation the behaviour actor's distance from the policy follows
    ``current_std``: an agent adapted from 0.2 down to 0.05 acts exactly as one that starts
    at 0.05 (one seed: the same noise draws), and less far from its policy than at 0.2."""
    obs = np.random.default_rng(0).normal(size=(32, 3))

    def agent(std: float) -> DDPGAgent:
        return DDPGAgent(DDPGConfig(noise=f"adaptive-param_{std:g}", seed=3,
                                    param_noise_adoption_coefficient=2.0), 3, 2)

    initial, adapted, fresh = agent(0.2), agent(0.2), agent(0.05)
    for _ in range(3):
        adapted.param_noise.adapt(1e9)  # the perturbation acts too strongly: std / 2
    adapted.param_noise.adapt(0.0)  # ... too weakly: std * 2
    assert adapted.param_noise_std == pytest.approx(0.05)
    for a in (initial, adapted, fresh):
        a.reset()
    d_initial, d_adapted = _behaviour_distance(initial, obs), _behaviour_distance(adapted, obs)
    assert d_adapted == pytest.approx(_behaviour_distance(fresh, obs), rel=1e-9)
    assert 0 < d_adapted < 0.6 * d_initial


def _actor(layer_norm=True, seed=0, obs=3, act=2):
    return Actor(obs, act, [16, 16], layer_norm, 3e-3, torch_generator(seed, "a"))


def test_perturbation_leaves_layer_norm_parameters_alone():
    actor, other = _actor(), _actor(seed=1)
    perturb_actor(actor, other, 0.5, torch_generator(0, "p"))
    mask = perturbable_mask(actor)
    assert mask.count(False) == 4  # two layer norms, gain and bias each
    ln = {id(p) for n in actor.norms for p in n.parameters()}
    for (name, p), q, noisy in zip(actor.named_parameters(), other.parameters(), mask,
                                   strict=True):
        assert noisy == (id(p) not in ln), name
        if noisy:
            assert not torch.equal(p, q), name
            assert (q - p).std().item() == pytest.approx(0.5, rel=0.5)
        else:
            assert torch.equal(p, q), name


def test_network_shapes_and_initialisation():
    gen = torch_generator(0, "n")
    actor = Actor(5, 2, [64, 64], True, 3e-3, gen)
    critic = Critic(5, 2, [64, 64], True, 3e-3, gen)
    assert critic.linears[0].in_features == 5
    assert critic.linears[1].in_features == 64 + 2  # the action enters at the second layer
    for net in (actor, critic):
        assert net.out.weight.abs().max().item() <= 3e-3
        assert torch.all(net.out.bias == 0)
        assert all(torch.all(lin.bias == 0) for lin in net.linears)
        assert all(isinstance(n, torch.nn.LayerNorm) for n in net.norms)
    assert all(w is not critic.out.weight for w in critic.l2_weights())
    assert len(critic.l2_weights()) == 2
    s, a = torch.randn(7, 5), torch.rand(7, 2)
    assert actor(s).shape == (7, 2) and actor(s).abs().max() <= 1
    assert critic(s, a).shape == (7, 1)
    assert Critic(5, 2, [8, 8], False, 3e-3, gen).norms[0].__class__ is torch.nn.Identity


def test_snapshot_matches_the_torch_actor():
    for ln in (True, False):
        actor = _actor(layer_norm=ln)
        with torch.no_grad():  # make the output layer matter
            actor.out.weight.normal_(0, 1, generator=torch_generator(0, "w"))
        snap = ActorSnapshot(actor)
        x = np.random.default_rng(0).normal(size=(10, 3))
        with torch.no_grad():
            ref = actor(torch.tensor(x, dtype=torch.float32)).numpy()
        # float64 against torch's float32: 3 layers of at most 16 inputs (and LayerNorm's 16)
        assert close32(snap(x), ref, terms=16 * 3)
        assert close32(snap(x[0]), ref[0], terms=16 * 3)
        assert not close32(snap(x[::-1]), ref, terms=16 * 3)  # other inputs' actions


def test_flat_parameters_receive_gradients():
    actor = _actor()
    flat, grad = flatten(list(actor.parameters()))
    actor.refresh()
    loss = actor(torch.randn(4, 3)).sum()
    loss.backward()
    assert grad.abs().sum() > 0
    assert all(p.grad.data_ptr() >= grad.data_ptr() for p in actor.parameters())
    with torch.no_grad():
        flat.zero_()
    assert all(torch.all(p == 0) for p in actor.parameters())


def test_flat_adam_is_baselines_mpi_adam_and_l2_is_half_squared_norm():
    rng = np.random.default_rng(0)
    w0 = rng.normal(size=5).astype(np.float32)
    target = rng.normal(size=5).astype(np.float32)
    lr, l2 = 1e-2, 0.1

    def run(l2_in_optimizer: bool) -> np.ndarray:
        p = torch.nn.Parameter(torch.tensor(w0))
        flat, grad = flatten([p])
        opt = FlatAdam(flat, grad, torch.full((5,), lr),
                       torch.full((5,), l2 if l2_in_optimizer else 0.0))
        for _ in range(3):
            opt.zero_grad()
            loss = ((p - torch.tensor(target)) ** 2).sum()
            if not l2_in_optimizer:
                loss = loss + l2 / 2 * (p**2).sum()
            loss.backward()
            opt.step()
        return p.detach().numpy().copy()

    # MpiAdam by hand
    w, m, v = w0.astype(np.float64), np.zeros(5), np.zeros(5)
    for t in range(1, 4):
        g = 2 * (w - target) + l2 * w
        a = lr * np.sqrt(1 - 0.999**t) / (1 - 0.9**t)
        m = 0.9 * m + 0.1 * g
        v = 0.999 * v + 0.001 * g * g
        w = w - a * m / (np.sqrt(v) + 1e-8)
    np.testing.assert_allclose(run(True), w, rtol=1e-5)
    np.testing.assert_allclose(run(False), w, rtol=1e-5)


def test_agent_l2_and_learning_rates_per_parameter():
    cfg = DDPGConfig(actor_lr=1e-4, critic_lr=1e-3, critic_l2_reg=1e-2, noise="ou_0.2")
    agent = DDPGAgent(cfg, 3, 1)
    n_actor = sum(p.numel() for p in agent.actor.parameters())
    lr, l2 = agent.optimizer.lr, agent.optimizer.l2
    assert torch.all(lr[:n_actor] == 1e-4) and torch.all(lr[n_actor:] == 1e-3)
    assert torch.all(l2[:n_actor] == 0)
    expected = sum(w.numel() for w in agent.critic.l2_weights())
    assert int((l2 == 1e-2).sum()) == expected
    # element by element: exactly the critic's hidden weight matrices, nothing shifted
    l2_ids = {id(w) for w in agent.critic.l2_weights()}
    layout = torch.cat([torch.full((p.numel(),), 1e-2 if id(p) in l2_ids else 0.0)
                        for p in (*agent.actor.parameters(), *agent.critic.parameters())])
    assert torch.equal(l2, layout)


@pytest.mark.parametrize("layer_norm", [True, False])
def test_gradient_step_uses_the_ddpg_gradients_and_soft_updates(layer_norm):
    """The fused step's flat gradient equals the critic's TD gradient and the actor's
    deterministic policy gradient (through a fixed critic), computed separately; the targets
    move by tau towards the updated networks."""
    agent = DDPGAgent(DDPGConfig(noise="ou_0.2", layer_norm=layer_norm, critic_l2_reg=0.0), 3, 2)
    g = torch_generator(1, "batch")
    o0, o1 = torch.randn(32, 3, generator=g), torch.randn(32, 3, generator=g)
    a, r = torch.rand(32, 2, generator=g) * 2 - 1, torch.randn(32, 1, generator=g)
    disc = torch.full((32, 1), 0.99)
    with torch.no_grad():
        y = r + disc * agent.critic_target(o1, agent.actor_target(o1))
    critic_params, actor_params = list(agent.critic.parameters()), list(agent.actor.parameters())
    gc = torch.autograd.grad(((agent.critic(o0, a) - y) ** 2).mean(), critic_params)
    ga = torch.autograd.grad(-agent.critic(o0, agent.actor(o0)).mean(), actor_params)
    reference = torch.cat([t.reshape(-1) for t in (*ga, *gc)])
    target_before = agent._target.clone()
    agent._gradient_step(o0, a, r, o1, disc, None)
    # per parameter, at its own scale: 32 samples x 64 inputs x 3 layers, forward and backward
    terms = 32 * (64 + 2) * 3 * 2
    at = 0
    for p in (*actor_params, *critic_params):
        got, want = agent.optimizer.grad[at:at + p.numel()], reference[at:at + p.numel()]
        assert close32(got, want, terms), p.shape
        at += p.numel()
    assert not close32(agent.optimizer.grad, reference.roll(1), terms)  # shifted by one
    assert close32(agent._target, 0.99 * target_before + 0.01 * agent._online, terms=2)
    assert not close32(agent._target, target_before, terms=2)  # the targets moved


def test_make_action_noise_builds_each_kind_from_its_spec():
    from pegexplore.ddpg.noise import make_action_noise

    rng = np.random.default_rng(0)
    normal = make_action_noise(parse_noise("normal_0.3"), 4, rng)
    assert isinstance(normal, NormalActionNoise) and normal.sigma == 0.3 and normal.size == 4
    assert normal.rng is rng
    ou = make_action_noise(parse_noise("ou_0.2"), 2, rng)
    assert isinstance(ou, OrnsteinUhlenbeckActionNoise) and ou.rng is rng
    assert (ou.sigma, ou.size, ou.theta, ou.dt, ou.mu) == (0.2, 2, 0.15, 1e-2, 0.0)
    assert ou.x.tolist() == [0.0, 0.0]  # starts at x0 = 0
    ou = make_action_noise(parse_noise("ou_0.2"), 2, rng, theta=0.3, dt=0.05)
    assert (ou.theta, ou.dt) == (0.3, 0.05)
    assert make_action_noise(parse_noise("adaptive-param_0.2"), 2, rng) is None
    assert make_action_noise(parse_noise("none"), 2, rng) is None
    assert AdaptiveParamNoise(0.2, 0.2).adoption_coefficient == 1.01


def test_ou_step_is_the_euler_maruyama_update():
    rng, ref = np.random.default_rng(5), np.random.default_rng(5)
    ou = OrnsteinUhlenbeckActionNoise(0.4, 3, rng, theta=0.5, dt=0.1, mu=0.2, x0=1.0)
    x = np.full(3, 1.0)
    for _ in range(3):
        x = x + 0.5 * (0.2 - x) * 0.1 + 0.4 * math.sqrt(0.1) * ref.standard_normal(3)
        assert np.allclose(ou(), x)


def test_adaptation_at_the_desired_distance_grows_sigma():
    spec = AdaptiveParamNoise(0.2, 0.2, 1.01)
    spec.adapt(0.2)  # not above the desired std: more noise
    assert spec.current_std == pytest.approx(0.2 * 1.01)


def test_parse_noise_boundary_and_message():
    assert parse_noise("normal_10").std == 10.0  # the interval (0, 10] is closed at 10
    with pytest.raises(ConfigError) as err:
        parse_noise("gauss_0.1")
    assert str(err.value) == (
        "noise='gauss_0.1' is invalid: must be 'none' or KIND_STD with KIND one of normal, ou, "
        "adaptive-param and STD a number in (0, 10], e.g. 'ou_0.2'")


def test_agent_draws_from_its_named_random_streams():
    """Networks from the seed's "ddpg-init" stream (actor, then critic), parameter noise from
    "param-noise", action noise from "action-noise" (:mod:`pegexplore.seeding`): recorded runs
    keep their numbers, and one consumer's draws never shift another's."""
    cfg = DDPGConfig(noise="adaptive-param_0.2", seed=7, hidden=[8, 8])
    agent = DDPGAgent(cfg, 3, 2)
    gen = torch_generator(7, "ddpg-init")
    actor = Actor(3, 2, [8, 8], True, 3e-3, gen)
    critic = Critic(3, 2, [8, 8], True, 3e-3, gen)
    for net, ref in ((agent.actor, actor), (agent.critic, critic),
                     (agent.actor_target, actor), (agent.critic_target, critic)):
        for p, q in zip(net.parameters(), ref.parameters(), strict=True):
            assert torch.equal(p, q)
    agent.reset()  # perturbs the acting actor with the initial std
    perturbed = copy.deepcopy(actor)
    perturb_actor(actor, perturbed, 0.2, torch_generator(7, "param-noise"))
    for p, q in zip(agent.perturbed_actor.parameters(), perturbed.parameters(), strict=True):
        assert torch.equal(p, q)
    noisy = DDPGAgent(cfg.replace(noise="normal_0.3"), 3, 2)
    ref_noise = NormalActionNoise(0.3, 2, spawn(7, "action-noise"))
    for _ in range(3):
        np.testing.assert_array_equal(noisy.action_noise(), ref_noise())
    for p, q in zip(noisy.actor.parameters(), actor.parameters(), strict=True):
        assert torch.equal(p, q)  # the noise kind does not touch the init stream


def test_agent_passes_its_config_on():
    """``ou_theta``/``ou_dt`` reach the OU noise; ``normalize_observations`` and ``obs_clip``
    the observation statistics; no distance is measured before the first adaptation."""
    cfg = DDPGConfig(noise="ou_0.2", ou_theta=0.3, ou_dt=0.05, obs_clip=2.0, seed=1)
    agent = DDPGAgent(cfg, 2, 1)
    assert (agent.action_noise.theta, agent.action_noise.dt) == (0.3, 0.05)
    assert math.isnan(agent.last_distance) and math.isnan(agent.param_noise_std)
    data = np.random.default_rng(0).normal(10.0, 1.0, size=(500, 2))
    far = np.array([100.0, -100.0])
    for normalize in (True, False):
        a = DDPGAgent(cfg.replace(normalize_observations=normalize), 2, 1)
        a.obs_rms.update(data)
        np.testing.assert_array_equal(a.obs_rms.normalize(far), [2.0, -2.0])  # clipped
        centre = a.obs_rms.normalize(data.mean(axis=0))
        if normalize:
            np.testing.assert_allclose(centre, 0.0, atol=1e-3)
        else:  # raw observations, only clipped (as baselines)
            np.testing.assert_array_equal(centre, [2.0, 2.0])
            np.testing.assert_allclose(a.obs_rms.normalize(np.array([0.5, -1.5])),
                                       [0.5, -1.5], rtol=1e-7)


def test_only_the_online_networks_are_trainable():
    """The targets and the perturbed copies of the actor take no gradient (no graph when
    called outside ``no_grad``, no gradient buffers); the online networks' gradients are
    views of the optimiser's flat gradient."""
    agent = DDPGAgent(DDPGConfig(noise="adaptive-param_0.2", hidden=[8, 8]), 3, 2)
    obs = torch.randn(4, 3, generator=torch_generator(0, "obs"))
    for actor in (agent.actor_target, agent.perturbed_actor, agent.adaptive_actor):
        assert not actor(obs).requires_grad
        assert all(not p.requires_grad and p.grad is None for p in actor.parameters())
    assert not agent.critic_target(obs, agent.actor_target(obs)).requires_grad
    assert all(not p.requires_grad and p.grad is None for p in agent.critic_target.parameters())
    g = agent.optimizer.grad
    for p in (*agent.actor.parameters(), *agent.critic.parameters()):
        assert p.requires_grad and p.grad.untyped_storage().data_ptr() == g.data_ptr()


def test_gradient_step_weights_the_squared_td_errors():
    """Under prioritised replay the critic loss is mean(w * td^2), with its gradient; the
    returned TD errors are Q(s, a) - y, unweighted."""
    agent = DDPGAgent(DDPGConfig(noise="ou_0.2", critic_l2_reg=0.0, hidden=[8, 8]), 3, 2)
    g = torch_generator(2, "batch")
    o0, o1 = torch.randn(16, 3, generator=g), torch.randn(16, 3, generator=g)
    a, r = torch.rand(16, 2, generator=g) * 2 - 1, torch.randn(16, 1, generator=g)
    disc, w = torch.full((16, 1), 0.99), torch.rand(16, 1, generator=g) + 0.1
    with torch.no_grad():
        y = r + disc * agent.critic_target(o1, agent.actor_target(o1))
    critic_params = list(agent.critic.parameters())
    q = agent.critic(o0, a).detach()
    td_ref = q - y
    loss_ref = (w * (agent.critic(o0, a) - y) ** 2).mean()
    gc = torch.autograd.grad(loss_ref, critic_params)
    n_actor = sum(p.numel() for p in agent.actor.parameters())
    td, critic_loss, _ = agent._gradient_step(o0, a, r, o1, disc, w)
    tol = bound32(float(q.abs().max() + y.abs().max()), (8 + 2) * 3 * 2)  # at Q's and y's
    assert float((td - td_ref).abs().max()) <= tol
    assert critic_loss == pytest.approx(loss_ref.item(), rel=1e-6)
    assert critic_loss != pytest.approx((td_ref**2).mean().item(), rel=1e-3)
    at = n_actor  # per parameter: 16 samples x 10 inputs x 3 layers, forward and backward
    for p, want in zip(critic_params, gc, strict=True):
        got = agent.optimizer.grad[at:at + p.numel()]
        assert close32(got, want.reshape(-1), 16 * (8 + 2) * 3 * 2), p.shape
        at += p.numel()


def test_act_adds_the_action_noise_and_clips_to_the_unit_box():
    """Exploring actions are clip(mu(s) + noise, -1, 1), the noise drawn from the agent's
    generator; with a large noise both bounds are hit exactly."""
    agent = DDPGAgent(DDPGConfig(noise="normal_5", seed=2, hidden=[8, 8]), 3, 3)
    with torch.no_grad():  # make mu(s) vary with s
        agent.actor.out.weight.normal_(0, 1, generator=torch_generator(0, "w"))
    agent.policy = agent.behaviour = ActorSnapshot(agent.actor)
    noise = copy.deepcopy(agent.action_noise)
    obs = np.random.default_rng(1).normal(size=(40, 3))
    acts = np.array([agent.act(o) for o in obs])
    expected = np.array([np.clip(agent.policy(agent.obs_rms.normalize(o)) + noise(), -1.0, 1.0)
                         for o in obs])
    np.testing.assert_array_equal(acts, expected)
    assert acts.min() == -1.0 and acts.max() == 1.0
    assert np.any(np.abs(acts) < 1.0)
