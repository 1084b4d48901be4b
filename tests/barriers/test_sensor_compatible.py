import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import safewing as sw
from conftest import PAPER_LIMITS, finite_difference, random_pairs


def test_refuses_ranges_at_or_below_r_min(turn):
    with pytest.raises(sw.SensingRangeError, match="318.4168") as info:
        sw.SensorCompatible(turn, sensing_range=318.4)
    assert isinstance(info.value, ValueError)
    assert info.value.minimum == pytest.approx(318.4168, abs=1e-4)
    sw.SensorCompatible(turn, sensing_range=318.42)


def test_xi_matches_the_paper_formula(turn):
    safe = sw.SensorCompatible(turn, sensing_range=350.0, beta=0.5)
    assert safe.xi == pytest.approx(math.sqrt((350.0 - 4 * turn.radius) ** 2 - 0.04) - 5.0)
    assert safe.plateau == pytest.approx(0.75 * safe.xi)


def test_theorem2_constant_outside_sensing_range(turn):
    sensing_range = 330.0
    safe = sw.SensorCompatible(turn, sensing_range=sensing_range, beta=0.5)
    x1, x2 = random_pairs(seed=21, count=50_000, spread=1500.0, altitude=100.0)
    distance = np.linalg.norm((x1 - x2)[:, [0, 1, 3]], axis=1)
    outside = distance > sensing_range
    assert outside.sum() > 40_000
    h_tilde, grad = safe.value_and_grad(x1[outside], x2[outside])
    assert np.all(h_tilde == safe.plateau) and safe.plateau > 0
    assert np.all(grad == 0.0)


def test_gradient_through_psi_matches_finite_differences(turn):
    safe = sw.SensorCompatible(turn, sensing_range=325.0, beta=0.5)
    x1, x2 = random_pairs(seed=13, count=4000, spread=200.0)
    h = turn.value(x1, x2)
    band = (h > safe.beta * safe.xi + 1e-3) & (h < safe.xi - 1e-3)
    assert band.sum() > 20
    _, grad = safe.value_and_grad(x1, x2)
    fd = finite_difference(safe.value, x1, x2)
    np.testing.assert_allclose(grad, fd, atol=3e-5, rtol=1e-5)


def test_psi_is_c1_at_the_switch_points(turn):
    safe = sw.SensorCompatible(turn, sensing_range=340.0, beta=0.4)
    for point in (safe.beta * safe.xi, safe.xi):
        below, slope_below = safe.psi(point - 1e-7)
        above, slope_above = safe.psi(point + 1e-7)
        assert abs(below - above) < 1e-6 and abs(slope_below - slope_above) < 1e-6


@pytest.mark.parametrize("alpha", [sw.Linear(1.0), sw.Cubic(0.1)])
def test_lemma3_alpha2_dominates_alpha_on_the_band(turn, alpha):
    safe = sw.SensorCompatible(turn, sensing_range=350.0, beta=0.5)
    h = np.linspace(safe.beta * safe.xi, safe.xi, 2001)[1:-1]
    value, slope = safe.psi(h)
    alpha2 = alpha(value) / slope
    # For the cubic, Assumption 1 (alpha' non-increasing on the band) fails; the lemma's
    # conclusion still holds there, which this checks numerically.
    assert np.all(alpha2 >= alpha(h) - 1e-12)


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-400, 400),
    st.floats(-400, 400),
    st.floats(-7, 7),
    st.floats(-20, 20),
    st.floats(-7, 7),
    st.floats(318.5, 600),
    st.floats(0.05, 0.95),
)
def test_h_tilde_below_h_and_equal_below_beta_xi(px, py, th1, pz, th2, sensing_range, beta):
    turn = sw.TurnBarrier(PAPER_LIMITS)
    safe = sw.SensorCompatible(turn, sensing_range=sensing_range, beta=beta)
    x1 = np.array([0.0, 0.0, th1, 0.0])
    x2 = np.array([px, py, th2, pz])
    h = float(turn.value(x1, x2))
    h_tilde = float(safe.value(x1, x2))
    assert h_tilde <= h + 1e-12
    if h <= beta * safe.xi:
        assert h_tilde == h


def test_bad_parameters(turn):
    for kwargs, key in [({"beta": 1.0}, "beta"), ({"beta": 0.0}, "beta"), ({"sensing_range": -3.0}, "sensing_range")]:
        args = {"sensing_range": 350.0, **kwargs}
        with pytest.raises(ValueError, match=key):
            sw.SensorCompatible(turn, **args)
    with pytest.raises(ValueError, match="barrier"):
        sw.SensorCompatible("turn", sensing_range=350.0)
