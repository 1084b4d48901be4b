"""Geofence rows in the safety filter: composition with the pair rows, the shared manoeuvre,
conflicts reported, exact pruning, the refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import linprog

import safewing as sw
from safewing.barriers.geofence import GeofenceBarrier, Region
from safewing.errors import ParameterError
from safewing.filters import FilterStatus

LIMITS = sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)
TURN = sw.TurnBarrier(LIMITS, eps=88.9)
ZONE = GeofenceBarrier(Region("keep_out", center=(0.0, 0.0), radius=100.0), LIMITS)
AREA = GeofenceBarrier(
    Region("keep_in", polygon=((-600, -600), (600, -600), (600, 600), (-600, 600)), floor=0.0, ceiling=300.0), LIMITS
)


def make_filter(geofences=(ZONE, AREA), **kwargs) -> sw.SafetyFilter:
    options = dict(limits=LIMITS, weights="range", clip_nominal=True, fallback="recover", dt=0.005)
    options.update(kwargs)
    return sw.SafetyFilter(TURN, sw.Cubic(0.1), geofences=geofences, **options)


def feasible(A: np.ndarray, b: np.ndarray) -> bool:
    """An independent check (an LP, not the filter's QP) that ``A u >= b`` has a solution in the box."""
    if not len(A):
        return True
    result = linprog(
        np.zeros(3), A_ub=-A, b_ub=-b, bounds=list(zip(LIMITS.lower, LIMITS.upper, strict=True)), method="highs"
    )
    return result.status == 0


def test_gamma_meets_every_pair_and_geofence_row_whenever_every_barrier_is_nonnegative():
    rng = np.random.default_rng(11)
    filt = make_filter()
    checked = 0
    for _ in range(300):
        states = np.column_stack(
            [rng.uniform(-550, 550, 6), rng.uniform(-550, 550, 6), rng.uniform(-4, 4, 6), rng.uniform(10, 290, 6)]
        )
        if any(np.min(fence.value(states)) < 0.0 for fence in (ZONE, AREA)):
            continue
        out = filt(states, rng.uniform(-50, 50, (6, 3)))
        if np.any(out.h < 0.0):
            continue
        checked += 1
        rows = out.rows
        margin = np.einsum("rk,rk->r", rows.A, out.gamma[rows.owner]) - rows.b
        assert np.all(margin >= -1e-9)
        assert not np.isin(out.status, (FilterStatus.FALLBACK, FilterStatus.INFEASIBLE, FilterStatus.RECOVERY)).any()
        assert out.geofence_counts()["geofence_infeasible"] == 0
    assert checked > 20


# Found by a random search over pairs near the zone for states where each set of rows alone is
# feasible and the two together are not (checked below with an LP): aircraft 0 is inside its
# keep-out barrier (h_g = -2.25 m) and its pair is below its barrier (h = -1.27 m).
CONFLICT = np.array(
    [
        [236.00958716044352, -79.71348691781583, 1.5546515685224307, 0.0],
        [244.68732789142973, -74.4386408299082, -2.9237987275219735, 0.0],
    ]
)


def test_a_conflict_between_a_geofence_row_and_a_pair_row_is_reported():
    filt = make_filter(geofences=(ZONE,))
    out = filt(CONFLICT, np.array([[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]]))
    assert ZONE.value(CONFLICT[0]) < 0.0 and out.h[0] < 0.0  # outside the theory: both below their barrier
    rows = out.rows
    own = rows.owner == 0
    static = rows.neighbour[own] < 0
    A, b = rows.A[own], rows.b[own]
    assert static.any() and (~static).any()
    assert feasible(A[~static], b[~static]) and feasible(A[static], b[static]) and not feasible(A, b)
    assert out.status[0] == FilterStatus.RECOVERY  # the fallback flew, and says so
    assert out.geofence_counts()["geofence_infeasible"] >= 1
    assert np.all(LIMITS.contains(out.u))
    hold = make_filter(geofences=(ZONE,), fallback="hold")(CONFLICT, np.array([[20.0, 0, 0], [20.0, 0, 0]]))
    assert hold.status[0] in (FilterStatus.FALLBACK, FilterStatus.INFEASIBLE)


def test_aircraft_far_from_every_region_get_the_bits_of_a_filter_without_geofences():
    rng = np.random.default_rng(2)
    states = np.zeros((8, 4))
    states[:, 0] = np.where(np.arange(8) % 2 == 0, -400.0, 400.0)  # 400 m from the zone, 200 m from the area's edge
    states[:, 1] = np.linspace(-400, 400, 8)
    states[:, 2] = rng.uniform(-4, 4, 8)
    states[:, 3] = 150.0
    u_hat = rng.uniform(-30, 30, (8, 3))
    fenced = make_filter()(states, u_hat)
    plain = make_filter(geofences=())(states, u_hat)
    untouched = np.setdiff1d(np.arange(8), fenced.geofence.owner)
    assert untouched.size  # every row of these aircraft was provably inactive: none kept
    np.testing.assert_array_equal(fenced.u[untouched], plain.u[untouched])
    assert plain.geofence is None and plain.geofence_counts() == {"geofence_constrained": 0, "geofence_infeasible": 0}


def test_an_aircraft_heading_into_a_zone_is_turned_away_and_its_row_is_active():
    state = np.array([[-182.0, -78.35, 0.0, 100.0]])  # heading +x: its evading circle 2 m from the zone
    out = make_filter()(state, np.array([[25.0, 0.0, 0.0]]))
    assert out.geofence_counts()["geofence_constrained"] == 1
    assert out.status[0] == FilterStatus.OPTIMAL
    rows = out.rows
    assert np.all(np.einsum("rk,rk->r", rows.A, out.u[rows.owner]) - rows.b >= -1e-7)


def test_non_cooperative_and_absent_aircraft_take_no_geofence_row():
    states = np.array([[-182.0, -78.35, 0.0, 100.0], [182.0, 78.35, math.pi, 100.0]])  # both close to the zone
    u_hat = np.array([[25.0, 0.0, 0.0], [25.0, 0.0, 0.0]])
    out = make_filter()(states, u_hat, cooperative=np.array([True, False]))
    assert set(out.geofence.owner.tolist()) == {0}
    out = make_filter()(states, u_hat, active=np.array([False, True]))
    assert set(out.geofence.owner.tolist()) == {1}


def test_the_filter_refuses_geofences_it_cannot_compose():
    with pytest.raises(ParameterError, match=r"^geofences\[0\]: expected the pair barrier's evading turn"):
        make_filter(geofences=(GeofenceBarrier(ZONE.region, LIMITS, margin=0.2),))
    with pytest.raises(ParameterError, match=r"^geofences\[0\]: expected the pair barrier's evading turn"):
        make_filter(geofences=(GeofenceBarrier(ZONE.region, LIMITS, direction=-1),))
    with pytest.raises(ParameterError, match=r"^geofences: expected mode 'decentralized'"):
        make_filter(mode="centralized", fallback="hold")
    with pytest.raises(ParameterError, match=r"^geofences: expected a list of GeofenceBarrier"):
        make_filter(geofences=ZONE)
    with pytest.raises(ParameterError, match=r"^dt: expected a number >= 0"):
        make_filter(dt=-1.0)


def test_the_compiled_engine_takes_a_filter_with_geofences_and_keeps_the_same_rows():
    from safewing.engine import CompiledEngine

    filt = make_filter()
    engine = CompiledEngine.from_filter(filt)
    rng = np.random.default_rng(8)
    states = np.column_stack([rng.uniform(-650.0, 650.0, (50, 2)), rng.uniform(-np.pi, np.pi, 50),
                              rng.uniform(-20.0, 320.0, 50)])  # fmt: skip
    u_hat = np.column_stack([rng.uniform(10.0, 30.0, 50), rng.normal(0.0, 0.3, 50), rng.normal(0.0, 3.0, 50)])
    out, ref = engine.step(states, u_hat, 0.005), filt(states, u_hat)
    np.testing.assert_array_equal(out.geofence_rows, np.bincount(ref.geofence.owner, minlength=50))
    assert out.geofence_rows.sum() > 0
    np.testing.assert_array_equal(out.status, ref.status)
    np.testing.assert_array_equal(out.u, ref.u)
