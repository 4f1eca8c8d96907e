"""psrab.robot.arm.PositionServo: the servos' linear response over a control period (Franka Kitchen's level), checked
against scipy's matrix exponential and its first-order limit; bad input refused naming it."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from psrab.robot.arm import PositionServo

KITCHEN = PositionServo((870.0,) * 4 + (120.0,) * 3, (100.0,) * 4 + (10.0,) * 3, (87.0,) * 4 + (12.0,) * 3, 0.08)
SCALE = np.full(7, 2.0)


def _inertia(seed: int = 0, size: float = 1.0) -> np.ndarray:
    rows = np.random.default_rng(seed).normal(size=(7, 7))
    return size * (rows @ rows.T / 7 + 0.2 * np.eye(7))


def test_the_response_is_scipys_exponential_of_the_period():
    mass, gravity = _inertia(), np.diag([30.0, -20.0, 10.0, 5.0, 1.0, 0.5, 0.1])
    n = 7
    system = np.zeros((3 * n, 3 * n))
    system[:n, n : 2 * n] = np.eye(n)
    system[n : 2 * n, :n] = -np.linalg.solve(mass, np.diag(KITCHEN.stiffness) + gravity)
    system[n : 2 * n, n : 2 * n] = -np.linalg.solve(mass, np.diag(KITCHEN.damping))
    system[n : 2 * n, 2 * n :] = np.linalg.solve(mass, np.diag(KITCHEN.stiffness))
    step = scipy.linalg.expm(system * 0.08)
    carried = step[:n, n : 2 * n] @ np.linalg.solve(np.eye(n) - step[n : 2 * n, n : 2 * n], step[n : 2 * n, 2 * n :])
    expected = (step[:n, 2 * n :] + carried) * SCALE
    np.testing.assert_allclose(KITCHEN.delivered_speed(mass, SCALE, gravity), expected, rtol=1e-9, atol=1e-12)


def test_without_inertia_and_load_the_response_is_the_first_order_fraction():
    speed = KITCHEN.delivered_speed(_inertia(size=1e-5), SCALE, np.zeros((7, 7)))
    np.testing.assert_allclose(speed, np.diag(KITCHEN.joint_speed(SCALE)), atol=1e-3)
    np.testing.assert_allclose(KITCHEN.fraction(), [1 - np.exp(-0.696)] * 4 + [1 - np.exp(-0.96)] * 3)


def test_the_linear_range_and_the_sag():
    np.testing.assert_allclose(KITCHEN.command_range(SCALE), 0.625)
    load = np.array([8.7] * 4 + [1.2] * 3)  # N m: 0.01 rad of each servo's offset over 0.08 s
    np.testing.assert_allclose(KITCHEN.load_speed(load), -KITCHEN.fraction() * 0.125)


@pytest.mark.parametrize(
    ("fields", "named"),
    [
        (((870.0, -1.0), (100.0, 10.0), (87.0, 12.0), 0.08), "stiffness"),
        (((870.0, 120.0), (100.0,), (87.0, 12.0), 0.08), "damping has 1 values"),
        (((870.0, 120.0), (100.0, 10.0), (87.0, np.nan), 0.08), "force_limit"),
        (((870.0, 120.0), (100.0, 10.0), (87.0, 12.0), 0.0), "period"),
    ],
)
def test_bad_servos_are_refused_naming_the_value(fields, named):
    with pytest.raises(ValueError, match=named):
        PositionServo(*fields)


def test_a_servo_for_other_joints_is_refused():
    with pytest.raises(ValueError, match="the servos have 7 joints, the arm 6"):
        KITCHEN.joint_speed(np.full(6, 2.0))
