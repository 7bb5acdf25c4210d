"""The visits measures: peg tips of logged states, the C12 share near the holes, the
visitation histogram."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pegexplore.envs import geometry as geo
from pegexplore.exploration import visits


def test_visitation_histogram_counts():
    states = [[0.1, 0.1], [0.1, 0.15], [0.9, 0.9], [1.0, 1.0], [2.0, 0.5]]
    h = visits.visitation_histogram(states, ((0, 1), (0, 1)), bins=(2, 4))
    assert h.shape == (2, 4)
    assert h[0, 0] == 2 and h[1, 3] == 2 and h.sum() == 4  # the last state is outside
    hn = visits.visitation_histogram(states, ((0, 1), (0, 1)), bins=2, normalize=True)
    assert hn.sum() == pytest.approx(0.8)
    with pytest.raises(ValueError, match="bounds"):
        visits.visitation_histogram(states, ((1, 0), (0, 1)))


def test_fraction_near():
    holes = [[0.0, 0.0], [1.0, 0.0]]
    states = [[0.0, 0.05], [1.0, -0.099], [0.5, 0.0], [0.0, 0.2]]
    assert visits.fraction_near(states, holes, 0.1) == 0.5
    assert visits.fraction_near(states, holes, 0.3) == 0.75
    assert visits.fraction_near(states, holes, 0.6) == 1.0
    assert math.isnan(visits.fraction_near(np.zeros((0, 2)), holes, 0.1))
    with pytest.raises(ValueError, match="radius"):
        visits.fraction_near(states, holes, 0.0)


def test_peg_tips_of_a_level_bar_hang_below_it():
    tips = visits.peg_tips(np.array([[0.01, 0.02, 0.0]]))
    assert tips.shape == (1, 2, 2)
    np.testing.assert_allclose(tips[0, :, 0], 0.01 + np.asarray(geo.peg_offsets_x()))
    np.testing.assert_allclose(tips[0, :, 1], 0.02 - geo.BAR_THICKNESS / 2 - geo.PEG_LENGTH)


def test_hole_focus_counts_a_state_once_when_either_tip_is_near_a_hole():
    (gx, gy), _ = geo.hole_mouths()
    above = gy + geo.BAR_THICKNESS / 2 + geo.PEG_LENGTH  # the bar's y that puts a tip at a mouth
    left = gx - geo.peg_offsets_x()[0]
    states = np.array([[left, above, 0.0], [left, above + 0.1, 0.0]])
    assert visits.hole_focus(states) == 0.5
    assert visits.hole_focus(states[:1], radius=1.0) == 1.0
    assert math.isnan(visits.hole_focus(np.zeros((0, 3))))
    # the same as fraction_near of both tips against the mouths
    assert visits.hole_focus(states) == visits.fraction_near(visits.peg_tips(states),
                                                             geo.hole_mouths(),
                                                             visits.HOLE_RADIUS)
    with pytest.raises(ValueError, match="shape"):
        visits.fraction_near(np.zeros((2, 3)), geo.hole_mouths(), 0.1)


def test_tip_distance_is_zero_where_both_pegs_are_inserted_and_grows_with_the_worse_peg() -> None:
    gx, gy, _ = geo.goal_raw()
    at_goal = np.array([[gx, gy, 0.0]])  # both tips on the hole floors
    assert visits.tip_distance(at_goal)[0] == pytest.approx(geo.HOLE_DEPTH - geo.INSERT_DEPTH)
    inserted = np.array([[gx, gy + geo.HOLE_DEPTH - geo.INSERT_DEPTH, 0.0]])
    assert visits.tip_distance(inserted)[0] == pytest.approx(0.0, abs=1e-12)
    shifted = inserted + np.array([[0.004, 0.0, 0.0]])  # both pegs 4 mm to the side
    assert visits.tip_distance(shifted)[0] == pytest.approx(0.004)
    tilted = inserted + np.array([[0.0, 0.0, 0.1]])  # one peg up, one down: the farther one counts
    tips = visits.peg_tips(tilted)
    target = np.array([(x, -geo.INSERT_DEPTH) for x, _ in geo.hole_mouths()])
    assert visits.tip_distance(tilted)[0] == pytest.approx(
        max(np.linalg.norm(tips[0] - target, axis=1)))
    states = np.concatenate([shifted, inserted, at_goal])
    got = visits.closest_approach(states, np.array([0, 0, 1]))
    assert got == {0: pytest.approx(0.0, abs=1e-12),
                   1: pytest.approx(geo.HOLE_DEPTH - geo.INSERT_DEPTH)}
