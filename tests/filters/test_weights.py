"""The QP metric (weights="range") and clip_nominal options of SafetyFilter."""

import math

import numpy as np
import pytest

import safewing as sw
from safewing.filters import qp, qp_reference

LIMITS = sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)
SAFE = sw.SensorCompatible(sw.TurnBarrier(LIMITS, eps=50.0), sensing_range=350.0)
SCALE = LIMITS.upper - LIMITS.lower


def dense_fleet(seed, count=25, side=500.0):
    rng = np.random.default_rng(seed)
    states = np.column_stack(
        [rng.uniform(0, side, (count, 2)), rng.uniform(-np.pi, np.pi, count), rng.uniform(-20, 20, count)]
    )
    u_hat = np.column_stack([rng.uniform(-40, 60, count), rng.uniform(-3, 3, count), rng.uniform(-8, 8, count)])
    return states, u_hat


@pytest.mark.parametrize("seed", range(8))
def test_range_weights_solve_the_scaled_qp_exactly(seed):
    states, u_hat = dense_fleet(seed)
    filt = sw.SafetyFilter(SAFE, sw.Cubic(0.1), LIMITS, weights="range")
    out = filt(states, u_hat)
    rows = out.rows
    reference = qp_reference.solve_reference(
        u_hat / SCALE, LIMITS.lower / SCALE, LIMITS.upper / SCALE, rows.A * SCALE, rows.b, rows.row_start
    )
    solved = reference.status <= qp.OPTIMAL
    assert solved.mean() > 0.9
    np.testing.assert_allclose(out.u[solved], reference.u[solved] * SCALE, atol=2e-4 * SCALE.max())
    assert np.all(LIMITS.contains(out.u, tol=0.0))
    margin = np.einsum("rk,rk->r", rows.A, out.u[rows.owner]) - rows.b
    assert margin.min() > -1e-7
    # The weights change which safe command is chosen, not the rows.
    identity = sw.SafetyFilter(SAFE, sw.Cubic(0.1), LIMITS)(states, u_hat)
    np.testing.assert_array_equal(identity.rows.A, rows.A)


def test_range_weights_choose_a_different_safe_command_in_an_encounter():
    states = np.array([[-25.0, 0.0, 0.0, 0.0], [25.0, 0.0, math.pi, 0.0]])
    u_hat = np.array([[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    weighted = sw.SafetyFilter(SAFE, sw.Cubic(0.1), LIMITS, weights="range")(states, u_hat)
    identity = sw.SafetyFilter(SAFE, sw.Cubic(0.1), LIMITS)(states, u_hat)
    assert np.all(weighted.status == sw.FilterStatus.OPTIMAL) and np.all(identity.status == sw.FilterStatus.OPTIMAL)
    # In SI units a rad/s is as cheap as a m/s, so the paper's metric turns; "range" also slows down.
    assert abs(weighted.u[0, 0] - 20.0) > abs(identity.u[0, 0] - 20.0) + 0.1


def test_range_weights_keep_a_safe_nominal_bit_for_bit():
    states = np.array([[0.0, 0.0, 0.0, 0.0], [600.0, 0.0, 0.0, 0.0], [0.0, 900.0, 1.0, 0.0]])
    u_hat = np.array([[17.3, 0.0123, 0.31], [24.9, -0.2, -1.7], [15.01, 0.1, 3.8]])
    out = sw.SafetyFilter(SAFE, sw.Cubic(0.1), LIMITS, weights="range")(states, u_hat)
    assert np.array_equal(out.u, u_hat)


@pytest.mark.parametrize("mode", ["decentralized", "centralized"])
def test_clip_nominal_is_the_filter_of_the_clipped_command(mode):
    states, u_hat = dense_fleet(3, count=12, side=300.0)
    clipped = sw.SafetyFilter(SAFE, sw.Cubic(0.1), LIMITS, mode=mode, clip_nominal=True)(states, u_hat)
    plain = sw.SafetyFilter(SAFE, sw.Cubic(0.1), LIMITS, mode=mode)(states, LIMITS.clip(u_hat))
    np.testing.assert_array_equal(clipped.u, plain.u)


def test_centralized_range_weights_are_feasible_and_no_worse_than_decentralized():
    for seed in range(5):
        states, u_hat = dense_fleet(seed, count=10, side=250.0)
        central = sw.SafetyFilter(SAFE, sw.Cubic(0.1), LIMITS, mode="centralized", weights="range")(states, u_hat)
        local = sw.SafetyFilter(SAFE, sw.Cubic(0.1), LIMITS, weights="range")(states, u_hat)
        if np.any(central.status >= 2) or np.any(local.status >= 2):
            continue
        terms = central.terms
        pair = (
            np.einsum("pk,pk->p", terms.a_first, central.u[terms.pairs[:, 0]])
            + np.einsum("pk,pk->p", terms.a_second, central.u[terms.pairs[:, 1]])
            + terms.alpha
        )
        assert pair.min() > -1e-7 and np.all(LIMITS.contains(central.u))

        def cost(u):
            return 0.5 * np.sum(((u - u_hat) / SCALE) ** 2)

        assert cost(central.u) <= cost(local.u) + 1e-9


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match="weights.*unit"):
        sw.SafetyFilter(SAFE, sw.Cubic(0.1), LIMITS, weights="unit")
    with pytest.raises(ValueError, match="clip_nominal"):
        sw.SafetyFilter(SAFE, sw.Cubic(0.1), LIMITS, clip_nominal="yes")
