"""``pegexplore bench`` suite ``nets``: speed of the learner's update, acting and planning calls.

Everything runs on one core (``torch.set_num_threads(1)``). The update is compute-bound: its
hot part is the targets' argmax over ``n_samples`` actions, ``heads x (heads x batch) x
n_samples`` rows through the advantage-MLP. Reported, all measured in this one process:

- ``matmul_gflops``: the core's fp32 matrix-multiply rate (1024 x 1024 x 1024 ``torch.mm``),
  the yardstick of the FLOP fractions below (``matmul_gflops_end``: the same at the end, a
  check that the load did not change in between);
- per setting (``fig`` = the figures' defaults :class:`~pegexplore.learner.config.LearnerConfig`,
  ``h64`` = the same with hidden 64; not in quick mode also ``b4`` = 4 transitions per head
  and ``h64_b64`` = hidden 64 with 64 per head): ``update_ms`` (one full update: batch draw,
  targets, the gradient step of every head and V, target-network averaging), ``targets_ms``,
  their achieved GFLOP/s and fraction of ``matmul_gflops`` (FLOPs = the multiply-adds of the
  matmuls executed, :func:`update_flops`), ``hot_bmm_flop_fraction`` (what a bare ``bmm`` of
  the hot layer's shape reaches: the ceiling at these shapes), ``loop_update_ms`` (the same
  update as a Python loop over heads, :func:`looped_gradient_step`) and ``speedup_vs_loop``,
  ``act_ms`` (one :meth:`~pegexplore.learner.agent.Learner.act`) and ``max_ucb5_ms`` (one planner
  objective evaluation: 5 states, a fixed candidate set);
- ``fig_fused`` and ``h64_fused``: the same two settings on the fused path
  (``learner.update_impl="fused"``, :mod:`pegexplore.learner.fused`; its own targets, no loop
  reference), and ``*_speedup``: the per-run (autograd) path's time / the fused path's.

Timings are the best of several rounds (each the mean of several calls), the usual guard
against other processes on a shared machine.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from ..learner.agent import Learner
from ..learner.config import LearnerConfig
from ..learner.ensemble import BootstrappedEnsemble
from ..learner.layers import HeadMLP, count_parameters
from ..learner.networks import AdvantageEnsemble
from ..learner.replay import Batch
from ..learner.targets import compute_targets
from ..seeding import spawn

__all__ = ["looped_gradient_step", "looped_targets", "run", "update_flops"]

STATE_DIM = ACTION_DIM = 3


def best_time(fn: Callable[[], Any], calls: int, rounds: int) -> float:
    """Seconds per call of ``fn``: the best of ``rounds`` rounds of ``calls`` calls each."""
    fn()
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


def timed(fn: Callable[[], Any], quick: bool) -> float:
    """:func:`best_time` with rounds of about 50 ms (15 ms quick), 7 rounds (3 quick)."""
    t0 = time.perf_counter()
    fn()
    once = max(time.perf_counter() - t0, 1e-6)
    calls = max(1, int((0.015 if quick else 0.05) / once))
    return best_time(fn, calls, 3 if quick else 7)


def matmul_gflops(quick: bool) -> float:
    """Single-core fp32 GFLOP/s of a 1024^3 ``torch.mm``."""
    n = 1024
    g = torch.Generator().manual_seed(0)
    a, b, c = torch.rand(n, n, generator=g), torch.rand(n, n, generator=g), torch.empty(n, n)
    t = best_time(lambda: torch.mm(a, b, out=c), 3 if quick else 10, 3 if quick else 7)
    return 2 * n**3 / t / 1e9


# -- FLOP count -------------------------------------------------------------------------------
def _mlp(rows: int, dims: list[int]) -> int:
    return 2 * rows * sum(a * b for a, b in itertools.pairwise(dims))


def update_flops(cfg: LearnerConfig, state_dim: int, action_dim: int) -> dict[str, int]:
    """Matmul FLOPs (2 per multiply-add) of one gradient step as :class:`Learner` executes
    it: ``targets`` and ``update`` (targets + loss forward + backward, backward counted as
    twice the forward)."""
    h, heads, n, m = cfg.hidden, cfg.n_heads, cfg.batch_size, cfg.n_samples
    hh = h if cfg.network == "advantage" else _q_width(cfg)
    rows = heads * n
    state = [state_dim, h, h, h, h]
    action = [action_dim, h, h, h, h]
    value = [h, h, h, h, 1]
    tgt = _mlp(rows, state) + heads * _mlp(m, action)
    tgt += heads * (_mlp(rows, [h, hh]) + _mlp(m, [h, hh]))  # split first head layer
    tgt += heads * _mlp(rows * m, [hh, hh, hh, 1])  # the hot part
    fwd = _mlp(rows, state) + heads * _mlp(n, action) + heads * (2 * _mlp(n, [h, hh]))
    fwd += heads * _mlp(n, [hh, hh, hh, 1])
    if cfg.network == "advantage":
        tgt += _mlp(rows, state) + 2 * _mlp(rows, value)  # V(s) and V(s')
        fwd += _mlp(rows, value)
    return {"targets": tgt, "update": tgt + 3 * fwd}


def _q_width(cfg: LearnerConfig) -> int:
    from ..learner.networks import q_head_width

    return q_head_width(STATE_DIM, ACTION_DIM, cfg.n_heads, cfg.hidden)


# -- the reference: one Python iteration per head --------------------------------------------
def _head(mlp: HeadMLP, b: int, x: torch.Tensor) -> torch.Tensor:
    """Head ``b`` of ``mlp`` on ``x (rows, d_in)``, one ``addmm`` per layer."""
    for i in range(len(mlp.layers)):
        layer = mlp.layer(i)
        x = torch.addmm(layer.bias[b, 0], x, layer.weight[b])
        if i < len(mlp.layers) - 1:
            x = F.leaky_relu(x, mlp.slope)
    return x


def looped_targets(
    net: BootstrappedEnsemble, batch: Batch, bhat: torch.Tensor, actions: torch.Tensor,
    gamma: float,
) -> tuple[torch.Tensor | None, torch.Tensor]:
    """:func:`~pegexplore.learner.targets.compute_targets` written the straightforward way: each
    head is its own 4-layer MLP on the summed features, applied in a Python loop over heads."""
    heads, n = batch.reward.shape
    is_adv = isinstance(net, AdvantageEnsemble)
    with torch.no_grad():
        s2 = batch.next_obs.reshape(heads * n, -1)
        fs2 = _head(net.state_mlp, 0, s2)
        est = []
        for b in range(heads):
            fa = _head(net.action_mlp, b, actions)
            z = (fs2[:, None, :] + fa[None, :, :]).reshape(-1, fs2.shape[1])
            out = _head(net.head_mlp, b, z).view(heads * n, -1)
            est.append(-torch.relu(out) if is_adv else out)
        grid = torch.stack(est)
        pi = grid.mean(0).argmax(1)
        nxt = grid[bhat.reshape(-1), torch.arange(heads * n), pi]
        r, disc = batch.reward.reshape(-1), gamma * (1 - batch.terminated.reshape(-1))
        if not isinstance(net, AdvantageEnsemble):  # = not is_adv
            return None, (r + disc * nxt).view(heads, n)
        v2 = _head(net.value_mlp, 0, fs2)[:, 0]
        v = _head(net.value_mlp, 0, _head(net.state_mlp, 0, batch.obs.reshape(heads * n, -1)))
        return (r + disc * v2).view(heads, n), (r + disc * (v2 + nxt) - v[:, 0]).view(heads, n)


def looped_gradient_step(
    learner: Learner, batch: Batch, bhat: torch.Tensor, actions: torch.Tensor
) -> None:
    """:meth:`Learner.gradient_step` with a Python loop over heads (MSE loss; the reference
    the batched version must beat, and a check of it in the tests)."""
    net, cfg = learner.net, learner.cfg
    y_v, y_h = looped_targets(learner.target, batch, bhat, actions, cfg.gamma)
    is_adv = isinstance(net, AdvantageEnsemble)
    loss = torch.zeros(())
    for b in range(cfg.n_heads):
        fs = _head(net.state_mlp, 0, batch.obs[b])
        fa = _head(net.action_mlp, b, batch.action[b])
        out = _head(net.head_mlp, b, fs + fa)[:, 0]
        pred = -torch.relu(out) if is_adv else out
        loss = loss + F.mse_loss(pred, y_h[b])
        if isinstance(net, AdvantageEnsemble):  # = is_adv
            assert y_v is not None  # the advantage network's value target
            v = _head(net.value_mlp, 0, fs)[:, 0]
            loss = loss + F.mse_loss(v, y_v[b]) / cfg.n_heads
    learner.apply_gradients(loss)


# -- the suite --------------------------------------------------------------------------------
def filled_learner(cfg: LearnerConfig, seed: int, steps_per_memory: int = 200) -> Learner:
    """A learner whose memories each hold ``steps_per_memory`` random transitions."""
    learner = Learner(cfg, STATE_DIM, ACTION_DIM, seed)
    rng = spawn(seed, "bench/nets/data")
    for _ in range(cfg.n_heads):
        learner.begin_episode()
        s = rng.uniform(-1, 1, (steps_per_memory + 1, STATE_DIM)).astype(np.float32)
        a = rng.uniform(-1, 1, (steps_per_memory, ACTION_DIM)).astype(np.float32)
        for t in range(steps_per_memory):
            learner.observe(s[t], a[t], -float(rng.random()), s[t + 1], False)
    return learner


def measure(cfg: LearnerConfig, peak: float, seed: int, quick: bool) -> dict[str, float]:
    """The timings of one setting (module docstring)."""
    learner = filled_learner(cfg, seed)
    flops = update_flops(cfg, STATE_DIM, ACTION_DIM)
    drawn = learner.draw()
    t_update = timed(learner.update, quick)
    if cfg.update_impl == "fused":
        from ..learner.fused import fused_targets

        view = learner.fused_step.target
        with torch.no_grad():
            t_targets = timed(lambda: fused_targets(view, *drawn, cfg.gamma, cfg.value_target),
                              quick)
        t_loop = float("nan")
    else:
        t_targets = timed(lambda: compute_targets(learner.target, *drawn, cfg.gamma), quick)
        t_loop = timed(lambda: looped_gradient_step(learner, *learner.draw()), quick)
    s = np.zeros(STATE_DIM, np.float32)
    states = spawn(seed, "bench/nets/states").uniform(-1, 1, (5, STATE_DIM))
    cands = spawn(seed, "bench/nets/cands").uniform(-1, 1, (cfg.act_samples, ACTION_DIM))
    t_act = timed(lambda: learner.act(s), quick)
    t_plan = timed(lambda: learner.max_ucb(states, cands), quick)
    # the attainable rate of the hot matmul's shape: one chunk of the targets' grid
    h, heads = cfg.hidden, cfg.n_heads
    rows = max(1, learner.net.chunk_rows() // cfg.n_samples) * cfg.n_samples
    g = torch.Generator().manual_seed(seed)
    x, w = torch.rand(heads, rows, h + 1, generator=g), torch.rand(heads, h + 1, h, generator=g)
    y = torch.empty(heads, rows, h)
    t_bmm = timed(lambda: torch.bmm(x, w, out=y), quick)
    return {
        "hidden": cfg.hidden,
        "batch_size": cfg.batch_size,
        "n_heads": cfg.n_heads,
        "n_samples": cfg.n_samples,
        "params": count_parameters(learner.net),
        "update_ms": round(1e3 * t_update, 3),
        "targets_ms": round(1e3 * t_targets, 3),
        "update_gflops": round(flops["update"] / t_update / 1e9, 1),
        "targets_gflops": round(flops["targets"] / t_targets / 1e9, 1),
        "update_flop_fraction": round(flops["update"] / t_update / 1e9 / peak, 3),
        "targets_flop_fraction": round(flops["targets"] / t_targets / 1e9 / peak, 3),
        "hot_bmm_flop_fraction": round(2 * heads * rows * (h + 1) * h / t_bmm / 1e9 / peak, 3),
        **({} if math.isnan(t_loop) else {
            "loop_update_ms": round(1e3 * t_loop, 3),
            "speedup_vs_loop": round(t_loop / t_update, 2)}),
        "act_ms": round(1e3 * t_act, 4),
        "max_ucb5_ms": round(1e3 * t_plan, 4),
    }


def run(cfg: Any) -> dict[str, Any]:
    """The ``nets`` suite (``cfg``: :class:`pegexplore.bench.BenchConfig`)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        peak = matmul_gflops(cfg.quick)
        fig = LearnerConfig()
        settings = {"fig": fig, "h64": fig.replace(hidden=64),
                    "fig_fused": fig.replace(update_impl="fused"),
                    "h64_fused": fig.replace(hidden=64, update_impl="fused")}
        if not cfg.quick:
            settings["b4"] = fig.replace(batch_size=4)
            settings["h64_b64"] = fig.replace(hidden=64, batch_size=64)
        out: dict[str, Any] = {"threads": 1}
        for tag, lc in settings.items():
            for k, v in measure(lc, peak, cfg.seed, cfg.quick).items():
                out[f"{tag}.{k}"] = v
        for tag in ("fig", "h64"):
            for k in ("update_ms", "targets_ms", "act_ms", "max_ucb5_ms"):
                out[f"{tag}_fused.{k}_speedup"] = round(out[f"{tag}.{k}"]
                                                         / out[f"{tag}_fused.{k}"], 2)
        out["matmul_gflops_end"] = round(matmul_gflops(cfg.quick), 1)  # load drift check
        out["matmul_gflops"] = round(peak, 1)
        return out
    finally:
        torch.set_num_threads(threads)
