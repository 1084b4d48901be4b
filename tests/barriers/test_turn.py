import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import safewing as sw
from conftest import PAPER_LIMITS, finite_difference, random_pairs
from safewing.barriers import turn_reference


def test_min_sensing_range_is_the_papers():
    turn = sw.TurnBarrier(PAPER_LIMITS, d_safe=5.0, delta=0.01, margin=0.1)
    assert turn.radius == pytest.approx(78.353203, abs=1e-6)
    assert turn.min_sensing_range() == pytest.approx(318.4168, abs=5e-5)
    # The authors' printed 318.4088 comes from sqrt(D_s^2 - 4 delta): not ours.
    assert abs(turn.min_sensing_range() - 318.4088) > 5e-3


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        # The other parameter sets take about 5 s each: CI's slow step.
        pytest.param({"sigma": 0.6}, marks=pytest.mark.slow),
        pytest.param({"direction": -1}, marks=pytest.mark.slow),
        pytest.param({"delta": 1.0, "margin": 0.3}, marks=pytest.mark.slow),
        {"sigma": 0.8, "direction": -1, "d_safe": 12.0},
    ],
)
def test_closed_form_matches_numerical_infimum(kwargs):
    turn = sw.TurnBarrier(PAPER_LIMITS, **kwargs)
    x1, x2 = random_pairs(seed=len(kwargs) + 7, count=1500)
    h = turn.value(x1, x2)
    reference = turn_reference(turn, samples=600).value(x1, x2)
    assert np.max(np.abs(h - reference)) < 1e-6


def test_closed_form_matches_numerical_near_parallel_and_close():
    turn = sw.TurnBarrier(PAPER_LIMITS)
    rng = np.random.default_rng(3)
    x1 = np.column_stack([rng.uniform(-30, 30, (500, 2)), rng.uniform(-np.pi, np.pi, 500), np.zeros(500)])
    x2 = x1 + np.column_stack([rng.uniform(-40, 40, (500, 2)), rng.normal(0, 1e-3, 500), rng.uniform(-3, 3, 500)])
    h = turn.value(x1, x2)
    keep = h > -turn.d_safe + 1.0  # away from the clamp at A - M <= 0
    reference = turn_reference(turn, samples=600).value(x1, x2)
    assert np.max(np.abs(h - reference)[keep]) < 1e-6


@pytest.mark.parametrize("kwargs", [{}, {"sigma": 0.7}, {"direction": -1}, {"eps": 100.0}])
def test_gradient_matches_finite_differences(kwargs):
    turn = sw.TurnBarrier(PAPER_LIMITS, **kwargs)
    x1, x2 = random_pairs(seed=11, count=2000)
    h, grad = turn.value_and_grad(x1, x2)
    fd = finite_difference(turn.value, x1, x2)
    assert grad.shape == (2000, 8)
    np.testing.assert_allclose(grad, fd, atol=2e-5, rtol=1e-5)


def test_invariant_along_the_evading_turn(turn):
    x1, x2 = random_pairs(seed=5, count=300)
    g1, g2 = turn.evading_inputs(x1, x2)
    h0 = turn.value(x1, x2)
    a1, a2 = sw.lie_derivative(turn.value_and_grad(x1, x2)[1], x1, x2)
    np.testing.assert_allclose(np.sum(a1 * g1, -1) + np.sum(a2 * g2, -1), 0.0, atol=1e-8)
    later = turn.value(sw.step(x1, g1, 3.7), sw.step(x2, g2, 3.7))
    np.testing.assert_allclose(later, h0, atol=1e-8)


def test_batch_shapes_broadcast(turn):
    x1, x2 = random_pairs(seed=1, count=12)
    h, grad = turn.value_and_grad(x1.reshape(3, 4, 4), x2.reshape(3, 4, 4))
    assert h.shape == (3, 4) and grad.shape == (3, 4, 8)
    h_one, _ = turn.value_and_grad(x1[0], x2)
    assert h_one.shape == (12,)


def test_bad_inputs_raise(turn):
    with pytest.raises(ValueError, match="x1.*finite"):
        turn.value_and_grad([np.nan, 0, 0, 0], [1.0, 0, 0, 0])
    with pytest.raises(ValueError, match=r"x2.*\(\.\.\., 4\).*\(3,\)"):
        turn.value_and_grad([0.0, 0, 0, 0], [1.0, 0, 0])
    with pytest.raises(ValueError, match="broadcast"):
        turn.value_and_grad(np.zeros((2, 4)), np.zeros((3, 4)))
    for kwargs, key in [
        ({"delta": 0.0}, "delta"),
        ({"margin": 1.0}, "margin"),
        ({"sigma": 1.5}, "sigma"),
        ({"d_safe": -5.0}, "d_safe"),
        ({"eps": -1.0}, "eps"),
        ({"direction": 0}, "direction"),
    ]:
        with pytest.raises(ValueError, match=key):
            sw.TurnBarrier(PAPER_LIMITS, **kwargs)


def test_violated_states_do_not_give_nan(turn):
    x = np.array([0.0, 0.0, 0.3, 0.0])
    h, grad = turn.value_and_grad(x, x)
    assert h == pytest.approx(-turn.d_safe)
    assert np.all(np.isfinite(grad))


angles = st.floats(-10.0, 10.0)
coords = st.floats(-500.0, 500.0)


@settings(max_examples=300, deadline=None)
@given(coords, coords, angles, st.floats(-30, 30), coords, coords, angles, st.floats(-30, 30))
def test_swap_symmetric_up_to_the_delta_phase(a, b, c, d, e, f, g, k):
    turn = sw.TurnBarrier(PAPER_LIMITS)
    x1, x2 = np.array([a, b, c, d]), np.array([e, f, g, k])
    h12, h21 = float(turn.value(x1, x2)), float(turn.value(x2, x1))
    # Swapping moves the delta phase to the other heading: rho^2 changes by at most 2 sqrt(2) delta.
    gap = abs((h12 + turn.d_safe) ** 2 - (h21 + turn.d_safe) ** 2)
    assert gap <= 2 * math.sqrt(2) * turn.delta + 1e-7


def test_smoothed_barrier_is_below_and_invariant():
    plain = sw.TurnBarrier(PAPER_LIMITS)
    x1, x2 = random_pairs(seed=9, count=3000)
    for eps in (1.0, 10.0, 100.0):
        smooth = sw.TurnBarrier(PAPER_LIMITS, eps=eps)
        h_eps = smooth.value(x1, x2)
        assert np.all(h_eps <= plain.value(x1, x2) + 1e-12)
        g1, g2 = smooth.evading_inputs(x1, x2)
        np.testing.assert_allclose(smooth.value(sw.step(x1, g1, 2.5), sw.step(x2, g2, 2.5)), h_eps, atol=1e-8)


@pytest.mark.parametrize("eps", [0.0, 10.0, 100.0])
def test_xi_is_a_lower_bound_outside_range_brute_force(eps):
    turn = sw.TurnBarrier(PAPER_LIMITS, eps=eps)
    sensing_range = 340.0
    xi = turn.xi_for_range(sensing_range)
    rng = np.random.default_rng(2)
    n = 200_000
    # States at exactly the sensing range (the worst case: h grows with distance out of range).
    direction = rng.normal(size=(n, 3))
    direction[:, 2] *= 0.2
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    x1 = np.column_stack([np.zeros((n, 2)), rng.uniform(-np.pi, np.pi, n), np.zeros(n)])
    x2 = np.column_stack(
        [sensing_range * direction[:, :2], rng.uniform(-np.pi, np.pi, n), sensing_range * direction[:, 2]]
    )
    worst = turn.value(x1, x2).min()
    assert worst >= xi
    if eps == 0.0:
        assert worst - xi < 0.05  # the bound is tight for the paper's barrier
    assert turn.min_sensing_range() == pytest.approx(4 * turn.radius + math.sqrt(turn.d_safe**2 + 4 * turn.delta + eps))


def test_sinusoid_components_give_the_barrier(turn):
    x1, x2 = random_pairs(seed=17, count=500)
    big_a, big_x, big_y = turn.sinusoid(x1, x2)
    h = turn.value(x1, x2)
    keep = h > -turn.d_safe
    np.testing.assert_allclose(np.sqrt(big_a - np.hypot(big_x, big_y))[keep] - turn.d_safe, h[keep], atol=1e-9)


def test_smoothed_barrier_guards_a_below_m_eps():
    # Parallel pair 8 m apart: with eps = 100 m^2, A - M_eps < 0 (parallel clearance sqrt(25 + 100)).
    turn = sw.TurnBarrier(PAPER_LIMITS, eps=100.0)
    x1 = np.array([0.0, 0.0, 0.3, 0.0])
    x2 = np.array([-8.0 * np.sin(0.3), 8.0 * np.cos(0.3), 0.3, 0.0])
    h, grad = turn.value_and_grad(x1, x2)
    assert h == pytest.approx(-turn.d_safe)
    assert np.all(np.isfinite(grad)) and np.linalg.norm(grad) < 1e5
    # The gradient still points toward more separation: moving vehicle 2 away raises A - M_eps.
    away = np.zeros(8)
    away[4:6] = (x2 - x1)[:2] / 8.0
    assert grad @ away > 0.0
