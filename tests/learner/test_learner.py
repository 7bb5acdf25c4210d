"""The learner's updates (paper Sec. IV): targets, per-head memories, determinism, convergence."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from hypothesis import given
from hypothesis import strategies as st
from test_networks import ucb_bound

from float32 import bound32, close32
from pegexplore.benchmarks.nets import looped_gradient_step
from pegexplore.config import ConfigError, field_docs
from pegexplore.learner.agent import Learner, make_network
from pegexplore.learner.config import LearnerConfig
from pegexplore.learner.fused import FusedStep
from pegexplore.learner.layers import sample_actions
from pegexplore.learner.networks import q_head_width
from pegexplore.learner.replay import EnsembleReplay
from pegexplore.learner.targets import compute_targets, draw_bhat
from pegexplore.seeding import spawn, torch_generator

S = A = 3
SMALL = dict(n_heads=4, hidden=16, batch_size=8, n_samples=20, act_samples=20)
TERMS = max(16, q_head_width(S, A, 4, 16)) * 8
"""Products summed into one of SMALL's network outputs (tests/float32.py): the widest layer
input (the Q-net's widened last MLP) times the 8 layers a value passes."""


@pytest.fixture(autouse=True)
def one_thread():
    torch.set_num_threads(1)


def filled(cfg: LearnerConfig, seed: int = 0, steps: int = 30, data_seed: int = 0,
           reward_shift: dict[int, float] | None = None) -> Learner:
    """A learner whose memories each got one episode of random transitions; memory ``b``'s
    rewards are shifted by ``reward_shift[b]``; every 7th transition is terminal."""
    learner = Learner(cfg, S, A, seed)
    rng = np.random.default_rng(data_seed)
    for _ in range(cfg.n_heads):
        b = learner.begin_episode()
        for t in range(steps):
            s, a, s2 = rng.uniform(-1, 1, S), rng.uniform(-1, 1, A), rng.uniform(-1, 1, S)
            r = -rng.random() + (reward_shift or {}).get(b, 0.0)
            learner.observe(s, a, r, s2, t % 7 == 6)
    return learner


def params(learner: Learner) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in learner.net.state_dict().items()}


def head_params(learner: Learner, b: int) -> list[torch.Tensor]:
    """Head ``b``'s slices of the bootstrapped action- and advantage-MLP."""
    mlps = (learner.net.action_mlp, learner.net.head_mlp)
    return [p[b].clone() for m in mlps for p in m.parameters()]


# -- config ---------------------------------------------------------------------------------
def test_every_field_is_documented_and_defaults_are_valid():
    cfg = LearnerConfig()
    docs = field_docs(LearnerConfig)
    assert {f.name for f in dataclasses.fields(cfg)} <= set(docs)
    assert cfg.n_samples == 100 and cfg.kappa == 1.96 and cfg.spread == "var"
    assert cfg.bhat == "other" and cfg.network == "advantage"


@pytest.mark.parametrize(
    "field, value",
    [("n_heads", 0), ("hidden", 0), ("gamma", 1.0), ("lr", 0.0), ("batch_size", 0),
     ("updates_per_step", 0), ("n_samples", 0), ("act_samples", 0), ("kappa", -1.0),
     ("tau", 0.0), ("tau", 1.5), ("leaky_slope", 1.0), ("capacity", 1), ("huber_delta", 0.0),
     ("network", "dueling"), ("spread", "iqr"), ("bhat", "any")],
)
def test_bad_values_are_rejected_naming_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        LearnerConfig(**{field: value})


def test_a_single_head_has_no_other_head():
    with pytest.raises(ConfigError, match="bhat"):
        LearnerConfig(n_heads=1)
    LearnerConfig(n_heads=1, bhat="same")


# -- bhat -----------------------------------------------------------------------------------
def test_bhat_is_another_head_uniformly():
    rng = np.random.default_rng(0)
    bhat = draw_bhat(rng, 5, 20_000, same=False)
    heads = np.arange(5)[:, None]
    assert bhat.shape == (5, 20_000) and (bhat != heads).all()
    for b in range(5):
        counts = np.bincount(bhat[b], minlength=5) / 20_000
        others = np.delete(counts, b)
        assert np.allclose(others, 0.25, atol=0.02)
    assert (draw_bhat(rng, 5, 10, same=True) == heads).all()
    assert (draw_bhat(rng, 2, 100, same=False) == 1 - np.arange(2)[:, None]).all()
    with pytest.raises(ValueError, match=r"^bhat != b needs at least 2 heads$"):
        draw_bhat(rng, 1, 3, same=False)


@given(st.integers(2, 9), st.integers(1, 16), st.integers(0, 2**32 - 1))
def test_bhat_is_b_plus_a_uniform_offset_mod_h(n_heads, batch_size, seed):
    """The documented draw, ``bhat = b + U{1..H-1} mod H`` (the double-Q analogue's other
    head): the same generator state gives exactly these numbers (the runs replay bit for bit)."""
    got = draw_bhat(np.random.default_rng(seed), n_heads, batch_size, same=False)
    offset = np.random.default_rng(seed).integers(1, n_heads, size=(n_heads, batch_size))
    assert np.array_equal(got, (np.arange(n_heads)[:, None] + offset) % n_heads)


def test_two_heads_are_enough_for_another_head():
    """``bhat="other"`` is valid from two heads on, where the other head is the only choice."""
    cfg = LearnerConfig(**{**SMALL, "n_heads": 2})
    assert cfg.n_heads == 2 and cfg.bhat == "other"
    _, bhat, _ = filled(cfg).draw()
    assert torch.equal(bhat, 1 - torch.arange(2)[:, None].expand(2, cfg.batch_size))


# -- the targets ------------------------------------------------------------------------------
@pytest.mark.parametrize(("network", "value_target"),
                         [("advantage", "behaviour"), ("advantage", "greedy"), ("q", "behaviour")])
def test_targets_follow_the_papers_equations(network, value_target):
    """Sec. IV's targets, entry by entry against a brute-force evaluation: V's
    ``r + (1 - t) gamma V(s')`` (``greedy``: ``+ mu_A(s', pi(s'))`` inside), head b's
    ``r + (1 - t) gamma Q_bhat(s', pi(s')) - V(s)`` with ``pi`` the argmax of the mean."""
    cfg = LearnerConfig(network=network, value_target=value_target, **SMALL)
    learner = filled(cfg)
    batch, bhat, cands = learner.draw()
    y = compute_targets(learner.target, batch, bhat, cands, cfg.gamma, value_target)
    net, m = learner.target, cands.shape[0]
    assert batch.terminated.sum() > 0
    with torch.no_grad():
        for b in range(cfg.n_heads):
            for n in range(cfg.batch_size):
                s, s2 = batch.obs[b, n], batch.next_obs[b, n]
                est = net.advantage(s2.expand(m, S), cands)  # (H, M) every head at s'
                star = int(est.mean(0).argmax())  # pi(s') = argmax mu(s', a)
                nxt = est[bhat[b, n], star]
                r, t = batch.reward[b, n], batch.terminated[b, n]
                if network == "advantage":
                    v2, v = net.value(s2[None])[0], net.value(s[None])[0]
                    want_h = r + (1 - t) * cfg.gamma * (v2 + nxt) - v  # Q_b - V(s)
                    greedy = est.mean(0)[star] if value_target == "greedy" else 0.0
                    want_v = r + (1 - t) * cfg.gamma * (v2 + greedy)
                    # the grid against pairs, at the magnitude of the summed terms
                    tol = bound32(abs(r) + abs(v2) + est.abs().max() + abs(v), TERMS)
                    assert (y.value[b, n] - want_v).abs() <= tol
                else:
                    want_h = r + (1 - t) * cfg.gamma * nxt
                    tol = bound32(abs(r) + est.abs().max(), TERMS)
                assert (y.heads[b, n] - want_h).abs() <= tol
    if network == "q":
        assert y.value is None


def test_bhat_same_and_other_give_different_targets():
    cfg = LearnerConfig(**SMALL)
    learner = filled(cfg)
    batch, bhat, cands = learner.draw()
    same = torch.arange(cfg.n_heads)[:, None].expand_as(bhat)
    y_other = compute_targets(learner.target, batch, bhat, cands, cfg.gamma)
    y_same = compute_targets(learner.target, batch, same, cands, cfg.gamma)
    assert torch.equal(y_other.value, y_same.value)
    assert not torch.allclose(y_other.heads, y_same.heads)


@pytest.mark.parametrize("network", ["advantage", "q"])
def test_batched_update_equals_a_python_loop_over_heads(network):
    cfg = LearnerConfig(network=network, optimiser="sgd", lr=0.05, **SMALL)
    a, b = filled(cfg), filled(cfg)
    before = params(a)
    drawn = a.draw()
    a.gradient_step(*drawn)
    looped_gradient_step(b, *drawn)
    for k, v in params(a).items():  # the gradients' forward and backward passes
        assert close32(v, params(b)[k], 2 * TERMS), k
        assert not torch.equal(v, before[k]), k  # every parameter is trained
    for p, q in zip(a.target.parameters(), b.target.parameters(), strict=True):
        assert close32(p, q, 2 * TERMS)


# -- memories -------------------------------------------------------------------------------
@pytest.mark.parametrize("network", ["advantage", "q"])
def test_head_b_learns_only_from_memory_b_and_v_from_all(network):
    cfg = LearnerConfig(network=network, **SMALL)
    base = filled(cfg)
    base.update()
    for c in range(cfg.n_heads):
        changed = filled(cfg, reward_shift={c: -5.0})  # memory c's rewards differ
        changed.update()  # same seed: the same batch indices, bhat and candidates
        for b in range(cfg.n_heads):
            same = all(torch.equal(p, q) for p, q in
                       zip(head_params(base, b), head_params(changed, b), strict=True))
            assert same == (b != c), (b, c)
        if network == "advantage":
            value = zip(base.net.value_mlp.parameters(), changed.net.value_mlp.parameters(),
                        strict=True)
            assert not all(torch.equal(p, q) for p, q in value)


def test_update_waits_until_every_memory_holds_a_batch():
    cfg = LearnerConfig(**SMALL)
    learner = Learner(cfg, S, A, 0)
    before = params(learner)
    for _ in range(cfg.n_heads - 1):
        learner.begin_episode()
        for _ in range(cfg.batch_size):
            learner.observe(np.zeros(S), np.zeros(A), -1.0, np.zeros(S), False)
            assert learner.update() == {}
    learner.begin_episode()
    for _ in range(cfg.batch_size - 1):
        learner.observe(np.zeros(S), np.zeros(A), -1.0, np.zeros(S), False)
        assert learner.update() == {}
    learner.observe(np.zeros(S), np.zeros(A), -1.0, np.zeros(S), False)
    stats = learner.update()
    assert stats["n_updates"] == 1 and "loss_value" in stats and "loss_heads" in stats
    assert any(not torch.equal(v, before[k]) for k, v in params(learner).items())


def test_updates_per_step_gradient_steps_per_call():
    learner = filled(LearnerConfig(updates_per_step=3, **SMALL))
    learner.update()
    learner.update()
    assert learner.n_updates == 6


def test_heads_trained_on_different_memories_predict_differently():
    cfg = LearnerConfig(**SMALL)
    shift = {b: -0.5 * b for b in range(cfg.n_heads)}  # memory b: rewards lower by b/2
    learner = filled(cfg, reward_shift=shift)
    s = torch.as_tensor(np.random.default_rng(1).uniform(-1, 1, (64, S)), dtype=torch.float32)
    a = sample_actions(64, A, torch.Generator().manual_seed(2))
    spread0 = learner.net.advantage(s, a).std(0).mean()
    for _ in range(300):
        learner.update()
    with torch.no_grad():
        out = learner.net.advantage(s, a)
    assert out.std(0).mean() > 3 * spread0
    for b in range(1, cfg.n_heads):
        assert not torch.allclose(out[0], out[b], atol=1e-2)


# -- determinism, checkpoints -----------------------------------------------------------------
@pytest.mark.parametrize("network", ["advantage", "q"])
def test_training_twice_with_one_seed_gives_identical_parameters(network):
    cfg = LearnerConfig(network=network, **SMALL)
    runs = []
    for _ in range(2):
        learner = filled(cfg, seed=3)
        for _ in range(20):
            learner.update()
        learner.act(np.zeros(S))
        runs.append(params(learner))
    for k in runs[0]:
        assert torch.equal(runs[0][k], runs[1][k]), k
    other = filled(cfg, seed=4)
    other.update()
    assert any(not torch.equal(v, runs[0][k]) for k, v in params(other).items())


def test_save_and_load_resume_identically(tmp_path):
    cfg = LearnerConfig(**SMALL)
    a = filled(cfg)
    for _ in range(5):
        a.update()
    a.save(tmp_path / "learner.pt")
    a.memory.save(tmp_path / "memory.npz")
    b = Learner(cfg, S, A, seed=99)
    b.load(tmp_path / "learner.pt")
    b.memory = type(a.memory).load(tmp_path / "memory.npz")
    for learner in (a, b):
        for _ in range(5):
            learner.update()
    for k, v in params(a).items():
        assert torch.equal(v, params(b)[k]), k
    assert np.array_equal(a.act(np.zeros(S)), b.act(np.zeros(S)))
    c = copy.deepcopy(a)
    a.update()
    c.update()
    for k, v in params(a).items():
        assert torch.equal(v, params(c)[k]), k


# -- acting -----------------------------------------------------------------------------------
@pytest.mark.parametrize("network", ["advantage", "q"])
def test_act_and_max_ucb(network):
    cfg = LearnerConfig(network=network, **SMALL)
    learner = filled(cfg)
    for _ in range(20):
        learner.update()
    for criterion in ("ucb", "mean"):
        a = learner.act(np.zeros(S), criterion)
        assert a.shape == (A,) and (np.abs(a) <= 1).all()
    states = np.random.default_rng(0).uniform(-1, 1, (5, S))
    cands = np.random.default_rng(1).uniform(-1, 1, (50, A))
    v = learner.max_ucb(states, cands)
    assert v.shape == (5,) and v.dtype == np.float64
    assert np.array_equal(v, learner.max_ucb(states, cands))  # deterministic with a fixed set
    st, ct = torch.as_tensor(states, dtype=torch.float32), torch.as_tensor(cands,
                                                                           dtype=torch.float32)
    for i in range(5):
        direct = learner.net.ucb(st[i].expand(50, S), ct, cfg.kappa, cfg.spread).max()
        tol = ucb_bound(learner.net.advantage(st[i].expand(50, S), ct), cfg.kappa,
                        cfg.spread, TERMS)  # the grid against pairs
        assert abs(v[i] - float(direct.detach())) <= tol
    assert learner.max_ucb(states).shape == (5,)
    learner.update()  # new weights: nothing cached may survive
    v2 = learner.max_ucb(states, cands)
    assert not np.array_equal(v, v2)
    for i in range(5):
        direct = learner.net.ucb(st[i].expand(50, S), ct, cfg.kappa, cfg.spread).max()
        tol = ucb_bound(learner.net.advantage(st[i].expand(50, S), ct), cfg.kappa,
                        cfg.spread, TERMS)
        assert abs(v2[i] - float(direct.detach())) <= tol
        assert not abs(v[i] - float(direct.detach())) <= tol  # the old weights' value


# -- convergence on a problem solved in closed form -------------------------------------------
K, GAMMA, SIGMA = 6, 0.8, 0.3
XS = np.linspace(-1.0, 1.0, K)  # a 1-D chain of K states, the goal (terminal) at the right end


def chain_step(i: int, a: float) -> tuple[int, float, bool]:
    """Action > 0 moves right, <= 0 left (the left wall stops); the paper's reward
    ``exp(-|x' - g| / sigma) - 1`` of the state reached."""
    j = min(i + 1, K - 1) if a > 0 else max(i - 1, 0)
    return j, float(np.exp(-abs(XS[j] - XS[-1]) / SIGMA) - 1.0), j == K - 1


def chain_solution() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact answers for data with both directions equally often in every state:
    ``V_mu`` (the value the paper's ``V <- r + gamma V(s')`` converges to: the data's
    behaviour, here the uniform random walk; a linear solve), the fixed point ``A`` of the
    advantage update under ``A <= 0`` and the optimal ``Q*`` (value iteration). Columns of
    ``A`` and ``Q*``: left, right."""
    p, b = np.zeros((K, K)), np.zeros(K)
    for i in range(K - 1):
        for a in (-1, 1):
            j, r, t = chain_step(i, a)
            b[i] += 0.5 * r
            p[i, j] += 0.0 if t else 0.5 * GAMMA
    v = np.linalg.solve(np.eye(K) - p, b)
    adv, q = np.zeros((K, 2)), np.zeros((K, 2))
    for _ in range(200):
        new_a, new_q = np.zeros((K, 2)), np.zeros((K, 2))
        for i in range(K - 1):
            for k, a in enumerate((-1, 1)):
                j, r, t = chain_step(i, a)
                new_a[i, k] = min(0.0, r + (0 if t else GAMMA * (v[j] + adv[j].max())) - v[i])
                new_q[i, k] = r + (0 if t else GAMMA * q[j].max())
        adv, q = new_a, new_q
    return v[:-1], adv[:-1], q[:-1]


def train_on_chain(network: str, steps: int) -> Learner:
    cfg = LearnerConfig(network=network, n_heads=3, hidden=32, gamma=GAMMA, batch_size=32,
                        n_samples=20, act_samples=20)
    learner = Learner(cfg, 1, 1, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(cfg.n_heads):  # every memory: 40 visits of each (state, direction)
        learner.begin_episode()
        for _ in range(40):
            for i in range(K - 1):
                for sign in (-1.0, 1.0):
                    a = sign * rng.uniform(0.05, 1.0)
                    j, r, t = chain_step(i, a)
                    learner.observe([XS[i]], [a], r, [XS[j]], t)
    for _ in range(steps):
        learner.update()
    return learner


def chain_estimates(learner: Learner) -> tuple[np.ndarray, np.ndarray]:
    s = torch.as_tensor(XS[:-1, None], dtype=torch.float32)
    with torch.no_grad():
        heads = np.stack([learner.net.advantage(s, torch.full((K - 1, 1), a)).numpy()
                          for a in (-0.6, 0.6)], axis=-1)  # (H, K - 1, [left, right])
        v = learner.net.value(s).numpy() if learner.cfg.network == "advantage" else None
    return heads, v


def test_advantage_learner_converges_to_the_closed_form_answer():
    """After 1500 updates: V within 0.3 of V_mu (V_mu spans -4.6..-1.7; measured errors
    0.11-0.17 over seeds 0-2), every head's advantage within 0.2 of the fixed point (measured
    0.03-0.08), the optimal action's (right) within 0.05 of 0, and where the true gap is at
    least 0.2 the other action at least 0.1 below it."""
    v_mu, adv, _ = chain_solution()
    heads, v = chain_estimates(train_on_chain("advantage", 1500))
    assert np.abs(v - v_mu).max() < 0.3
    assert np.abs(heads - adv).max() < 0.2
    assert (heads[..., 1] > -0.05).all()
    gap = adv[:, 0] <= -0.2
    assert gap.sum() >= 3
    assert (heads[:, gap, 0] < heads[:, gap, 1] - 0.1).all()


def test_q_net_converges_to_the_optimal_q():
    """The Q-net baseline's heads approach Q* (so max_a Q -> V*) within 0.1 (Q* spans
    -3.2..0; measured errors 0.02-0.03 over seeds 0-2), the greedy action is the optimal one
    everywhere."""
    _, _, q_star = chain_solution()
    heads, _ = chain_estimates(train_on_chain("q", 1500))
    assert np.abs(heads - q_star).max() < 0.1
    assert np.abs(heads.mean(0).max(-1) - q_star.max(-1)).max() < 0.1
    assert (heads.mean(0).argmax(-1) == 1).all()


# -- the flat parameter vector and its optimiser -----------------------------------------------
def test_parameters_are_views_of_one_flat_vector_and_gradients_accumulate_there():
    learner = filled(LearnerConfig(**SMALL))
    flat = learner.flat
    n = sum(p.numel() for p in learner.net.parameters())
    assert flat.numel() == n
    learner.update()
    joined = torch.cat([p.detach().reshape(-1) for p in learner.net.parameters()])
    assert torch.equal(joined, flat.detach())
    grads = torch.cat([p.grad.reshape(-1) for p in learner.net.parameters()])
    assert torch.equal(grads, flat.grad) and flat.grad.abs().sum() > 0


@pytest.mark.parametrize("kind", ["adam", "sgd"])
def test_flat_optimiser_matches_torch_optim(kind):
    from pegexplore.optim import FlatOptimiser

    g = torch.Generator().manual_seed(0)
    mine = torch.nn.Parameter(torch.randn(500, generator=g))
    ref = torch.nn.Parameter(mine.detach().clone())
    opt = FlatOptimiser(mine, kind, 1e-2)
    ref_opt = (torch.optim.Adam if kind == "adam" else torch.optim.SGD)([ref], lr=1e-2)
    for _ in range(30):
        grad = torch.randn(500, generator=g) * (torch.rand(500, generator=g) < 0.5)  # zeros
        mine.grad, ref.grad = grad.clone(), grad.clone()
        opt.step()
        ref_opt.step()
    assert torch.allclose(mine, ref, rtol=1e-5, atol=1e-7)
    with pytest.raises(ValueError, match="optimiser"):
        FlatOptimiser(mine, "rmsprop", 1e-3)  # type: ignore[arg-type]


@pytest.mark.parametrize("change", [dict(loss="huber"), dict(optimiser="sgd"),
                                    dict(target_network="none"), dict(bhat="same"),
                                    dict(spread="std"), dict(gamma=0.5)])
def test_every_option_trains_and_changes_the_result(change):
    base, other = filled(LearnerConfig(**SMALL)), filled(LearnerConfig(**SMALL, **change))
    for learner in (base, other):
        for _ in range(5):
            learner.update()
    assert other.n_updates == 5
    if "spread" in change:  # acting only
        s = np.zeros((3, S))
        assert not np.allclose(base.max_ucb(s), other.max_ucb(s))
    else:
        assert any(not torch.equal(v, params(other)[k]) for k, v in params(base).items())
    if change.get("target_network") == "none":
        assert other.target is other.net


@pytest.mark.parametrize("network", ["advantage", "q"])
def test_act_picks_a_top_scoring_action(network):
    """``act`` is the argmax over its ``act_samples`` (20) candidates: its score beats the
    median of 2,000 uniform actions (the argmax of 20 misses with probability 2^-20; a
    non-argmax candidate misses half the time, at 3 states x 2 criteria)."""
    cfg = LearnerConfig(network=network, **SMALL)
    learner = filled(cfg)
    for _ in range(20):
        learner.update()
    rand = torch.as_tensor(np.random.default_rng(5).uniform(-1, 1, (2000, A)), dtype=torch.float32)
    for s in np.random.default_rng(6).uniform(-1, 1, (3, S)):
        rep = torch.as_tensor(s, dtype=torch.float32).expand(2000, S)
        for criterion in ("ucb", "mean"):
            a = torch.as_tensor(learner.act(s, criterion))[None]
            with torch.no_grad():
                if criterion == "ucb":
                    score = learner.net.ucb(rep, rand, cfg.kappa, cfg.spread)
                    mine = learner.net.ucb(rep[:1], a, cfg.kappa, cfg.spread)
                else:
                    score = learner.net.advantage(rep, rand).mean(0)
                    mine = learner.net.advantage(rep[:1], a).mean(0)
            assert float(mine) >= float(torch.quantile(score, 0.5)), criterion


# (field, the valid extreme(s), the first invalid value beyond, the stated valid range)
_BOUNDS = [
    ("n_heads", [1], 0, ">= 1"),
    ("hidden", [1, 4096], 4097, "in [1, 4096]"),
    ("hidden", [1, 4096], 0, "in [1, 4096]"),
    ("advantage_bias_init", [0.0], -1e-9, ">= 0"),
    ("leaky_slope", [0.0, 0.999], 1.0, "in [0, 1)"),
    ("leaky_slope", [0.0], -1e-9, "in [0, 1)"),
    ("gamma", [0.0, 0.999], 1.0, "in [0, 1)"),
    ("gamma", [0.0], -1e-9, "in [0, 1)"),
    ("lr", [1e-12, 1.0], 1.0 + 1e-9, "in (0, 1]"),
    ("lr", [1.0], 0.0, "in (0, 1]"),
    ("huber_delta", [1e-12], 0.0, "> 0"),
    ("batch_size", [1, 65_536], 65_537, "in [1, 65536]"),
    ("batch_size", [1], 0, "in [1, 65536]"),
    ("updates_per_step", [1, 1000], 1001, "in [1, 1000]"),
    ("updates_per_step", [1], 0, "in [1, 1000]"),
    ("n_samples", [1, 100_000], 100_001, "in [1, 100000]"),
    ("n_samples", [1], 0, "in [1, 100000]"),
    ("act_samples", [1, 100_000], 100_001, "in [1, 100000]"),
    ("act_samples", [1], 0, "in [1, 100000]"),
    ("kappa", [0.0], -1e-9, ">= 0"),
    ("tau", [1e-12, 1.0], 1.0 + 1e-9, "in (0, 1]"),
    ("tau", [1.0], 0.0, "in (0, 1]"),
]


@pytest.mark.parametrize(("field", "valid", "bad", "stated"), _BOUNDS)
def test_each_bound_is_exact_and_the_error_states_the_valid_range(field, valid, bad, stated):
    """LearnerConfig.check: the extremes of each range are accepted, the first value beyond
    is rejected with the one-line message naming the field, the value and the range."""
    extra = {"capacity": 65_536} if field == "batch_size" else \
        {"bhat": "same"} if field == "n_heads" else {}
    for v in valid:
        assert getattr(LearnerConfig(**{field: v, **extra}), field) == v
    with pytest.raises(ConfigError) as err:
        LearnerConfig(**{field: bad, **extra})
    assert str(err.value) == f"{field}={bad!r} is invalid: must be {stated}"


def test_capacity_must_hold_one_batch_and_says_which():
    assert LearnerConfig(batch_size=8, capacity=8).capacity == 8
    with pytest.raises(ConfigError) as err:
        LearnerConfig(batch_size=8, capacity=7)
    assert str(err.value) == "capacity=7 is invalid: must be >= batch_size (8)"
    with pytest.raises(ConfigError) as err:
        LearnerConfig(n_heads=1, bhat="other")
    assert str(err.value) == ("bhat='other' is invalid: must be 'same' when n_heads == 1 "
                              "(no other head to draw)")


# -- every option and every stream reaches its use ---------------------------------------------
LOSS_CASES = [dict(value_target="greedy"), dict(loss="huber", huber_delta=0.25),
              dict(network="q"), dict(value_target="greedy", update_impl="fused"),
              dict(loss="huber", huber_delta=0.25, update_impl="fused")]


@pytest.mark.parametrize("change", LOSS_CASES,
                         ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_reported_losses_are_the_regression_losses_toward_the_targets(change):
    """A gradient step reports each stream's mean loss (``cfg.loss``, ``cfg.huber_delta``)
    toward the Sec. IV targets of ``cfg.value_target``, computed here before the step: head
    b's regression toward ``Q_b - V(s)``, V's toward its target; on both update paths."""
    cfg = LearnerConfig(**SMALL, **change)
    learner = filled(cfg)
    batch, bhat, cands = learner.draw()
    y = compute_targets(learner.target, batch, bhat, cands, cfg.gamma, cfg.value_target)

    def loss(pred, target):
        if cfg.loss == "huber":
            return float(F.huber_loss(pred, target, delta=cfg.huber_delta))
        return float(F.mse_loss(pred, target))

    with torch.no_grad():
        want_heads = loss(learner.net.advantage(batch.obs, batch.action), y.heads)
        if cfg.network == "advantage":
            want_value = loss(learner.net.value(batch.obs), y.value)
            other = "behaviour" if cfg.value_target == "greedy" else "greedy"
            y_other = compute_targets(learner.target, batch, bhat, cands, cfg.gamma, other)
            assert not torch.allclose(y.value, y_other.value, atol=1e-2)  # the choice matters
    stats = learner.gradient_step(batch, bhat, cands)
    assert stats["loss_heads"] == pytest.approx(want_heads, rel=1e-5)
    if cfg.network == "advantage":
        assert stats["loss_value"] == pytest.approx(want_value, rel=1e-5)
    else:
        assert "loss_value" not in stats
    assert stats["n_updates"] == 1.0


@pytest.mark.parametrize("network", ["advantage", "q"])
def test_update_impl_fused_runs_the_fused_step(network):
    """``update_impl="fused"`` takes :class:`~pegexplore.learner.fused.FusedStep`'s update (the same
    losses, gradient and weights bit for bit as that step on a same-seed learner) and agrees
    with the autograd reference up to float rounding."""
    cfg = LearnerConfig(network=network, **SMALL)
    fused = filled(dataclasses.replace(cfg, update_impl="fused"))
    ref, auto = filled(cfg), filled(cfg)
    drawn = fused.draw()
    got, want = fused.gradient_step(*drawn), FusedStep(ref).step(*drawn)
    assert got == want
    assert torch.equal(fused.flat.grad, ref.flat.grad)
    assert torch.equal(fused.flat, ref.flat) and torch.equal(fused.target_flat,
                                                                ref.target_flat)
    auto_stats = auto.gradient_step(*drawn)
    assert auto_stats == pytest.approx(got, rel=1e-5)
    assert close32(auto.flat, fused.flat, 2 * TERMS)  # forward and backward


@pytest.mark.parametrize("update_impl", ["autograd", "fused"])
def test_each_random_draw_comes_from_its_own_named_stream(update_impl):
    """Every draw of ``Learner(cfg, S, A, seed)`` comes from its own stream of
    :mod:`pegexplore.seeding` (initial weights ``learner/init``, batches and ``bhat``
    ``learner/batches``, the targets' candidates ``learner/target-actions``, acting
    ``learner/act``, the planner's fresh candidates ``learner/plan``), and acting uses the
    configured UCB (``kappa``, ``spread``). The cached runs are keyed by config and seed: a
    renamed stream or a draw from torch's global generator would silently change them."""
    seed = 7
    cfg = LearnerConfig(**SMALL, spread="std", kappa=0.5, update_impl=update_impl)
    learner = filled(cfg, seed=seed)
    init = make_network(cfg, S, A, torch_generator(seed, "learner/init"))
    for k, v in init.state_dict().items():
        assert torch.equal(learner.net.state_dict()[k], v), k

    batch, bhat, cands = learner.draw()
    rng = spawn(seed, "learner/batches")
    idx = learner.memory.sample_indices(rng, cfg.batch_size)
    for got, want in zip(batch, learner.memory.gather(idx), strict=True):
        assert torch.equal(got, want)
    assert np.array_equal(bhat.numpy(), draw_bhat(rng, cfg.n_heads, cfg.batch_size, False))
    want = sample_actions(cfg.n_samples, A, torch_generator(seed, "learner/target-actions"))
    assert torch.equal(cands, want)

    for _ in range(20):  # trained a little: UCB differences between candidates >> 1e-6
        learner.update()
    states = np.random.default_rng(1).uniform(-1, 1, (4, S))
    st_ = torch.as_tensor(states, dtype=torch.float32)
    act_gen = torch_generator(seed, "learner/act")
    for s in st_:
        want_a, _ = learner.net.best_action(s[None], cfg.act_samples, "ucb", cfg.kappa,
                                            cfg.spread, generator=act_gen)
        assert np.array_equal(learner.act(s.numpy()), want_a[0].numpy())
    _, want_v = learner.net.best_action(st_, cfg.act_samples, "ucb", cfg.kappa, cfg.spread,
                                        generator=torch_generator(seed, "learner/plan"))
    plan = sample_actions(cfg.act_samples, A, torch_generator(seed, "learner/plan"))
    tol = max(ucb_bound(learner.net.advantage(s.expand(len(plan), S), plan), cfg.kappa,
                        cfg.spread, TERMS) for s in st_)  # the fused path's own kernels
    assert np.abs(learner.max_ucb(states) - want_v.numpy()).max() <= tol
    cands = np.random.default_rng(2).uniform(-1, 1, (30, A))  # a fixed set: no draw at all
    _, want_v = learner.net.best_action(st_, 0, "ucb", cfg.kappa, cfg.spread,
                                        actions=torch.as_tensor(cands, dtype=torch.float32))
    assert np.abs(learner.max_ucb(states, cands) - want_v.numpy()).max() <= tol


@pytest.mark.parametrize("choice", ["cycle", "uniform"])
def test_memory_choice_draws_from_the_memory_stream(choice):
    """An episode's memory is chosen by ``cfg.memory_choice`` from the ``learner/memory``
    stream (:mod:`pegexplore.learner.replay`): ``cycle`` visits every memory once per block of
    ``n_heads`` episodes, ``uniform`` does not (12 blocks of 4 heads: all permutations by
    chance with probability 0.09^12)."""
    seed = 5
    cfg = LearnerConfig(**SMALL, memory_choice=choice)
    learner = Learner(cfg, S, A, seed)
    got = [learner.begin_episode() for _ in range(12 * cfg.n_heads)]
    ref = EnsembleReplay(cfg.n_heads, cfg.capacity, S, A, choice)
    rng = spawn(seed, "learner/memory")
    assert got == [ref.start_episode(rng) for _ in got]
    blocks = np.sort(np.reshape(got, (12, cfg.n_heads)), axis=1)
    assert (blocks == np.arange(cfg.n_heads)).all() == (choice == "cycle")


def test_advantage_output_reaches_the_network():
    """``cfg.advantage_output`` maps the advantage-MLP's output ``x`` to ``A``: with the same
    seed (the same weights, the same ``x``) ``neg_relu`` gives ``-relu(x)``, ``neg_softplus``
    ``-softplus(x)``."""
    s = torch.as_tensor(np.random.default_rng(0).uniform(-1, 1, (64, S)), dtype=torch.float32)
    a = sample_actions(64, A, torch.Generator().manual_seed(1))
    out = {}
    for kind in ("neg_relu", "neg_softplus"):
        learner = Learner(LearnerConfig(**SMALL, advantage_output=kind), S, A, seed=0)
        with torch.no_grad():
            out[kind] = learner.net.advantage(s, a)
    live = out["neg_relu"] < 0  # x = -A there (bias 1.0: most of them)
    assert live.float().mean() > 0.5
    want = -F.softplus(-out["neg_relu"][live])
    assert close32(out["neg_softplus"][live], want, TERMS)
    assert not close32(out["neg_softplus"][live], out["neg_relu"][live], TERMS)


def test_the_polyak_target_is_a_frozen_copy():
    """The target network only moves by Polyak averaging: its parameters take no gradient,
    so its estimates carry no autograd graph (they read as numpy directly) and backprop
    through them fails, unlike the online network's."""
    learner = filled(LearnerConfig(**SMALL))
    learner.update()
    s, a = torch.zeros(2, S), torch.zeros(2, A)
    assert learner.target.value(s).numpy().shape == (2,)
    assert learner.target.advantage(s, a).numpy().shape == (SMALL["n_heads"], 2)
    with pytest.raises(RuntimeError, match="does not require grad"):
        learner.target.value(s).sum().backward()
    assert learner.net.value(s).requires_grad


def test_deepcopy_keeps_references_shared_with_the_learner():
    """``copy.deepcopy`` of a structure holding a learner and its memory gives a copy whose
    memory is that structure's copied memory (one shared object, as in the original), and
    independent of the original."""
    a = filled(LearnerConfig(**SMALL))
    a.update()
    c, mem = copy.deepcopy([a, a.memory])
    assert mem is c.memory and mem is not a.memory
    n = len(a.memory)
    c.observe(np.zeros(S), np.zeros(A), 0.0, np.zeros(S), False)
    assert len(mem) == n + 1 and len(a.memory) == n


class _Payload:
    """An arbitrary pickled object (what a tampered checkpoint could carry)."""


def test_load_refuses_pickled_objects_whatever_the_environment(tmp_path, monkeypatch):
    """``Learner.load`` reads tensors and plain values only (``weights_only=True`` passed
    explicitly, so ``TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD`` cannot turn it off): a checkpoint
    carrying another object is refused, a plain one loads."""
    monkeypatch.setenv("TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD", "1")
    cfg = LearnerConfig(**SMALL)
    a = filled(cfg)
    a.update()
    state = a.state_dict()
    state["extra"] = _Payload()
    torch.save(state, tmp_path / "tampered.pt")
    b = Learner(cfg, S, A, seed=1)
    with pytest.raises(pickle.UnpicklingError, match="Weights only load failed"):
        b.load(tmp_path / "tampered.pt")
    a.save(tmp_path / "plain.pt")
    b.load(tmp_path / "plain.pt")
    for k, v in params(a).items():
        assert torch.equal(v, params(b)[k]), k
