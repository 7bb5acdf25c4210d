"""The shared part of the bootstrapped networks (paper Sec. IV, Fig. 2):
:class:`BootstrappedEnsemble`, the base of :class:`~pegexplore.learner.networks.AdvantageEnsemble`
and :class:`~pegexplore.learner.networks.QEnsemble`.

Both share one interface: :meth:`~BootstrappedEnsemble.advantage` gives every head's estimate
(for the Q-net, its ``Q`` heads: "advantage" names the bootstrapped quantity the UCB and the
greedy policy are built on), :meth:`~BootstrappedEnsemble.ucb` the upper confidence bound
(:mod:`pegexplore.learner.ucb`), :meth:`~BootstrappedEnsemble.best_action` the argmax over
sampled actions. Every head is computed in one batched matmul over a leading head dimension
(:class:`~pegexplore.learner.layers.HeadLinear`), never in a Python loop over heads.

Evaluating many actions per state (the targets' argmax, the UCB policy, the planner's
objective) uses the linearity of the advantage-MLP's first layer: with state features ``f_s``
and action features ``f_a``, ``W (f_s + f_a) + c = (W f_s + c) + W f_a``, so the first layer is
computed once per state and once per action and combined by a broadcast add; only layers 2-4
run on the ``heads x states x actions`` rows. This is exact (up to float rounding) and removes a
third of the hot matmuls.
"""

from __future__ import annotations

from typing import Any, Literal

import torch
from torch import Tensor, nn

from .layers import HeadMLP, sample_actions
from .ucb import Spread, ucb_from_heads

__all__ = ["BootstrappedEnsemble", "Criterion", "check_sizes"]

Criterion = Literal["mean", "ucb"]
"""What :meth:`BootstrappedEnsemble.best_action` maximises: the mean over heads or the UCB."""


def check_sizes(**sizes: Any) -> None:
    """A one-line error naming the first size that is not a positive integer."""
    for name, v in sizes.items():
        if not isinstance(v, int) or v < 1:
            raise ValueError(f"{name}={v!r} is invalid: must be a positive integer")


class BootstrappedEnsemble(nn.Module):
    """Shared part of :class:`~pegexplore.learner.networks.AdvantageEnsemble` and
    :class:`~pegexplore.learner.networks.QEnsemble`.

    A single state-MLP (``state_dim -> hidden``), ``n_heads`` action-MLPs
    (``action_dim -> hidden``) and ``n_heads`` head-MLPs (``hidden -> head_hidden -> 1``) whose
    output goes through :meth:`head_output`. States are ``(N, state_dim)`` or, for per-head
    batches, ``(n_heads, N, state_dim)``; actions likewise, in ``[-1, 1]``.
    """

    has_value: bool = False
    """Whether the network has a separate value stream (the paper's split)."""

    def __init__(self, state_dim: int, action_dim: int, n_heads: int, hidden: int,
                 head_hidden: int, slope: float = 0.01,
                 generator: torch.Generator | None = None):
        super().__init__()
        check_sizes(state_dim=state_dim, action_dim=action_dim, n_heads=n_heads,
                       hidden=hidden, head_hidden=head_hidden)
        if not 0.0 <= slope < 1.0:
            raise ValueError(f"slope={slope!r} is invalid: must be in [0, 1)")
        self.state_dim, self.action_dim, self.n_heads = state_dim, action_dim, n_heads
        self.hidden, self.head_hidden = hidden, head_hidden
        self.state_mlp = HeadMLP(1, state_dim, hidden, hidden, slope, generator)
        self.action_mlp = HeadMLP(n_heads, action_dim, hidden, hidden, slope, generator)
        self.head_mlp = HeadMLP(n_heads, hidden, head_hidden, 1, slope, generator)

    # -- building blocks ------------------------------------------------------------------
    def head_output(self, x: Tensor) -> Tensor:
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
        return self.head_output(self.head_mlp.forward_from_first(h1)).squeeze(-1)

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
        key = self.weights_key()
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

    def weights_key(self) -> tuple[int, int]:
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
        return self.head_output(self.head_mlp.forward_from_first(h1)).view(self.n_heads, n, m)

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
        return self.head_output(out)

    def _augmented_weights(self) -> list[Tensor]:
        """``[W; b]`` of head layers 2-4, ``(heads, in + 1, out)``, cached per weight version."""
        key = self.weights_key()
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
