"""Reference signals: derivatives against finite differences, geometry, step timing."""

import math

import numpy as np
import pytest

from hexarotor.control.references import Sinusoid, Steps, circle, hover

REFERENCES = {
    "hover": hover((1.0, -2.0, 3.0)),
    "circle": circle(1.5, 8.0, 2.0, (0.5, -0.5)),
    "lissajous": Sinusoid((1.0, 0.5, 0.2), (0.1, 0.2, 0.35), (0.3, 1.0, -0.4), (0.0, 1.0, 1.5)),
    "attitude_lissajous": Sinusoid((0.2, 0.1, 0.5), (0.5, 0.25, 0.05), (0.0, 0.7, 1.2), (0.0, 0.0, 0.3)),
}


def at(reference, t: float) -> np.ndarray:
    out = np.empty(9)
    reference.evaluate(t, out)
    return out


@pytest.mark.parametrize("name", REFERENCES)
def test_derivatives_against_finite_differences(name: str) -> None:
    reference, h = REFERENCES[name], 1e-5
    for t in (0.0, 0.73, 3.1, 11.4):
        value = at(reference, t)
        rate = (at(reference, t + h)[0:3] - at(reference, t - h)[0:3]) / (2 * h)
        acceleration = (at(reference, t + h)[3:6] - at(reference, t - h)[3:6]) / (2 * h)
        np.testing.assert_allclose(value[3:6], rate, atol=1e-8)
        np.testing.assert_allclose(value[6:9], acceleration, atol=1e-8)


def test_circle_geometry() -> None:
    reference = circle(1.5, 8.0, 2.0, (0.5, -0.5))
    np.testing.assert_allclose(at(reference, 0.0)[0:3], [2.0, -0.5, 2.0], atol=1e-15)
    for t in np.linspace(0.0, 8.0, 17):
        value = at(reference, t)
        assert math.hypot(value[0] - 0.5, value[1] + 0.5) == pytest.approx(1.5, abs=1e-12)
        assert value[2] == 2.0
        np.testing.assert_allclose(at(reference, t + 8.0), value, atol=1e-12)
    # Counter-clockwise seen from above: positive angular momentum about z.
    value = at(reference, 1.0)
    assert (value[0] - 0.5) * value[4] - (value[1] + 0.5) * value[3] > 0


def test_step_times() -> None:
    reference = Steps((0.0, 0.0, 1.0), (2.0, 5.0), ((1.0, 0.0, 1.0), (1.0, 1.0, 2.0)))
    np.testing.assert_array_equal(at(reference, 1.999)[0:3], [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(at(reference, 2.0)[0:3], [1.0, 0.0, 1.0])
    np.testing.assert_array_equal(at(reference, 7.0), [1.0, 1.0, 2.0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError):
        Steps((0.0, 0.0, 1.0), (2.0, 1.0), ((1.0, 0.0, 1.0), (1.0, 1.0, 2.0)))
