import numpy as np
import pytest

import safewing as sw
from conftest import finite_difference, random_pairs
from safewing.barriers import straight_reference


@pytest.mark.parametrize("zetas", [(0.0, 0.0), pytest.param((1.0, -0.5), marks=pytest.mark.slow)])
def test_closed_form_matches_numerical_infimum(zetas):
    barrier = sw.StraightBarrier(d_safe=5.0, v1=16.0, v2=16.16, zeta1=zetas[0], zeta2=zetas[1])
    x1, x2 = random_pairs(seed=4, count=1500)
    h = barrier.value(x1, x2)
    reference = straight_reference(barrier, horizon=3000.0, samples=1500).value(x1, x2)
    assert np.max(np.abs(h - reference)) < 1e-6


def test_diverging_lines_keep_the_current_distance():
    barrier = sw.StraightBarrier(5.0, 16.0, 17.0)
    x1 = np.array([-10.0, 0.0, np.pi, 2.0])
    x2 = np.array([10.0, 0.0, 0.0, 0.0])
    assert barrier.value(x1, x2) == pytest.approx(np.sqrt(400 + 4) - 5.0)


def test_gradient_matches_finite_differences():
    barrier = sw.StraightBarrier(5.0, 16.0, 18.0, zeta1=0.5)
    x1, x2 = random_pairs(seed=8, count=2000)
    _, grad = barrier.value_and_grad(x1, x2)
    np.testing.assert_allclose(grad, finite_difference(barrier.value, x1, x2), atol=2e-5, rtol=1e-5)


def test_remark_head_on_outside_range_is_minus_d_safe():
    sensing_range, gap = 350.0, 1.0
    barrier = sw.StraightBarrier(5.0, 16.0, 16.16)
    x1 = np.array([-sensing_range / 2 - gap, 0.0, 0.0, 0.0])
    x2 = np.array([sensing_range / 2 + gap, 0.0, np.pi, 0.0])
    h, grad = barrier.value_and_grad(x1, x2)
    assert h == pytest.approx(-5.0, abs=1e-9)
    assert np.all(np.isfinite(grad))
    with pytest.raises(ValueError, match="cannot be made sensor compatible"):
        sw.SensorCompatible(barrier, sensing_range=sensing_range)


def test_fleet_speeds_distinct_and_swap_symmetric():
    speeds = sw.StraightBarrier.speed_schedule(16.0, 5)
    np.testing.assert_allclose(speeds, 16.0 * (1 + 0.01 * np.arange(5)))
    x1, x2 = random_pairs(seed=2, count=100)
    forward = sw.StraightBarrier(5.0, speeds[1], speeds[3]).value(x1, x2)
    swapped = sw.StraightBarrier(5.0, speeds[3], speeds[1]).value(x2, x1)
    np.testing.assert_allclose(forward, swapped, atol=1e-9)


def test_equal_speeds_refused():
    with pytest.raises(ValueError, match="v2"):
        sw.StraightBarrier(5.0, 16.0, 16.0)
