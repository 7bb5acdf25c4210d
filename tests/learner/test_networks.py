"""The bootstrapped advantage network, the Q-net baseline and the UCB (paper Sec. IV, Fig. 2)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from float32 import bound32, close32
from pegexplore.learner.ensemble import BootstrappedEnsemble
from pegexplore.learner.layers import HeadLinear, HeadMLP, count_parameters, sample_actions
from pegexplore.learner.networks import AdvantageEnsemble, QEnsemble, q_head_width

S, A, H, HID = 3, 3, 5, 16
NET_TERMS = max(HID, q_head_width(S, A, H, HID)) * 8
"""Products summed into one head's output across code paths (tests/float32.py), counted
generously: the widest layer input (the Q-net's widened last MLP) times the 8 layers a value
passes (the state- or action-MLP, then the head MLP)."""


def ucb_bound(heads: torch.Tensor, kappa: float, spread: str = "var",
              terms: int = NET_TERMS) -> float:
    """Float32 bound on a mean + ``kappa`` x spread of ``heads`` computed by two code paths:
    each head is off by ``dh = bound32(max|h|, terms)``; the mean by ``dh``, the variance
    (``mean(dev^2)``) by ``2 max|dev| dh <= 4 max|h| dh`` and the std by
    ``max|dev| / std * dh <= sqrt(H) dh`` (``var >= max dev^2 / H``, ``H`` = ``len(heads)``)."""
    h = float(heads.detach().abs().max())
    dh = bound32(h, terms)
    return dh * (1.0 + kappa * (4.0 * h if spread == "var" else len(heads) ** 0.5))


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
        tol = ucb_bound(heads, kappa, spread, terms=H)  # the same heads, mean/var over H
        assert (net.ucb(s, a, kappa, spread) - expected).abs().max() <= tol
        assert not (net.ucb(s, a, kappa + 0.1, spread) - expected).abs().max() <= tol


def test_ucb_default_is_the_papers_variance(net):
    s, a = states(10), sample_actions(10, A, gen(5))
    heads = net.advantage(s, a)
    expected = heads.mean(0) + 1.96 * heads.var(0, correction=0)
    assert (net.ucb(s, a) - expected).abs().max() <= ucb_bound(heads, 1.96, terms=H)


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
        tol = ucb_bound(heads, 0.0 if criterion == "mean" else 1.96)  # grid against pairs
        assert (score[i] - values.max()).abs() <= tol
        chosen = int(torch.nonzero((cands == acts[i]).all(1))[0, 0])  # which candidate it is
        assert values[chosen] >= values.max() - tol  # ... and it is a best one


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
    tol = max(ucb_bound(net.advantage(s[i].expand(30, S), cands), 1.96) for i in range(5))
    assert (v3 - direct).abs().max() <= tol
    assert not torch.allclose(v3, v1)


def test_grid_equals_pairwise_evaluation_with_and_without_autograd(net):
    s, a = states(23), sample_actions(37, A, gen(9))
    net.chunk_bytes = 4 * H * (2 * net.head_hidden + 1) * 100  # chunks of 2 states + 1
    with torch.no_grad():
        fast = net.grid(s, a)
    slow = net.grid(s, a)  # autograd path
    assert slow.requires_grad and fast.shape == (H, 23, 37)
    pairs = net.advantage(s.repeat_interleave(37, 0), a.repeat(23, 1)).view(H, 23, 37)
    assert close32(fast, pairs, NET_TERMS) and close32(slow, pairs, NET_TERMS)
    assert not close32(fast, pairs.roll(1, 2), NET_TERMS)  # another action's values


def test_per_head_batches():
    torch.set_num_threads(1)
    net = AdvantageEnsemble(S, A, H, HID, generator=gen())
    s, a = states(H * 4).view(H, 4, S), sample_actions(H * 4, A, gen(2)).view(H, 4, A)
    out = net.advantage(s, a)
    for b in range(H):
        assert close32(out[b], net.advantage(s[b], a[b])[b], NET_TERMS)
    assert net.value(s).shape == (H, 4)


def test_head_linear_is_one_linear_layer_per_head():
    layer = HeadLinear(4, 3, 2, gen())
    x = torch.randn(4, 5, 3, generator=gen(1))
    y = layer(x)
    for b in range(4):
        w, c = layer.weight[b].detach(), layer.bias[b].detach()
        scale = float((x[b].abs() @ w.abs() + c.abs()).max())
        tol = bound32(scale, 3 + 1)  # 3 inputs and the bias, at the magnitude of the products
        assert (y[b] - (x[b] @ layer.weight[b] + layer.bias[b])).abs().max() <= tol
        assert not (y[b] - (x[b] @ layer.weight[b])).abs().max() <= tol  # without the bias


def test_q_ensemble_value_is_the_greedy_mean_q():
    torch.set_num_threads(1)
    net = QEnsemble(S, A, H, HID, generator=gen())
    s = states(4)
    v = net.value(s, n_samples=50, generator=gen(3))
    cands = sample_actions(50, A, gen(3))  # the same draw as value's
    for i in range(4):
        scores = brute_force_scores(net, s[i], cands, "mean")
        assert float(v[i]) == pytest.approx(scores.max(),
                                            abs=bound32(np.abs(scores).max(), NET_TERMS))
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
        heads = net.advantage(s[i].expand(n_cands, S), cands)
        tol = ucb_bound(heads, kappa if criterion == "ucb" else 0.0, spread)
        assert scores[chosen] >= scores.max() - tol
        assert float(score[i]) == pytest.approx(scores.max(), abs=tol)


# -- plain reference computations, output maps, caches and argument checks ------------------

def mlp_reference(mlp: HeadMLP, head: int, x: torch.Tensor, slope: float) -> torch.Tensor:
    """Head ``head`` of ``mlp`` as the paper's plain MLP (Fig. 2): ``x @ W + b`` per layer,
    leaky ReLU with ``slope`` after the first three, linear last (no batched kernels)."""
    layers = list(mlp.layers)
    for i, layer in enumerate(layers):
        assert isinstance(layer, HeadLinear)
        x = x @ layer.weight[head] + layer.bias[head, 0]
        if i < len(layers) - 1:
            x = torch.nn.functional.leaky_relu(x, slope)
    return x


def heads_reference(net: BootstrappedEnsemble, s: torch.Tensor, a: torch.Tensor,
                    slope: float) -> torch.Tensor:
    """Every head's estimate at the pairs ``(s_n, a_n)`` -> ``(heads, N)``: state-MLP and head
    ``b``'s action-MLP added, head ``b``'s last MLP, then the output map (``A = -g(x)`` for the
    advantage ensemble, the linear ``Q_b`` otherwise)."""
    fs = mlp_reference(net.state_mlp, 0, s, slope)
    out = []
    for b in range(net.n_heads):
        x = mlp_reference(net.head_mlp, b, fs + mlp_reference(net.action_mlp, b, a, slope),
                          slope)[:, 0]
        if isinstance(net, AdvantageEnsemble):
            x = {"neg_relu": lambda t: -torch.relu(t),
                 "neg_softplus": lambda t: -torch.nn.functional.softplus(t),
                 "neg_leaky_relu": lambda t: -torch.nn.functional.leaky_relu(t, slope),
                 }[net.output](x)
        out.append(x)
    return torch.stack(out)


def make_net(kind: str, slope: float | None = None, seed: int = 0,
             **kwargs: Any) -> BootstrappedEnsemble:
    """A small network of ``kind`` (``advantage``, ``q``, or ``base``: the shared class with a
    head width of its own); ``slope=None`` keeps the constructor's default."""
    torch.set_num_threads(1)
    extra: dict[str, Any] = {} if slope is None else {"slope": slope}
    if kind == "advantage":
        return AdvantageEnsemble(S, A, H, HID, generator=gen(seed), **extra, **kwargs)
    if kind == "q":
        return QEnsemble(S, A, H, HID, generator=gen(seed), **extra, **kwargs)
    return BootstrappedEnsemble(S, A, H, HID, 7, generator=gen(seed), **extra, **kwargs)


@pytest.mark.parametrize(("kind", "slope", "output"), [
    ("advantage", 0.2, "neg_relu"), ("advantage", 0.2, "neg_softplus"),
    ("advantage", 0.2, "neg_leaky_relu"), ("advantage", 0.0, "neg_leaky_relu"),
    ("q", 0.2, None), ("q", 0.0, None), ("base", None, None),
])
def test_every_path_matches_the_plain_per_head_reference(kind, slope, output):
    """``advantage``, ``grid`` (autograd and the chunked no-grad path) and ``V`` equal the
    plain per-head MLPs of Fig. 2 with the network's own leaky slope (0 = ReLU is allowed; the
    base class defaults to the paper's 0.01) and its output map ``A = -g(x)``."""
    kwargs: dict[str, Any] = {} if output is None else {"output": output, "output_bias": 0.0}
    net = make_net(kind, slope, **kwargs)
    ref_slope = 0.01 if slope is None else slope
    s, a = states(6, scale=3.0), sample_actions(9, A, gen(11)) * 3.0
    pairs_s, pairs_a = s.repeat_interleave(9, 0), a.repeat(6, 1)
    with torch.no_grad():
        expected = heads_reference(net, pairs_s, pairs_a, ref_slope)
        assert close32(net.advantage(pairs_s, pairs_a), expected, NET_TERMS)
        wrong = heads_reference(net, pairs_s, pairs_a, ref_slope + 0.05)  # another slope
        assert not close32(net.advantage(pairs_s, pairs_a), wrong, NET_TERMS)
        fast = net.grid(s, a, cache=False)
        if isinstance(net, AdvantageEnsemble):
            fs = mlp_reference(net.state_mlp, 0, s, ref_slope)
            v = mlp_reference(net.value_mlp, 0, fs, ref_slope)[:, 0]
            assert close32(net.value(s), v, NET_TERMS)
    assert close32(fast, expected.view(H, 6, 9), NET_TERMS)
    assert close32(net.grid(s, a), expected.view(H, 6, 9), NET_TERMS)
    if output == "neg_leaky_relu" and ref_slope > 0:
        assert (expected > 0).any()  # the leaky output lets A be slightly positive
    elif output is not None:
        assert (expected <= 0).all() and (expected < 0).any()
    if output == "neg_relu":  # pre-activations of both signs: the output maps differ here
        assert (expected == 0).any()


@pytest.mark.parametrize("output_bias", [None, 0.7])
def test_output_bias_starts_every_head_at_minus_output_bias(output_bias):
    """The advantage-MLP's last-layer bias is ``output_bias`` (default 1.0) in every head, so
    with that layer's weights at zero every head gives ``A = -output_bias`` everywhere."""
    kwargs = {} if output_bias is None else {"output_bias": output_bias}
    net = make_net("advantage", **kwargs)
    with torch.no_grad():
        net.head_mlp.layers[-1].weight.zero_()
        adv = net.advantage(states(8, scale=5.0), sample_actions(8, A, gen(12)))
    expected = 1.0 if output_bias is None else output_bias
    assert torch.allclose(adv, torch.full((H, 8), -expected))


def test_q_head_width_is_the_closest_parameter_match():
    """Sec. V-A: the Q-net's last MLP is as wide as makes the parameter counts closest. Only
    the bootstrapped last MLP differs (the state- and action-MLPs are the same), so the Q-net
    has ``heads`` head MLPs of width ``w`` against the ``heads`` advantage MLPs and the value
    MLP; every width is counted on a real HeadMLP, small sizes included."""
    torch.set_num_threads(1)
    cases = [(heads, hidden) for hidden in range(1, 9) for heads in range(1, 7)]
    cases.append((5, 30))  # closest at width 34 (+419 parameters), width 33 at -421
    counts: dict[tuple[int, int], int] = {}
    for heads, hidden in cases:
        for w in range(1, 4 * hidden + 9):
            if (hidden, w) not in counts:
                counts[hidden, w] = count_parameters(HeadMLP(1, hidden, w, 1, 0.01, None))
        gap = {w: abs(heads * counts[hidden, w] - (heads + 1) * counts[hidden, hidden])
               for w in range(1, 4 * hidden + 9)}
        w = q_head_width(S, A, heads, hidden)
        assert w in gap and gap[w] == min(gap.values()), (heads, hidden)
    net_adv, net_q = AdvantageEnsemble(S, A, 2, 4), QEnsemble(S, A, 2, 4)
    assert net_q.head_hidden == q_head_width(S, A, 2, 4)
    one_head = count_parameters(HeadMLP(1, 4, net_q.head_hidden, 1, 0.01, None))
    assert count_parameters(net_q) - count_parameters(net_adv) == (
        2 * one_head - 3 * count_parameters(HeadMLP(1, 4, 4, 1, 0.01, None)))


def test_head_linear_init_is_uniform_in_plus_minus_one_over_sqrt_in():
    """Each head's weights and biases are drawn like torch.nn.Linear's: uniform in
    ``+-1/sqrt(d_in)``, covering the whole interval (not shifted, not one-sided)."""
    layer = HeadLinear(8, 100, 50, gen())
    for p in (layer.weight, layer.bias):
        assert p.abs().max() <= 0.1
        assert p.min() < -0.09 and p.max() > 0.09
    assert not torch.equal(layer.bias[0], layer.bias[1])


def test_error_messages_name_the_bad_argument():
    """Every rejected input is named in the message (the value and the expected shape)."""
    torch.set_num_threads(1)
    sizes = {"state_dim": S, "action_dim": A, "n_heads": H, "hidden": HID, "head_hidden": 7}
    for name in sizes:
        with pytest.raises(ValueError, match=rf"^{name}=0 is invalid: must be a positive"):
            BootstrappedEnsemble(**{**sizes, name: 0})
    with pytest.raises(ValueError, match=r"^slope=1\.0 is invalid"):
        QEnsemble(S, A, H, HID, slope=1.0)
    with pytest.raises(ValueError, match=r"^output='relu' is invalid: must be one of"):
        AdvantageEnsemble(S, A, H, HID, output="relu")  # type: ignore[arg-type]
    net = make_net("advantage")
    with pytest.raises(ValueError, match=r"^s must have 3 columns, got \(4, 4\)$"):
        net.value(torch.zeros(4, 4))
    with pytest.raises(ValueError, match=rf"^s has {H + 1} heads, the network {H}$"):
        net.advantage(torch.zeros(H + 1, 4, S), torch.zeros(H + 1, 4, A))
    for call in (net.advantage, net.grid):
        with pytest.raises(ValueError, match=r"^s must have shape \(N, 3\)"):
            call(torch.zeros(4, S + 1), torch.zeros(4, A))
        with pytest.raises(ValueError, match=r"^a must have shape \(N, 3\)"):
            call(torch.zeros(4, S), torch.zeros(4, A + 1))
    with pytest.raises(ValueError, match=r"^a must have shape \(M, 3\) in grid, got \(5, 2, 3\)$"):
        net.grid(torch.zeros(4, S), torch.zeros(H, 2, A))
    for grad in (True, False):  # per-head state batches are advantage's, not grid's
        with torch.set_grad_enabled(grad), pytest.raises(
                ValueError, match=r"^s must have shape \(N, 3\) in grid, got \(5, 4, 3\)$"):
            net.grid(torch.zeros(H, 4, S), torch.zeros(2, A))
    for bad in (0, -5, 1.5):  # named before the Q-net's width search would trip on it
        with pytest.raises(ValueError, match=rf"^hidden={bad!r} is invalid: must be a positive"):
            QEnsemble(S, A, H, bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^n_heads=0 is invalid: must be a positive"):
        QEnsemble(S, A, 0, HID)
    with pytest.raises(ValueError, match=r"^n_samples=0 is invalid: must be >= 1$"):
        net.best_action(torch.zeros(1, S), n_samples=0)
    acts, _ = net.best_action(torch.zeros(2, S), n_samples=1, generator=gen(4))
    assert torch.equal(acts, sample_actions(1, A, gen(4)).expand(2, A))  # one candidate


def test_default_sample_counts_and_criterion():
    """``best_action`` and the Q-net's greedy ``V`` default to 100 sampled actions (they use
    exactly 100 draws of the generator) and ``best_action`` to the mean criterion."""
    net = make_net("q")
    s = states(4)
    for run in (lambda g: net.best_action(s, generator=g)[1],
                lambda g: net.value(s, generator=g)):
        g_used = gen(3)
        got = run(g_used)
        g_ref = gen(3)
        cands = sample_actions(100, A, g_ref)
        assert torch.equal(torch.rand(4, generator=g_used), torch.rand(4, generator=g_ref))
        with torch.no_grad():
            expected = net.grid(s, cands, cache=False).mean(0).max(1).values
        assert close32(got, expected, NET_TERMS)
    cands = sample_actions(20, A, gen(5))
    assert torch.equal(net.best_action(s, actions=cands)[1],
                       net.best_action(s, criterion="mean", actions=cands)[1])


def count_action_mlp_calls(net: BootstrappedEnsemble) -> list[int]:
    """A one-element counter of the action-MLP's forward passes (a forward hook)."""
    calls = [0]

    def hook(*_: Any) -> None:
        calls[0] += 1

    net.action_mlp.register_forward_hook(hook)
    return calls


def test_grid_reuses_the_action_terms_of_a_fixed_candidate_set(net):
    """The planner evaluates one candidate set many times: without autograd ``grid`` (and
    ``best_action`` with ``actions=``) runs the action-MLP once per set and weight version;
    ``cache=False``, autograd and sampled candidates compute afresh without evicting it."""
    s, cands = states(3), sample_actions(10, A, gen(6))
    calls = count_action_mlp_calls(net)
    with torch.no_grad():
        first = net.grid(s, cands)
        assert torch.equal(net.grid(s, cands.clone()), first) and calls[0] == 1
        net.grid(s, cands, cache=False)
        assert calls[0] == 2
        net.grid(s, sample_actions(10, A, gen(7)))  # another set replaces the cached one
        net.grid(s, cands)
        assert calls[0] == 4
    net.grid(s, cands)  # autograd: fresh terms with a graph
    assert calls[0] == 5
    net.best_action(s, actions=cands)
    net.best_action(s, actions=cands)
    net.best_action(s, generator=gen(8))  # sampled: computed, not cached
    net.best_action(s, generator=gen(9))
    net.best_action(s, actions=cands)  # still the cached terms
    assert calls[0] == 7


def test_autograd_grid_builds_a_fresh_graph_every_call(net):
    """Two gradient steps on the same candidates (the learner's loop) each get their own
    graph: the second backward works and gives the same gradients as the first."""
    s, cands = states(3), sample_actions(10, A, gen(6))
    grads = []
    for _ in range(2):
        net.zero_grad()
        net.grid(s, cands).sum().backward()
        grads.append([p.grad.clone() for p in net.parameters() if p.grad is not None])
    assert len(grads[0]) == 3 * 4 * 2  # state-, action- and head-MLP: 4 layers, W and b
    for g1, g2 in zip(*grads, strict=True):
        assert torch.equal(g1, g2)


def test_grid_is_differentiable_in_the_actions_of_a_frozen_network(net):
    """With frozen weights (a target network) and actions that require gradients, ``grid``
    still builds a graph: d/da of the summed grid equals that of the pairwise advantages."""
    net.requires_grad_(False)
    s = states(1)
    a1 = sample_actions(6, A, gen(6)).requires_grad_(True)
    net.grid(s, a1).sum().backward()
    a2 = a1.detach().clone().requires_grad_(True)
    net.advantage(s.expand(6, S), a2).sum().backward()
    assert a1.grad is not None and a2.grad is not None
    assert close32(a1.grad, a2.grad, 2 * NET_TERMS)  # forward and backward


def fresh_grid(net: BootstrappedEnsemble, s: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
    """The grid from the current weights by the autograd path (no cache involved)."""
    return net.grid(s, a, cache=False).detach()


def test_weights_changed_and_load_state_dict_invalidate_the_cached_terms(net):
    """Writes through ``.data`` (as the flat-vector optimiser does) bypass the version
    counters: after ``weights_changed()`` the grid is the new weights' grid, each time it is
    called; ``cache=False`` never uses stale terms; in-place writes to the head layers and
    ``load_state_dict`` are detected without it."""
    s, cands = states(3), sample_actions(10, A, gen(6))
    for layers in (net.action_mlp.layers, net.head_mlp.layers, net.head_mlp.layers):
        with torch.no_grad():
            net.grid(s, cands)  # fills the caches
        for layer in layers:
            layer.weight.data.mul_(1.5)
        with torch.no_grad():
            assert close32(net.grid(s, cands, cache=False), fresh_grid(net, s, cands), NET_TERMS)
            net.weights_changed()
            assert close32(net.grid(s, cands), fresh_grid(net, s, cands), NET_TERMS)
    with torch.no_grad():
        net.grid(s, cands)
        net.head_mlp.layers[2].weight.mul_(2.0)  # in place: the version counter moves
        assert close32(net.grid(s, cands), fresh_grid(net, s, cands), NET_TERMS)
    other = type(net)(S, A, H, HID, generator=gen(42))
    with torch.no_grad():
        other.grid(s, cands)
        other.load_state_dict(net.state_dict())
        assert close32(other.grid(s, cands), fresh_grid(net, s, cands), NET_TERMS)
    partial = {k: v for k, v in net.state_dict().items() if not k.startswith("head_mlp")}
    result = other.load_state_dict(partial, strict=False)
    assert result.missing_keys and all(k.startswith("head_mlp") for k in result.missing_keys)


def test_grid_from_features_equals_grid(net):
    """The learner's entry point: state and action features in, the same grid out."""
    s, cands = states(4), sample_actions(7, A, gen(6))
    with torch.no_grad():
        g = net.grid_from_features(net.state_features(s), net.action_features(cands))
        assert close32(g, net.grid(s, cands, cache=False), NET_TERMS)
    assert close32(net.grid_from_features(net.state_features(s), net.action_features(cands)),
                   g, NET_TERMS)


def test_chunk_rows_fill_but_do_not_exceed_chunk_bytes(net):
    """``chunk_rows`` is the largest row count whose two float32 work buffers
    (``heads x rows x h`` and ``heads x rows x (h + 1)``) fit in ``chunk_bytes``, at least 1."""
    row_bytes = 4 * H * (2 * net.head_hidden + 1)
    for chunk_bytes in (1, row_bytes - 1, row_bytes, 3 * row_bytes + 5, 1_300_000):
        net.chunk_bytes = chunk_bytes
        rows = net.chunk_rows()
        assert rows >= 1
        assert rows == 1 or rows * row_bytes <= chunk_bytes < (rows + 1) * row_bytes
    net.chunk_bytes = 3 * row_bytes + 5
    assert net.chunk_rows() == 3
