"""Tests of the compiled step engine (safewing.engine) against the reference pipeline.

Oracles: the numpy reference, :class:`safewing.SafetyFilter` followed by
:func:`safewing.dynamics.step` (commands to 1e-10, identical statuses, the same sensed pairs
and barrier values, the same next states); :func:`safewing.sensing.nearest_distance` for the
minimum separation and the close pairs (a KD-tree, independent of the engine's cell list);
and the engine itself run on each world alone for the packed multi-world call (bit for bit).
Every random input comes from a fixed numpy seed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import safewing as sw
from safewing.controllers import PointController
from safewing.dynamics import step
from safewing.engine import PARALLEL_MIN, CompiledEngine
from safewing.errors import ParameterError
from safewing.filters import FilterStatus, Unfiltered
from safewing.scenarios.build import resolve
from safewing.sensing import nearest_distance

TOL_U = 1e-10


def random_filter(rng: np.random.Generator, kind: str | None = None) -> sw.SafetyFilter:
    """A decentralised filter with random limits, barrier settings, range, alpha and weights."""
    v_min = rng.uniform(10.0, 20.0)
    limits = sw.FixedWingLimits(
        v_min=v_min,
        v_max=v_min + rng.uniform(4.0, 15.0),
        omega_max=math.radians(rng.uniform(8.0, 25.0)),
        zeta_max=rng.uniform(1.0, 6.0),
    )
    turn = sw.TurnBarrier(
        limits,
        d_safe=rng.uniform(3.0, 12.0),
        delta=rng.uniform(0.005, 0.05),
        margin=rng.uniform(0.0, 0.4),
        eps=float(rng.choice([0.0, rng.uniform(0.0, 60.0)])),
        direction=int(rng.choice([1, -1])),
    )
    kind = kind or str(rng.choice(["compatible", "compatible", "finite", "unlimited"]))
    if kind == "compatible":
        sensing = turn.min_sensing_range() + rng.uniform(5.0, 250.0)
        barrier = sw.SensorCompatible(turn, sensing_range=sensing, beta=rng.uniform(0.2, 0.8))
    else:
        barrier = turn
        sensing = rng.uniform(40.0, 400.0) if kind == "finite" else math.inf
    alpha = sw.Cubic(rng.uniform(0.01, 0.5)) if rng.random() < 0.6 else sw.Linear(rng.uniform(0.1, 3.0))
    return sw.SafetyFilter(
        barrier,
        alpha=alpha,
        limits=limits,
        sensing_range=sensing,
        weights=str(rng.choice(["identity", "range"])),
        clip_nominal=bool(rng.random() < 0.5),
    )


def random_fleet(rng: np.random.Generator, count: int, spacing: float) -> np.ndarray:
    """States (count, 4) about ``spacing`` apart, a few pairs placed almost on top of each other."""
    side = spacing * math.sqrt(count)
    states = np.column_stack(
        [
            rng.uniform(0.0, side, (count, 2)),
            rng.uniform(-2 * np.pi, 2 * np.pi, count),
            rng.uniform(-1.0, 1.0, count) * rng.uniform(0.0, 80.0),
        ]
    )
    crowd = rng.choice(count, size=min(count // 10, 10), replace=False)
    for a in crowd:
        b = rng.integers(count)
        if b != a:
            states[a, [0, 1, 3]] = states[b, [0, 1, 3]] + rng.normal(0.0, 4.0, 3)
    return states


def random_commands(rng: np.random.Generator, count: int) -> np.ndarray:
    return np.column_stack([rng.uniform(5.0, 40.0, count), rng.normal(0.0, 0.5, count), rng.normal(0.0, 5.0, count)])


def spacing_for(filt: sw.SafetyFilter, rng: np.random.Generator) -> float:
    """A spacing that gives a few sensed neighbours (or a dense fleet with unlimited range)."""
    reach = filt.sensing_range if math.isfinite(filt.sensing_range) else 300.0
    return reach * rng.uniform(0.4, 1.6)


def assert_step_matches(filt, engine, states, u_hat, dt):
    """One engine step equals the reference filter + dynamics.step; returns the statuses."""
    out = engine.step(states, u_hat, dt)
    ref = filt(states, u_hat)
    np.testing.assert_array_equal(out.pairs, ref.pairs)
    np.testing.assert_allclose(out.h, ref.h, rtol=0.0, atol=1e-9)
    np.testing.assert_array_equal(out.status, ref.status)
    np.testing.assert_allclose(out.u, ref.u, rtol=0.0, atol=TOL_U)
    np.testing.assert_allclose(out.next_states, step(states, ref.u, dt), rtol=0.0, atol=1e-9)
    np.testing.assert_array_equal(out.neighbours, np.bincount(ref.pairs.ravel(), minlength=len(states)))
    assert out.min_barrier.shape == (1,)
    assert out.min_barrier[0] == pytest.approx(ref.min_barrier, abs=1e-9, rel=0.0)
    distance, close = nearest_distance(states, engine.close_distance)
    assert out.min_separation.shape == (1,)
    assert out.min_separation[0] == pytest.approx(distance, rel=1e-12, abs=0.0)
    assert {tuple(p) for p in out.close_pairs.tolist()} == {tuple(p) for p in close.tolist()}
    return out, ref


# --------------------------------------------------------------------------------------------
# One step on random fleets
# --------------------------------------------------------------------------------------------


def test_random_fleets_match_the_reference_filter():
    seen = set()
    rng = np.random.default_rng(12)
    for _ in range(40):
        filt = random_filter(rng)
        engine = CompiledEngine.from_filter(filt)
        count = int(rng.integers(2, 201))
        states = random_fleet(rng, count, spacing_for(filt, rng))
        out, _ = assert_step_matches(filt, engine, states, random_commands(rng, count), float(rng.uniform(0.001, 0.1)))
        seen.update(out.status.tolist())
    # The comparisons covered constrained aircraft and the infeasible branch, not just free flight.
    assert {FilterStatus.UNCONSTRAINED, FilterStatus.OPTIMAL, FilterStatus.INFEASIBLE} <= seen


@pytest.mark.parametrize("kind", ["compatible", "finite", "unlimited"])
def test_every_kind_of_sensing_matches(kind):
    rng = np.random.default_rng(len(kind))
    for _ in range(5):
        filt = random_filter(rng, kind)
        engine = CompiledEngine.from_filter(filt)
        count = int(rng.integers(2, 120))
        states = random_fleet(rng, count, spacing_for(filt, rng))
        assert_step_matches(filt, engine, states, random_commands(rng, count), 0.005)


@pytest.mark.parametrize("height", [0.0, 40.0, 3000.0])
def test_flat_and_tall_worlds_match(height):
    # The neighbour search reads one run of cells per column when the world is at most three
    # cells tall, and cell by cell otherwise: both must find the reference's pairs.
    rng = np.random.default_rng(int(height) + 3)
    filt = random_filter(rng, "compatible")
    reach = filt.sensing_range
    count = 400
    side = 0.8 * reach * math.sqrt(count / 4)
    states = np.column_stack(
        [rng.uniform(0.0, side, (count, 2)), rng.uniform(-np.pi, np.pi, count), rng.uniform(0.0, height + 1e-9, count)]
    )
    engine = CompiledEngine.from_filter(filt)
    out, _ = assert_step_matches(filt, engine, states, random_commands(rng, count), 0.005)
    assert out.pairs.shape[0] > count // 4


def test_weights_range_keeps_an_unconstrained_nominal_bit_for_bit():
    limits = sw.FixedWingLimits()
    filt = sw.SafetyFilter(
        sw.SensorCompatible(sw.TurnBarrier(limits), sensing_range=350.0), sw.Cubic(0.1), limits, weights="range"
    )
    states = np.array([[0.0, 0.0, 0.0, 0.0], [2000.0, 0.0, 0.0, 0.0], [2300.0, 0.0, math.pi, 0.0]])
    u_hat = np.array([[20.0, 0.1, 1.0], [21.0, 0.0, 0.0], [19.0, 0.0, 0.0]])
    out, ref = assert_step_matches(filt, CompiledEngine.from_filter(filt), states, u_hat, 0.005)
    assert np.array_equal(out.u[0], u_hat[0]) and out.status[0] == FilterStatus.UNCONSTRAINED
    assert out.pairs.tolist() == [[1, 2]]


def test_fallback_flies_gamma_with_the_reference_status():
    # Two aircraft inside D_s, nose to nose: the QP is infeasible; h < 0 makes gamma violate a row.
    limits = sw.FixedWingLimits()
    turn = sw.TurnBarrier(limits)
    filt = sw.SafetyFilter(sw.SensorCompatible(turn, sensing_range=350.0), sw.Linear(1.0), limits)
    states = np.array([[0.0, 0.0, 0.0, 0.0], [2.0, 0.0, math.pi, 0.0]])
    out, ref = assert_step_matches(filt, CompiledEngine.from_filter(filt), states, np.full((2, 3), 20.0), 0.005)
    assert set(out.status.tolist()) <= {FilterStatus.FALLBACK, FilterStatus.INFEASIBLE}
    np.testing.assert_array_equal(out.u, np.tile([turn.speed, turn.turn_rate, 0.0], (2, 1)))
    assert out.close_pairs.tolist() == [[0, 1]]


def test_chunked_kernel_gives_the_same_bits():
    # The kernel's loops run chunk by chunk (what a parallel build spreads over threads).
    rng = np.random.default_rng(21)
    for kind in ("compatible", "finite", "unlimited"):
        filt = random_filter(rng, kind)
        count = 300 if kind == "unlimited" else 2500
        states = random_fleet(rng, count, spacing_for(filt, rng))
        u_hat = random_commands(rng, count)
        engine = CompiledEngine.from_filter(filt)
        out, _ = assert_step_matches(filt, engine, states, u_hat, 0.01)
        engine._chunk_size = count // 7  # 7 chunks (the default cuts 1 or 4)
        chunked = engine.step(states, u_hat, 0.01)
        for name in ("next_states", "u", "status", "neighbours", "pairs", "h", "min_separation", "close_pairs"):
            np.testing.assert_array_equal(getattr(chunked, name), getattr(out, name))


# --------------------------------------------------------------------------------------------
# 500-step closed loops
# --------------------------------------------------------------------------------------------


def circle_fleet(rng, count, radius):
    angles = np.sort(rng.uniform(0.0, 2 * np.pi, count))
    start = np.column_stack([radius * np.cos(angles), radius * np.sin(angles)])
    altitude = rng.uniform(-10.0, 10.0, count)
    states = np.column_stack([start, angles + np.pi + rng.normal(0.0, 0.2, count), altitude])
    goals = np.column_stack([-start, -altitude])
    return states, goals


def crossing_fleet(rng, count):
    """A random fleet (about 3 neighbours each at 350 m) flying to goals across the box."""
    side = 300.0 * math.sqrt(count)
    states = np.column_stack([rng.uniform(0.0, side, (count, 2)), rng.uniform(-np.pi, np.pi, count), np.zeros(count)])
    goals = np.column_stack([side - states[:, :2], rng.uniform(-20.0, 20.0, count)])
    return states, goals


@pytest.mark.parametrize(
    ("seed", "kind", "layout"),
    [(0, "compatible", "circle"), (1, "compatible", "circle"), (2, "finite", "circle"), (3, "unlimited", "circle"),
     (4, "compatible", "crossing")],
)  # fmt: skip
def test_closed_loop_runs_match_step_by_step(seed, kind, layout):
    rng = np.random.default_rng(100 + seed)
    filt = random_filter(rng, kind)
    engine = CompiledEngine.from_filter(filt)
    controller = PointController(gain=0.1, offset=1.0)
    if layout == "circle":
        count = int(rng.integers(10, 40))
        states, goals = circle_fleet(rng, count, radius=rng.uniform(150.0, 300.0))
    else:
        states, goals = crossing_fleet(rng, 200)
    x_ref = x_eng = states
    dt = 0.05
    statuses = set()
    for k in range(500):
        u_ref_hat = controller(k * dt, x_ref, goals)
        u_eng_hat = controller(k * dt, x_eng, goals)
        ref = filt(x_ref, u_ref_hat)
        out = engine.step(x_eng, u_eng_hat, dt)
        np.testing.assert_array_equal(out.status, ref.status, err_msg=f"step {k}")
        np.testing.assert_allclose(out.u, ref.u, rtol=0.0, atol=TOL_U, err_msg=f"step {k}")
        x_ref = step(x_ref, ref.u, dt)
        np.testing.assert_allclose(out.next_states, x_ref, rtol=0.0, atol=1e-9, err_msg=f"step {k}")
        if k % 50 == 0:
            distance, _ = nearest_distance(x_eng, engine.close_distance)
            assert out.min_separation[0] == pytest.approx(distance, rel=1e-12)
        x_eng = out.next_states
        statuses.update(out.status.tolist())
    assert FilterStatus.OPTIMAL in statuses  # the fleets met: the filter was active
    # Same operations in the same order (alpha through numpy's own power): the same bits.
    np.testing.assert_array_equal(x_eng, x_ref)


# --------------------------------------------------------------------------------------------
# Many worlds in one call
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["compatible", "finite", "unlimited"])
def test_packed_worlds_equal_each_world_alone(kind):
    rng = np.random.default_rng(7 + len(kind))
    filt = random_filter(rng, kind)
    engine = CompiledEngine.from_filter(filt)
    sizes = [1, 2, 2, 5, 30, 80, 3] + [2] * 300
    worlds = [random_fleet(rng, n, spacing_for(filt, rng)) for n in sizes]  # overlapping in space
    commands = [random_commands(rng, n) for n in sizes]
    labels = np.concatenate([np.full(n, w) for w, n in enumerate(sizes)])
    order = rng.permutation(len(labels))  # worlds interleaved in the packed arrays
    labels = labels[order]
    states = np.concatenate(worlds)[order]
    u_hat = np.concatenate(commands)[order]
    packed = engine.step(states, u_hat, 0.01, world=labels)
    assert packed.min_separation.shape == packed.min_barrier.shape == (len(sizes),)
    for w in range(len(sizes)):
        ids = np.flatnonzero(labels == w)  # ascending: the world's aircraft keep their order
        alone = engine.step(states[ids], u_hat[ids], 0.01)
        np.testing.assert_array_equal(packed.u[ids], alone.u)
        np.testing.assert_array_equal(packed.status[ids], alone.status)
        np.testing.assert_array_equal(packed.next_states[ids], alone.next_states)
        np.testing.assert_array_equal(packed.neighbours[ids], alone.neighbours)
        in_world = labels[packed.pairs[:, 0]] == w
        assert np.all(labels[packed.pairs[:, 1]] == labels[packed.pairs[:, 0]])
        np.testing.assert_array_equal(ids[alone.pairs], packed.pairs[in_world])
        np.testing.assert_array_equal(alone.h, packed.h[in_world])
        assert packed.min_barrier[w] == alone.min_barrier[0]
        assert packed.min_separation[w] == alone.min_separation[0]
        close_in_world = packed.close_pairs[labels[packed.close_pairs[:, 0]] == w]
        np.testing.assert_array_equal(ids[alone.close_pairs], close_in_world)
        # And each world alone is the reference filter.
        assert_step_matches(filt, engine, states[ids], u_hat[ids], 0.01)


def test_a_world_without_pairs_in_range_still_gets_its_exact_separation():
    limits = sw.FixedWingLimits()
    filt = sw.SafetyFilter(sw.SensorCompatible(sw.TurnBarrier(limits), sensing_range=350.0), sw.Cubic(0.1), limits)
    engine = CompiledEngine.from_filter(filt)
    rng = np.random.default_rng(3)
    # A 12 x 12 lattice 800 m apart (more aircraft than the brute-force limit: the ring search),
    # a 3-aircraft world far apart (brute force) and a lone aircraft.
    grid = np.stack(np.meshgrid(np.arange(12.0), np.arange(12.0)), axis=-1).reshape(-1, 2) * 800.0
    big = np.column_stack([grid + rng.uniform(-50.0, 50.0, grid.shape), np.zeros(len(grid)), rng.normal(0, 50, 144)])
    small = np.array([[0.0, 0.0, 0.0, 0.0], [5000.0, 0.0, 0.0, 0.0], [0.0, 700.0, 0.0, 0.0]])
    lone = np.array([[10.0, 10.0, 0.0, 0.0]])
    states = np.concatenate([big, small, lone])
    labels = np.repeat([0, 1, 2], [len(big), len(small), 1])
    out = engine.step(states, np.full((len(states), 3), 20.0), 0.005, world=labels)
    assert len(out.pairs) == 0
    assert out.min_separation[0] == pytest.approx(nearest_distance(big)[0], rel=1e-12)
    assert out.min_separation[1] == pytest.approx(700.0, rel=1e-12)
    assert out.min_separation[2] == math.inf
    assert np.all(out.min_barrier == math.inf)
    separation, close = engine.separation(states, world=labels)
    np.testing.assert_array_equal(separation, out.min_separation)
    assert close.shape == (0, 2)


# --------------------------------------------------------------------------------------------
# The shared-manoeuvre check and refusals
# --------------------------------------------------------------------------------------------


def test_sigma_below_one_works_and_fails_as_the_reference():
    limits = sw.FixedWingLimits()
    turn = sw.TurnBarrier(limits, sigma=0.8)
    filt = sw.SafetyFilter(turn, sw.Cubic(0.1), limits, sensing_range=400.0)
    engine = CompiledEngine.from_filter(filt)
    pair = np.array([[0.0, 0.0, 0.0, 0.0], [100.0, 0.0, math.pi, 0.0]])
    assert_step_matches(filt, engine, pair, np.full((2, 3), 20.0), 0.005)
    chain = np.array([[0.0, 0.0, 0.0, 0.0], [100.0, 0.0, math.pi, 0.0], [200.0, 0.0, 0.0, 0.0]])
    with pytest.raises(ParameterError) as reference_error:
        filt(chain, np.full((3, 3), 20.0))
    with pytest.raises(ParameterError) as engine_error:
        engine.step(chain, np.full((3, 3), 20.0), 0.005)
    assert str(engine_error.value) == str(reference_error.value)


def test_unsupported_filters_are_refused_with_what_is_supported():
    limits = sw.FixedWingLimits()
    turn = sw.TurnBarrier(limits)
    safe = sw.SensorCompatible(turn, sensing_range=350.0)
    straight = sw.StraightBarrier(5.0, fleet_speeds=np.array([20.0, 21.0]))

    class OtherCubic(sw.Cubic):
        pass

    refused = [
        sw.SafetyFilter(safe, sw.Cubic(0.1), limits, mode="centralized"),
        sw.SafetyFilter(straight, sw.Cubic(0.1), limits),
        sw.SafetyFilter(sw.SensorCompatible(straight, sensing_range=350.0, xi=50.0), sw.Cubic(0.1), limits),
        sw.SafetyFilter(safe, OtherCubic(0.1), limits),
        Unfiltered(limits),
    ]
    for filt in refused:
        with pytest.raises(ParameterError, match="supported: |expected the decentralized"):
            CompiledEngine.from_filter(filt)


def test_bad_inputs_are_refused():
    limits = sw.FixedWingLimits()
    filt = sw.SafetyFilter(sw.SensorCompatible(sw.TurnBarrier(limits), sensing_range=350.0), sw.Cubic(0.1), limits)
    engine = CompiledEngine.from_filter(filt)
    states, u_hat = np.zeros((2, 4)), np.full((2, 3), 20.0)
    states[1, 0] = 100.0
    with pytest.raises(ParameterError, match="world: expected values in"):
        engine.step(states, u_hat, 0.005, world=np.array([0, 3]), n_worlds=2)
    with pytest.raises(ParameterError, match="world: expected an integer array"):
        engine.step(states, u_hat, 0.005, world=np.array([0.0, 1.0]))
    with pytest.raises(ParameterError, match="states, u_hat"):
        engine.step(states, u_hat[:1], 0.005)
    with pytest.raises(ParameterError, match="dt"):
        engine.step(states, u_hat, 0.0)
    with pytest.raises(ParameterError, match="states: expected finite"):
        engine.step(np.full((2, 4), np.nan), u_hat, 0.005)


@pytest.mark.slow
def test_parallel_build_gives_the_same_bits():
    # The parallel build (compiled on first use, 15-40 s) against the serial one, on a fleet
    # large enough for "auto" to choose it, and with every chunk count a thread count gives.
    import numba

    rng = np.random.default_rng(33)
    filt = random_filter(rng, "compatible")
    count = 3000
    states = random_fleet(rng, count, spacing_for(filt, rng))
    u_hat = random_commands(rng, count)
    serial = CompiledEngine.from_filter(filt, threads=1).step(states, u_hat, 0.005)
    threads = numba.config.NUMBA_NUM_THREADS
    auto = CompiledEngine.from_filter(filt)
    assert auto.threads_for(PARALLEL_MIN) == threads
    assert auto.threads_for(PARALLEL_MIN - 1) == 1
    for n in sorted({1, 2, threads} & set(range(1, threads + 1))):
        out = CompiledEngine.from_filter(filt, threads=n).step(states, u_hat, 0.005)
        for name in ("next_states", "u", "status", "neighbours", "pairs", "h", "min_separation", "close_pairs"):
            np.testing.assert_array_equal(getattr(out, name), getattr(serial, name))
    # A forced parallel step with more chunks than aircraft per thread still agrees.
    tiny = random_fleet(rng, 5, spacing_for(filt, rng))
    np.testing.assert_array_equal(
        CompiledEngine.from_filter(filt, threads=threads).step(tiny, u_hat[:5], 0.005).u,
        CompiledEngine.from_filter(filt, threads=1).step(tiny, u_hat[:5], 0.005).u,
    )


def test_threads_is_validated():
    filt = random_filter(np.random.default_rng(1), "compatible")
    for bad in (0, -1, 1.5, True, "all", 10_000):
        with pytest.raises(ParameterError, match="threads: expected 'auto' or an integer"):
            CompiledEngine.from_filter(filt, threads=bad)


# --------------------------------------------------------------------------------------------
# Autopilot lag on the compiled engine
# --------------------------------------------------------------------------------------------


def lagged_scenario(rng: np.random.Generator, remove: bool = False, margin: bool = False) -> sw.Scenario:
    """A converging circle with random limits, barrier, range, alpha, filter settings and lag
    (``margin``: with ``robustness.margin = "auto"``, which inflates D_s by tens of metres)."""
    v_min = rng.uniform(10.0, 18.0)
    turn_rate = rng.uniform(8.0, 25.0)
    radius = v_min / math.radians(turn_rate)  # the evading circle's radius, about the turn radius
    count = int(rng.integers(6, 16))
    tau = rng.choice([0.02, 0.1, 0.3, 1.0]) * rng.uniform(0.8, 1.25) / (5.0 if margin else 1.0)
    overrides = [
        f"formation.count={count}",
        f"formation.radius={rng.uniform(120.0, 260.0):.3f}",
        f"vehicle.v_min={v_min:.4f}",
        f"vehicle.v_max={v_min + rng.uniform(4.0, 12.0):.4f}",
        f"vehicle.turn_rate_max_deg={turn_rate:.4f}",
        f"vehicle.climb_rate_max={rng.uniform(1.0, 6.0):.4f}",
        f"vehicle.autopilot_lag_s={tau:.4f}",
        f"barrier.d_safe={rng.uniform(3.0, 10.0):.4f}",
        f"sensing.range={4 * radius + rng.uniform(40.0, 250.0) + (150.0 if margin else 0.0):.3f}",
        f"alpha.gain={rng.uniform(0.05, 0.4):.4f}",
        f"filter.weights={rng.choice(['identity', 'range'])}",
        f"filter.clip_nominal={str(rng.random() < 0.5).lower()}",
        "robustness.margin=" + ('"auto"' if margin else "0.0"),
        "sim.dt=0.05",
        "sim.duration=25.0",
        f"sim.seed={int(rng.integers(0, 2**31))}",
    ]
    if remove:
        overrides += ["mission.on_arrival=remove", "mission.arrival_radius=60"]
    return sw.load_scenario("circle-20", overrides)


@pytest.mark.parametrize(
    ("seed", "remove", "margin"), [(0, False, False), (1, False, False), (2, False, False), (3, True, False),
                                   (4, False, True)],
)  # fmt: skip
def test_autopilot_lag_on_the_compiled_engine_matches_the_reference_at_every_step(seed, remove, margin):
    scenario = lagged_scenario(np.random.default_rng(500 + seed), remove, margin)
    assert scenario.vehicle.autopilot_lag_s > 0 and scenario.steps == 500
    assert (resolve(scenario).robustness.margin > 0) == margin
    compiled = sw.simulate(dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, engine="compiled")))
    reference = sw.simulate(dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, engine="reference")))
    assert (compiled.stats["engine"], reference.stats["engine"]) == ("compiled", "reference")
    np.testing.assert_array_equal(compiled.status, reference.status)
    np.testing.assert_allclose(compiled.u_safe, reference.u_safe, rtol=0.0, atol=TOL_U)
    np.testing.assert_allclose(compiled.states, reference.states, rtol=0.0, atol=1e-8)
    np.testing.assert_allclose(compiled.min_separation, reference.min_separation, rtol=0.0, atol=1e-8)
    # The counts of the summary too; the close pairs are those below the scenario's D_s (the
    # metrics'), not below the margin-inflated D_s of the barrier the filter flies.
    for key in ("pairs_below_d_safe", "constrained_steps", "fallback_steps", "infeasible_steps"):
        assert compiled.stats[key] == reference.stats[key], key
    assert FilterStatus.OPTIMAL in set(compiled.status.ravel().tolist())  # the aircraft met: the filter acted
    # The lag is flown: without it the same aircraft go elsewhere.
    instant = sw.simulate(
        dataclasses.replace(scenario, vehicle=dataclasses.replace(scenario.vehicle, autopilot_lag_s=0.0))
    )
    assert np.max(np.abs(instant.states - compiled.states)) > 1e-3


def test_close_pairs_are_counted_below_the_scenarios_d_safe_not_the_margin_inflated_one():
    # Two aircraft flying side by side 20 m apart with a 30 m margin: inside the barrier's
    # D_s + margin = 35 m, never below the scenario's D_s = 5 m (what the metrics measure).
    scenario = sw.load_scenario("head-on", ["sim.duration=2", "robustness.margin=30", "sensing.range=450"])
    aircraft = [
        dataclasses.replace(scenario.aircraft[0], position=(0.0, 0.0, 0.0), heading=0.0, goal=(3000.0, 0.0, 0.0)),
        dataclasses.replace(scenario.aircraft[1], position=(0.0, 20.0, 0.0), heading=0.0, goal=(3000.0, 20.0, 0.0)),
    ]
    scenario = dataclasses.replace(scenario, aircraft=tuple(aircraft))
    runs = {
        engine: sw.simulate(dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, engine=engine)))
        for engine in ("compiled", "reference")
    }
    packed = sw.simulate_many([scenario, scenario])
    assert [r.stats["engine"] for r in (*runs.values(), *packed)] == ["compiled", "reference", "compiled", "compiled"]
    assert 19.0 < runs["reference"].min_separation.min() < 35.0
    assert [r.stats["pairs_below_d_safe"] for r in (*runs.values(), *packed)] == [0, 0, 0, 0]


def test_step_unchecked_is_step():
    # The simulator's loop calls the unchecked step with its own arrays: every output is step's.
    rng = np.random.default_rng(11)
    for _ in range(5):
        filt = random_filter(rng)
        engine = CompiledEngine.from_filter(filt, threads=1)
        states = random_fleet(rng, 60, 30.0)
        u_hat = rng.uniform(filt.limits.lower - 2.0, filt.limits.upper + 2.0, (60, 3))
        world = np.repeat(np.arange(3), 20)
        checked = engine.step(states, u_hat, 0.01, world=world)
        unchecked = engine.step_unchecked(states, u_hat, 0.01, world, 3)
        for field in dataclasses.fields(checked):
            np.testing.assert_array_equal(getattr(unchecked, field.name), getattr(checked, field.name))


def test_the_nearest_distance_is_exact_when_the_nearest_candidate_is_beyond_a_cell():
    # Eight aircraft in two rows (the corridor built-in at 5 s): every aircraft has a candidate
    # in the neighbouring cells, none within reach, and the nearest pair is not among them.
    limits = sw.FixedWingLimits()
    filt = sw.SafetyFilter(sw.SensorCompatible(sw.TurnBarrier(limits), sensing_range=350.0), sw.Cubic(0.1), limits)
    states = np.array([
        [-1374.5, -120.0, 0.0, 117.47597324], [1374.50813209, 81.41691401, 3.12797909, 119.578],
        [-1734.5, 120.0, 0.0, 117.47597324], [1734.50813209, -81.41691401, 3.15520622, 105.92478083],
        [-2094.5, -120.0, 0.0, 117.47597324], [2094.50813209, 81.41691401, 3.12797909, 119.578],
        [-2454.5, 120.0, 0.0, 117.47597324], [2454.50530946, -81.14120505, 3.15298712, 105.92478083],
    ])  # fmt: skip
    out = CompiledEngine.from_filter(filt).step(states, np.tile([20.0, 0.0, 0.0], (8, 1)), 0.02)
    assert out.min_separation[0] == pytest.approx(nearest_distance(states, 5.0)[0], rel=1e-12, abs=0.0)
