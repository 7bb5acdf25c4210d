"""Drawing the double peg-in-hole scene (``render_mode="rgb_array"``) and ``pegexplore render``,
which writes a rollout as an animated GIF.

Headless: matplotlib's Agg canvas on a bare ``Figure`` (no pyplot, no display), imported only
when something is drawn. Each frame clears the axes and redraws the shapes from the Space.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
from typing import Any, Literal

import numpy as np

from ..cli import Command, UserError
from ..config import Config, require
from ..io import atomic_write_bytes
from . import geometry as G

__all__ = ["COMMAND", "RenderConfig", "SceneRenderer", "render_rollout"]

GREEN, BLUE, GREY = "#3a9b4a", "#2f63c4", "#9a9a9a"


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
        """The scene of ``env`` (unwrapped or not) as a new RGB array."""
        from matplotlib.patches import Polygon, Rectangle

        u = env.unwrapped
        ax = self.ax
        ax.clear()
        lo, hi = u.task_spec.low, u.task_spec.high
        mm = 1000.0  # draw in millimetres
        ax.add_patch(Rectangle((lo[0] * mm, lo[1] * mm), (hi[0] - lo[0]) * mm,
                               (hi[1] - lo[1]) * mm, fill=False, ls="--", lw=0.8, ec=GREY))
        ax.add_patch(Polygon(u.landmarks["object"] * mm, closed=True, fc=GREEN, ec="none"))
        for shape in u.space.shapes:
            body = shape.body
            if body is u.space.static_body:
                continue
            pts = [body.local_to_world(v) for v in shape.get_vertices()]
            ax.add_patch(Polygon([(p.x, p.y) for p in pts], closed=True, fc=BLUE, ec="none",
                                 alpha=0.9))
        ctrl = u._ctrl.position
        gx, gy, _ = G.goal_raw()
        ax.plot([ctrl.x], [ctrl.y], "+", color="k", ms=8, mew=1)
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


def _run(cfg: RenderConfig, args: argparse.Namespace) -> int:
    try:
        frames = render_rollout(cfg)
        write_gif(cfg.out, frames, cfg.fps)
    except OSError as e:
        raise UserError(f"cannot write {cfg.out}: {e}") from None
    print(f"wrote {cfg.out} ({len(frames)} frames)")
    return 0


COMMAND = Command(
    name="render",
    help="draw a rollout of a double peg-in-hole task as a GIF",
    config_cls=RenderConfig,
    run=_run,
)
