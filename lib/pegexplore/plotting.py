"""Matplotlib helpers for the workbook's figures (Figs. 3-5 and the robot log).

One colour per method and per DDPG noise, dashed lines for DDPG from scratch and solid ones for
DDPG from exploration data (as the paper's Fig. 5), means with one standard error shaded (the
paper's "one standard deviation of the mean estimator", Sec. V-A), the undisturbed run of
Fig. 4 as a grey band. Importing this module changes no global state: the workbook's rcParams
apply only inside ``with rc_context():``, and :func:`savefig_atomic` writes PNG and PDF with
fixed metadata, so the same figure gives the same bytes.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection, QuadMesh
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon

from .io import atomic_write_bytes
from .methods import CONTROLS, METHOD_ORDER
from .stats.estimates import mean_sem

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

__all__ = [
    "COLORS",
    "LABELS",
    "METHODS",
    "NOISES",
    "RC",
    "heatmap_with_landmarks",
    "mark_horizontal",
    "mark_vertical",
    "plot_hline",
    "plot_mean_sem",
    "plot_reference_band",
    "rc_context",
    "savefig_atomic",
    "sequential_colors",
    "style",
]

METHODS = METHOD_ORDER
"""The exploration methods of Fig. 3 in legend order (:data:`pegexplore.methods.METHOD_ORDER`)."""

NOISES = ("normal", "ou", "adaptive-param")
"""The DDPG exploration noises of Fig. 5 (openai/baselines' noise-type prefixes)."""

COLORS: dict[str, str] = {  # Okabe-Ito palette: distinguishable with colour-vision deficiency
    "ours": "#0072B2",
    "qnet": "#D55E00",
    "ucb-greedy": "#009E73",
    "qnet-greedy": "#CC79A7",
    "random": "#E69F00",
    "goal-steer": "0.35",
    "random-waypoints": "0.6",
    "normal": "#999933",
    "ou": "#882255",
    "adaptive-param": "#117733",
    "ddpgfd": "#0072B2",
    "ddpgfd-no-success": "#332288",
}
"""Line colour per method / noise; ``ddpgfd`` (DDPG from our exploration data) shares ours'."""

LABELS: dict[str, str] = {
    "ours": "ours",
    "qnet": "Q-net",
    "ucb-greedy": "UCB-greedy",
    "qnet-greedy": "Q-net-greedy",
    "random": "random",
    "goal-steer": "goal-steer (learner-free control)",
    "random-waypoints": "random waypoints (learner-free control)",
    "normal": "DDPG, Gaussian noise",
    "ou": "DDPG, OU noise",
    "adaptive-param": "DDPG, parameter noise",
    "ddpgfd": "DDPG + exploration data (ours)",
    "ddpgfd-no-success": "DDPG + exploration data, successes removed (C7)",
}
"""Legend label per key."""

RC: dict[RcKeyType, Any] = {
    "figure.dpi": 100,
    "savefig.dpi": 150,
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.5,
    "savefig.bbox": "tight",
}
"""The workbook's rcParams, applied only inside :func:`rc_context`."""

REFERENCE_GREY = "0.75"
"""Colour of Fig. 4's undisturbed band."""


@contextlib.contextmanager
def rc_context() -> Iterator[None]:
    """``with rc_context(): ...`` builds figures in the workbook's style, then restores the
    rcParams of :data:`RC` (and only those).

    Everything else stays as the block left it: when pyplot loads its backend for the first
    time inside the block (a Jupyter kernel's inline backend turns interactive mode on then),
    restoring all rcParams, as ``matplotlib.rc_context`` does, would turn it off again, and no
    later figure of the session would display.
    """
    saved = {k: mpl.rcParams[k] for k in RC}
    try:
        mpl.rcParams.update(RC)
        yield
    finally:
        mpl.rcParams.update(saved)


def style(key: str, from_scratch: bool | None = None) -> dict[str, Any]:
    """``color``, ``linestyle`` and ``label`` keyword arguments for a method or a DDPG noise.

    ``from_scratch=True`` (DDPG from scratch) gives a dashed line, otherwise solid (Fig. 5);
    the learner-free controls of Fig. 3 (:data:`pegexplore.methods.CONTROLS`) are dashed grey.
    """
    if key not in COLORS:
        raise ValueError(f"unknown style key {key!r} (known: {', '.join(COLORS)})")
    scratch = key in (*NOISES, *CONTROLS) if from_scratch is None else from_scratch
    return {"color": COLORS[key], "linestyle": "--" if scratch else "-", "label": LABELS[key]}


def sequential_colors(n: int, cmap: str = "viridis") -> list[tuple[float, ...]]:
    """``n`` colours along a colormap, for ordered conditions (Fig. 4's noise levels)."""
    if n < 1:
        raise ValueError(f"n must be positive, got {n}")
    cm = mpl.colormaps[cmap]
    return [tuple(cm(v)) for v in np.linspace(0.1, 0.85, n)]


def _curves(x: Any, curves: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xs = np.asarray(x, dtype=np.float64)
    mean, sem = mean_sem(curves)
    if xs.shape != mean.shape:
        raise ValueError(f"x has shape {xs.shape} but curves have {mean.shape[0]} time points")
    return xs, mean, sem


def plot_mean_sem(
    ax: Axes,
    x: Any,
    curves: Any,
    label: str | None = None,
    *,
    key: str | None = None,
    from_scratch: bool | None = None,
    alpha: float = 0.2,
    **line_kw: Any,
) -> Line2D:
    """Mean over seeds (``curves`` of shape ``(seeds, T)``) as a line, one standard error
    shaded. ``key`` picks the method's :func:`style`; ``label`` and ``line_kw`` override it."""
    xs, mean, sem = _curves(x, curves)
    kw = style(key, from_scratch) if key is not None else {}
    if label is not None:
        kw["label"] = label
    kw.update(line_kw)
    (line,) = ax.plot(xs, mean, **kw)
    if np.isfinite(sem).any():
        ax.fill_between(xs, mean - sem, mean + sem, color=line.get_color(), alpha=alpha,
                        linewidth=0)
    return line


def plot_reference_band(
    ax: Axes, x: Any, curves: Any, label: str | None = "undisturbed (± s.e.)",
    color: str = REFERENCE_GREY,
) -> PolyCollection:
    """Fig. 4's grey shade: mean ± one standard error of the undisturbed run, behind the lines."""
    xs, mean, sem = _curves(x, curves)
    sem = np.nan_to_num(sem)
    return ax.fill_between(xs, mean - sem, mean + sem, color=color, alpha=0.6, linewidth=0,
                           label=label, zorder=0)


def plot_hline(
    ax: Axes, y: float, label: str | None = None, color: str = "k", linestyle: str = ":",
    **kw: Any,
) -> Line2D:
    """A horizontal reference line (e.g. Fig. 4's best Fig. 3 baseline at the last episode)."""
    return ax.axhline(y, color=color, linestyle=linestyle, label=label, linewidth=1.0, **kw)


def mark_vertical(ax: Axes, x: float, text: str) -> None:
    """A dotted reference line at ``x``, named by a label written along it (not a legend
    entry that could sit on the data)."""
    ax.axvline(x, color="k", ls=":", lw=0.8)
    ax.annotate(text, xy=(x, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -3),
                textcoords="offset points", rotation=90, ha="left", va="top", fontsize=8)


def mark_horizontal(ax: Axes, y: float, text: str) -> None:
    """A dotted reference line at ``y``, named by a label just below its left end (where a
    curve that falls over the episodes is not)."""
    ax.axhline(y, color="k", ls=":", lw=0.8)
    ax.annotate(text, xy=(0.0, y), xycoords=("axes fraction", "data"), xytext=(3, -2),
                textcoords="offset points", ha="left", va="top", fontsize=8)


def heatmap_with_landmarks(
    ax: Axes,
    hist: Any,
    bounds: Any,
    holes: Any = (),
    outline: Any = None,
    *,
    cmap: str = "magma",
    log: bool = False,
    colorbar: bool = True,
    label: str = "visits",
) -> QuadMesh:
    """Visitation heatmap over the state box with the holes (and the object's outline) drawn.

    ``hist`` is ``(bins_x, bins_y)`` as from
    :func:`pegexplore.exploration.visits.visitation_histogram` over
    ``bounds = ((xmin, xmax), (ymin, ymax))`` in metres; ``holes`` are (x, y) hole mouths,
    ``outline`` an optional polygon (the green object). ``log`` uses a log colour scale with
    empty cells left blank. Claim C12.
    """
    h = np.asarray(hist, dtype=np.float64)
    (x0, x1), (y0, y1) = np.asarray(bounds, dtype=np.float64)
    if h.ndim != 2:
        raise ValueError(f"hist must be 2-D, got shape {h.shape}")
    xe, ye = np.linspace(x0, x1, h.shape[0] + 1), np.linspace(y0, y1, h.shape[1] + 1)
    data, norm = h.T, None
    if log:
        pos = h[h > 0]
        data = np.ma.masked_less_equal(h.T, 0)
        norm = LogNorm(vmin=float(pos.min()) if pos.size else 1.0,
                       vmax=float(pos.max()) if pos.size else 1.0)
    mesh = ax.pcolormesh(xe, ye, data, cmap=cmap, norm=norm, shading="flat")
    if outline is not None:
        ax.add_patch(Polygon(np.asarray(outline, dtype=np.float64), closed=True, fill=False,
                             edgecolor="#009E73", linewidth=1.2, label="object"))
    pts = np.asarray(holes, dtype=np.float64).reshape(-1, 2)
    if len(pts):
        ax.scatter(pts[:, 0], pts[:, 1], marker="x", s=40, color="#56B4E9", linewidths=2,
                   label="holes", zorder=3)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(False)
    if colorbar:
        ax.figure.colorbar(mesh, ax=ax, label=label, shrink=0.8)
    return mesh


_METADATA = {"png": {"Software": None}, "pdf": {"CreationDate": None, "Creator": None}}


def savefig_atomic(
    fig: Figure, stem: str | Path, formats: Sequence[str] = ("png", "pdf"), dpi: float = 150
) -> list[Path]:
    """Write ``stem.png`` and ``stem.pdf`` atomically; return their paths.

    Every format is rendered in memory first, so a drawing error leaves all old files as they
    were; each file then replaces its old version by an atomic rename (:mod:`pegexplore.io`).
    Metadata without timestamps: the same figure gives the same bytes.
    """
    base = Path(stem)
    if base.suffix.lstrip(".").lower() in {f.lower() for f in formats}:
        raise ValueError(f"pass the stem without an extension, got {stem}")
    rendered = []
    for fmt in formats:
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=dpi, metadata=_METADATA.get(fmt))
        rendered.append((base.with_name(f"{base.name}.{fmt}"), buf.getvalue()))
    for path, data in rendered:
        atomic_write_bytes(path, data)
    return [p for p, _ in rendered]
