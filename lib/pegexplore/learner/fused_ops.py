"""The building blocks of the fused gradient step (:mod:`pegexplore.learner.fused`): the
per-head MLPs of Fig. 2 forward and backward without autograd (one batched ``baddbmm``/``bmm``
per layer and direction, the leaky ReLU's derivative from its saved pre-activation), and the
feature-major grid of every head at every state x action.

The targets' grid (every head at every next state x candidate action) is computed with the
activations stored feature-major, ``(heads, features, rows)``: the last layer (one output) is
then a row vector times a matrix, which the BLAS does about 5x faster than the matrix times
a column vector of the row-major layout (measured; ``make bench``, ``nets.``).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from .ensemble import BootstrappedEnsemble
from .layers import HeadMLP
from .networks import AdvantageEnsemble

__all__ = ["Layers", "action_terms", "augmented_transposed", "chunked_grid", "detached_layers",
           "grid_feature_major", "layer_grads", "mlp_apply", "mlp_backward", "mlp_forward",
           "output_backward", "work_buffers"]

_aten = torch.ops.aten

Layers = list[tuple[Tensor, Tensor]]


def detached_layers(mlp: HeadMLP) -> Layers:
    """``(weight, bias)`` of each layer of ``mlp`` as detached views (same storage): ops on
    them skip autograd's dispatch."""
    return [(w.detach(), b.detach()) for w, b in mlp.weights()]


def layer_grads(mlp: HeadMLP) -> Layers:
    """The ``.grad`` views of each layer's ``(weight, bias)`` (views of the flat gradient)."""
    out = []
    for w, b in mlp.weights():
        assert w.grad is not None and b.grad is not None, "flatten_parameters first"
        out.append((w.grad, b.grad))
    return out


def mlp_forward(layers: Layers, x: Tensor,
                slope: float) -> tuple[Tensor, list[Tensor], list[Tensor]]:
    """The MLP of Fig. 2 on ``x (heads, N, in)``; returns the linear output and, per layer,
    its input and (for the hidden layers) its pre-activation, as the backward pass needs."""
    inputs, pres = [], []
    for w, b in layers[:-1]:
        inputs.append(x)
        pre = torch.baddbmm(b, x, w)
        pres.append(pre)
        x = F.leaky_relu(pre, slope)
    inputs.append(x)
    w, b = layers[-1]
    return torch.baddbmm(b, x, w), inputs, pres


def mlp_backward(
    layers: Layers, grads: Layers, inputs: list[Tensor], pres: list[Tensor], dy: Tensor,
    slope: float, need_input_grad: bool,
) -> Tensor | None:
    """Backward pass of :func:`mlp_forward` from the output gradient ``dy (heads, N, out)``:
    writes every layer's weight and bias gradient into ``grads`` (overwriting, not adding)
    and returns the gradient of the input (``None`` unless ``need_input_grad``)."""
    last = len(layers) - 1
    for i in range(last, -1, -1):
        (w, _), (gw, gb) = layers[i], grads[i]
        torch.bmm(inputs[i].transpose(1, 2), dy, out=gw)
        torch.sum(dy, 1, keepdim=True, out=gb)
        if i == 0 and not need_input_grad:
            return None
        dx = torch.bmm(dy, w.transpose(1, 2))
        dy = _aten.leaky_relu_backward(dx, pres[i - 1], slope, False) if i > 0 else dx
    return dy


def output_backward(net: BootstrappedEnsemble, x: Tensor, grad: Tensor) -> Tensor:
    """Gradient of :meth:`BootstrappedEnsemble.head_output` at its input ``x`` given the
    gradient ``grad`` of its output (``A = -g(x)``,
    :data:`pegexplore.learner.networks.AdvantageOutput`; the Q-net's output is linear)."""
    if not isinstance(net, AdvantageEnsemble):
        return grad
    if net.output == "neg_softplus":
        return _aten.softplus_backward(grad, x, 1.0, 20.0).neg_()
    if net.output == "neg_leaky_relu":
        return _aten.leaky_relu_backward(grad, x, net.head_mlp.slope, False).neg_()
    return _aten.threshold_backward(grad, x, 0.0).neg_()


def augmented_transposed(layers: Layers) -> list[Tensor]:
    """``[W^T | b^T]`` of each layer, ``(heads, out, in + 1)``: the feature-major layer is then
    one ``bmm`` on activations carrying a constant row of ones."""
    return [torch.cat([w.transpose(1, 2), b.transpose(1, 2)], 2) for w, b in layers]


MAX_WORK_BUFFERS = 9
"""How many shapes' work buffers are kept (the oldest goes first)."""
_buffers: dict[tuple[int, int, int, bool], tuple[Tensor, Tensor]] = {}


def work_buffers(heads: int, h: int, rows: int) -> tuple[Tensor, Tensor]:
    """Reused work buffers ``(heads, h, rows)`` and ``(heads, h + 1, rows)`` (last row ones);
    kept apart per inference mode (buffers made under ``torch.inference_mode``, by
    ``best_action``, cannot be written outside it, by ``step``), as the networks' own."""
    key = (heads, h, rows, torch.is_inference_mode_enabled())
    if key not in _buffers:
        if len(_buffers) >= MAX_WORK_BUFFERS:  # drop the oldest, never the pair just made
            del _buffers[next(iter(_buffers))]
        _buffers[key] = (torch.empty(heads, h, rows), torch.ones(heads, h + 1, rows))
    return _buffers[key]


def action_terms(head: Layers, fa: Tensor) -> Tensor:
    """The head-MLP's first layer (no bias) on action features ``fa (heads, M, hidden)``,
    feature-major: ``(heads, h, M)``."""
    return torch.bmm(head[0][0].transpose(1, 2), fa.transpose(1, 2))


def grid_feature_major(net: BootstrappedEnsemble, head: Layers, fs: Tensor, pa: Tensor,
                       weights: list[Tensor] | None = None) -> Tensor:
    """Every head's estimate at every state x action, like
    :meth:`BootstrappedEnsemble.grid_from_features`, with feature-major activations.

    ``head`` the head-MLP's detached layers, ``fs (N, hidden)`` state features, ``pa`` the
    action side of the first layer (:func:`action_terms`, ``(heads, h, M)``), ``weights``
    :func:`augmented_transposed` of layers 2-4 if at hand -> ``(heads, N, M)``, no autograd. The
    first layer is split over the feature sum (:mod:`pegexplore.learner.networks`); the work is
    chunked over heads so the two buffers stay in cache (the network's
    :attr:`~BootstrappedEnsemble.chunk_bytes`).
    """
    w1, b1 = head[0]
    heads, n, m = net.n_heads, fs.shape[0], pa.shape[2]
    h = w1.shape[2]
    ps = torch.baddbmm(b1.transpose(1, 2), w1.transpose(1, 2),
                       fs.t().expand(heads, -1, -1))  # (H, h, N)
    if weights is None:
        weights = augmented_transposed(head[1:])
    c = max(1, min(heads, net.chunk_bytes // (4 * (2 * h + 1) * n * m)))
    c = -(-heads // -(-heads // c))  # balanced chunks
    return net.head_output(chunked_grid(ps, pa, weights, net.head_mlp.slope, c))


def chunked_grid(ps: Tensor, pa: Tensor, weights: list[Tensor], slope: float,
                 chunk: int) -> Tensor:
    """The head-MLP's raw outputs from its first layer's state side ``ps (H, h, N)`` and
    action side ``pa (H, h, M)``, ``chunk`` heads at a time (two cached work buffers);
    ``weights`` :func:`augmented_transposed` of the later layers -> ``(H, N, M)``."""
    heads, h, n = ps.shape
    m = pa.shape[2]
    rows = n * m
    out = torch.empty(heads, 1, rows)
    leaky = _aten.leaky_relu.out
    for i in range(0, heads, chunk):
        k = min(chunk, heads - i)
        x, y1 = work_buffers(k, h, rows)
        y = y1[:, :h]
        torch.add(ps[i : i + k].unsqueeze(3), pa[i : i + k].unsqueeze(2),
                  out=x.view(k, h, n, m))
        leaky(x, slope, out=y)
        for w in weights[:-1]:
            torch.bmm(w[i : i + k], y1, out=x)
            leaky(x, slope, out=y)
        torch.bmm(weights[-1][i : i + k], y1, out=out[i : i + k])
    return out.view(heads, n, m)


def mlp_apply(layers: Layers, x: Tensor, slope: float) -> Tensor:
    """Forward pass only (no saved activations)."""
    for w, b in layers[:-1]:
        x = F.leaky_relu(torch.baddbmm(b, x, w), slope)
    w, b = layers[-1]
    return torch.baddbmm(b, x, w)
