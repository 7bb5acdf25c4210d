"""The bootstrapped advantage network, the Q-net baseline and the UCB (paper Sec. IV, Fig. 2)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from pegexplore.networks import (
    AdvantageEnsemble,
    HeadLinear,
    QEnsemble,
    count_parameters,
    sample_actions,
)

S, A, H, HID = 3, 3, 5, 16


def gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


@pytest.fixture(params=["advantage", "q"])
def net(request):
    torch.set_num_threads(1)
    cls = AdvantageEnsemble if request.param == "advantage" else QEnsemble
    return cls(S, A, H, HID, generator=gen())


def states(n: int, scale: float = 1.0, seed: int = 1) -> torch.Tensor:
    return sample_actions(n, S, gen(seed)) * scale


def test_advantage_is_never_positive():
    torch.set_num_threads(1)
    net = AdvantageEnsemble(S, A, H, HID, generator=gen(), output_bias=-0.5)  # many zeros
    for scale in (1.0, 10.0, 1000.0):
        s, a = states(300, scale), sample_actions(300, A, gen(2)) * scale
        adv = net.advantage(s, a)
        assert adv.shape == (H, 300)
        assert (adv <= 0).all()
        assert (net.grid(s[:7], a[:50]) <= 0).all()
    assert (adv < 0).any() and (adv == 0).any()  # the ReLU really cuts


def test_exactly_one_value_stream_shared_state_mlp():
    torch.set_num_threads(1)
    net = AdvantageEnsemble(S, A, H, HID, generator=gen())
    assert net.state_mlp.heads == 1 and net.value_mlp.heads == 1
    assert net.action_mlp.heads == H and net.head_mlp.heads == H
    assert len(net.state_mlp.layers) == len(net.value_mlp.layers) == 4
    assert len(net.action_mlp.layers) == len(net.head_mlp.layers) == 4
    s = states(20)
    v = net.value(s)
    assert v.shape == (20,)
    with torch.no_grad():  # the bootstrapped lower part does not feed V
        for p in [*net.action_mlp.parameters(), *net.head_mlp.parameters()]:
            p.add_(1.0)
    assert torch.equal(net.value(s), v)


def test_heads_are_initialised_independently(net):
    w = net.head_mlp.layers[1].weight
    assert not torch.equal(w[0], w[1])
    out = net.advantage(states(50), sample_actions(50, A, gen(3)))
    for b in range(1, H):
        assert not torch.allclose(out[0], out[b])
    same = type(net)(S, A, H, HID, generator=gen())
    for p, q in zip(net.parameters(), same.parameters(), strict=True):
        assert torch.equal(p, q)


@pytest.mark.parametrize("heads", [1, 2, 3, 5, 10])
@pytest.mark.parametrize("hidden", [16, 24, 32, 48, 64, 100, 128])
def test_parameter_counts_match_within_two_percent(heads, hidden):
    """One unit of the Q-MLP's width moves its count by about 4 / hidden of a head, so
    below hidden 16 a 2% match is not always possible (see q_head_width)."""
    n_adv = count_parameters(AdvantageEnsemble(S, A, heads, hidden))
    n_q = count_parameters(QEnsemble(S, A, heads, hidden))
    assert abs(n_q - n_adv) / n_adv <= 0.02
    assert QEnsemble(S, A, heads, hidden).head_hidden > hidden  # the last MLP is widened


@pytest.mark.parametrize("spread", ["var", "std"])
def test_ucb_is_mean_plus_kappa_times_spread(net, spread):
    s, a = states(40), sample_actions(40, A, gen(4))
    heads = net.advantage(s, a)
    mean = heads.mean(0)
    var = ((heads - mean) ** 2).mean(0)
    bonus = var if spread == "var" else var.sqrt()
    for kappa in (0.0, 1.96, 5.0):
        expected = mean + kappa * bonus
        assert torch.allclose(net.ucb(s, a, kappa, spread), expected, atol=1e-6)


def test_ucb_default_is_the_papers_variance(net):
    s, a = states(10), sample_actions(10, A, gen(5))
    heads = net.advantage(s, a)
    expected = heads.mean(0) + 1.96 * heads.var(0, correction=0)
    assert torch.allclose(net.ucb(s, a), expected, atol=1e-6)


@pytest.mark.parametrize("criterion", ["mean", "ucb"])
def test_best_action_is_the_best_sampled_one(net, criterion):
    s = states(6)
    acts, score = net.best_action(s, n_samples=64, criterion=criterion, generator=gen(7))
    assert acts.shape == (6, A) and score.shape == (6,)
    assert (acts.abs() <= 1).all()
    cands = sample_actions(64, A, gen(7))  # the same draw
    for i in range(6):
        rep = s[i].expand(64, S)
        heads = net.advantage(rep, cands)
        values = heads.mean(0) if criterion == "mean" else net.ucb(rep, cands)
        assert torch.allclose(score[i], values.max(), atol=1e-5)
        chosen = int(torch.nonzero((cands == acts[i]).all(1))[0, 0])  # which candidate it is
        assert values[chosen] >= values.max() - 1e-5  # ... and it is a best one


def test_best_action_with_a_fixed_candidate_set_is_deterministic(net):
    s, cands = states(5), sample_actions(30, A, gen(8))
    a1, v1 = net.best_action(s, criterion="ucb", actions=cands)
    a2, v2 = net.best_action(s, criterion="ucb", actions=cands)  # cached action terms
    assert torch.equal(a1, a2) and torch.equal(v1, v2)
    for i in range(5):
        assert any(torch.equal(a1[i], c) for c in cands)
    with torch.no_grad():  # changed weights invalidate the cache
        net.action_mlp.layers[0].weight.mul_(3.0)
    _, v3 = net.best_action(s, criterion="ucb", actions=cands)
    direct = torch.stack([net.ucb(s[i].expand(30, S), cands).max() for i in range(5)])
    assert torch.allclose(v3, direct, atol=1e-5)
    assert not torch.allclose(v3, v1)


def test_grid_equals_pairwise_evaluation_with_and_without_autograd(net):
    s, a = states(23), sample_actions(37, A, gen(9))
    net.chunk_bytes = 4 * H * (2 * net.head_hidden + 1) * 100  # chunks of 2 states + 1
    with torch.no_grad():
        fast = net.grid(s, a)
    slow = net.grid(s, a)  # autograd path
    assert slow.requires_grad and fast.shape == (H, 23, 37)
    pairs = net.advantage(s.repeat_interleave(37, 0), a.repeat(23, 1)).view(H, 23, 37)
    assert torch.allclose(fast, pairs, atol=1e-5)
    assert torch.allclose(slow, pairs, atol=1e-5)


def test_per_head_batches():
    torch.set_num_threads(1)
    net = AdvantageEnsemble(S, A, H, HID, generator=gen())
    s, a = states(H * 4).view(H, 4, S), sample_actions(H * 4, A, gen(2)).view(H, 4, A)
    out = net.advantage(s, a)
    for b in range(H):
        assert torch.allclose(out[b], net.advantage(s[b], a[b])[b], atol=1e-6)
    assert net.value(s).shape == (H, 4)


def test_head_linear_is_one_linear_layer_per_head():
    layer = HeadLinear(4, 3, 2, gen())
    x = torch.randn(4, 5, 3, generator=gen(1))
    y = layer(x)
    for b in range(4):
        assert torch.allclose(y[b], x[b] @ layer.weight[b] + layer.bias[b], atol=1e-6)


def test_q_ensemble_value_is_the_greedy_mean_q():
    torch.set_num_threads(1)
    net = QEnsemble(S, A, H, HID, generator=gen())
    s = states(4)
    v = net.value(s, n_samples=50, generator=gen(3))
    cands = sample_actions(50, A, gen(3))  # the same draw as value's
    for i in range(4):
        scores = brute_force_scores(net, s[i], cands, "mean")
        assert float(v[i]) == pytest.approx(scores.max(), abs=1e-5)
    assert (net.advantage(s, sample_actions(4, A, gen(1))) > 0).any()  # no sign constraint


def test_bad_input_raises(net):
    with pytest.raises(ValueError, match="s must have shape"):
        net.advantage(torch.zeros(4, S + 1), torch.zeros(4, A))
    with pytest.raises(ValueError, match="different numbers of rows"):
        net.advantage(torch.zeros(4, S), torch.zeros(5, A))
    with pytest.raises(ValueError, match="heads"):
        net.advantage(torch.zeros(H + 1, 4, S), torch.zeros(H + 1, 4, A))
    with pytest.raises(ValueError, match="criterion"):
        net.best_action(torch.zeros(1, S), criterion="max")
    with pytest.raises(ValueError, match="spread"):
        net.ucb(torch.zeros(1, S), torch.zeros(1, A), spread="iqr")
    with pytest.raises(ValueError, match="n_heads"):
        AdvantageEnsemble(S, A, 0, HID)
    with pytest.raises(ValueError, match="slope"):
        QEnsemble(S, A, H, HID, slope=1.5)


def brute_force_scores(net, s: torch.Tensor, cands: torch.Tensor, criterion: str,
                       kappa: float = 1.96, spread: str = "var") -> np.ndarray:
    """Each candidate's mean or UCB at state ``s (S,)``, one network call per pair and the
    statistics in numpy (independent of ``grid`` and ``ucb_from_heads``)."""
    out = []
    with torch.no_grad():
        for a in cands:
            heads = net.advantage(s[None], a[None])[:, 0].double().numpy()  # (H,)
            mean, var = heads.mean(), ((heads - heads.mean()) ** 2).mean()
            out.append(mean if criterion == "mean" else
                       mean + kappa * (var if spread == "var" else np.sqrt(var)))
    return np.array(out)


@given(seed=st.integers(0, 2**16), n_states=st.integers(1, 4), n_cands=st.integers(1, 40),
       network=st.sampled_from(["advantage", "q"]), criterion=st.sampled_from(["mean", "ucb"]),
       kappa=st.floats(0.0, 5.0, allow_subnormal=False),  # another import may set FTZ
       spread=st.sampled_from(["var", "std"]))
def test_best_action_is_the_brute_force_argmax(seed, n_states, n_cands, network, criterion,
                                               kappa, spread):
    torch.set_num_threads(1)
    cls = AdvantageEnsemble if network == "advantage" else QEnsemble
    net = cls(S, A, H, HID, generator=gen(seed))
    s, cands = states(n_states, seed=seed + 1), sample_actions(n_cands, A, gen(seed + 2))
    acts, score = net.best_action(s, criterion=criterion, kappa=kappa, spread=spread,
                                  actions=cands)
    for i in range(n_states):
        scores = brute_force_scores(net, s[i], cands, criterion, kappa, spread)
        matches = torch.nonzero((cands == acts[i]).all(1))
        assert len(matches), "best_action returned an action that is not a candidate"
        chosen = int(matches[0, 0])
        assert scores[chosen] >= scores.max() - 1e-5
        assert float(score[i]) == pytest.approx(scores.max(), abs=1e-5)
