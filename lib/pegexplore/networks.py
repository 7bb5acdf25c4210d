"""Bootstrapped advantage networks and the bootstrapped Q-net baseline (paper Sec. IV, Fig. 2).

:class:`AdvantageEnsemble` is the network of Fig. 2: four MLPs, each of 4 fully connected layers
(leaky ReLU after the first three, linear last). The state-MLP encodes ``s``, the action-MLP
encodes ``a``; their outputs are added element-wise and fed to the advantage-MLP, whose output
goes through a ReLU and is negated, so ``A(s, a) <= 0``. The state-MLP's output also feeds the
value-MLP, giving the single ``V(s)``. The action-MLP and the advantage-MLP ("the lower part")
are bootstrapped: ``n_heads`` independently initialised copies, giving ``n_heads`` advantage
estimates and one ``V``.

:class:`QEnsemble` is the ablation's "Q-net" (Sec. V-A): the same layout without the V/A split;
the bootstrapped last MLP predicts ``Q_b(s, a)`` (linear output) and is widened
(:func:`q_head_width`) so the total parameter count matches :class:`AdvantageEnsemble`'s.

Both share one interface: :meth:`~BootstrappedEnsemble.advantage` gives every head's estimate
(for :class:`QEnsemble`, its ``Q`` heads: "advantage" names the bootstrapped quantity the UCB and
the greedy policy are built on), :meth:`~BootstrappedEnsemble.ucb` the upper confidence bound
(Sec. IV, eq. after (1), footnote 1), :meth:`~BootstrappedEnsemble.best_action` the argmax over
sampled actions. Every head is computed in one batched matmul over a leading head dimension
(:class:`HeadLinear`), never in a Python loop over heads.

Evaluating many actions per state (the targets' argmax, the UCB policy, the planner's
objective) uses the linearity of the advantage-MLP's first layer: with state features ``f_s``
and action features ``f_a``, ``W (f_s + f_a) + c = (W f_s + c) + W f_a``, so the first layer is
computed once per state and once per action and combined by a broadcast add; only layers 2-4
run on the ``heads x states x actions`` rows. This is exact (up to float rounding) and removes a
third of the hot matmuls.
"""

from __future__ import annotations

import itertools
import math
from typing import Any, Literal, cast

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = [
    "ADVANTAGE_OUTPUTS",
    "AdvantageEnsemble",
    "AdvantageOutput",
    "BootstrappedEnsemble",
    "HeadLinear",
    "HeadMLP",
    "QEnsemble",
    "count_parameters",
    "q_head_width",
    "sample_actions",
]

Criterion = Literal["mean", "ucb"]
Spread = Literal["var", "std"]
AdvantageOutput = Literal["neg_relu", "neg_softplus", "neg_leaky_relu"]
"""Map from the advantage-MLP's linear output ``x`` to ``A``: ``neg_relu`` = ``-ReLU(x)``, the
paper's (Sec. IV; zero gradient for ``x < 0``: a head there is dead); ``neg_softplus`` =
``-softplus(x)`` (smooth, ``A < 0``, never a zero gradient); ``neg_leaky_relu`` =
``-LeakyReLU(x)`` with the network's leaky slope (``A`` may be slightly positive)."""
ADVANTAGE_OUTPUTS: tuple[str, ...] = ("neg_relu", "neg_softplus", "neg_leaky_relu")


def count_parameters(module: nn.Module) -> int:
    """Total number of scalar parameters of ``module``."""
    return sum(p.numel() for p in module.parameters())


def sample_actions(n: int, action_dim: int, generator: torch.Generator | None = None) -> Tensor:
    """``n`` actions drawn uniformly from ``[-1, 1]^action_dim`` -> ``(n, action_dim)``."""
    return torch.rand(n, action_dim, generator=generator).mul_(2.0).sub_(1.0)


class HeadLinear(nn.Module):
    """``heads`` independent fully connected layers applied in one batched matmul.

    ``x (heads, N, in) -> (heads, N, out)`` via ``torch.baddbmm``; each head's weights are drawn
    independently, like :class:`torch.nn.Linear` (uniform in ``+-1/sqrt(in)``).
    """

    def __init__(self, heads: int, d_in: int, d_out: int, generator: torch.Generator | None):
        super().__init__()
        bound = 1.0 / math.sqrt(d_in)
        self.weight = nn.Parameter(torch.empty(heads, d_in, d_out))
        self.bias = nn.Parameter(torch.empty(heads, 1, d_out))
        with torch.no_grad():
            nn.init.uniform_(self.weight, -bound, bound, generator=generator)
            nn.init.uniform_(self.bias, -bound, bound, generator=generator)

    def forward(self, x: Tensor) -> Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


class HeadMLP(nn.Module):
    """The paper's MLP (Fig. 2): 4 fully connected layers, leaky ReLU on the first three,
    linear last, as ``heads`` independent copies evaluated together.

    ``x (heads, N, d_in) -> (heads, N, d_out)``.
    """

    def __init__(
        self,
        heads: int,
        d_in: int,
        hidden: int,
        d_out: int,
        slope: float,
        generator: torch.Generator | None,
    ):
        super().__init__()
        self.heads = heads
        self.slope = slope
        dims = [d_in, hidden, hidden, hidden, d_out]
        self.layers = nn.ModuleList(
            HeadLinear(heads, a, b, generator) for a, b in itertools.pairwise(dims)
        )

    def weights(self) -> list[tuple[Tensor, Tensor]]:
        """``(weight, bias)`` of each layer, the Parameter objects themselves (kept in a plain
        list: the hot paths call ``baddbmm`` on them without module-call overhead)."""
        wb = self.__dict__.get("_wb")
        if wb is None:
            wb = self.__dict__["_wb"] = [(ly.weight, ly.bias) for ly in self.layers]
        return wb

    def layer(self, i: int) -> HeadLinear:
        """Layer ``i`` (typed: indexing the ``ModuleList`` gives a plain ``Module``)."""
        return cast(HeadLinear, self.layers[i])

    def forward(self, x: Tensor) -> Tensor:
        return self.forward_layers(x, 0)

    def forward_layers(self, x: Tensor, start: int) -> Tensor:
        """Layers ``start``.. on the input ``x`` of layer ``start``."""
        wb = self.weights()
        for w, b in wb[start:-1]:
            x = F.leaky_relu(torch.baddbmm(b, x, w), self.slope)
        w, b = wb[-1]
        return torch.baddbmm(b, x, w)

    def forward_from_first(self, h1: Tensor) -> Tensor:
        """Layers 2-4 given the first layer's pre-activation ``h1 (heads, R, hidden)``."""
        return self.forward_layers(F.leaky_relu(h1, self.slope), 1)


def _positive_ints(**sizes: Any) -> None:
    """A one-line error naming the first size that is not a positive integer."""
    for name, v in sizes.items():
        if not isinstance(v, int) or v < 1:
            raise ValueError(f"{name}={v!r} is invalid: must be a positive integer")


class BootstrappedEnsemble(nn.Module):
    """Shared part of :class:`AdvantageEnsemble` and :class:`QEnsemble`.

    A single state-MLP (``state_dim -> hidden``), ``n_heads`` action-MLPs
    (``action_dim -> hidden``) and ``n_heads`` head-MLPs (``hidden -> head_hidden -> 1``) whose
    output goes through :meth:`_output`. States are ``(N, state_dim)`` or, for per-head batches,
    ``(n_heads, N, state_dim)``; actions likewise, in ``[-1, 1]``.
    """

    has_value: bool = False
    """Whether the network has a separate value stream (the paper's split)."""

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        n_heads: int,
        hidden: int,
        head_hidden: int,
        slope: float = 0.01,
        generator: torch.Generator | None = None,
    ):
        super().__init__()
        _positive_ints(state_dim=state_dim, action_dim=action_dim, n_heads=n_heads,
                       hidden=hidden, head_hidden=head_hidden)
        if not 0.0 <= slope < 1.0:
            raise ValueError(f"slope={slope!r} is invalid: must be in [0, 1)")
        self.state_dim, self.action_dim, self.n_heads = state_dim, action_dim, n_heads
        self.hidden, self.head_hidden = hidden, head_hidden
        self.state_mlp = HeadMLP(1, state_dim, hidden, hidden, slope, generator)
        self.action_mlp = HeadMLP(n_heads, action_dim, hidden, hidden, slope, generator)
        self.head_mlp = HeadMLP(n_heads, hidden, head_hidden, 1, slope, generator)

    # -- building blocks ------------------------------------------------------------------
    def _output(self, x: Tensor) -> Tensor:
        """Map the head-MLP's linear output to the head's estimate (identity here)."""
        return x

    def state_features(self, s: Tensor) -> Tensor:
        """State-MLP output ``(..., state_dim) -> (..., hidden)`` (one shared MLP)."""
        lead = s.shape[:-1]
        return self.state_mlp(s.reshape(1, -1, self.state_dim)).reshape(*lead, self.hidden)

    def action_features(self, a: Tensor) -> Tensor:
        """Every head's action-MLP output: ``(M, A)`` or ``(heads, M, A)`` ->
        ``(heads, M, hidden)``."""
        if a.dim() == 2:
            a = a.expand(self.n_heads, *a.shape)
        return self.action_mlp(a)

    def _check(self, x: Tensor, dim: int, what: str) -> None:
        if x.dim() not in (2, 3) or x.shape[-1] != dim:
            raise ValueError(
                f"{what} must have shape (N, {dim}) or ({self.n_heads}, N, {dim}), "
                f"got {tuple(x.shape)}"
            )
        if x.dim() == 3 and x.shape[0] != self.n_heads:
            raise ValueError(f"{what} has {x.shape[0]} heads, the network {self.n_heads}")

    def heads_from_features(self, fs: Tensor, fa: Tensor) -> Tensor:
        """Every head's estimate for paired features: ``fs``, ``fa`` broadcastable to
        ``(heads, N, hidden)`` -> ``(heads, N)``."""
        first = self.head_mlp.layer(0)
        h1 = torch.baddbmm(first.bias, (fs + fa).expand(self.n_heads, -1, -1), first.weight)
        return self._output(self.head_mlp.forward_from_first(h1)).squeeze(-1)

    def advantage(self, s: Tensor, a: Tensor) -> Tensor:
        """Every head's estimate at the pairs ``(s_n, a_n)``: ``(heads, N)``.

        ``s (N, S)`` or ``(heads, N, S)``, ``a (N, A)`` or ``(heads, N, A)``; a 3-D input gives
        each head its own batch (head ``b`` sees ``s[b], a[b]``), as in the per-head updates.
        For :class:`QEnsemble` the heads are its Q estimates.
        """
        self._check(s, self.state_dim, "s")
        self._check(a, self.action_dim, "a")
        if s.shape[-2] != a.shape[-2]:
            raise ValueError(f"s and a hold different numbers of rows: {s.shape}, {a.shape}")
        return self.heads_from_features(self.state_features(s), self.action_features(a))

    def grid_from_features(self, fs: Tensor, fa: Tensor) -> Tensor:
        """Every head's estimate for every state x every action, one batched pass.

        ``fs (N, hidden)`` state features, ``fa (heads, M, hidden)`` action features
        -> ``(heads, N, M)``. The first head layer is split over the sum (module docstring).
        """
        return self._grid_from_terms(fs, torch.bmm(fa, self.head_mlp.layer(0).weight))

    def grid(self, s: Tensor, a: Tensor, cache: bool = True) -> Tensor:
        """Every head's estimate at every state ``s (N, S)`` x action ``a (M, A)``:
        ``(heads, N, M)``. Without autograd and with ``cache``, the action-side terms of the
        last candidate set are reused while the weights are unchanged (the planner evaluates
        one fixed set hundreds of times)."""
        self._check(s, self.state_dim, "s")
        self._check(a, self.action_dim, "a")
        for x, rows, dim, what in ((s, "N", self.state_dim, "s"), (a, "M", self.action_dim, "a")):
            if x.dim() != 2:  # grid has no per-head batches (advantage has)
                raise ValueError(f"{what} must have shape ({rows}, {dim}) in grid, "
                                 f"got {tuple(x.shape)}")
        return self._grid_from_terms(self.state_features(s), self._action_terms(a, cache))

    def _action_terms(self, a: Tensor, cache: bool) -> Tensor:
        """Action-MLP then the first head layer (no bias) on candidates ``a (M, A)`` ->
        ``(heads, M, head_hidden)``; cached without autograd (see :meth:`grid`)."""
        first = self.head_mlp.layer(0).weight
        if torch.is_grad_enabled() or not cache:
            return torch.bmm(self.action_features(a), first)
        key = self._weights_key()
        cached = self.__dict__.get("_action_cache")
        if cached is not None and cached[0] == key and torch.equal(cached[1], a):
            return cached[2]
        pa = torch.bmm(self.action_features(a), first)
        self.__dict__["_action_cache"] = (key, a.clone(), pa)
        return pa

    def weights_changed(self) -> None:
        """Invalidate the caches of derived weights (:meth:`grid`). Needed after writes that
        bypass the parameters' version counters: fused optimiser kernels and writes through
        a flat vector the parameters are views of (the learner calls it after every step).
        Ordinary in-place changes and :meth:`load_state_dict` are detected by themselves."""
        self.__dict__["_generation"] = self.__dict__.get("_generation", 0) + 1

    def load_state_dict(self, *args: Any, **kwargs: Any) -> Any:
        self.weights_changed()
        return super().load_state_dict(*args, **kwargs)

    def _weights_key(self) -> tuple[int, int]:
        """Changes whenever the weights may have: the generation (:meth:`weights_changed`)
        and the sum of the parameters' in-place version counters (which only grow)."""
        params = self.__dict__.get("_param_list")
        if params is None:
            params = self.__dict__["_param_list"] = list(self.parameters())
        return self.__dict__.get("_generation", 0), sum(p._version for p in params)

    def _grid_from_terms(self, fs: Tensor, pa: Tensor) -> Tensor:
        first = self.head_mlp.layer(0)
        n, m = fs.shape[0], pa.shape[1]
        ps = torch.baddbmm(first.bias, fs.expand(self.n_heads, -1, -1), first.weight)
        if not (torch.is_grad_enabled() and (ps.requires_grad or pa.requires_grad)):
            return self._grid_no_grad(ps, pa)
        h1 = (ps.unsqueeze(2) + pa.unsqueeze(1)).view(self.n_heads, n * m, self.head_hidden)
        return self._output(self.head_mlp.forward_from_first(h1)).view(self.n_heads, n, m)

    chunk_bytes: int = 1_300_000
    """Size of the two work buffers of :meth:`_grid_no_grad` together: they should stay in
    the core's L2 cache (2 MB here; measured best at hidden 32 and 64 with 10 heads)."""

    def chunk_rows(self) -> int:
        """Rows per head per chunk of :meth:`_grid_no_grad` (from :attr:`chunk_bytes`)."""
        return max(1, self.chunk_bytes // (4 * self.n_heads * (2 * self.head_hidden + 1)))

    def _grid_no_grad(self, ps: Tensor, pa: Tensor) -> Tensor:
        """The grid's layers 1-4 without autograd, chunked over states.

        ``ps (heads, N, h)`` (first layer on the states, bias included), ``pa (heads, M, h)``
        (first layer on the actions) -> ``(heads, N, M)``. Each chunk of states goes through
        the broadcast add, the leaky ReLUs and layers 2-4 in two reused buffers (``out=``
        everywhere: no allocation or copy of the big activations), small enough to stay in
        cache. The activations' buffer carries a constant column of ones and the weights
        their bias as an extra row, so each layer is one plain ``bmm`` over the head
        dimension, without a separate pass writing the bias.
        """
        heads, n, h = ps.shape
        m = pa.shape[1]
        slope = self.head_mlp.slope
        weights = self._augmented_weights()
        chunks = -(-n // max(1, self.chunk_rows() // m))
        c = -(-n // chunks)  # balanced chunks of at most chunk_rows // m states
        out = torch.empty(heads, n, m)
        leaky = torch.ops.aten.leaky_relu.out
        for i in range(0, n, c):
            k = min(c, n - i)
            x, y1 = self._buffers_for(heads, k * m, h)
            y = y1[..., :h]
            torch.add(ps[:, i : i + k].unsqueeze(2), pa.unsqueeze(1), out=x.view(heads, k, m, h))
            leaky(x, slope, out=y)
            for w in weights[:-1]:
                torch.bmm(y1, w, out=x)
                leaky(x, slope, out=y)
            out[:, i : i + k] = torch.bmm(y1, weights[-1]).view(heads, k, m)
        return self._output(out)

    def _augmented_weights(self) -> list[Tensor]:
        """``[W; b]`` of head layers 2-4, ``(heads, in + 1, out)``, cached per weight version."""
        key = self._weights_key()
        cached = self.__dict__.get("_augmented")
        if cached is None or cached[0] != key:
            with torch.no_grad():
                cached = (key, [torch.cat(wb, 1) for wb in self.head_mlp.weights()[1:]])
            self.__dict__["_augmented"] = cached
        return cached[1]

    def _buffers_for(self, heads: int, rows: int, h: int) -> tuple[Tensor, Tensor]:
        """Work buffers ``(heads, rows, h)`` and ``(heads, rows, h + 1)`` (last column ones),
        kept between calls (not parameters, not saved)."""
        cache = self.__dict__.setdefault("_work_buffers", {})
        key = (heads, rows, h, torch.is_inference_mode_enabled())
        if key not in cache:
            if len(cache) > 8:
                cache.clear()
            cache[key] = (torch.empty(heads, rows, h), torch.ones(heads, rows, h + 1))
        return cache[key]

    # -- the paper's quantities ------------------------------------------------------------
    def value(self, s: Tensor) -> Tensor:
        """``V(s)`` for ``s (N, S)`` -> ``(N,)``."""
        raise NotImplementedError

    def ucb(self, s: Tensor, a: Tensor, kappa: float = 1.96, spread: Spread = "var") -> Tensor:
        """``UCB(s, a) = mu(s, a) + kappa * sigma^2(s, a)`` over heads (Sec. IV, footnote 1)
        -> ``(N,)``; ``spread="std"`` uses ``sigma`` instead of the paper's variance."""
        return ucb_from_heads(self.advantage(s, a), kappa, spread)

    def best_action(
        self,
        s: Tensor,
        n_samples: int = 100,
        criterion: Criterion = "mean",
        kappa: float = 1.96,
        spread: Spread = "var",
        generator: torch.Generator | None = None,
        actions: Tensor | None = None,
    ) -> tuple[Tensor, Tensor]:
        """The argmax over sampled actions of the mean estimate or the UCB (Sec. IV).

        For ``s (N, S)`` draws ``n_samples`` uniform actions in ``[-1, 1]^A`` (one set per call,
        shared by the N states), or uses the fixed set ``actions (M, A)``, evaluates all of them
        for every state in one batched pass and returns ``(actions (N, A), scores (N,))``: each
        state's best action and its score (computed in ``torch.inference_mode``: no
        gradients).
        """
        if criterion not in ("mean", "ucb"):
            raise ValueError(f"criterion={criterion!r} is invalid: must be 'mean' or 'ucb'")
        given = actions is not None
        if actions is None:
            if n_samples < 1:
                raise ValueError(f"n_samples={n_samples!r} is invalid: must be >= 1")
            actions = sample_actions(n_samples, self.action_dim, generator)
        with torch.inference_mode():
            g = self.grid(s, actions, cache=given)
            score = g.mean(0) if criterion == "mean" else ucb_from_heads(g, kappa, spread)
            best, idx = score.max(dim=1)
        return actions[idx], best


def ucb_from_heads(heads: Tensor, kappa: float, spread: Spread) -> Tensor:
    """``mean + kappa * var`` (or ``* std``) over the leading head axis; population variance
    (divide by the number of heads), so one head gives zero spread."""
    if spread not in ("var", "std"):
        raise ValueError(f"spread={spread!r} is invalid: must be 'var' or 'std'")
    mean = heads.mean(0)
    dev = heads - mean
    var = (dev * dev).mean(0)  # two passes: torch.var_mean over dim 0 is ~10x slower here
    return mean + kappa * (var if spread == "var" else var.sqrt())


class AdvantageEnsemble(BootstrappedEnsemble):
    """The bootstrapped advantage network of Fig. 2 (see the module docstring).

    :param state_dim: state size (3 for the peg tasks).
    :param action_dim: action size (3).
    :param n_heads: bootstrap copies ``B`` of the action- and advantage-MLP.
    :param hidden: width of every layer of the four MLPs (and of the feature sum).
    :param slope: negative slope of the leaky ReLUs.
    :param generator: torch generator for the initial weights (heads drawn independently).
    :param output_bias: initial bias of the advantage-MLP's last layer. With the usual
        small random bias about half of the heads start with a negative pre-activation for
        every input, i.e. ``A = 0`` with zero gradient, and never learn (measured in the
        chain test); a positive bias starts every head at ``A ~ -output_bias`` with live
        gradients.
    :param output: the map from the advantage-MLP's output to ``A`` (:data:`AdvantageOutput`;
        ``neg_relu`` is the paper's).
    """

    has_value = True

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        n_heads: int,
        hidden: int,
        slope: float = 0.01,
        generator: torch.Generator | None = None,
        output_bias: float = 1.0,
        output: AdvantageOutput = "neg_relu",
    ):
        if output not in ADVANTAGE_OUTPUTS:
            raise ValueError(f"output={output!r} is invalid: must be one of {ADVANTAGE_OUTPUTS}")
        super().__init__(state_dim, action_dim, n_heads, hidden, hidden, slope, generator)
        self.output = output
        self.value_mlp = HeadMLP(1, hidden, hidden, 1, slope, generator)
        with torch.no_grad():
            self.head_mlp.layer(-1).bias.fill_(output_bias)

    def _output(self, x: Tensor) -> Tensor:
        """``A = -g(x) <= 0`` (Sec. IV: advantages of the optimal policy are not positive),
        ``g`` = ReLU (the paper), softplus or leaky ReLU (:data:`AdvantageOutput`)."""
        if self.output == "neg_softplus":
            return F.softplus(x).neg()
        if self.output == "neg_leaky_relu":
            return F.leaky_relu(x, self.head_mlp.slope).neg()
        return torch.relu(x).neg()

    def value_from_features(self, fs: Tensor) -> Tensor:
        """Value-MLP on state features ``(..., hidden) -> (...)``."""
        lead = fs.shape[:-1]
        return self.value_mlp(fs.reshape(1, -1, self.hidden)).reshape(lead)

    def value(self, s: Tensor) -> Tensor:
        """The single ``V(s)``: ``(N, S) -> (N,)`` (or ``(heads, N, S) -> (heads, N)``)."""
        if s.shape[-1] != self.state_dim:
            raise ValueError(f"s must have {self.state_dim} columns, got {tuple(s.shape)}")
        return self.value_from_features(self.state_features(s))


def q_head_width(state_dim: int, action_dim: int, n_heads: int, hidden: int) -> int:
    """Width of :class:`QEnsemble`'s Q-MLP that makes its parameter count closest to
    :class:`AdvantageEnsemble`'s (the paper "changed the number of states in the last MLP to
    match the total number of parameters", Sec. V-A). One unit of width changes a head's
    count by about ``4 / hidden`` of it, so the match is within 2% from hidden 16 on (0.2% at
    hidden 32 with 10 heads), not always below."""
    def mlp(d_in: int, h: int, d_out: int) -> int:
        return d_in * h + h + 2 * (h * h + h) + h * d_out + d_out

    target = mlp(hidden, hidden, 1) * (n_heads + 1)  # advantage heads + the value MLP
    return min(range(1, 4 * hidden + 8), key=lambda w: abs(n_heads * mlp(hidden, w, 1) - target))


class QEnsemble(BootstrappedEnsemble):
    """The "Q-net" baseline (Sec. V-A): bootstrapped Q networks without the V/A split.

    Same state- and action-MLPs as :class:`AdvantageEnsemble`; the bootstrapped last MLP
    predicts ``Q_b(s, a)`` with a linear output and has width :func:`q_head_width` so the
    parameter count matches. :meth:`advantage` returns the Q heads ``(heads, N)``;
    :meth:`value` is the greedy value ``max_a mu_Q(s, a)`` over sampled actions.
    """

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        n_heads: int,
        hidden: int,
        slope: float = 0.01,
        generator: torch.Generator | None = None,
    ):
        _positive_ints(hidden=hidden)  # before the width search trips on it
        width = q_head_width(state_dim, action_dim, n_heads, hidden)
        super().__init__(state_dim, action_dim, n_heads, hidden, width, slope, generator)

    def value(
        self, s: Tensor, n_samples: int = 100, generator: torch.Generator | None = None
    ) -> Tensor:
        """``max_a mu_Q(s, a)`` over ``n_samples`` sampled actions: ``(N, S) -> (N,)``."""
        return self.best_action(s, n_samples, "mean", generator=generator)[1]
