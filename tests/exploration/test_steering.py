"""The steering function and its Fig. 4 perturbations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pegexplore.exploration.steering import (
    SteeringPerturbation,
    bound_action,
    rotation_matrix,
    steer,
)

MAX_OFFSET = np.array([0.1, 0.05, 0.2])


def angle_between(u: np.ndarray, v: np.ndarray) -> float:
    c = float(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)))
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def rotation_angle(r: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, max(-1.0, (np.trace(r) - 1) / 2))))


def textbook(axis: str, deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def test_steer_reaches_free_space_waypoint() -> None:
    """Integrating s += a * max_offset (free space) arrives at the waypoint, on a straight line."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        s, w = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        start, direction = s.copy(), (w - s) / np.linalg.norm(w - s)
        for _step in range(200):
            a = steer(s, w, MAX_OFFSET)
            assert np.all(np.abs(a) <= 1 + 1e-12)
            s = s + a * MAX_OFFSET
            off_line = (s - start) - ((s - start) @ direction) * direction
            assert np.linalg.norm(off_line) < 1e-9
            if np.linalg.norm(s - w) < 1e-9:
                break
        assert np.linalg.norm(s - w) < 1e-9


def test_steer_takes_full_steps_when_far() -> None:
    a = steer(np.zeros(3), np.array([1.0, 0.2, -0.3]), MAX_OFFSET)
    assert np.max(np.abs(a)) == pytest.approx(1.0)
    assert np.allclose(steer(np.zeros(3), np.array([0.01, 0.0, 0.0]), MAX_OFFSET), [0.1, 0, 0])


def test_bound_action_keeps_direction() -> None:
    a = np.array([3.0, -1.5, 0.3])
    b = bound_action(a)
    assert np.max(np.abs(b)) == pytest.approx(1.0)
    assert angle_between(a, b) < 1e-6
    small = np.array([0.2, -0.4, 0.1])
    assert np.array_equal(bound_action(small), small)


@pytest.mark.parametrize("deg", [5.0, 10.0, 30.0, -20.0])
def test_rotation_1d_turns_xy_plane_by_angle(deg: float) -> None:
    r = rotation_matrix(deg, "1d")
    assert np.allclose(r, textbook("z", deg))
    assert np.allclose(r @ r.T, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
    v = np.array([0.6, -0.3, 0.0])
    assert angle_between(v, r @ v) == pytest.approx(abs(deg))
    assert np.allclose(r @ np.array([0, 0, 1.0]), [0, 0, 1])  # the theta axis is the axis
    assert rotation_angle(r) == pytest.approx(abs(deg))


@pytest.mark.parametrize("deg", [5.0, 10.0, 30.0])
def test_rotation_3d_is_x_then_y_then_theta(deg: float) -> None:
    r = rotation_matrix(deg, "3d")
    assert np.allclose(r, textbook("z", deg) @ textbook("y", deg) @ textbook("x", deg))
    assert not np.allclose(r, textbook("x", deg) @ textbook("y", deg) @ textbook("z", deg))
    assert np.allclose(r @ r.T, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
    assert rotation_angle(r) > abs(deg)  # three turns of deg compose to a larger one
    for v in np.random.default_rng(1).normal(size=(10, 3)):
        assert np.linalg.norm(r @ v) == pytest.approx(np.linalg.norm(v))


@pytest.mark.parametrize("axes", ["1d", "3d"])
def test_rotation_perturbation_keeps_norm_inside_box(axes: str) -> None:
    pert = SteeringPerturbation(0.0, 10.0, axes, np.random.default_rng(0))  # type: ignore[arg-type]
    for v in np.random.default_rng(2).uniform(-0.5, 0.5, size=(50, 3)):
        out = pert(v)
        assert np.linalg.norm(out) == pytest.approx(np.linalg.norm(v))
        assert np.allclose(out, pert.rotation @ v)


def test_noise_perturbation_has_the_stated_std_and_is_seeded() -> None:
    a = np.zeros(3)
    first = SteeringPerturbation(0.1, 0.0, "1d", np.random.default_rng(3))(a)
    pert = SteeringPerturbation(0.1, 0.0, "1d", np.random.default_rng(3))
    samples = np.array([pert(a) for _ in range(4000)])
    assert np.array_equal(samples[0], first)  # same generator state -> same draw
    assert samples.std(axis=0) == pytest.approx([0.1] * 3, rel=0.08)
    assert np.abs(samples.mean(axis=0)).max() < 0.01


def test_inactive_perturbation_is_identity_and_draws_nothing() -> None:
    rng = np.random.default_rng(4)
    state = rng.bit_generator.state
    pert = SteeringPerturbation(0.0, 0.0, "3d", rng)
    v = np.array([0.3, -0.9, 0.1])
    assert np.array_equal(pert(v), v) and not pert.active
    assert rng.bit_generator.state == state


def test_perturbed_action_stays_in_box() -> None:
    pert = SteeringPerturbation(0.5, 30.0, "3d", np.random.default_rng(5))
    for _ in range(200):
        assert np.all(np.abs(pert(np.array([1.0, -1.0, 1.0]))) <= 1 + 1e-12)


def test_bad_axes() -> None:
    with pytest.raises(ValueError, match="axes"):
        rotation_matrix(5.0, "2d")  # type: ignore[arg-type]


def test_the_noise_is_drawn_per_component_from_the_given_generator() -> None:
    rng, ref = np.random.default_rng(3), np.random.default_rng(3)
    perturb = SteeringPerturbation(0.05, 0.0, "1d", rng)
    a = np.array([0.2, -0.1, 0.3])
    assert np.allclose(perturb(a), bound_action(a + ref.normal(0.0, 0.05, size=3)))


def test_rotation_without_noise_draws_nothing() -> None:
    rng = np.random.default_rng(3)
    perturb = SteeringPerturbation(0.0, 10.0, "3d", rng)
    before = rng.bit_generator.state
    out = perturb(np.array([0.2, -0.1, 0.3]))
    assert rng.bit_generator.state == before
    assert np.allclose(out, rotation_matrix(10.0, "3d") @ np.array([0.2, -0.1, 0.3]))


def test_bound_action_of_an_empty_action() -> None:
    assert bound_action(np.zeros(0)).shape == (0,)
