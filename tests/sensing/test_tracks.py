"""The track layer (safewing.sensing.tracks): prediction, coasting, dropping, the buffer's bound,
the filter's per-pair buffer, the scenario keys, and raw reports bit-identical to before."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import safewing as sw
from safewing.dynamics import step_unchecked
from safewing.errors import ScenarioError
from safewing.filters.rows import buffered_value_and_grad
from safewing.scenarios.build import plan
from safewing.scenarios.io import load_scenario, to_toml
from safewing.sensing import Observations, Sensor, SensorModel, Tracker, TrackModel
from safewing.sensing.tracks import HEADING_SAMPLES, predict

LIMITS = sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)
DT = 0.005
RADIUS = 78.3


def model(**options) -> TrackModel:
    return TrackModel(LIMITS, RADIUS, DT, options.pop("coast_s", 1.0), **options)


def test_prediction_is_the_closed_form_arc():
    start = np.array([10.0, -20.0, 0.7, 50.0])
    v, w, zeta = 21.0, 0.19, -1.5
    for age in (0.0, 0.005, 0.37, 2.0, 9.0):
        got = predict(start, np.array([v, w, zeta]), age)
        theta = start[2] + w * age
        arc = [
            start[0] + v / w * (math.sin(theta) - math.sin(start[2])),
            start[1] + v / w * (math.cos(start[2]) - math.cos(theta)),
            theta,
            start[3] + zeta * age,
        ]
        np.testing.assert_allclose(got, arc, rtol=0, atol=1e-9)
    straight = predict(start, np.array([v, 0.0, 0.0]), 2.0)
    np.testing.assert_allclose(straight[:2], start[:2] + 2.0 * v * np.array([math.cos(0.7), math.sin(0.7)]), atol=1e-12)


@pytest.mark.parametrize("intent", [True, False])
def test_a_constant_turn_neighbour_is_predicted_exactly_through_latency(intent):
    # Aircraft 1 turns at a constant rate; aircraft 0 sees it 40 steps late, every 20 steps.
    latency, every = 40, 20
    sensor = Sensor(
        SensorModel(latency_steps=latency, update_steps=every, intent=intent), math.inf, 2, 1, with_inputs=True
    )
    tracker = Tracker(model(coast_s=2.0), 2)
    states = np.array([[0.0, 0.0, 0.0, 0.0], [100.0, 50.0, 1.0, 10.0]])
    u = np.array([[20.0, 0.0, 0.0], [18.0, 0.15, 0.5]])
    flown = None
    for k in range(200):
        tracks = tracker.update(k, sensor.observe(k, states, flown), states)
        if k >= latency + 2 * every:  # the turn rate is known (intent) or estimated from two reports
            row = np.flatnonzero((tracks.observer == 0) & (tracks.target == 1))[0]
            np.testing.assert_allclose(tracks.states[row], states[1], rtol=0, atol=1e-8)
            age = (k - tracks.report_step[row]) * DT
            assert latency * DT <= age <= (latency + every) * DT
            assert tracks.buffer[row] > 0.0 and tracks.buffer_rate[row] > 0.0
        states, flown = step_unchecked(states, u, DT), u


def test_tracks_coast_through_missed_reports_and_are_dropped_after_coast_s():
    tracker = Tracker(model(coast_s=0.5, lost_close_m=300.0), 3)
    states = np.array([[0.0, 0.0, 0.0, 0.0], [100.0, 0.0, math.pi, 0.0], [1000.0, 0.0, 0.0, 0.0]])
    reports = Observations(
        np.array([0, 0]), np.array([1, 2]), states[[1, 2]].copy(), np.array([0, 0]), np.full((2, 3), [20.0, 0.0, 0.0])
    )
    first = tracker.update(0, reports, states)
    assert first.buffer.tolist() == [0.0, 0.0] and first.buffer_rate.tolist() == [0.0, 0.0]  # fresh: no buffer
    coast = tracker.model.coast_steps
    assert coast == 100
    for k in range(1, coast + 1):
        kept = tracker.update(k, None, states)
        assert kept.target.tolist() == [1, 2]
        np.testing.assert_allclose(kept.states[0, 0], 100.0 - 20.0 * k * DT, atol=1e-9)  # flown on, straight
        assert np.all(np.diff(kept.buffer) == 0.0) and kept.buffer[0] > 0.0
    assert tracker.last is not None and tracker.last.dropped.tolist() == [0]
    gone = tracker.update(coast + 1, None, states)
    assert len(gone.observer) == 0
    # Both dropped; only aircraft 1 (100 m away, true distance) was within lost_close_m.
    assert tracker.last.dropped.tolist() == [2] and tracker.last.lost_close.tolist() == [1]


def test_a_held_report_does_not_bring_back_a_dropped_track():
    tracker = Tracker(model(coast_s=0.1), 2)
    states = np.zeros((2, 4))
    held = Observations(np.array([0]), np.array([1]), np.ones((1, 4)), np.array([0]), np.array([[20.0, 0.0, 0.0]]))
    drops = 0
    for k in range(60):  # the sensor holds its report of step 0 (a 1 Hz broadcast)
        out = tracker.update(k, held, states)
        drops += int(tracker.last.dropped.sum())
        assert len(out.observer) == (1 if k <= 20 else 0)
    assert drops == 1


def test_a_report_older_than_its_track_changes_nothing():
    tracker = Tracker(model(), 2)
    states = np.zeros((2, 4))
    new = Observations(
        np.array([0]), np.array([1]), np.array([[5.0, 0.0, 0.0, 0.0]]), np.array([10]), np.array([[20.0, 0.0, 0.0]])
    )
    old = Observations(
        np.array([0]), np.array([1]), np.array([[9.0, 0.0, 0.0, 0.0]]), np.array([4]), np.array([[20.0, 0.0, 0.0]])
    )
    tracker.update(10, new, states)
    again = tracker.update(10, old, states)
    assert again.states[0, 0] == 5.0 and again.report_step.tolist() == [10]


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    age_steps=st.integers(1, 400),
    reported=st.tuples(st.floats(15.0, 25.0), st.floats(-0.2269, 0.2269), st.floats(-3.9, 3.9)),
)
def test_the_bound_contains_every_manoeuvre_within_the_limits(seed, age_steps, reported):
    """Whatever the target does within its limits after its report, its true position and heading
    stay within e_p(a) and e_th(a) of the prediction (the buffer is built from them)."""
    rng = np.random.default_rng(seed)
    start = np.array([0.0, 0.0, rng.uniform(-math.pi, math.pi), 0.0])
    x = start.copy()
    # Piecewise-constant inputs anywhere in the box, switching every few steps.
    for block in np.array_split(np.arange(age_steps), max(1, age_steps // 7)):
        u = np.array([rng.uniform(15.0, 25.0), rng.uniform(-1.0, 1.0) * LIMITS.omega_max, rng.uniform(-3.9, 3.9)])
        if rng.random() < 0.3:  # often at a corner of the box
            u = np.array(
                [rng.choice([15.0, 25.0]), rng.choice([-1.0, 1.0]) * LIMITS.omega_max, rng.choice([-3.9, 3.9])]
            )
        for _ in block:
            x = step_unchecked(x, u, DT)
    age = age_steps * DT
    inputs = np.array(reported)
    guess = predict(start, inputs, age)
    m = model(position_error_m=0.0, heading_error=0.0)
    drift = LIMITS.omega_max + abs(inputs[1])
    heading_bound = min(math.pi, drift * age)
    assert abs(math.remainder(x[2] - guess[2], 2 * math.pi)) <= heading_bound + 1e-9
    buffer, _ = m.bound(age, *inputs)
    position_bound = float(buffer) - 2.0 * RADIUS * heading_bound
    assert np.linalg.norm(x[[0, 1, 3]] - guess[[0, 1, 3]]) <= position_bound + 1e-9


TURN = sw.TurnBarrier(LIMITS, d_safe=5.0, eps=88.0)


def barrier_model(**options) -> TrackModel:
    """Tracks with the filter's barrier (h~ on the smoothed turn barrier, R = 450 m): the
    barrier's own bound."""
    barrier = sw.SensorCompatible(TURN, 450.0)
    return TrackModel(LIMITS, abs(TURN.radius), DT, options.pop("coast_s", 3.0), barrier=barrier, **options)


def pair_value(own, other, observer_first):
    """The raw turn barrier of (observer, target), the lower id first."""
    return TURN.value(own, other) if observer_first else TURN.value(other, own)


def tracked(seed, age_steps, distance, errors):
    """A target reported at step 0 and tracked ``age_steps`` later by an observer ``distance``
    away: (model, (the target's true state at the report, the report), the observer's state,
    whether the observer has the lower id, the track's state, buffer and rate, the draws)."""
    rng = np.random.default_rng(seed)
    pe, ze, he = errors
    m = barrier_model(position_error_m=pe, altitude_error_m=ze, heading_error=he)
    truth = np.array([0.0, 0.0, rng.uniform(-math.pi, math.pi), 0.0])
    bearing = rng.uniform(-math.pi, math.pi)
    shift = pe * math.sqrt(rng.uniform()) * np.array([math.cos(bearing), math.sin(bearing)])
    report = truth + [shift[0], shift[1], rng.uniform(-he, he), rng.uniform(-ze, ze)]
    bearing = rng.uniform(-math.pi, math.pi)
    own = np.array(
        [
            distance * math.cos(bearing),
            distance * math.sin(bearing),
            rng.uniform(-math.pi, math.pi),
            rng.uniform(-20, 20),
        ]
    )
    observer_first = bool(rng.random() < 0.5)
    o, t = (0, 1) if observer_first else (1, 0)
    states = np.zeros((2, 4))
    states[o], states[t] = own, truth
    inputs = np.array([[rng.uniform(15.0, 25.0), rng.uniform(-0.2269, 0.2269), rng.uniform(-3.9, 3.9)]])
    tracker = Tracker(m, 2)
    tracker.update(0, Observations(np.array([o]), np.array([t]), report[None], np.array([0]), inputs), states)
    out = tracker.update(age_steps, None, states)
    assert len(out.observer) == 1
    return m, (truth, report), own, observer_first, out.states[0], float(out.buffer[0]), float(out.buffer_rate[0]), rng


def manoeuvres(rng, start, age_steps, count=300):
    """``count`` true states after ``age_steps`` of piecewise-constant inputs anywhere in the
    box (often at its corners) from ``start``: samples of the reachable set."""
    x = np.repeat(start[None], count, axis=0)
    for block in np.array_split(np.arange(age_steps), max(1, age_steps // 9)):
        u = np.column_stack(
            [
                rng.uniform(15.0, 25.0, count),
                rng.uniform(-1.0, 1.0, count) * LIMITS.omega_max,
                rng.uniform(-3.9, 3.9, count),
            ]
        )
        corner = rng.random(count) < 0.4
        u[corner] = np.column_stack(
            [
                rng.choice([15.0, 25.0], count),
                rng.choice([-1.0, 1.0], count) * LIMITS.omega_max,
                rng.choice([-3.9, 3.9], count),
            ]
        )[corner]
        for _ in block:
            x = step_unchecked(x, u, DT)
    return x


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    age_steps=st.integers(1, 500),
    distance=st.floats(8.0, 400.0),
    errors=st.sampled_from([(0.0, 0.0, 0.0), (3.6, 3.81, 0.0031), (2.0, 1.0, 0.05)]),
)
def test_the_barrier_bound_holds_for_every_reachable_true_state(seed, age_steps, distance, errors):
    """The reachable-set oracle: whatever the target did within its limits since its report
    (and wherever the report's error put it), the barrier at its true state is at least the
    barrier at the track's state less the buffer, ``h(x_true) >= h(x^) - b``: the buffered row
    ``h(x^) - b >= 0`` implies the true pair is safe."""
    m, (truth, _), own, first, state, buffer, _, rng = tracked(seed, age_steps, distance, errors)
    truths = manoeuvres(rng, truth, age_steps)
    # The corners of the heading interval too: full turns, either way, at either speed.
    for w in (-1.0, 1.0):
        for v in (15.0, 25.0):
            x = truth.copy()
            for _ in range(age_steps):
                x = step_unchecked(x, np.array([v, w * LIMITS.omega_max, 0.0]), DT)
            truths = np.vstack([truths, x])
    predicted = pair_value(own, state, first)
    worst = pair_value(np.broadcast_to(own, truths.shape), truths, first)
    # The argument needs the bound where the buffered row holds, h(x^) - b >= 0 (then the true
    # pair is safe). Deep inside the unsafe set it can fail: seed 471254, one step, 8 m apart,
    # h(x^) = -3.23 m, by 0.023 m (docs/robustness.md).
    if predicted - buffer >= 0.0:
        assert np.all(worst >= predicted - buffer - 1e-9), float((predicted - buffer - worst).max())
    assert buffer < m.bound(age_steps * DT, 20.0, 0.0, 0.0)[0]  # and below the barrier-free bound


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    age_steps=st.integers(1, 400),
    distance=st.floats(8.0, 300.0),
    errors=st.sampled_from([(0.0, 0.0, 0.0), (3.6, 3.81, 0.0031)]),
)
def test_the_barrier_bound_falls_at_most_at_its_rate(seed, age_steps, distance, errors):
    """With the geometry frozen (the observer and the track's position), ``min_k h(theta_k) - b``
    over the samples of the widening heading interval about the report's heading falls within
    a step by at most the rate handed to the filter times dt (the time-varying barrier's b'),
    to first order in dt."""
    m, (_, report), own, first, state, buffer, rate, _ = tracked(seed, age_steps, distance, errors)
    fraction = np.linspace(-1.0, 1.0, HEADING_SAMPLES)

    def lowest(a):
        pieces = np.repeat(state[None], HEADING_SAMPLES, axis=0)
        pieces[:, 2] = report[2] + fraction * float(m.reach(a)[2])
        h = pair_value(np.broadcast_to(own, pieces.shape), pieces, first)
        return float(h.min()) - float(m.buffer(a, 20.0, 0.0, 0.0))

    age = age_steps * DT
    assert abs(lowest(age) - (pair_value(own, state, first) - buffer)) < 1e-9  # the track's row
    fall = lowest(age) - lowest(age + DT)
    # b' is the rate at the step's start: it bounds the fall to first order in dt. The Taylor
    # remainder of one step: h_theta_theta (w_max dt)^2 / 2 for the samples' headings (the
    # curvature measured over the interval by second differences) and v_c w_max dt^2 / 2 for
    # the position's reach (the discrete-time error every row has).
    grid = report[2] + np.linspace(-1.0, 1.0, 401) * float(m.reach(age + DT)[2])
    along = np.repeat(state[None], len(grid), axis=0)
    along[:, 2] = grid
    h = pair_value(np.broadcast_to(own, along.shape), along, first)
    step = grid[1] - grid[0]
    curvature = float(np.abs(np.diff(h, 2)).max()) / step**2 if step > 0 else 0.0
    remainder = 0.5 * curvature * (LIMITS.omega_max * DT) ** 2 + 0.5 * 20.0 * LIMITS.omega_max * DT**2
    assert fall <= rate * DT + remainder + 1e-12, (fall / DT, rate, remainder)


def test_the_buffer_grows_at_most_at_its_rate():
    m = model(position_error_m=1.0, altitude_error_m=0.5, heading_error=0.01)
    ages = np.linspace(0.0, 1.0, 2001)
    for inputs in ([15.0, 0.0, 0.0], [25.0, 0.2, 3.0], [20.0, -0.1, -1.0]):
        buffer, rate = m.bound(ages, *inputs)
        assert np.all(np.diff(buffer) >= 0.0)
        assert np.all(np.diff(buffer) <= rate[1:] * np.diff(ages) + 1e-12)


@pytest.mark.parametrize("compatible", [False, True])
def test_per_pair_buffers_equal_the_barrier_built_with_each_buffer(compatible):
    barrier = sw.TurnBarrier(LIMITS)
    if compatible:
        barrier = sw.SensorCompatible(barrier, sensing_range=450.0)
    rng = np.random.default_rng(3)
    x1 = np.column_stack(
        [rng.uniform(-300, 300, 200), rng.uniform(-300, 300, 200), rng.uniform(-3, 3, 200), rng.uniform(-5, 5, 200)]
    )
    x2 = np.column_stack(
        [rng.uniform(-300, 300, 200), rng.uniform(-300, 300, 200), rng.uniform(-3, 3, 200), rng.uniform(-5, 5, 200)]
    )
    buffer = rng.uniform(0.0, 60.0, 200)
    h, grad = buffered_value_and_grad(barrier, x1, x2, buffer)
    for p in range(0, 200, 17):
        want_h, want_grad = barrier.with_buffer(float(buffer[p])).value_and_grad(x1[p], x2[p])
        np.testing.assert_allclose(h[p], want_h, rtol=0, atol=1e-9)
        np.testing.assert_allclose(grad[p], want_grad, rtol=0, atol=1e-9)


def test_the_filter_takes_each_pairs_buffer_and_rate():
    barrier = sw.SensorCompatible(sw.TurnBarrier(LIMITS), sensing_range=450.0)
    filt = sw.SafetyFilter(barrier, alpha=sw.Cubic(0.1), limits=LIMITS)
    states = np.array([[-60.0, 0.0, 0.0, 0.0], [60.0, 3.0, math.pi, 0.0]])
    u_hat = np.array([[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    observer, target = np.array([0, 1]), np.array([1, 0])
    plain = filt(states, u_hat, observations=Observations(observer, target, states[target]))
    zero = Observations(observer, target, states[target], buffer=np.zeros(2), buffer_rate=np.zeros(2))
    np.testing.assert_array_equal(filt(states, u_hat, observations=zero).u, plain.u)
    buffered = filt(
        states,
        u_hat,
        observations=Observations(observer, target, states[target], buffer=np.full(2, 20.0), buffer_rate=np.zeros(2)),
    )
    np.testing.assert_allclose(buffered.h, plain.h - 20.0, atol=1e-9)  # h below beta xi: h~ - b
    inflated = sw.SafetyFilter(barrier.with_buffer(20.0), alpha=sw.Cubic(0.1), limits=LIMITS)
    np.testing.assert_allclose(
        buffered.u, inflated(states, u_hat, observations=Observations(observer, target, states[target])).u, atol=1e-9
    )


def test_ideal_sensing_has_no_tracks_and_writes_as_before():
    scenario = load_scenario("head-on")
    assert "tracks" not in to_toml(scenario) and "coast_s" not in to_toml(scenario)
    assert plan(scenario).tracking is None
    noisy = load_scenario("head-on", ["sensing.position_noise_m=1.0"])
    assert plan(noisy).tracking is not None  # auto: on with a sensor model
    assert plan(load_scenario("head-on", ["sensing.position_noise_m=1.0", 'sensing.tracks="off"'])).tracking is None
    resolved = sw.scenarios.build.resolve(noisy)
    assert resolved.sensing.tracks == "on" and 'tracks = "on"' in to_toml(resolved)


@pytest.mark.parametrize(
    "override, key",
    [
        ('sensing.tracks="maybe"', "sensing.tracks"),
        ("sensing.coast_s=-1.0", "sensing.coast_s"),
        ('sensing.intent="yes"', "sensing.intent"),
        ("sensing.heading_quantum_deg=-1.0", "sensing.heading_quantum"),
        ("sensing.position_quantum_m=-5.0", "sensing.position_quantum_m"),
        ("sensing.track_buffer=2", "sensing.track_buffer"),
    ],
)
def test_bad_track_keys_get_one_line(override, key):
    with pytest.raises(ScenarioError) as caught:
        load_scenario("head-on", [override])
    message = str(caught.value)
    assert key in message and "\n" not in message


def test_tracks_on_with_the_ideal_sensor_is_refused_in_one_line():
    with pytest.raises(ScenarioError, match=r'^sensing.tracks: expected "auto" or "off" with an ideal sensor[^\n]*$'):
        plan(load_scenario("head-on", ['sensing.tracks="on"']))


def test_adsb_model_quantises_the_reports():
    adsb = SensorModel.adsb(DT, rate_hz=1.0, latency_s=0.5, intent=True)
    assert adsb.update_steps == 200 and adsb.latency_steps == 100 and not adsb.ideal
    sensor = Sensor(adsb, math.inf, 2, 0, with_inputs=True)
    states = np.array([[1.0, 2.0, 0.3, 10.0], [103.3, -47.9, 2.0001, 33.0]])
    reports = sensor.observe(0, states, np.array([[20.3, 0.1, 1.0], [19.9, -0.05, 0.2]]))
    assert reports is not None
    np.testing.assert_allclose(
        reports.states[0] / [5.1, 5.1, adsb.heading_quantum, 7.62],
        np.round(reports.states[0] / [5.1, 5.1, adsb.heading_quantum, 7.62]),
        atol=1e-9,
    )
    assert np.all(
        np.abs(reports.states - states[[1, 0]]) <= np.array([2.55, 2.55, adsb.heading_quantum / 2, 3.81]) + 1e-9
    )
    assert reports.report_step.tolist() == [0, 0]
    q = 0.514  # speed and climb rounded to the quantum; the commanded turn rate (intent) as sent
    np.testing.assert_allclose(reports.inputs, [[39 * q, -0.05, 0.0], [39 * q, 0.1, 2 * q]], atol=1e-12)
    plain = Sensor(SensorModel.adsb(DT), math.inf, 2, 0, with_inputs=True).observe(0, states, None)
    assert plain is not None and np.isnan(plain.inputs).all()  # nothing flown before the first step


@pytest.mark.slow
def test_raw_reports_are_bit_identical_to_before():
    """tracks = "off" flies today's raw reports: the digests and separations of today's main
    (/work/wt_base, head-on at R = 350 m, 12 s)."""
    cases = [
        (
            ["sensing.position_noise_m=1.0", "sensing.dropout=0.2", "sensing.burst_s=0.5"],
            "87399085e54fd9c6",
            5.865730015418853,
        ),
        (["sensing.latency_s=0.1", "sensing.update_rate_hz=10.0"], "64dcb98f6874abb5", 6.642799651959103),
    ]
    for overrides, digest, separation in cases:
        scenario = load_scenario(
            "head-on", ["sensing.range=350", "sim.duration=12.0", 'sensing.tracks="off"', *overrides]
        )
        result = sw.simulate(scenario)
        assert hashlib.sha256(np.ascontiguousarray(result.states).tobytes()).hexdigest()[:16] == digest
        assert float(result.min_separation.min()) == separation


@pytest.mark.slow
def test_tracks_keep_their_pair_apart_and_packed_worlds_fly_as_alone():
    common = ["sensing.range=450", "sim.duration=14.0", "sensing.dropout=0.3", "sensing.burst_s=1.0"]
    common += ["sensing.latency_s=0.2", "sensing.update_rate_hz=5.0"]
    scenarios = [load_scenario("head-on", [*common, f"sim.seed={seed}"]) for seed in (1, 3)]
    alone = [sw.simulate(s) for s in scenarios]
    for result in alone:
        assert float(result.min_separation.min()) >= 5.0
        assert "tracks_mean_buffer_m" in result.stats
    packed = sw.simulate_many(scenarios)
    for a, b in zip(alone, packed, strict=True):
        np.testing.assert_array_equal(a.states, b.states)
        assert a.stats["tracks_mean_buffer_m"] == b.stats["tracks_mean_buffer_m"]


def test_a_barrier_the_bound_does_not_cover_is_refused_in_one_line():
    with pytest.raises(sw.ParameterError, match=r"^barrier: expected a TurnBarrier .*got StraightBarrier$"):
        TrackModel(LIMITS, RADIUS, DT, 1.0, barrier=sw.StraightBarrier())
    wider = sw.TurnBarrier(LIMITS, margin=0.5)  # a slower, wider evading turn than the tracks' radius
    with pytest.raises(sw.ParameterError, match=r"^barrier: expected a turn radius of at most radius = "):
        TrackModel(LIMITS, RADIUS, DT, 1.0, barrier=sw.SensorCompatible(wider, 1000.0))
