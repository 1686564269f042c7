"""Attitude references give both forms (Euler η, η̇, η̈ and rotation R_d, Ω_d, Ω̇_d), each the derivative of the
other by finite differences in time; the axis rotation turns by its angle at its mean rate and holds; bad keys are
one-line errors."""

import math

import numpy as np
import pytest
from conftest import scenario_from

from hexarotor.control.attitude_references import (
    AxisRotation,
    EulerAttitude,
    rotation_from_euler_angles,
    rotation_from_quaternion,
)
from hexarotor.control.references import Sinusoid
from hexarotor.scenario.parse import ScenarioError

H = 1e-5


def both_forms(reference, t: float) -> np.ndarray:
    out = np.empty(24)
    reference.evaluate(t, out)
    return out


def body_rate_by_finite_difference(reference, t: float) -> np.ndarray:
    """Ω from Ṙ: [Ω]× = Rᵀ Ṙ (central difference)."""
    r = both_forms(reference, t)[9:18].reshape(3, 3)
    r_dot = (both_forms(reference, t + H)[9:18] - both_forms(reference, t - H)[9:18]).reshape(3, 3) / (2 * H)
    skew = r.T @ r_dot
    return np.array([skew[2, 1], skew[0, 2], skew[1, 0]])


def derivative(reference, t: float, part: slice) -> np.ndarray:
    return (both_forms(reference, t + H)[part] - both_forms(reference, t - H)[part]) / (2 * H)


EULER = EulerAttitude(Sinusoid((0.3, 0.4, 1.0), (0.5, 0.3, 0.2), (0.1, 0.7, 0.0), (0.1, -0.2, 0.5)))
FLIP = AxisRotation(rotation_from_euler_angles((0.2, 0.1, 0.7)), (0.3, 1.0, -0.2), 2 * math.pi, 1.0, 1.5)


@pytest.mark.parametrize("t", [0.3, 1.7, 4.2])
def test_the_rotation_form_of_an_euler_reference_is_its_derivative(t: float) -> None:
    out = both_forms(EULER, t)
    np.testing.assert_allclose(out[9:18], rotation_from_euler_angles(out[0:3]).ravel(), atol=1e-15)
    np.testing.assert_allclose(out[18:21], body_rate_by_finite_difference(EULER, t), atol=1e-8)
    np.testing.assert_allclose(out[21:24], derivative(EULER, t, slice(18, 21)), atol=1e-8)
    np.testing.assert_allclose(out[3:9], [*derivative(EULER, t, slice(0, 3)), *derivative(EULER, t, slice(3, 6))],
                               atol=1e-8)


@pytest.mark.parametrize("t", [1.2, 1.6, 2.3])  # during the turn, away from pitch ±90°
def test_the_axis_rotation_rates_are_the_derivatives_of_its_rotation(t: float) -> None:
    out = both_forms(FLIP, t)
    assert abs(math.cos(out[1])) > 0.1
    np.testing.assert_allclose(out[18:21], body_rate_by_finite_difference(FLIP, t), atol=1e-8)
    np.testing.assert_allclose(out[21:24], derivative(FLIP, t, slice(18, 21)), atol=1e-7)
    np.testing.assert_allclose(out[0:3], [math.atan2(out[16], out[17]), -math.asin(out[15]),
                                          math.atan2(out[12], out[9])], atol=1e-15)
    np.testing.assert_allclose(out[3:6], derivative(FLIP, t, slice(0, 3)), atol=1e-7)  # its Euler form
    np.testing.assert_allclose(out[6:9], derivative(FLIP, t, slice(3, 6)), atol=1e-5)


def test_the_axis_rotation_turns_by_its_angle_at_its_mean_rate_and_holds() -> None:
    start = both_forms(FLIP, 0.5)
    np.testing.assert_allclose(start[9:18], both_forms(FLIP, 1.0)[9:18], atol=1e-15)  # held before the start
    np.testing.assert_allclose(both_forms(FLIP, 3.0)[9:18], start[9:18], atol=1e-12)  # a full turn comes back
    times = np.linspace(1.0, 2.5, 15001)
    rates = np.array([both_forms(FLIP, t)[18:21] for t in times])
    axis = np.array(FLIP.axis) / np.linalg.norm(FLIP.axis)
    np.testing.assert_allclose(rates, np.outer(rates @ axis, axis), atol=1e-15)  # about the fixed body axis
    turned = np.trapezoid(rates @ axis, times)
    assert turned == pytest.approx(2 * math.pi, rel=1e-7)
    assert (rates @ axis).max() == pytest.approx(2 * (2 * math.pi / 1.5), rel=1e-6)  # peak = twice the mean
    np.testing.assert_array_equal(both_forms(FLIP, 1.0)[18:24], 0.0)
    np.testing.assert_allclose(both_forms(FLIP, 2.5)[18:24], 0.0, atol=1e-12)  # at rest at both ends
    half = both_forms(FLIP, 1.75)[9:18].reshape(3, 3)  # half way: turned by π about the axis
    np.testing.assert_allclose(start[9:18].reshape(3, 3).T @ half, 2 * np.outer(axis, axis) - np.eye(3), atol=1e-12)


def test_a_quaternion_is_normalised_and_matches_the_euler_rotation() -> None:
    eta = (0.3, -0.4, 1.1)
    from hexarotor.physics.state import quaternion_from_euler

    q = quaternion_from_euler(np.array(eta))
    np.testing.assert_allclose(rotation_from_quaternion(tuple(3 * q)), rotation_from_euler_angles(eta), atol=1e-15)
    table = f'[attitude]\ntype = "quaternion"\nquaternion = {(3 * q).tolist()}\n'
    scenario = scenario_from('duration = 1.0\n[reference]\ntype = "hover"\n' + table)
    out = both_forms(scenario.attitude_reference, 2.0)
    np.testing.assert_allclose(out[0:3], eta, atol=1e-12)
    np.testing.assert_array_equal(out[3:9], 0.0)
    np.testing.assert_array_equal(out[18:24], 0.0)


@pytest.mark.parametrize(("table", "key"), [
    ('type = "quaternion"\nquaternion = [0.0, 0.0, 0.0, 0.0]', "quaternion"),
    ('type = "quaternion"\nquaternion = [1.0, 0.0, 0.0]', "quaternion"),
    ('type = "rotation"\naxis = [0.0, 0.0, 0.0]', "axis"),
    ('type = "rotation"\nrate_deg = 0.0', "rate_deg"),
    ('type = "rotation"\nrate_deg = -10.0', "rate_deg"),
    ('type = "rotation"\nangle_deg = nan', "angle_deg"),
    ('type = "rotation"\naxis = [1e-300, 0.0, 0.0]', "axis"),
    ('type = "rotation"\naxis = [5e-324, 0.0, 0.0]', "axis"),
    ('type = "rotation"\nangle_deg = 1e12\nrate_deg = 1e-300', "rate_deg"),
    ('type = "rotation"\nangle_deg = 1e-300\nrate_deg = 1e308', "rate_deg"),
    ('type = "quaternion"\nquaternion = [1e308, 1e308, 0.0, 0.0]', None),
])
def test_bad_rotation_keys_name_the_key(table: str, key: str | None) -> None:
    text = f'duration = 1.0\n[reference]\ntype = "hover"\n[attitude]\n{table}\n'
    if key is None:  # huge but valid: normalised without overflow
        out = both_forms(scenario_from(text).attitude_reference, 0.0)
        np.testing.assert_allclose(out[9:18].reshape(3, 3), rotation_from_quaternion((1.0, 1.0, 0.0, 0.0)),
                                   atol=1e-15)
        return
    with pytest.raises(ScenarioError, match=key):
        scenario_from(text)


def test_a_huge_axis_is_normalised() -> None:
    text = 'duration = 1.0\n[reference]\ntype = "hover"\n[attitude]\ntype = "rotation"\naxis = [1e308, 1e308, 0.0]\n'
    assert scenario_from(text).attitude_reference.kernel().parameters[9:12] == pytest.approx(
        [math.sqrt(0.5), math.sqrt(0.5), 0.0], abs=1e-15)
