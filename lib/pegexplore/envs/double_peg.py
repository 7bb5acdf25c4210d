"""The double peg-in-hole environment of the paper (Sec. V "Simulation Tasks", Fig. 1), in pymunk 7.

A blue bar with two pegs moves in a vertical plane above a static green object with two holes.
The agent commands the next pose of the bar. A kinematic control body is put at that pose and
joined to the bar by a pivot and a gear joint (pymunk's ``examples/tank.py`` pattern) whose force
and torque are capped and whose error correction is capped at the speed limits: a force-limited
velocity servo (the velocity points at the target, with dead-beat stopping), so contact stops
the motion instead of letting shapes sink in, and no Python runs per substep. The physical
parameters live in :mod:`pegexplore.envs.geometry`; the table is appended to the class docstring.
"""

from __future__ import annotations

import math
import textwrap
from typing import Any

import gymnasium as gym
import numpy as np
import pymunk
from gymnasium import spaces

from . import geometry as G
from .abort import AbortGuard, check_threshold
from .description import SECTIONS
from .motion import check_action, settle
from .sensor import ForceTorqueSensor, check_filter_tau
from .servo import PathReference
from .world import REACH, World, build_world, overlap

__all__ = ["VALID_OPTIONS", "DoublePegEnv"]

_U = G.SIM_UNITS_PER_M  # simulation length units (mm) per metre
VALID_OPTIONS = ("state",)
"""Keys ``reset(options=...)`` accepts."""


class DoublePegEnv(gym.Env):
    """Double peg-in-hole (Hoppe et al., Sec. V, Fig. 1): insert both pegs of the blue bar into
    the two holes of the green object.

    The sections (gymnasium's): :data:`~.description.SECTIONS`, then the physical parameters
    (:func:`~.geometry.parameter_table`).
    """

    # gym.Env declares metadata an instance variable (mypy: no ClassVar), set per class (RUF012)
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self,
        task: str = "A",
        sigma: float = 0.3,
        render_mode: str | None = None,
        max_substeps: int = G.MAX_SUBSTEPS,
        ft_force_threshold: float | None = None,
        ft_torque_threshold: float | None = None,
        ft_filter_tau: float = G.FT_FILTER_TAU,
        version: str = "v0",
        sim: dict[str, float] | None = None,
    ) -> None:
        if task not in G.TASKS:
            raise ValueError(f"unknown task {task!r}; valid tasks: {', '.join(G.TASKS)}")
        if isinstance(sigma, bool) or not (isinstance(sigma, int | float) and 0 < sigma < math.inf):
            raise ValueError(f"sigma={sigma!r} is invalid: must be a positive finite number")
        guard = G.ft_thresholds(version)  # None: the version's calibrated guard
        ft_force_threshold = guard[0] if ft_force_threshold is None else ft_force_threshold
        ft_torque_threshold = guard[1] if ft_torque_threshold is None else ft_torque_threshold
        check_threshold("ft_force_threshold", ft_force_threshold)
        check_threshold("ft_torque_threshold", ft_torque_threshold)
        check_filter_tau(ft_filter_tau)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode={render_mode!r} is invalid: must be None or 'rgb_array'")
        least = G.CHECK_EVERY * G.QUIET_CHECKS
        if isinstance(max_substeps, bool) or not isinstance(max_substeps, int) or (
            max_substeps < least
        ):
            raise ValueError(
                f"max_substeps={max_substeps!r} is invalid: must be an integer >= {least}"
            )
        self.task = task
        self.task_spec = t = G.TASKS[task]
        self.version = version
        self.sim = G.sim_params(version, sim)
        """The version's physical parameters (:class:`~.geometry.SimParams`), with ``sim``'s
        changes (the calibration screens candidates this way)."""
        self.sigma = float(sigma)
        self.render_mode = render_mode
        self.max_substeps = max_substeps
        self.ft_force_threshold = float(ft_force_threshold)
        self.ft_torque_threshold = float(ft_torque_threshold)
        self.ft_filter_tau = float(ft_filter_tau)
        self.sensor = ForceTorqueSensor(self.ft_filter_tau)
        """The force-torque sensor (robot mode; :mod:`~.sensor`)."""
        self.guard = AbortGuard(self.ft_force_threshold, self.ft_torque_threshold)
        """The force-torque abort (robot mode; :mod:`~.abort`)."""
        self.dt = G.DT
        """Physics substep (s)."""

        self._lo, self._hi = t.low, t.high
        self._half = tuple((h - lo) / 2 for lo, h in zip(t.low, t.high, strict=True))
        self._mid = tuple((h + lo) / 2 for lo, h in zip(t.low, t.high, strict=True))
        self.max_offset = np.array(t.max_offset, dtype=np.float64)
        """Largest offset of one action per dimension (scaled units)."""
        self._step_raw = tuple(o * h for o, h in zip(t.max_offset, self._half, strict=True))
        self.goal = self.scale(G.goal_raw())
        """Scaled goal state: both pegs fully inserted."""
        self._goal = tuple(self.goal.tolist())
        self.landmarks = {
            "holes": np.array(G.hole_mouths(), dtype=np.float64),
            "object": np.array(G.object_outline(self.sim.hole_width), dtype=np.float64),
        }
        """Raw (m) landmarks: ``holes`` = (x, y) of each hole mouth, ``object`` = outline."""
        move_time = t.move_substeps * G.DT
        self.max_speed = max(self._step_raw[0], self._step_raw[1]) / move_time
        """Speed limit of the servo (m/s): a full-size action takes ``move_substeps``."""
        self.max_spin = self._step_raw[2] / move_time
        """Angular speed limit of the servo (rad/s)."""

        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self.space: pymunk.Space | None = None
        """The pymunk Space (rebuilt by every reset), in millimetres."""
        self.world: World
        """The bodies and joints in ``space`` (rebuilt by every reset; :mod:`~.world`)."""
        self.raw_state = G.goal_raw()
        """The bar's pose (m, m, rad) after the last reset or step."""
        self._path: PathReference | None = None  # the coupled servo's reference, per action
        self._renderer: Any = None

    # --- coordinates ------------------------------------------------------------------------------
    def scale(self, raw: Any) -> np.ndarray:
        """Raw (m, m, rad) -> scaled state, linear, [-1, 1] over the box (not clipped)."""
        return (np.asarray(raw, dtype=np.float64) - self._mid) / self._half

    def unscale(self, scaled: Any) -> np.ndarray:
        """Scaled state -> raw (m, m, rad)."""
        return np.asarray(scaled, dtype=np.float64) * self._half + self._mid

    @property
    def state(self) -> np.ndarray:
        """Current scaled state (x, y, theta) of the bar in the Space, clipped to [-1, 1] like
        the observation (between steps: the last observation, in float64)."""
        if self.space is None:
            return np.clip(self.scale(self.raw_state), -1.0, 1.0)
        p = self.world.bar.position
        return np.clip(self.scale((p.x / _U, p.y / _U, self.world.bar.angle)), -1.0, 1.0)

    # --- gymnasium API ----------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start at ``options["state"]`` (scaled) or at a random state at the top of the box, with
        the pegs at rest, in a fresh Space."""
        super().reset(seed=seed)
        options = {} if options is None else options
        unknown = sorted(set(options) - set(VALID_OPTIONS))
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {', '.join(map(repr, unknown))}; "
                f"valid options: {', '.join(VALID_OPTIONS)}"
            )
        if options.get("state") is not None:
            start = np.asarray(options["state"], dtype=np.float64)
            if start.shape != (3,) or not np.all(np.isfinite(start)):
                raise ValueError(
                    f"options['state'] must be 3 finite numbers, got {options['state']!r}"
                )
            if np.any(np.abs(start) > 1.0):
                raise ValueError(f"options['state'] must lie in [-1, 1], got {start.tolist()}")
        else:
            r = self.np_random
            start = np.array([r.uniform(-1.0, 1.0), 1.0, r.uniform(-1.0, 1.0)])
        self.world = build_world(tuple(self.unscale(start).tolist()), self.task_spec.dangling,
                                 self.sim, self.max_speed, self.max_spin)
        self.space = space = self.world.space
        self._path = None
        worst = max(overlap(space, shape) for shape in self.world.blue_shapes)
        if worst > G.PENETRATION_TOLERANCE:
            self.space = None
            raise ValueError(
                f"options['state']={start.tolist()} puts the blue object {1000 * worst:.2f} mm "
                "into the green object; choose a start state free of overlap"
            )
        substeps, settled = settle(self.world, None, 0, self.max_substeps)
        self.read_state()
        if self.task_spec.ft_abort:  # the sensor starts in the steady state of the resting wrench
            self.sensor.settle_on(self.raw_wrench())
        obs, _, info = self._observe(substeps, settled, False, (0.0, 0.0, 0.0))
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Command ``state + action * max_offset`` (clipped to the box), then simulate until the
        bar and the pegs rest."""
        if self.space is None:
            raise RuntimeError("call reset() before step()")
        nominal = self.set_target(*check_action(action))
        if self.task_spec.ft_abort:  # Sec. V-C: the guard reads the sensor every substep
            sensor = self.sensor
            sensor.start_action()
            substeps, settled, aborted, after = self.guard.advance(
                self.world, self.sense, self._path, self.max_substeps,
                (self._hi[1] - self._lo[1]) * _U, self.max_speed * _U)
            peaks = (sensor.force_peak, sensor.torque_peak, after)
        else:
            substeps, settled = settle(self.world, self._path, nominal, self.max_substeps)
            aborted, peaks = False, (0.0, 0.0, 0.0)
        self.read_state()
        obs, reward, info = self._observe(substeps, settled, aborted, peaks)
        return obs, reward, info["is_success"], False, info

    def render(self) -> np.ndarray | None:
        """The scene as an RGB array (H, W, 3) uint8 (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array'")
            return None
        if self.space is None:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            from .render import SceneRenderer  # matplotlib only once something is drawn

            self._renderer = SceneRenderer()
        return self._renderer.draw(self)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- the servo -------------------------------------------------------------------------------
    def set_target(self, ax: float, ay: float, at: float) -> int:
        """Put the control body at ``state + action * max_offset``, clipped to the box; return
        the substeps the motion takes at the speed limits (its nominal duration)."""
        (x, y, t), (dx, dy, da), lo, hi = self.raw_state, self._step_raw, self._lo, self._hi
        tx = min(max(x + ax * dx, lo[0]), hi[0])
        ty = min(max(y + ay * dy, lo[1]), hi[1])
        tt = min(max(t + at * da, lo[2]), hi[2])
        duration = max(math.hypot(tx - x, ty - y) / self.max_speed, abs(tt - t) / self.max_spin)
        nominal = math.ceil(duration / G.DT - 1e-9)
        if self.sim.servo_coupling and nominal > 0:  # one path, tracked (envs/servo.py)
            self._path = PathReference(
                self.world.ctrl, self.world.bar, (x * _U, y * _U, t), (tx * _U, ty * _U, tt),
                nominal, (math.hypot(dx, dy) * _U, da))
        else:  # v0: the control body at the target at once, each axis servoed on its own
            self._path = None
            self.world.ctrl.position = (tx * _U, ty * _U)
            self.world.ctrl.angle = tt
        return nominal

    # --- measurements -----------------------------------------------------------------------------
    def read_state(self) -> None:
        """Read the bar's pose from the Space into :attr:`raw_state`."""
        p, a = self.world.bar.position, self.world.bar.angle
        self.raw_state = (p.x / _U, p.y / _U, a)

    def contact_wrench(self) -> tuple[float, float, bool, float]:
        """Over the last substep: contact force (N), torque (N m, about the bar centre), whether
        the blue and green objects touch, the largest overlap (m); raw, not the sensor's reading
        (:meth:`.world.World.contact_wrench`)."""
        return self.world.contact_wrench()

    def raw_wrench(self) -> list[float]:
        """The last substep's contact wrench as components: fx, fy (N), torque (N m)."""
        return self.world.raw_wrench()

    def sense(self) -> tuple[float, float]:
        """The force-torque sensor after a substep: the contact wrench (:meth:`raw_wrench`)
        through the sensor's low-pass (:class:`~.sensor.ForceTorqueSensor`); returns the
        reading's force magnitude (N) and torque (N m, signed)."""
        return self.sensor.update(self.world.raw_wrench())

    @property
    def ft_reading(self) -> tuple[float, float]:
        """The force-torque sensor's current reading (robot mode): force magnitude (N) and
        torque (N m, signed), filtered (see :meth:`sense`)."""
        return self.sensor.reading

    def peg_tips(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """World coordinates (m) of the two lower corners of each peg, left peg first."""
        w, length = G.PEG_WIDTH, G.PEG_LENGTH
        out: list[tuple[tuple[float, float], tuple[float, float]]] = []
        if self.task_spec.dangling:
            axis = -G.PEG_PIVOT_X
            for peg in self.world.pegs:
                p, a = peg.position, peg.angle
                c, s = math.cos(a), math.sin(a)
                ox, oy = p.x / _U, p.y / _U
                left, right = ((ox + c * lx + s * length, oy + s * lx - c * length)
                               for lx in (axis - w / 2, axis + w / 2))
                out.append((left, right))
        else:
            x, y, a = self.raw_state
            c, s = math.cos(a), math.sin(a)
            ly = -G.BAR_THICKNESS / 2 - length
            for px in G.peg_offsets_x():
                left, right = ((x + c * lx - s * ly, y + s * lx + c * ly)
                               for lx in (px - w / 2, px + w / 2))
                out.append((left, right))
        return out

    def inserted(self) -> tuple[bool, bool]:
        """Whether each peg is inserted: both tip corners INSERT_DEPTH below the mouth and no
        further than INSERT_LATERAL_TOLERANCE outside the hole's walls."""
        if self.raw_state[1] - REACH > -G.INSERT_DEPTH:  # too high for any tip to be that deep
            return False, False
        half_w, deep = self.sim.hole_width / 2 + G.INSERT_LATERAL_TOLERANCE, -G.INSERT_DEPTH
        res = [all(abs(px - hx) <= half_w and py <= deep for px, py in tips)
               for (hx, _), tips in zip(G.hole_mouths(), self.peg_tips(), strict=True)]
        return res[0], res[1]

    def peg_angles(self) -> np.ndarray:
        """Angle (rad) of each peg relative to the bar, 0 = upright (tasks B and robot)."""
        a = self.world.bar.angle
        return np.array([p.angle - a for p in self.world.pegs], dtype=np.float64)

    def penetration(self) -> float:
        """Largest overlap (m) of a blue shape with the green object after the last substep."""
        return self.contact_wrench()[3]

    def _observe(
        self, substeps: int, settled: bool, aborted: bool, peaks: tuple[float, float, float]
    ) -> tuple[np.ndarray, float, dict[str, Any]]:
        """Observation, reward (paper footnote 4) and info of the current state."""
        raw, mid, half, g = self.raw_state, self._mid, self._half, self._goal
        s = [min(max((raw[i] - mid[i]) / half[i], -1.0), 1.0) for i in range(3)]
        dist = math.sqrt((s[0] - g[0]) ** 2 + (s[1] - g[1]) ** 2 + (s[2] - g[2]) ** 2)
        force, torque, touching, depth = self.contact_wrench()
        ins = self.inserted()
        info: dict[str, Any] = {
            "settled": settled,
            "substeps": substeps,
            "contact_force": force,
            "contact_torque": torque,
            "in_contact": touching,
            "penetration": depth,
            "inserted": ins,
            "is_success": ins[0] and ins[1],
            "raw_state": np.array(raw, dtype=np.float64),
        }
        if self.world.pegs:
            info["peg_angles"] = self.peg_angles()
        if self.task_spec.ft_abort:
            info["aborted"] = aborted
            info["ft_force_peak"], info["ft_torque_peak"], info["ft_peak_after_abort"] = peaks
        return np.array(s, dtype=np.float32), math.exp(-dist / self.sigma) - 1.0, info


DoublePegEnv.__doc__ = "\n".join([(DoublePegEnv.__doc__ or "").split("\n\n    The sections")[0], "",
                                   textwrap.indent(SECTIONS, "    "),
                                   G.parameter_table(indent="    ")])
