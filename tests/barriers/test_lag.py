"""h_lag: the turn barrier whose evading manoeuvre starts from the actual rate, speed and climb rate."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import safewing as sw
from conftest import PAPER_LIMITS
from safewing.barriers.lag import ChannelLags, LagTurnBarrier, lag_rows
from safewing.dynamics import ChannelLag

LAGS = ChannelLags(turn_s=0.7, speed_up_s=1.0, slow_down_s=3.0, climb_s=0.5)


def _barrier(lags=LAGS, **kwargs):
    return LagTurnBarrier(sw.TurnBarrier(PAPER_LIMITS, **kwargs), lags)


def _random_states(rng, count, spread=150.0):
    lim = PAPER_LIMITS
    s = np.zeros((count, 7))
    s[:, :2] = rng.uniform(-spread, spread, (count, 2))
    s[:, 2] = rng.uniform(-np.pi, np.pi, count)
    s[:, 3] = rng.uniform(-10.0, 10.0, count)
    s[:, 4] = rng.uniform(lim.v_min, lim.v_max, count)
    s[:, 5] = rng.uniform(-lim.omega_max, lim.omega_max, count)
    s[:, 6] = rng.uniform(-lim.zeta_max, lim.zeta_max, count)
    return s


def _fly(barrier, s, seconds, dt=2e-3, command=None):
    """RK4 of the lagged model under a held command (default: the evading one); every state (T+1, ..., 7)."""
    lags = barrier.lags
    if command is None:
        command = np.broadcast_to(np.array([barrier.turn.speed, barrier.turn.turn_rate, 0.0]), s.shape[:-1] + (3,))

    def f(x):
        tau_v = np.where(command[..., 0] > x[..., 4], lags.speed_up_s, lags.slow_down_s)
        return np.stack(
            [
                x[..., 4] * np.cos(x[..., 2]),
                x[..., 4] * np.sin(x[..., 2]),
                x[..., 5],
                x[..., 6],
                (command[..., 0] - x[..., 4]) / tau_v,
                (command[..., 1] - x[..., 5]) / lags.turn_s,
                (command[..., 2] - x[..., 6]) / lags.climb_s,
            ],
            axis=-1,
        )

    out = [s.copy()]
    for _ in range(int(round(seconds / dt))):
        k1 = f(s)
        k2 = f(s + dt / 2 * k1)
        k3 = f(s + dt / 2 * k2)
        k4 = f(s + dt * k3)
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(s.copy())
    return np.array(out)


def test_virtual_aircraft_is_the_asymptote_of_the_lagged_manoeuvre():
    # The closed-form centre and phase: after 15 slow-down lags the lagged aircraft is on the
    # virtual aircraft's circle (within the decayed transient), and |p - p~| <= B all along.
    barrier = _barrier()
    rng = np.random.default_rng(3)
    s = _random_states(rng, 25)
    track = _fly(barrier, s, 45.0)
    w_e, v_e = barrier.turn.turn_rate, barrier.turn.speed
    virtual, _, bound, _ = barrier.virtual(s)
    t = np.arange(track.shape[0]) * 2e-3
    phase = virtual[None, :, 2] + w_e * t[:, None]
    centre = virtual[:, 0] + 1j * virtual[:, 1] + 1j * (v_e / w_e) * np.exp(1j * virtual[:, 2])
    circle = centre[None, :] - 1j * (v_e / w_e) * np.exp(1j * phase)
    gap = np.hypot(track[..., 0] - circle.real, track[..., 1] - circle.imag)
    gap = np.hypot(gap, track[..., 3] - virtual[None, :, 3])
    assert np.all(gap <= bound[None, :] + 1e-6)
    assert np.max(gap[-1]) < 1e-4
    assert np.max(np.abs(np.angle(np.exp(1j * (track[-1, :, 2] - phase[-1]))))) < 1e-6


def test_value_is_a_lower_bound_of_the_lagged_future_and_never_drops_along_it():
    barrier = _barrier()
    rng = np.random.default_rng(11)
    s1, s2 = _random_states(rng, 40), _random_states(rng, 40)
    h = barrier.value(s1, s2)
    seconds = 2.0 * 2.0 * math.pi / abs(barrier.turn.turn_rate)
    a, b = _fly(barrier, s1, seconds), _fly(barrier, s2, seconds)
    distance = np.sqrt(np.sum((a[..., [0, 1, 3]] - b[..., [0, 1, 3]]) ** 2, axis=-1)) - barrier.d_safe
    assert np.all(h <= distance.min(axis=0) + 1e-9)
    along = np.array([barrier.value(a[k], b[k]) for k in range(0, a.shape[0], 200)])
    assert np.all(np.diff(along, axis=0) >= -1e-9)
    # Not vacuous: the pairs range from inside the unsafe set to far apart.
    assert h.min() < 0.0 < h.max()


def test_no_transient_is_the_turn_barrier():
    # Flying the evading command already: h_lag = h_turn (up to the smoothing of |.|).
    barrier = _barrier()
    rng = np.random.default_rng(5)
    s1, s2 = _random_states(rng, 50), _random_states(rng, 50)
    for s in (s1, s2):
        s[:, 4:] = [barrier.turn.speed, barrier.turn.turn_rate, 0.0]
    h_lag = barrier.value(s1, s2)
    h_turn = barrier.turn.value(s1[:, :4], s2[:, :4])
    assert np.all(h_lag <= h_turn)
    assert np.max(h_turn - h_lag) < 0.1


def test_without_lags_it_is_the_turn_barrier():
    barrier = _barrier(ChannelLags())
    rng = np.random.default_rng(6)
    s1, s2 = _random_states(rng, 30), _random_states(rng, 30)
    assert np.array_equal(barrier.value(s1, s2), barrier.turn.value(s1[:, :4], s2[:, :4]))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), turn=st.sampled_from([0.0, 0.3, 0.7, 2.0]), climb=st.sampled_from([0.0, 0.5]))
def test_gradient_matches_finite_differences(seed, turn, climb):
    lags = ChannelLags(turn_s=turn, speed_up_s=1.0, slow_down_s=3.0, climb_s=climb)
    barrier = _barrier(lags, eps=50.0)
    rng = np.random.default_rng(seed)
    s1, s2 = _random_states(rng, 8), _random_states(rng, 8)
    _, grad = barrier.value_and_grad(s1, s2)
    pair = np.concatenate([s1, s2], axis=-1)
    step = 1e-6
    for k in range(14):
        bump = np.zeros(14)
        bump[k] = step
        plus, minus = pair + bump, pair - bump
        numeric = (barrier.value(plus[:, :7], plus[:, 7:]) - barrier.value(minus[:, :7], minus[:, 7:])) / (2 * step)
        assert np.allclose(grad[:, k], numeric, atol=1e-4 * (1.0 + np.abs(numeric).max()), rtol=1e-4)


def test_row_is_the_time_derivative_for_any_command_on_the_evading_side():
    # dh/dt along the lagged model = a_1.u_1 + a_2.u_2 + L_f h for commands whose speed lies on the
    # evading speed's side of the actual speed (the row's speed lag is that side's).
    barrier = _barrier()
    rng = np.random.default_rng(8)
    s1, s2 = _random_states(rng, 60), _random_states(rng, 60)
    h, grad = barrier.value_and_grad(s1, s2)
    g1, g2 = barrier.evading_inputs(s1, s2)
    a1, a2, drift = lag_rows(grad, s1, s2, barrier.lags, g1, g2)

    def command(s, gamma):
        u = np.column_stack(
            [
                rng.uniform(PAPER_LIMITS.v_min, PAPER_LIMITS.v_max, len(s)),
                rng.uniform(-PAPER_LIMITS.omega_max, PAPER_LIMITS.omega_max, len(s)),
                rng.uniform(-PAPER_LIMITS.zeta_max, PAPER_LIMITS.zeta_max, len(s)),
            ]
        )
        down = s[:, 4] > gamma[:, 0]
        u[:, 0] = np.where(down, np.minimum(u[:, 0], s[:, 4]), np.maximum(u[:, 0], s[:, 4]))
        return u

    u1, u2 = command(s1, g1), command(s2, g2)
    dt = 1e-4
    a, b = _fly(barrier, s1, 2 * dt, dt=dt, command=u1), _fly(barrier, s2, 2 * dt, dt=dt, command=u2)
    # Richardson's extrapolation of the forward differences over dt and 2 dt: O(dt^2).
    numeric = 2.0 * (barrier.value(a[1], b[1]) - h) / dt - (barrier.value(a[2], b[2]) - h) / (2 * dt)
    predicted = np.einsum("pk,pk->p", a1, u1) + np.einsum("pk,pk->p", a2, u2) + drift
    assert np.allclose(predicted, numeric, rtol=1e-3, atol=1e-3)
    # And at the evading command the derivative is >= 0 (B decays, h_turn(x~) is constant).
    assert np.all(np.einsum("pk,pk->p", a1, g1) + np.einsum("pk,pk->p", a2, g2) + drift >= -1e-9)


def test_channel_lag_plant_flies_the_lagged_model():
    # The plant's exact per-step update (asymmetric speed lag) against the RK4 of the same model.
    barrier = _barrier()
    rng = np.random.default_rng(2)
    s = _random_states(rng, 10)
    command = np.column_stack([np.full(10, 16.0), np.full(10, 0.1), np.zeros(10)])
    command[:5, 0] = 24.0
    plant = ChannelLag(LAGS, s[:, 4:])
    dt = 1e-3
    for _ in range(3000):
        plant(command, dt)
    exact = _fly(barrier, s, 3.0, dt=1e-3, command=command)[-1]
    assert np.allclose(plant.actual, exact[:, 4:], atol=1e-9)


def test_channel_lag_dead_time_delays_every_command():
    lags = ChannelLags(turn_s=0.5, dead_time_s=0.1)
    plant = ChannelLag(lags, np.array([[20.0, 0.0, 0.0]]))
    flown = [plant(np.array([[20.0, 0.2, 1.0]]), 0.01)[0].copy() for _ in range(12)]
    assert all(np.array_equal(f, [20.0, 0.0, 0.0]) for f in flown[:10])
    assert flown[10][1] > 0.0 and flown[10][2] == 1.0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"speed_up_s": 1.0}, "speed_up_lag_s, slow_down_lag_s: expected both > 0 or both 0"),
        ({"turn_s": 20.0}, "turn_lag_s: expected 2 omega_max turn_lag_s <= 4"),
    ],
)
def test_bad_lags_are_refused(kwargs, message):
    with pytest.raises(sw.ParameterError, match=message):
        _barrier(ChannelLags(**kwargs))


def test_negative_lag_is_refused():
    with pytest.raises(sw.ParameterError, match="climb_s"):
        ChannelLags(climb_s=-1.0)
