"""The compiled engine's geofence rows against the reference filter: the same bits.

Oracle: :class:`safewing.SafetyFilter` with ``geofences`` followed by
:func:`safewing.dynamics.step` (commands, statuses and next states bit for bit; the geofence
rows each aircraft kept and whether one is active, as ``FilterResult.geofence`` and
``row_active`` say). Random regions (keep-out circles and convex polygons with and without a
floor and a top, a keep-in polygon or circle with altitude bounds, altitude bounds alone),
random filters and random fleets from fixed numpy seeds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import safewing as sw
from safewing.barriers.geofence import GeofenceBarrier, Region
from safewing.dynamics import step
from safewing.engine import CompiledEngine
from safewing.errors import ParameterError
from safewing.filters import FilterStatus


def random_polygon(rng: np.random.Generator, centre: np.ndarray, radius: float) -> list[list[float]]:
    """A convex polygon: 3-7 vertices on a circle at sorted random angles."""
    count = int(rng.integers(3, 8))
    angles = np.sort(rng.uniform(0.0, 2 * math.pi, count))
    while np.min(np.diff(np.concatenate([angles, [angles[0] + 2 * math.pi]]))) < 0.3:
        angles = np.sort(rng.uniform(0.0, 2 * math.pi, count))
    return [[float(centre[0] + radius * math.cos(a)), float(centre[1] + radius * math.sin(a))] for a in angles]


def random_regions(rng: np.random.Generator, side: float) -> list[Region]:
    """A keep-in area (polygon, circle or altitude bounds only) and 1-6 keep-out zones."""
    regions = []
    area = str(rng.choice(["square", "polygon", "circle", "altitude"]))
    floor, ceiling = float(rng.uniform(-60.0, 0.0)), float(rng.uniform(60.0, 150.0))
    half = 0.5 * side + 300.0
    if area == "square":
        regions.append(Region("keep_in", polygon=((-half, -half), (half, -half), (half, half), (-half, half)),
                              floor=floor, ceiling=ceiling))  # fmt: skip
    elif area == "polygon":
        regions.append(Region("keep_in", polygon=tuple(map(tuple, random_polygon(rng, np.zeros(2), 1.5 * half))),
                              floor=floor))  # fmt: skip
    elif area == "circle":
        regions.append(Region("keep_in", center=(0.0, 0.0), radius=1.5 * half, ceiling=ceiling))
    else:
        regions.append(Region("keep_in", floor=floor, ceiling=ceiling))
    for _ in range(int(rng.integers(1, 7))):
        centre = rng.uniform(-0.5 * side, 0.5 * side, 2)
        radius = float(rng.uniform(40.0, 200.0))
        bounds = {}
        if rng.random() < 0.4:
            bounds = {"floor": float(rng.uniform(-80.0, 0.0)), "ceiling": float(rng.uniform(10.0, 90.0))}
        if rng.random() < 0.5:
            regions.append(Region("keep_out", center=(float(centre[0]), float(centre[1])), radius=radius, **bounds))
        else:
            regions.append(Region("keep_out", polygon=tuple(map(tuple, random_polygon(rng, centre, radius))), **bounds))
    return regions


def random_fenced_filter(rng: np.random.Generator, side: float) -> sw.SafetyFilter:
    v_min = rng.uniform(10.0, 20.0)
    limits = sw.FixedWingLimits(v_min, v_min + rng.uniform(4.0, 15.0), math.radians(rng.uniform(8.0, 25.0)),
                                rng.uniform(1.0, 6.0))  # fmt: skip
    margin, direction = float(rng.uniform(0.0, 0.4)), int(rng.choice([1, -1]))
    turn = sw.TurnBarrier(limits, d_safe=rng.uniform(3.0, 12.0), margin=margin, direction=direction,
                          eps=float(rng.uniform(0.0, 60.0)))  # fmt: skip
    barrier = turn
    sensing = float(rng.uniform(100.0, 400.0))
    if rng.random() < 0.5:
        sensing = turn.min_sensing_range() + rng.uniform(5.0, 250.0)
        barrier = sw.SensorCompatible(turn, sensing_range=sensing)
    buffer = float(rng.choice([0.0, rng.uniform(0.0, 5.0)]))
    fences = [GeofenceBarrier(region, limits, margin=margin, direction=direction, buffer_m=buffer)
              for region in random_regions(rng, side)]  # fmt: skip
    alpha = sw.Cubic(rng.uniform(0.01, 0.5)) if rng.random() < 0.6 else sw.Linear(rng.uniform(0.1, 3.0))
    return sw.SafetyFilter(
        barrier, alpha=alpha, limits=limits, sensing_range=sensing, weights=str(rng.choice(["identity", "range"])),
        clip_nominal=bool(rng.random() < 0.5), fallback=str(rng.choice(["hold", "recover"])), geofences=fences,
        dt=float(rng.choice([0.0, rng.uniform(0.001, 0.05)])),
    )  # fmt: skip


def assert_fenced_step_matches(filt, engine, states, u_hat, dt):
    """One engine step equals the reference filter and dynamics.step."""
    out = engine.step(states, u_hat, dt)
    ref = filt(states, u_hat)
    np.testing.assert_array_equal(out.pairs, ref.pairs)
    np.testing.assert_array_equal(out.status, ref.status)
    kept = np.bincount(ref.geofence.owner, minlength=len(states))
    # The aircraft with geofence rows bit for bit; the others as tests/engine/test_engine.py
    # compares one step of the pair rows (to 1e-10: weights = "range" can differ in the last bits).
    np.testing.assert_array_equal(out.u[kept > 0], ref.u[kept > 0])
    np.testing.assert_array_equal(out.next_states[kept > 0], step(states, ref.u, dt)[kept > 0])
    np.testing.assert_allclose(out.u, ref.u, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(out.next_states, step(states, ref.u, dt), rtol=0.0, atol=1e-9)
    np.testing.assert_array_equal(out.geofence_rows, kept)
    active = np.zeros(len(states), dtype=bool)
    active[np.unique(ref.rows.owner[(ref.rows.neighbour < 0) & ref.row_active])] = True
    np.testing.assert_array_equal(out.geofence_active, active)
    return out, ref


def test_random_fences_and_fleets_match_the_reference_filter_bit_for_bit():
    rng = np.random.default_rng(29)
    seen, constrained, rows = set(), 0, 0
    for _ in range(30):
        side = float(rng.uniform(600.0, 2000.0))
        filt = random_fenced_filter(rng, side)
        engine = CompiledEngine.from_filter(filt)
        count = int(rng.integers(2, 120))
        states = np.column_stack([rng.uniform(-0.6 * side, 0.6 * side, (count, 2)),
                                  rng.uniform(-2 * np.pi, 2 * np.pi, count),
                                  rng.uniform(-70.0, 160.0, count)])  # fmt: skip
        u_hat = np.column_stack([rng.uniform(5.0, 40.0, count), rng.normal(0.0, 0.5, count),
                                 rng.normal(0.0, 5.0, count)])  # fmt: skip
        out, ref = assert_fenced_step_matches(filt, engine, states, u_hat, float(rng.uniform(0.001, 0.1)))
        seen.update(out.status.tolist())
        constrained += int(out.geofence_active.sum())
        rows += int(out.geofence_rows.sum())
    # The comparisons covered active geofence rows and the fallback, not just free flight.
    assert constrained > 0 and rows > 100
    assert {FilterStatus.OPTIMAL, FilterStatus.UNCONSTRAINED} <= seen
    assert seen & {FilterStatus.FALLBACK, FilterStatus.INFEASIBLE, FilterStatus.RECOVERY}


def test_only_the_fenced_aircraft_take_geofence_rows():
    rng = np.random.default_rng(3)
    filt = random_fenced_filter(rng, 800.0)
    engine = CompiledEngine.from_filter(filt)
    count = 60
    states = np.column_stack([rng.uniform(-500.0, 500.0, (count, 2)), rng.uniform(-np.pi, np.pi, count),
                              rng.uniform(-70.0, 160.0, count)])  # fmt: skip
    u_hat = np.column_stack([np.full(count, 20.0), np.zeros(count), np.zeros(count)])
    every = engine.step(states, u_hat, 0.01)
    assert every.geofence_rows.sum() > 0
    fenced = rng.random(count) < 0.5
    some = engine.step(states, u_hat, 0.01, fenced=fenced)
    np.testing.assert_array_equal(some.geofence_rows, np.where(fenced, every.geofence_rows, 0))
    with pytest.raises(ParameterError, match=r"^fenced: expected a bool array of shape \(60,\)"):
        engine.step(states, u_hat, 0.01, fenced=np.ones(count))


def test_the_rows_grow_the_scratch_when_a_fleet_needs_more():
    rng = np.random.default_rng(11)
    filt = random_fenced_filter(rng, 1200.0)
    engine = CompiledEngine.from_filter(filt)
    engine._grow(16)  # smaller than the rows of one step: the kernel asks for more and is called again
    count = 100
    states = np.column_stack([rng.uniform(-700.0, 700.0, (count, 2)), rng.uniform(-np.pi, np.pi, count),
                              rng.uniform(-70.0, 160.0, count)])  # fmt: skip
    u_hat = np.column_stack([rng.uniform(5.0, 40.0, count), rng.normal(0.0, 0.5, count), rng.normal(0.0, 5.0, count)])
    out, _ = assert_fenced_step_matches(filt, engine, states, u_hat, 0.02)
    assert out.geofence_rows.sum() > 16


def test_environments_keep_the_numpy_shield_with_geofences():
    # The environments' fused call (safewing.envs.fused) has no static rows: a shield with
    # geofences steps through the reference filter there, one without takes the engine.
    from safewing.envs.core import StepRules
    from safewing.envs.shell import compiled_engine

    filt = random_fenced_filter(np.random.default_rng(5), 800.0)
    bare = sw.SafetyFilter(filt.barrier, alpha=filt.alpha, limits=filt.limits, sensing_range=filt.sensing_range)
    rules = [StepRules(f, 0.02, 1, 10, 10.0, 5.0, filt.limits, f.sensing_range) for f in (filt, bare)]
    assert compiled_engine(rules[0]) is None
    assert isinstance(compiled_engine(rules[1]), CompiledEngine)


def test_the_compiled_clearance_is_region_clearance_bit_for_bit():
    # What the GeofenceRecorder measures every step (safewing.engine.fence_kernel.record_clearances).
    from safewing.engine import fence_kernel

    rng = np.random.default_rng(21)
    signs = set()
    for _ in range(20):
        regions = random_regions(rng, 1000.0)
        points = np.column_stack([rng.uniform(-900.0, 900.0, (400, 2)), rng.uniform(-100.0, 200.0, 400)])
        ours = fence_kernel.clearances(points, fence_kernel.pack_regions(regions))
        np.testing.assert_array_equal(ours, np.stack([region.clearance(points) for region in regions], axis=1))
        signs.update(np.sign(ours).ravel().tolist())
    assert {-1.0, 1.0} <= signs  # points inside and outside


@pytest.mark.slow
def test_the_parallel_build_gives_the_same_geofence_bits():
    # The parallel build (compiled on first use) against the serial one, with geofence rows in
    # most aircraft's QPs and every chunk count a thread count gives.
    import numba

    rng = np.random.default_rng(34)
    filt = random_fenced_filter(rng, 3000.0)
    count = 3000
    states = np.column_stack([rng.uniform(-1800.0, 1800.0, (count, 2)), rng.uniform(-np.pi, np.pi, count),
                              rng.uniform(-70.0, 160.0, count)])  # fmt: skip
    u_hat = np.column_stack([rng.uniform(5.0, 40.0, count), rng.normal(0.0, 0.5, count), rng.normal(0.0, 5.0, count)])
    serial = CompiledEngine.from_filter(filt, threads=1).step(states, u_hat, 0.005)
    assert serial.geofence_rows is not None and serial.geofence_rows.sum() > 100
    threads = numba.config.NUMBA_NUM_THREADS
    for n in sorted({2, threads} & set(range(2, threads + 1))):
        out = CompiledEngine.from_filter(filt, threads=n).step(states, u_hat, 0.005)
        for name in ("next_states", "u", "status", "neighbours", "pairs", "h", "min_separation", "close_pairs",
                     "geofence_rows", "geofence_active"):  # fmt: skip
            np.testing.assert_array_equal(getattr(out, name), getattr(serial, name))
