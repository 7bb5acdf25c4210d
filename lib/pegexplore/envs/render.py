"""Drawing the double peg-in-hole scene (``render_mode="rgb_array"``) and ``pegexplore render``,
which writes a rollout as an animated GIF.

Headless: matplotlib's Agg canvas on a bare ``Figure`` (no pyplot, no display), imported only
when something is drawn. Each frame clears the axes and redraws the shapes from the Space.
"""

from __future__ import annotations

import dataclasses
import io
from typing import Any, Literal

import numpy as np

from ..config import Config, require
from ..io import atomic_write_bytes
from . import geometry as G

__all__ = ["RenderConfig", "SceneRenderer", "blue_outlines", "render_rollout"]

GREEN, BLUE, GREY, WAYPOINT = "#3a9b4a", "#2f63c4", "#9a9a9a", "#d9661f"


def blue_outlines(raw: Any, peg_angles: Any = None) -> list[np.ndarray]:
    """World outlines (m, (4, 2) each) of the bar and its two pegs with the bar at ``raw``
    (x, y, theta; m, m, rad counter-clockwise): pegs rigid below the bar (task A) when
    ``peg_angles`` is None, else each peg turned by its angle (rad, relative to the bar, 0 =
    upright) about its pivot, as :class:`~.double_peg.DoublePegEnv` builds them (tasks B and
    robot)."""
    x, y, theta = (float(v) for v in raw)
    half_t, w, length = G.BAR_THICKNESS / 2, G.PEG_WIDTH, G.PEG_LENGTH

    def place(local: list[tuple[float, float]], angle: float, ox: float, oy: float
              ) -> np.ndarray:
        c, s = np.cos(angle), np.sin(angle)
        p = np.asarray(local, np.float64)
        return np.stack([ox + c * p[:, 0] - s * p[:, 1], oy + s * p[:, 0] + c * p[:, 1]], 1)

    def box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
        return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]

    out = [place(box(-G.BAR_LENGTH / 2, -half_t, G.BAR_LENGTH / 2, half_t), theta, x, y)]
    for k, px in enumerate(G.peg_offsets_x()):
        if peg_angles is None:
            out.append(place(box(px - w / 2, -half_t - length, px + w / 2, -half_t), theta, x, y))
            continue
        pivot = place([(px + G.PEG_PIVOT_X, -half_t)], theta, x, y)[0]  # on the bar
        axis = -G.PEG_PIVOT_X  # the peg's frame: origin at the pivot, its axis at x = axis
        out.append(place(box(axis - w / 2, -length, axis + w / 2, 0.0),
                         theta + float(peg_angles[k]), float(pivot[0]), float(pivot[1])))
    return out


class SceneRenderer:
    """Draws an environment's current scene into an RGB array (H, W, 3) uint8."""

    def __init__(self, width: int = 480, height: int = 360) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        dpi = 100
        self.fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes((0.0, 0.0, 1.0, 1.0))

    def draw(self, env: Any, caption: str = "") -> np.ndarray:
        """The scene of ``env`` (unwrapped or not) as a new RGB array: the blue shapes as the
        Space holds them, the servo's target (+) and the goal (x)."""
        from matplotlib.patches import Polygon

        u = env.unwrapped
        lo, hi = self._background(u.task_spec.low, u.task_spec.high)
        for shape in u.space.shapes:
            body = shape.body
            if body is u.space.static_body:
                continue
            pts = [body.local_to_world(v) for v in shape.get_vertices()]
            self.ax.add_patch(Polygon([(p.x, p.y) for p in pts], closed=True, fc=BLUE,
                                      ec="none", alpha=0.9))
        ctrl = u.world.ctrl.position
        self.ax.plot([ctrl.x], [ctrl.y], "+", color="k", ms=8, mew=1)
        return self._finish(lo, hi, caption)

    def draw_state(self, task: str, raw: Any, peg_angles: Any = None,
                   waypoints: Any = None, target: int = -1, caption: str = "") -> np.ndarray:
        """The scene at a recorded pose, drawn from the geometry alone (no Space, no step):
        the bar at ``raw`` (m, m, rad), its pegs rigid or (``peg_angles``, rad relative to the
        bar) turned about their pivots (:func:`blue_outlines`), the goal (x) and, when given,
        the plan's ``waypoints`` (raw, (h, 3)) as numbered markers with a tick along each
        waypoint's bar angle, ``target`` (0-based) the one being steered to."""
        from matplotlib.patches import Polygon

        spec = G.TASKS[task]
        lo, hi = self._background(spec.low, spec.high)
        mm, ax = 1000.0, self.ax
        for outline in blue_outlines(raw, peg_angles):
            ax.add_patch(Polygon(outline * mm, closed=True, fc=BLUE, ec="none", alpha=0.9))
        for k, (wx, wy, wt) in enumerate(np.asarray(waypoints if waypoints is not None
                                                    else np.zeros((0, 3)), np.float64)):
            on = k == target
            half = G.BAR_LENGTH / 4 * mm  # the tick: a half-length bar at the waypoint's angle
            ax.plot([wx * mm - half * np.cos(wt), wx * mm + half * np.cos(wt)],
                    [wy * mm - half * np.sin(wt), wy * mm + half * np.sin(wt)],
                    color=WAYPOINT if on else GREY, lw=1.2, zorder=3)
            ax.plot([wx * mm], [wy * mm], "o", ms=11, mfc="white", zorder=4,
                    mec=WAYPOINT if on else GREY, mew=1.5 if on else 1.0)
            ax.text(wx * mm, wy * mm, str(k + 1), ha="center", va="center", fontsize=7,
                    color=WAYPOINT if on else "k", zorder=5)
        return self._finish(lo, hi, caption)

    def _background(self, lo: Any, hi: Any) -> tuple[Any, Any]:
        """Clear the axes; draw the state box (dashed) and the green object."""
        from matplotlib.patches import Polygon, Rectangle

        ax, mm = self.ax, 1000.0  # draw in millimetres
        ax.clear()
        ax.add_patch(Rectangle((lo[0] * mm, lo[1] * mm), (hi[0] - lo[0]) * mm,
                               (hi[1] - lo[1]) * mm, fill=False, ls="--", lw=0.8, ec=GREY))
        ax.add_patch(Polygon(np.asarray(G.object_outline()) * mm, closed=True, fc=GREEN,
                             ec="none"))
        return lo, hi

    def _finish(self, lo: Any, hi: Any, caption: str) -> np.ndarray:
        """Draw the goal and the caption, fix the view; the canvas as a new RGB array."""
        ax, mm = self.ax, 1000.0
        gx, gy, _ = G.goal_raw()
        ax.plot([gx * mm], [gy * mm], "x", color=GREEN, ms=6, mew=1)
        if caption:
            ax.text(0.02, 0.97, caption, transform=ax.transAxes, va="top", fontsize=8)
        ax.set_xlim(lo[0] * mm - 8, hi[0] * mm + 8)
        ax.set_ylim(-G.OBJECT_HEIGHT * mm - 3, hi[1] * mm + 20)
        ax.set_aspect("equal")
        ax.axis("off")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        """Release the figure."""
        self.fig.clear()


@dataclasses.dataclass(frozen=True)
class RenderConfig(Config):
    """What ``pegexplore render`` draws."""

    task: Literal["A", "B", "robot"] = "B"
    """Which task: A (rigid pegs), B (dangling pegs) or robot (task B at robot scale)."""
    seed: int = 0
    """Seed of the start state and of the random policy."""
    steps: int = 60
    """Largest number of steps drawn (the rollout stops when both pegs are inserted)."""
    policy: Literal["random", "steer-to-goal", "contact-insertion"] = "contact-insertion"
    """random (uniform actions), steer-to-goal (straight line to the goal state) or
    contact-insertion (the scripted task-B strategy that uses contact)."""
    out: str = "rollout.gif"
    """Output GIF path."""
    fps: int = 8
    """Frames per second of the GIF."""
    width: int = 480
    """Frame width in pixels."""
    height: int = 360
    """Frame height in pixels."""

    def check(self) -> None:
        require(self.seed >= 0, "seed", "a non-negative integer", self.seed)
        require(1 <= self.steps <= 10_000, "steps", "an integer in [1, 10000]", self.steps)
        require(1 <= self.fps <= 100, "fps", "an integer in [1, 100]", self.fps)
        require(64 <= self.width <= 4096, "width", "an integer in [64, 4096]", self.width)
        require(64 <= self.height <= 4096, "height", "an integer in [64, 4096]", self.height)
        require(self.out.lower().endswith(".gif"), "out", "a path ending in .gif", self.out)


def render_rollout(cfg: RenderConfig) -> list[np.ndarray]:
    """Run one episode of ``cfg.policy`` and return its frames (start state included)."""
    from ..seeding import spawn
    from . import make_env
    from .demo_policies import ContactInsertion, straight_line_action

    env = make_env(cfg.task)
    rng = spawn(cfg.seed, "render-policy")
    script = ContactInsertion(env)
    renderer = SceneRenderer(cfg.width, cfg.height)
    try:
        env.reset(seed=cfg.seed)
        frames = [renderer.draw(env, f"task {cfg.task}  step 0")]
        for t in range(1, cfg.steps + 1):
            if cfg.policy == "random":
                action = rng.uniform(-1.0, 1.0, size=3).astype(np.float32)
            elif cfg.policy == "steer-to-goal":
                # the env's own attributes, read as draw() and the demo policies do
                base: Any = env.unwrapped
                action = straight_line_action(env, base.goal)
            else:
                action = script()
            _, reward, terminated, truncated, info = env.step(action)
            note = "  inserted" if terminated else ("  abort" if info.get("aborted") else "")
            frames.append(renderer.draw(env, f"task {cfg.task}  step {t}  r={reward:.3f}{note}"))
            if terminated or truncated:
                break
    finally:
        renderer.close()
        env.close()
    return frames


def write_gif(path: str, frames: list[np.ndarray], fps: int) -> None:
    """Write ``frames`` as a looping GIF, atomically."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:],
                   duration=round(1000 / fps), loop=0)
    atomic_write_bytes(path, buf.getvalue())
