"""The pymunk world of one episode (Sec. V, Fig. 1): the green object, the blue bar and its
pegs, the force-limited servo that moves the bar, and the simulator's measurements of it (the
contact wrench, the rest probe). Built afresh by every reset of
:class:`~pegexplore.envs.double_peg.DoublePegEnv` (bitwise reproducible); lengths in
millimetres (:data:`~.geometry.SIM_UNITS_PER_M`)."""

from __future__ import annotations

import dataclasses
import math

import pymunk

from . import geometry as G

__all__ = ["REACH", "World", "box", "build_world", "overlap", "within_one"]

_U = G.SIM_UNITS_PER_M  # simulation length units (mm) per metre
_F = 1.0 / _U  # newtons per simulation force unit (kg mm / s^2)
_T = 1.0 / _U**2  # newton metres per simulation torque unit (kg mm^2 / s^2)
REACH = math.hypot(G.HOLE_SPACING / 2 + G.PEG_WIDTH, G.BAR_THICKNESS / 2) + math.hypot(
    G.PEG_WIDTH, G.PEG_LENGTH
)
"""Every point of the blue object lies within this distance (m) of the bar centre (early-out of
the insertion test: a peg cannot be inserted while the bar centre is higher than this)."""


@dataclasses.dataclass(eq=False)
class World:
    """One episode's pymunk Space and the bodies and joints the environment drives."""

    space: pymunk.Space
    """The Space, in millimetres."""
    bar: pymunk.Body
    """The blue bar (task A: with its rigid pegs)."""
    pegs: list[pymunk.Body]
    """The dangling pegs (tasks B and robot), left first; empty in task A."""
    ctrl: pymunk.Body
    """The kinematic control body the servo joints pull the bar toward."""
    pivot: pymunk.PivotJoint
    """The translational servo (force- and speed-limited)."""
    gear: pymunk.GearJoint
    """The rotational servo (torque- and spin-limited)."""
    blue_shapes: list[pymunk.Poly]
    """The shapes of the bar and its pegs."""

    def __post_init__(self) -> None:
        window = G.CHECK_EVERY * G.DT  # s between two rest checks
        self.k_lin = 1.0 / (G.REST_SPEED * _U * window)  # rest check in units of tolerance
        self.k_ang = 1.0 / (G.REST_SPIN * window)
        self._acc = [0.0] * 7

    def probe(self) -> list[float]:
        """Bar x, y, angle and peg angles in units of the rest tolerance over one window."""
        bar, k, ka = self.bar, self.k_lin, self.k_ang
        p = bar.position
        if not self.pegs:
            return [p.x * k, p.y * k, bar.angle * ka]
        return [p.x * k, p.y * k, bar.angle * ka, *[peg.angle * ka for peg in self.pegs]]

    def _add_contact(self, arb: pymunk.Arbiter) -> None:
        acc = self._acc
        j = arb.total_impulse  # on the static body; the blue body gets -j
        pts = arb.contact_point_set.points
        k = 1.0 / len(pts)
        mx = sum(q.point_b.x for q in pts) * k - acc[5]
        my = sum(q.point_b.y for q in pts) * k - acc[6]
        acc[0] -= j.x
        acc[1] -= j.y
        acc[2] -= mx * j.y - my * j.x
        acc[3] = max(acc[3], -min(q.distance for q in pts))
        acc[4] += 1.0

    def _accumulate(self) -> bool:
        """Sum the last substep's contact impulses into ``_acc``; False (nothing summed) when
        every blue point is above the object's top face (no contact possible)."""
        acc = self._acc
        c = self.bar.position
        if c.y > REACH * _U:
            return False
        acc[0] = acc[1] = acc[2] = acc[3] = acc[4] = 0.0
        acc[5], acc[6] = c.x, c.y
        self.space.static_body.each_arbiter(self._add_contact)
        return True

    def contact_wrench(self) -> tuple[float, float, bool, float]:
        """Over the last substep: contact force (N, magnitude) and torque (N m, about the bar
        centre, counter-clockwise) of the green object on the blue bodies, whether they touch,
        and the largest overlap (m). Raw (the impulse / DT), not the sensor's reading.

        Each contact pair's impulse is applied at the mean of its contact points (exact for one
        point; pymunk exposes only the pair's total impulse)."""
        if not self._accumulate():
            return 0.0, 0.0, False, 0.0
        acc = self._acc
        return (math.hypot(acc[0], acc[1]) * _F / G.DT, acc[2] * _T / G.DT, acc[4] > 0.0,
                acc[3] / _U)

    def raw_wrench(self) -> list[float]:
        """The last substep's contact wrench as components: fx, fy (N), torque (N m)."""
        if not self._accumulate():
            return [0.0, 0.0, 0.0]
        acc, k = self._acc, _F / G.DT
        return [acc[0] * k, acc[1] * k, acc[2] * _T / G.DT]


def build_world(raw: tuple[float, float, float], dangling: bool, sim: G.SimParams,
                max_speed: float, max_spin: float) -> World:
    """A fresh Space: the green object, the bar (and its pegs) at ``raw`` (m, m, rad), the
    servo with the speed limits ``max_speed`` (m/s) and ``max_spin`` (rad/s)."""
    s = pymunk.Space()
    s.gravity = (0.0, -G.GRAVITY * _U)
    s.iterations = G.SOLVER_ITERATIONS
    s.collision_slop = G.COLLISION_SLOP * _U
    s.collision_bias = (1.0 - G.CORRECTION_PER_SUBSTEP) ** (1.0 / G.DT)
    for x0, y0, x1, y1 in G.object_blocks(sim.hole_width):
        block = pymunk.Poly(s.static_body, box(x0, y0, x1, y1))
        block.friction = sim.friction
        s.add(block)

    x, y, theta = raw
    half_t = G.BAR_THICKNESS / 2
    bar_verts = box(-G.BAR_LENGTH / 2, -half_t, G.BAR_LENGTH / 2, half_t)
    peg_boxes = [
        box(px - G.PEG_WIDTH / 2, -half_t - G.PEG_LENGTH, px + G.PEG_WIDTH / 2, -half_t)
        for px in G.peg_offsets_x()
    ]
    if dangling:
        bar = pymunk.Body(G.BAR_MASS, pymunk.moment_for_poly(G.BAR_MASS, bar_verts))
    else:  # one rigid body, bar and pegs, with its reference point at the bar centre
        moment = pymunk.moment_for_poly(G.BAR_MASS, bar_verts) + sum(
            pymunk.moment_for_poly(G.PEG_MASS, v) for v in peg_boxes
        )
        bar = pymunk.Body(G.BAR_MASS + 2 * G.PEG_MASS, moment)
    bar.angle = theta  # angle before position: pymunk keeps the centre of gravity fixed
    bar.position = (x * _U, y * _U)
    shapes = [pymunk.Poly(bar, bar_verts)]
    if not dangling:
        shapes += [pymunk.Poly(bar, v) for v in peg_boxes]
    s.add(bar)

    pegs: list[pymunk.Body] = []
    if dangling:
        w, length = G.PEG_WIDTH * _U, G.PEG_LENGTH * _U
        axis = -G.PEG_PIVOT_X * _U  # peg frame: origin at the pivot, peg axis at x = axis
        verts = [(axis - w / 2, -length), (axis + w / 2, -length), (axis + w / 2, 0.0),
                 (axis - w / 2, 0.0)]
        free = -math.atan2(axis, length / 2)  # centre of mass straight below the pivot
        rel = min(max(free - theta, G.PEG_ANGLE_MIN), G.PEG_ANGLE_MAX)  # hanging at rest
        c, sn = math.cos(theta), math.sin(theta)
        for px in G.peg_offsets_x():
            ax_, ay_ = (px + G.PEG_PIVOT_X) * _U, -half_t * _U
            peg = pymunk.Body(G.PEG_MASS, pymunk.moment_for_box(G.PEG_MASS, (w, length)))
            peg.center_of_gravity = (axis, -length / 2)  # order: cog, angle, position
            shape = pymunk.Poly(peg, verts)
            for k in range(11):  # hanging, or turned toward upright until clear of the object
                peg.angle = theta + rel + (G.PEG_ANGLE_MAX - rel) * k / 10
                peg.position = (x * _U + c * ax_ - sn * ay_, y * _U + sn * ax_ + c * ay_)
                if overlap(s, shape) <= G.COLLISION_SLOP:
                    break
            shapes.append(shape)
            pivot = pymunk.PivotJoint(bar, peg, (ax_, ay_), (0.0, 0.0))
            pivot.error_bias = s.collision_bias
            limit = pymunk.RotaryLimitJoint(bar, peg, G.PEG_ANGLE_MIN, G.PEG_ANGLE_MAX)
            limit.error_bias = s.collision_bias
            damper = pymunk.DampedRotarySpring(bar, peg, 0.0, 0.0, G.PEG_JOINT_DAMPING / _T)
            for j in (pivot, limit, damper):
                j.collide_bodies = False
            s.add(peg, pivot, limit, damper)
            pegs.append(peg)
    blue = pymunk.ShapeFilter(group=1)  # the bar and its pegs never collide with each other
    for sh in shapes:
        sh.friction = sim.friction
        sh.filter = blue
    s.add(*shapes)

    ctrl = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    ctrl.angle = theta
    ctrl.position = bar.position
    pivot = pymunk.PivotJoint(ctrl, bar, (0.0, 0.0), (0.0, 0.0))
    pivot.max_force = sim.max_force / _F
    pivot.max_bias = max_speed * _U
    pivot.error_bias = 0.0  # dead-beat: the whole pose error is corrected per substep, ...
    gear = pymunk.GearJoint(ctrl, bar, 0.0, 1.0)
    gear.max_force = sim.max_torque / _T  # ... within the force and speed limits
    gear.max_bias = max_spin
    gear.error_bias = 0.0
    for joint in (pivot, gear):
        joint.collide_bodies = False
    s.add(ctrl, pivot, gear)
    return World(s, bar, pegs, ctrl, pivot, gear, shapes)


def overlap(space: pymunk.Space, shape: pymunk.Shape) -> float:
    """Largest overlap (m) of ``shape`` with the static (green) shapes of ``space``."""
    worst = 0.0
    for hit in space.shape_query(shape):
        if hit.shape is not None and hit.shape.body is space.static_body:
            for p in hit.contact_point_set.points:
                worst = max(worst, -p.distance / _U)
    return worst


def within_one(before: list[float], after: list[float]) -> bool:
    """Whether every entry moved by at most 1 (the probes are in units of their tolerance)."""
    for b, a in zip(before, after, strict=True):
        if a - b > 1.0 or b - a > 1.0:
            return False
    return True


def box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    """Counter-clockwise corners of an axis-aligned box given in metres, in simulation units."""
    return [(x0 * _U, y0 * _U), (x1 * _U, y0 * _U), (x1 * _U, y1 * _U), (x0 * _U, y1 * _U)]
