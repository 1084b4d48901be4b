import numpy as np
import pytest

import safewing as sw


def test_values_and_derivatives():
    h = np.linspace(-3, 3, 13)
    np.testing.assert_allclose(sw.Cubic(0.1)(h), 0.1 * h**3)
    np.testing.assert_allclose(sw.Linear(2.0)(h), 2.0 * h)
    step = 1e-6
    for alpha in (sw.Cubic(0.1), sw.Linear(2.0)):
        np.testing.assert_allclose(
            alpha.derivative(h), (alpha(h + step) - alpha(h - step)) / (2 * step), rtol=1e-6, atol=1e-8
        )
    assert sw.Cubic().gain == 0.1


@pytest.mark.parametrize("cls", [sw.Cubic, sw.Linear])
def test_gain_validation(cls):
    with pytest.raises(ValueError, match="alpha.gain.*-1"):
        cls(-1.0)
