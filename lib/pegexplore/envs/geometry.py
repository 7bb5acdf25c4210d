"""Physical parameters of the double peg-in-hole tasks (paper Sec. V "Simulation Tasks", Fig. 1;
robot scale from Sec. V-C).

Every constant is in SI units (metres, radians, kilograms, seconds, newtons) as its comment
says; the comment of each UPPERCASE constant is its documentation (:func:`parameter_table` turns
them into the table of the environment's docstring and of the README). The pymunk space itself is
simulated in millimetres (:data:`SIM_UNITS_PER_M`) so that Chipmunk's length tolerances are small
against the 0.25 mm clearance per side; the conversion happens in the simulator's modules
only (:mod:`~pegexplore.envs.double_peg`, :mod:`~pegexplore.envs.world`,
:mod:`~pegexplore.envs.abort`).

World frame: origin at the centre of the green object's top face, x to the right, y up,
angles counter-clockwise. The paper gives no dimensions for the simulated tasks; all three tasks
use the robot-scale geometry (an object about 4.5 cm wide, a state box 8 cm x 5 cm); the
simulated tasks differ from the robot mode in the rotation range, the speed and the abort.

Force-torque guard (robot mode, Sec. V-C)
-----------------------------------------
Sensor model: the guard does not read the simulator's raw contact wrench (each substep's
contact impulse / DT, whose contact-onset spikes no real sensor reports) but a force-torque
reading: the raw wrench's components (fx, fy, torque) through a first-order low-pass of time
constant FT_FILTER_TAU, updated every substep (DT). 5 ms (-3 dB at 1 / (2 pi 5 ms) = 32 Hz) is
the scale of the filtering between a 6-axis F/T sensor, which samples at 1-7 kHz, and a robot
controller that reads it at a few hundred Hz (the Nextage's controller runs at 200 Hz, one
reading per 5 ms); the reading's magnitude and its torque are what the guard compares with
FT_FORCE_THRESHOLD and FT_TORQUE_THRESHOLD, at every substep.

Calibration rule (fixed before the thresholds were computed): a person sets the "manually set
threshold" above the forces of a correct insertion. We run the scripted contact strategy
(:class:`~pegexplore.envs.demo_policies.ContactInsertion`) in robot mode with the guard off
(thresholds inf) from the starts ``reset(seed=s)`` for s in FT_CALIBRATION_STARTS (no C11 run
and no test uses these starts); over its successful episodes, take each episode's peak reading
(the largest filtered force, and separately the largest filtered |torque|, over all substeps
of the episode); each threshold is FT_CALIBRATION_MULTIPLE times the FT_CALIBRATION_QUANTILE
quantile (numpy's linear interpolation) of those peaks, rounded to 3 significant digits.
:func:`pegexplore.envs.calibration.calibrate_ft_guard` (``pegexplore ft-calibrate``) recomputes
it; the robot notebook checks the constants below against it.

Calibrated values (``pegexplore ft-calibrate``, FT_FILTER_TAU = 5 ms): the scripted strategy
inserted both pegs on 20 of the 20 starts 100-119 (median 10 steps). Per-episode peak
reading, force: median 3.2315 N, 0.95 quantile 3.2317 N, max 3.2319 N; torque: median
0.037533 N m, 0.95 quantile 0.037533 N m, max 0.037547 N m. x 1.5: FT_FORCE_THRESHOLD =
4.85 N, FT_TORQUE_THRESHOLD = 0.0563 N m (the previous, uncalibrated guard: 1.5 N and
0.03 N m on the raw wrench). Every insertion's peak is the servo pushing the blocked bar down
at its limit (MAX_FORCE 3 N plus the blue weight 0.29 N) while the hole walls turn the pegs
upright: a correct insertion needs the servo's full force, so a threshold above it cannot be
reached by sustained pushing at all, only by an impact (the reading adds about the bar's
momentum / FT_FILTER_TAU, 0.3 N at the robot's 5 cm/s, 6 N at 1 m/s).

On v1 (the same rule, its numbers recomputed by ``pegexplore ft-calibrate --env-version v1``
into data/robot_ft_calibration_v1.json: ``DoublePegRobot-v1``, the scripted strategy at its v1
contact shift ROBOT_V1_CONTACT_SHIFT = 2.8 mm, the same starts, quantile and multiple): 20 of
the 20 starts inserted (median 92 steps: the 0.2 mm clearance makes the walls turn the pegs
upright slowly). Per-episode peak reading, force: median 3.3403 N, 0.95 quantile 3.3403 N, max
3.3403 N; torque: median 0.051157 N m, 0.95 quantile 0.051158 N m, max 0.051191 N m. x 1.5:
FT_FORCE_THRESHOLD_V1 = 5.01 N, FT_TORQUE_THRESHOLD_V1 = 0.0767 N m (:data:`FT_THRESHOLDS`;
v0's torque threshold, 0.0563 N m, lies within 10% of v1's insertions' torque peaks).

Simulator versions (:data:`SIM_VERSIONS`, docs/calibration.md)
--------------------------------------------------------------
v0: the constants below and decoupled servos. v1 (chosen by the calibration's pre-registered
rule, Amendment 1): the coupled servo (``servo_coupling = 1``, :mod:`pegexplore.envs.servo`: the
reference of a position-controlled arm follows the commanded straight segment in
(x, y, theta) as one path and stops on all axes when contact blocks the bar; source: the
path-consistent interpolation and following-error window of industrial position controllers)
and HOLE_WIDTH 8.2 mm (clearance 0.2 mm; source: the 0.1-0.6 mm FDM design guides give for a
sliding fit of printed parts); every other constant as v0.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

# --- green object (static): a block with two rectangular holes, sharp edges -----------------------
OBJECT_WIDTH = 0.045  # m, width of the green object (paper: "approximately 4.5 cm")
OBJECT_HEIGHT = 0.020  # m, height of the green object
HOLE_SPACING = 0.025  # m, distance of the two hole axes (= distance of the peg axes)
HOLE_WIDTH = 0.0085  # m, width of each hole
HOLE_DEPTH = 0.012  # m, depth of each hole, mouth (y = 0) to floor

# --- blue object: a bar with two pegs below it ----------------------------------------------------
BAR_LENGTH = 0.040  # m, length of the bar; the state (x, y) is its centre, theta its angle
BAR_THICKNESS = 0.006  # m, thickness of the bar
PEG_WIDTH = 0.008  # m, width of each peg: clearance HOLE_WIDTH - PEG_WIDTH = 0.5 mm
PEG_LENGTH = 0.016  # m, length of each peg below the bar (longer than the hole depth)
BAR_MASS = 0.020  # kg, mass of the bar
PEG_MASS = 0.005  # kg, mass of each peg
FRICTION = 0.4  # -, Coulomb friction coefficient of every contact (printed PLA on PLA)

# --- task B: dangling pegs on off-axis pivots -----------------------------------------------------
PEG_PIVOT_X = -PEG_WIDTH / 2  # m, pivot of each peg from its axis: its upper left corner
PEG_ANGLE_MIN = math.radians(-10.0)  # rad, joint limit (peg angle relative to the bar): hanging
PEG_ANGLE_MAX = 0.0  # rad, joint limit: upright; free pegs rest at PEG_ANGLE_MIN
PEG_JOINT_DAMPING = 5e-5  # N m s/rad, viscous friction of each peg pivot

# --- control: force-limited servo from a kinematic control body to the bar ------------------------
MAX_FORCE = 3.0  # N, force limit of the translational servo (about 10x the blue weight)
MAX_TORQUE = 0.15  # N m, torque limit of the rotational servo: 2x MAX_FORCE x reach (25 mm)
MOVE_SUBSTEPS = 40  # -, substeps a full-size action takes in tasks A and B (0.125 m/s)
ROBOT_MOVE_SUBSTEPS = 100  # -, the same on the robot (4x slower: small impacts before an abort)
DT = 1e-3  # s, fixed physics substep
SOLVER_ITERATIONS = 30  # -, Chipmunk solver iterations per substep (jammed pegs need > 20)
COLLISION_SLOP = 2e-5  # m, allowed resting overlap of shapes (Chipmunk's default: 0.1 unit)
CORRECTION_PER_SUBSTEP = 0.2  # -, fraction of overlap and joint error removed per substep
GRAVITY = 9.81  # m/s^2, gravity (along -y)
ROTATION_COMPLIANCE = math.radians(0.6)  # rad, most that contact turns the task-A bar per action

# --- rest detection (the simulation "waits until ... a stable position", Sec. V) ------------------
REST_SPEED = 1e-3  # m/s, the bar rests when it moves less than this x the check window
REST_SPIN = 0.2  # rad/s, ... and the bar and each peg turn less than this x the check window
CHECK_EVERY = 5  # -, substeps per check window
QUIET_CHECKS = 2  # -, consecutive quiet windows that end an action
MAX_SUBSTEPS = 400  # -, substep cap per action (info["settled"] is False when it is hit)

# --- success and invariants -----------------------------------------------------------------------
INSERT_DEPTH = 0.009  # m, a peg is inserted when both tip corners are this far below the mouth
INSERT_LATERAL_TOLERANCE = 2e-4  # m, tip corners may be this far outside the walls (overlap)
PENETRATION_TOLERANCE = 2e-4  # m, largest blue-green overlap allowed after an action

# --- robot mode: force-torque sensor and abort (Sec. V-C) -----------------------------------------
FT_FILTER_TAU = 0.005  # s, time constant of the F/T reading's first-order low-pass (-3 dB at 32 Hz)
FT_FORCE_THRESHOLD = 4.85  # N, filtered contact force that aborts the action (calibrated: above)
FT_TORQUE_THRESHOLD = 0.0563  # N m, filtered contact torque (about the bar centre) that aborts it
FT_FORCE_THRESHOLD_V1 = 5.01  # N, the same on DoublePegRobot-v1 (the rule rerun on v1: above)
FT_TORQUE_THRESHOLD_V1 = 0.0767  # N m, the same on DoublePegRobot-v1 (the rule rerun on v1)
FT_CALIBRATION_STARTS = (100, 120)  # -, reset seeds [a, b) of the scripted insertions calibrated on
FT_CALIBRATION_QUANTILE = 0.95  # -, quantile of the insertions' per-episode peak readings ...
FT_CALIBRATION_MULTIPLE = 1.5  # -, ... times this multiple is the threshold (3 significant digits)
FT_FORCE_MARGIN = 2.0  # N, after an abort the contact force stays below threshold + margin
RETREAT_SPEED = 0.05  # m/s, upward speed of the retreat after an abort
RELIEF_SUBSTEPS = 5  # -, substeps below both thresholds that end the retreat

SIM_UNITS_PER_M = 1000.0  # 1/m, pymunk length units per metre (the space is in millimetres)


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """One task: its state box, its action size and which mechanics it uses."""

    name: str
    low: tuple[float, float, float]
    """Lower corner of the state box (m, m, rad)."""
    high: tuple[float, float, float]
    """Upper corner of the state box (m, m, rad)."""
    max_offset: tuple[float, float, float]
    """Largest offset of one action per dimension, in scaled units (the box spans 2)."""
    dangling: bool
    """Pegs on off-axis pivots (task B) instead of rigidly fixed (task A)."""
    ft_abort: bool
    """Force-torque abort of the real robot (Sec. V-C)."""
    move_substeps: int
    """Substeps a full-size action takes at the speed limits."""


BOX_X = (-0.040, 0.040)  # m, range of the bar centre's x: 8 cm (Sec. V-C), centred on the object
BOX_Y = (0.005, 0.055)  # m, range of the bar centre's height above the object's top face: 5 cm
THETA_RANGE = math.pi / 2  # rad, tasks A and B: theta in [-pi/2, pi/2] (Sec. V)
ROBOT_THETA_RANGE = math.radians(30.0)  # rad, robot: "a rotation of up to 30 deg", read as +-30

TASKS: dict[str, TaskSpec] = {
    "A": TaskSpec("A", (BOX_X[0], BOX_Y[0], -THETA_RANGE), (BOX_X[1], BOX_Y[1], THETA_RANGE),
                  (0.125, 0.125, 0.125), dangling=False, ft_abort=False,
                  move_substeps=MOVE_SUBSTEPS),
    "B": TaskSpec("B", (BOX_X[0], BOX_Y[0], -THETA_RANGE), (BOX_X[1], BOX_Y[1], THETA_RANGE),
                  (0.125, 0.125, 0.125), dangling=True, ft_abort=False,
                  move_substeps=MOVE_SUBSTEPS),
    # Robot: at most 0.5 cm per action in x (0.125 of 4 cm) and in y (0.2 of 2.5 cm).
    "robot": TaskSpec("robot", (BOX_X[0], BOX_Y[0], -ROBOT_THETA_RANGE),
                      (BOX_X[1], BOX_Y[1], ROBOT_THETA_RANGE), (0.125, 0.2, 0.125),
                      dangling=True, ft_abort=True, move_substeps=ROBOT_MOVE_SUBSTEPS),
}
"""Task name -> :class:`TaskSpec`. Crossing the box takes 16 full actions (10 in y on the robot)."""


# --- simulator versions: the parameters v1 may change (docs/calibration.md) --------------------
SIM_KNOBS = ("friction", "hole_width", "max_force", "max_torque", "servo_coupling")
"""The :class:`SimParams` fields the calibration may change (v0: the constants above, and
the decoupled servos, ``servo_coupling = 0``)."""


@dataclasses.dataclass(frozen=True)
class SimParams:
    """The physical parameters that differ between simulator versions; v0's are the module's
    constants (see the table for each one's meaning and source)."""

    friction: float = FRICTION
    """Coulomb friction coefficient of every contact (FRICTION)."""
    hole_width: float = HOLE_WIDTH
    """m, width of each hole (HOLE_WIDTH; the clearance is hole_width - PEG_WIDTH)."""
    max_force: float = MAX_FORCE
    """N, force limit of the translational servo (MAX_FORCE)."""
    max_torque: float = MAX_TORQUE
    """N m, torque limit of the rotational servo (MAX_TORQUE)."""
    servo_coupling: float = 0.0
    """-, 0: v0's decoupled servos (the control body is put at the commanded pose at once,
    translation and rotation each servoed to its own target); 1: the coupled servo of a
    position-controlled arm, whose reference moves along the commanded straight segment in
    (x, y, theta) only as far as the bar follows (:mod:`pegexplore.envs.servo`;
    docs/calibration.md, Amendment 1). A switch stored as a number (0.0 or 1.0)."""

    def __post_init__(self) -> None:
        if self.servo_coupling not in (0.0, 1.0) or isinstance(self.servo_coupling, bool):
            raise ValueError(f"servo_coupling={self.servo_coupling!r} is invalid: must be 0.0 "
                             "(decoupled) or 1.0 (coupled)")
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "servo_coupling":
                continue
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    0 < v < math.inf):
                raise ValueError(f"{f.name}={v!r} is invalid: must be a positive finite number")
        if self.hole_width <= PEG_WIDTH or self.hole_width >= HOLE_SPACING - PEG_WIDTH:
            raise ValueError(f"hole_width={self.hole_width!r} is invalid: must lie between "
                             f"PEG_WIDTH ({PEG_WIDTH}) and HOLE_SPACING - PEG_WIDTH")

    def changed(self, base: SimParams | None = None) -> dict[str, float]:
        """The fields that differ from ``base`` (v0's when None)."""
        base = SimParams() if base is None else base
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if getattr(self, f.name) != getattr(base, f.name)}


SIM_VERSIONS: dict[str, SimParams] = {
    "v0": SimParams(),
    "v1": SimParams(hole_width=0.0082, servo_coupling=1.0),
}
"""Simulator version -> its parameters. v1 is the set the calibration's pre-registered
selection rule chose (``pegexplore calibrate``, docs/calibration.md, Amendment 1; the selected
row of data/sim_calibration.csv): the coupled servo of a position-controlled arm (one path in
(x, y, theta), stopped as a whole by contact) and holes of 8.2 mm (0.2 mm clearance, inside the
0.1-0.6 mm of FDM sliding fits); everything else as v0.
tests/experiments/test_sim_calibration.py holds every criterion on it."""


FT_THRESHOLDS: dict[str, tuple[float, float]] = {
    "v0": (FT_FORCE_THRESHOLD, FT_TORQUE_THRESHOLD),
    "v1": (FT_FORCE_THRESHOLD_V1, FT_TORQUE_THRESHOLD_V1),
}
"""Simulator version -> the robot's calibrated guard (force N, torque N m): the calibration
rule (module docstring) run on that version's robot task (``pegexplore ft-calibrate
--env-version V``; data/robot_ft_calibration.json, data/robot_ft_calibration_v1.json). The
default thresholds of ``DoublePegRobot-<version>``."""


def ft_thresholds(version: str = "v0") -> tuple[float, float]:
    """The calibrated force-torque guard (force N, torque N m) of ``version``'s robot task."""
    if version not in FT_THRESHOLDS:
        raise ValueError(f"unknown version {version!r}; valid versions: "
                         f"{', '.join(FT_THRESHOLDS)}")
    return FT_THRESHOLDS[version]


def sim_params(version: str = "v0", changes: dict[str, float] | None = None) -> SimParams:
    """The parameters of ``version`` with ``changes`` applied (unknown names: ValueError)."""
    if version not in SIM_VERSIONS:
        raise ValueError(f"unknown version {version!r}; valid versions: "
                         f"{', '.join(SIM_VERSIONS)}")
    base = SIM_VERSIONS[version]
    if not changes:
        return base
    unknown = sorted(set(changes) - set(SIM_KNOBS))
    if unknown:
        raise ValueError(f"unknown simulator parameter(s) {', '.join(unknown)}; valid: "
                         f"{', '.join(SIM_KNOBS)}")
    return dataclasses.replace(base, **changes)


def hole_centres_x() -> tuple[float, float]:
    """x (m) of the two hole axes, left then right."""
    return (-HOLE_SPACING / 2, HOLE_SPACING / 2)


def peg_offsets_x() -> tuple[float, float]:
    """x (m) of each peg's axis in the bar's frame, left then right."""
    return hole_centres_x()


def object_blocks(hole_width: float = HOLE_WIDTH) -> list[tuple[float, float, float, float]]:
    """The green object as convex boxes ``(x0, y0, x1, y1)`` in metres (holes left out)."""
    (hl, hr), w = hole_centres_x(), hole_width / 2
    half, floor = OBJECT_WIDTH / 2, -HOLE_DEPTH
    return [
        (-half, floor, hl - w, 0.0),
        (hl + w, floor, hr - w, 0.0),
        (hr + w, floor, half, 0.0),
        (-half, -OBJECT_HEIGHT, half, floor),
    ]


def object_outline(hole_width: float = HOLE_WIDTH) -> list[tuple[float, float]]:
    """Outline polygon (m) of the green object, counter-clockwise, holes included."""
    (hl, hr), w = hole_centres_x(), hole_width / 2
    half, floor = OBJECT_WIDTH / 2, -HOLE_DEPTH
    return [
        (-half, -OBJECT_HEIGHT), (half, -OBJECT_HEIGHT), (half, 0.0),
        (hr + w, 0.0), (hr + w, floor), (hr - w, floor), (hr - w, 0.0),
        (hl + w, 0.0), (hl + w, floor), (hl - w, floor), (hl - w, 0.0), (-half, 0.0),
    ]


def hole_mouths() -> list[tuple[float, float]]:
    """Raw (x, y) in metres of the centre of each hole's mouth, left then right."""
    return [(x, 0.0) for x in hole_centres_x()]


def goal_raw() -> tuple[float, float, float]:
    """The raw goal state: bar level above the holes, peg tips on the hole floors."""
    return (0.0, -HOLE_DEPTH + PEG_LENGTH + BAR_THICKNESS / 2, 0.0)


_CONSTANT = re.compile(r"^([A-Z][A-Z0-9_]*) = .*?  # (.*)$")


def parameter_table(indent: str = "") -> str:
    """A markdown table of every documented constant of this module (name, value, comment)."""
    rows = [f"{indent}| Parameter | Value | Unit, meaning |", f"{indent}|---|---|---|"]
    for line in Path(__file__).read_text().splitlines():
        m = _CONSTANT.match(line)
        if m:
            value = globals()[m.group(1)]
            text = f"{value:.6g}" if isinstance(value, float) else repr(value)
            rows.append(f"{indent}| {m.group(1)} | {text} | {m.group(2)} |")
    return "\n".join(rows)
