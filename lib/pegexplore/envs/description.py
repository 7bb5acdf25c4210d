"""The documentation of :class:`~pegexplore.envs.double_peg.DoublePegEnv` in gymnasium's
sections (Sec. V "Simulation Tasks", Fig. 1, Sec. V-C), appended to its docstring together with
the table of physical parameters (:func:`~pegexplore.envs.geometry.parameter_table`)."""

from __future__ import annotations

__all__ = ["SECTIONS"]

SECTIONS = """\
## Description

Three tasks share one geometry (robot scale: a 4.5 cm object, Sec. V-C):

- ``"A"``: the pegs are rigidly fixed to the bar and the bar's rotation is stiff: the
  rotational servo exerts up to MAX_TORQUE, twice the torque of the full pushing force at the
  bar's reach, so contact turns the bar by at most ROTATION_COMPLIANCE (0.6 deg) per action;
  only a peg wedged in a hole and pushed again and again adds this up (up to 1.7 deg over 60
  pushes at 3-5 deg of tilt). Given the right pose, insertion avoids contact.
- ``"B"``: each peg hangs from an off-axis pivot (its upper left corner) with joint limits
  [-10 deg, 0 deg] relative to the bar, so free pegs hang tilted by 10 deg. Inserting them
  needs sustained contact between peg tips and hole walls, which rotates the pegs upright.
  The peg angles are not observed (partially observable, as in the paper).
- ``"robot"``: task B in the real robot's box (8 cm x 5 cm x +-30 deg), at most 0.5 cm per
  action in x and in y, a slower servo and a force-torque abort: when the force-torque
  reading (the contact wrench through a first-order low-pass of time constant
  ``ft_filter_tau``, a sensor model; see :mod:`~pegexplore.envs.geometry`) exceeds its force
  (or torque) threshold during an action, the action stops and the bar moves up until the
  reading has been below the thresholds for a few substeps.

After each action the simulation runs substeps of :data:`~.geometry.DT` until the bar and
both pegs are at rest (displacement over a check window below REST_SPEED / REST_SPIN for
QUIET_CHECKS consecutive windows of CHECK_EVERY substeps), or MAX_SUBSTEPS; never shorter
than the motion takes at the speed limits (``max_speed``, ``max_spin``: a full-size action
takes MOVE_SUBSTEPS, ROBOT_MOVE_SUBSTEPS on the robot), so a blocked bar keeps pushing
with up to MAX_FORCE for that long.

## Action Space

``Box(-1, 1, (3,), float32)``: the offset of the next state from the current one, in units
of ``max_offset`` (scaled units; 1/16 of the box per action, 1/10 in y on the robot). The
commanded state is clipped to the box. Actions of the wrong shape, NaN/inf or outside
[-1, 1] raise ``ValueError``.

| Num | Action | Min | Max |
|-----|--------|-----|-----|
| 0 | offset of x / max_offset[0] | -1 | 1 |
| 1 | offset of y / max_offset[1] | -1 | 1 |
| 2 | offset of theta / max_offset[2] | -1 | 1 |

## Observation Space

``Box(-1, 1, (3,), float32)``: the bar's pose scaled linearly from the state box to
[-1, 1] (and clipped to it, in case contact pushes the bar slightly out of the box).

| Num | Observation | raw range A/B | raw range robot |
|-----|-------------|---------------|-----------------|
| 0 | x of the bar centre | -0.04 .. 0.04 m | -0.04 .. 0.04 m |
| 1 | y (height) of the bar centre above the object | 0.005 .. 0.055 m | same |
| 2 | theta, counter-clockwise | -pi/2 .. pi/2 | -pi/6 .. pi/6 |

## Rewards

``r = exp(-||s - g||_2 / sigma) - 1`` in scaled coordinates (paper footnote 4), with ``g``
the goal (both pegs fully inserted) and ``sigma = 0.3``; ``r`` lies in [-1, 0].

## Starting State

x uniform over the box, y at the top of the box, theta uniform over its range; the pegs at
rest. ``reset(options={"state": [x, y, theta]})`` starts at a given scaled state instead
(task B: pegs hanging, or turned toward upright just enough to clear the object, e.g. at
the goal); a state that puts the blue object into the green one raises ``ValueError``.
Every reset builds a fresh pymunk Space (bitwise reproducible).

## Episode End

Terminated when both pegs are inserted (both tip corners INSERT_DEPTH below the mouth,
inside the hole); truncated after 200 steps by gymnasium's TimeLimit.

## Info

``settled`` (bool), ``substeps`` (int), ``contact_force`` (N, magnitude of the green object's
force on the blue bodies after the step, at rest: the simulator's wrench over the last
substep, unfiltered), ``contact_torque`` (N m about the bar centre, the same), ``in_contact``,
``penetration`` (m), ``inserted`` (bool per peg), ``is_success``, ``raw_state`` (m, m, rad);
tasks B/robot: ``peg_angles`` (rad, relative to the bar, 0 = upright); robot: ``aborted``,
``ft_force_peak`` (N) and ``ft_torque_peak`` (N m, of |torque|): the largest force-torque
reading (filtered) within the step, what the guard compares with its thresholds;
``ft_peak_after_abort`` (N, the largest filtered force after the abort, retreat-triggering
substeps left out).

## Arguments

```python
>>> import gymnasium as gym, pegexplore
>>> env = gym.make("pegexplore/DoublePegB-v0", sigma=0.3, render_mode="rgb_array")
```

``task`` ("A", "B", "robot"), ``sigma`` (reward width), ``render_mode`` (None or
"rgb_array"), ``max_substeps`` (cap per action), ``ft_force_threshold`` (N) and
``ft_torque_threshold`` (N m) of the robot's abort (``inf``: the guard never aborts; default:
the version's calibrated guard, ``geometry.FT_THRESHOLDS``), and
``ft_filter_tau`` (s, time constant of the force-torque reading's low-pass; 0: raw),
``version`` (simulator version, ``"v0"``) and ``sim`` (changes of the version's
:class:`~.geometry.SimParams`, for the calibration's screening).

## Version History

* v0: initial version (its parameters: ``geometry.SIM_VERSIONS["v0"]``, the constants
  below). ``version`` and ``sim`` (a dict of :data:`~.geometry.SIM_KNOBS` changes) pick
  a simulator version and the calibration's candidates.
* v1: calibrated to the paper's evidence of difficulty (docs/calibration.md, chosen by its
  pre-registered rule): the coupled servo (``servo_coupling = 1``: the control body
  follows the commanded straight segment in (x, y, theta) as one path, at most two
  substeps ahead of the bar, :mod:`~pegexplore.envs.servo`) and 8.2 mm holes (0.2 mm
  clearance). v0 stays registered and unchanged.

## Physical parameters
"""
"""Description, spaces, rewards, start, end, info, arguments and version history of the tasks."""
