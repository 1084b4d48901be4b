"""Tests of the fleet safety filters: safewing.filters.safety_filter, rows and sensing.

Oracles used here:

* the actuator box and the rows themselves, evaluated by hand from :class:`PairTerms`;
* clarabel, one aircraft at a time (``solve_reference``), and the KKT conditions
  (``check_kkt``) on QPs built from real fleets' rows, degenerate ones included;
* an independent clarabel solve of the centralised QP assembled in this file;
* the composition identity (the two split rows of a pair add up to the full pair condition)
  and the theory's feasibility statement (``u = gamma`` meets every row when ``h >= 0``);
* symmetry: with unlimited sensing, decentralised and centralised agree on a mirror-symmetric
  encounter;
* structure: an aircraft's command and rows do not change, bit for bit, when an aircraft it
  cannot sense moves;
* a brute-force all-pairs range check for the sensor.

Every random input comes from a fixed numpy seed; hypothesis runs derandomised.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import safewing as sw
from safewing.barriers import rho_distance
from safewing.errors import ParameterError
from safewing.filters import qp, qp_reference
from safewing.filters.rows import pair_terms, split_rows
from safewing.filters.safety_filter import (
    FALLBACK,
    INFEASIBLE,
    OPTIMAL,
    STATUS_NAMES,
    UNCONSTRAINED,
)
from safewing.sensing import sensed_pairs

# The paper's aircraft and filter settings.
LIMITS = sw.FixedWingLimits(v_min=15.0, v_max=25.0, omega_max=math.radians(13.0), zeta_max=3.9)
LO, HI = LIMITS.lower, LIMITS.upper
TURN = sw.TurnBarrier(LIMITS, d_safe=5.0, delta=0.01, margin=0.1)
RANGE = 350.0
SAFE = sw.SensorCompatible(TURN, sensing_range=RANGE, beta=0.5)
ALPHA = sw.Cubic(0.1)

PROPERTY = settings(
    max_examples=150,
    database=None,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
SEEDS = st.integers(min_value=0, max_value=2**32 - 1)


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------


def make_filter(mode="decentralized", barrier=SAFE, alpha=ALPHA, **kwargs) -> sw.SafetyFilter:
    return sw.SafetyFilter(barrier, alpha=alpha, limits=LIMITS, mode=mode, **kwargs)


def random_fleet(rng, count, side, altitude=30.0) -> np.ndarray:
    """States (count, 4): uniform in a side x side box, any heading, altitudes +-altitude."""
    return np.column_stack(
        [
            rng.uniform(0.0, side, (count, 2)),
            rng.uniform(-np.pi, np.pi, count),
            rng.uniform(-altitude, altitude, count),
        ]
    )


def random_commands(rng, count, spread="huge") -> np.ndarray:
    """Nominal commands (count, 3): ``"box"`` inside the box, ``"wide"`` up to a few box widths
    outside it, ``"huge"`` wide with one aircraft in ten scaled by +-1000."""
    if spread == "box":
        return LO + (HI - LO) * rng.uniform(0.0, 1.0, (count, 3))
    u_hat = np.column_stack(
        [rng.uniform(-20.0, 60.0, count), rng.uniform(-2.0, 2.0, count), rng.uniform(-20.0, 20.0, count)]
    )
    if spread == "huge":
        huge = rng.uniform(size=count) < 0.1
        u_hat[huge] *= rng.choice([1e3, -1e3], size=(int(huge.sum()), 1))
    return u_hat


def separated_fleet(rng, count, side, barrier=SAFE, sensing_range=RANGE, altitude=30.0) -> np.ndarray:
    """Random fleet whose every sensed pair has ``h >= 0`` (aircraft added one at a time by
    rejection sampling, the new aircraft being the pair's higher id)."""
    states = np.empty((0, 4))
    while len(states) < count:
        candidate = random_fleet(rng, 1, side, altitude)
        if len(states):
            distance = np.linalg.norm(states[:, [0, 1, 3]] - candidate[:, [0, 1, 3]], axis=1)
            near = states[distance <= sensing_range]
            if len(near) and np.min(barrier.value(near, np.repeat(candidate, len(near), axis=0))) < 0.0:
                continue
        states = np.vstack([states, candidate])
    return states


def fleet_rows(states, barrier=SAFE, sensing_range=RANGE, alpha=ALPHA):
    pairs = sensed_pairs(states, sensing_range)
    terms = pair_terms(barrier, alpha, states, pairs)
    return terms, split_rows(terms, len(states))


def row_margins(rows, u) -> np.ndarray:
    """``A_r . u_owner - b_r`` for every split row, shape (R,)."""
    return np.einsum("rk,rk->r", rows.A, u[rows.owner]) - rows.b


def pair_margins(terms, u) -> np.ndarray:
    """The full pair condition ``a_ij.u_i + a_ji.u_j + alpha(h_ij)`` of every pair, (P,)."""
    i, j = terms.pairs[:, 0], terms.pairs[:, 1]
    return np.einsum("pk,pk->p", terms.a_first, u[i]) + np.einsum("pk,pk->p", terms.a_second, u[j]) + terms.alpha


def in_box(u) -> np.ndarray:
    return np.all((u >= LO) & (u <= HI), axis=-1)


# --------------------------------------------------------------------------------------------
# 1. The command always lies inside the actuator box
# --------------------------------------------------------------------------------------------


@PROPERTY
@given(seed=SEEDS, count=st.integers(1, 50), mode=st.sampled_from(["decentralized", "centralized"]))
def test_command_always_inside_box(seed, count, mode):
    rng = np.random.default_rng(seed)
    # Dense enough for conflicts, overlapping aircraft (h < 0, fallbacks) included.
    states = random_fleet(rng, count, side=rng.choice([30.0, 300.0, 900.0]))
    u_hat = random_commands(rng, count)
    out = make_filter(mode)(states, u_hat)
    assert out.u.shape == (count, 3)
    assert np.all(in_box(out.u)), out.u[~in_box(out.u)]
    assert sum(out.counts().values()) == count


# --------------------------------------------------------------------------------------------
# 2. u = u_hat, bit for bit, when u_hat is in the box and already meets every row
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["decentralized", "centralized"])
def test_far_apart_diverging_aircraft_keep_u_hat(mode):
    # 300 m apart (inside R = 350 m) and flying away from each other: h~ sits on its plateau.
    states = np.array([[-150.0, 0.0, math.pi, 0.0], [150.0, 0.0, 0.0, 0.0]])
    u_hat = np.array([[24.0, -0.2, 3.0], [15.5, 0.1, -3.8]])
    out = make_filter(mode)(states, u_hat)
    assert len(out.pairs) == 1
    assert np.array_equal(out.u, u_hat)
    assert out.status.tolist() == [UNCONSTRAINED, UNCONSTRAINED]
    assert not np.any(out.row_active)


@PROPERTY
@given(seed=SEEDS, count=st.integers(2, 40))
def test_safe_u_hat_is_returned_bit_for_bit(seed, count):
    rng = np.random.default_rng(seed)
    states = separated_fleet(rng, count, side=rng.choice([150.0, 400.0]))
    filt = make_filter()
    terms, rows = fleet_rows(states)
    gamma = np.tile([TURN.speed, TURN.turn_rate, 0.0], (count, 1))  # every aircraft's manoeuvre
    # Commands near gamma (which meets every row): many meet every row by a margin, some not.
    u_hat = np.clip(gamma + rng.normal(size=(count, 3)) * (HI - LO) * rng.choice([0.01, 0.1, 0.5]), LO, HI)
    # The rows by hand, from the pair terms (not from split_rows).
    half_slack = 0.5 * (
        np.einsum("pk,pk->p", terms.a_first, terms.gamma_first)
        + np.einsum("pk,pk->p", terms.a_second, terms.gamma_second)
        + terms.alpha
    )
    margin = np.full(count, np.inf)
    for side, a, g in ((0, terms.a_first, terms.gamma_first), (1, terms.a_second, terms.gamma_second)):
        owner = terms.pairs[:, side]
        norm = np.maximum(np.linalg.norm(a, axis=1), 1e-300)
        m = (np.einsum("pk,pk->p", a, u_hat[owner] - g) + half_slack) / norm
        m = np.where(np.linalg.norm(a, axis=1) < 1e-12, np.inf, m)
        np.minimum.at(margin, owner, m)
    safe = margin >= 1e-6
    violating = margin <= -1e-6
    out = filt(states, u_hat)
    assert np.array_equal(out.u[safe], u_hat[safe])
    assert np.all(out.status[safe] == UNCONSTRAINED)
    # ... and an aircraft whose u_hat violates a row is moved.
    assert not np.any(np.all(out.u[violating] == u_hat[violating], axis=1))
    assert np.all(out.status[violating] == OPTIMAL)
    # u_hat = gamma meets every row of every aircraft at these states: returned unchanged.
    at_gamma = filt(states, gamma)
    assert np.array_equal(at_gamma.u, gamma)
    assert np.all(at_gamma.status == UNCONSTRAINED)


@PROPERTY
@given(seed=SEEDS, count=st.integers(2, 25))
def test_centralized_keeps_safe_u_hat(seed, count):
    rng = np.random.default_rng(seed)
    states = separated_fleet(rng, count, side=300.0)
    terms, _ = fleet_rows(states)
    u_hat = random_commands(rng, count, "box")
    margin = pair_margins(terms, u_hat)
    norm = np.linalg.norm(np.hstack([terms.a_first, terms.a_second]), axis=1)
    safe = bool(np.all(margin >= 1e-6 * np.maximum(norm, 1.0)))
    out = make_filter("centralized")(states, u_hat)
    if safe:
        assert np.array_equal(out.u, u_hat)
        assert np.all(out.status == UNCONSTRAINED)
    unconstrained = out.status == UNCONSTRAINED
    # Box-clipped but otherwise free aircraft: u_hat clipped (quadprog: to round-off, 7e-15 seen).
    clipped = np.clip(u_hat, LO, HI)
    np.testing.assert_allclose(out.u[unconstrained], clipped[unconstrained], rtol=0, atol=1e-12)


# --------------------------------------------------------------------------------------------
# 3. The per-aircraft QPs of real fleets: solve_batch vs clarabel and the KKT conditions
# --------------------------------------------------------------------------------------------


def assert_batch_matches_reference(u_hat, A, b, row_start):
    """solve_batch agrees with clarabel and meets the KKT conditions; returns its solution.

    clarabel is an interior-point method: its distance to the optimum is about its own KKT
    residual (seen up to a few 1e-6 near box corners), while the active-set answer is exact, so
    the comparison is scaled by clarabel's residual. Where clarabel stops at its iteration cap
    (seen on exactly duplicated rows) the KKT residual is the only oracle.
    """
    sol = qp.solve_batch(u_hat, LO, HI, A, b, row_start)
    ref = qp_reference.solve_reference(u_hat, LO, HI, A, b, row_start)
    assert not np.any(sol.status == qp.MAXITER)
    ref_capped = ref.status == qp.MAXITER
    np.testing.assert_array_equal(sol.status[~ref_capped], ref.status[~ref_capped])
    solved = sol.status != qp.INFEASIBLE
    kkt = qp_reference.check_kkt(u_hat, LO, HI, A, b, row_start, sol)
    assert np.max(kkt[solved], initial=0.0) <= 1e-8, np.max(kkt[solved])
    compare = solved & ~ref_capped
    with np.errstate(invalid="ignore"):  # NaN rows of clarabel's infeasible aircraft
        ref_kkt = qp_reference.check_kkt(u_hat, LO, HI, A, b, row_start, ref)
    error = np.max(np.abs(sol.u - ref.u), axis=1)
    # Near-parallel active constraints (a row a few mrad from a box face) amplify clarabel's
    # residual into its position error (seen: 1.5e-7 from a residual of 1.1e-9).
    bound = 1e-6 + 100.0 * ref_kkt
    assert np.all(error[compare] <= bound[compare]), np.max(error[compare] - bound[compare])
    cost = 0.5 * np.sum((sol.u - u_hat) ** 2, axis=1)
    ref_cost = 0.5 * np.sum((ref.u - u_hat) ** 2, axis=1)
    # (clarabel's answer may be cheaper by its own infeasibility times the multiplier.)
    cost_bound = 1e-7 * (1.0 + ref_cost) + 10.0 * ref_kkt * (1.0 + np.linalg.norm(ref.u - u_hat, axis=1))
    assert np.all((np.abs(cost - ref_cost) <= cost_bound)[compare])
    return sol, int(np.sum(ref_capped))


def dense_fleet_batch(rng, count=30, side=600.0, copies=0, jitter=0.0):
    """Rows of a random dense fleet; ``copies`` aircraft are placed on another one's state
    (plus ``jitter`` metres), so their common neighbours get duplicate rows."""
    states = random_fleet(rng, count, side)
    if copies:
        source = rng.choice(count, copies, replace=False)
        target = rng.choice(np.setdiff1d(np.arange(count), source), copies, replace=False)
        states[target] = states[source]
        states[target, [0]] += jitter * rng.normal(size=copies)
    _, rows = fleet_rows(states)
    return rows


def test_real_fleet_qps_match_clarabel_and_kkt():
    rng = np.random.default_rng(20210530)
    n_qps = n_optimal = 0
    for k in range(80):
        rows = dense_fleet_batch(rng)
        count = len(rows.row_start) - 1
        if k % 2:
            u_hat = random_commands(rng, count)
        else:
            # Push each aircraft against one of its own rows (from inside the box).
            u_hat = random_commands(rng, count, "box")
            for i in range(count):
                own = np.arange(rows.row_start[i], rows.row_start[i + 1])
                own = own[np.linalg.norm(rows.A[own], axis=1) > 1e-12]
                if own.size:
                    r = rng.choice(own)
                    u_hat[i] -= rng.uniform(0.0, 0.5) * rows.A[r] / np.linalg.norm(rows.A[r]) ** 2
        sol, capped = assert_batch_matches_reference(u_hat, rows.A, rows.b, rows.row_start)
        assert capped == 0
        n_qps += count
        n_optimal += int(np.sum(sol.status == qp.OPTIMAL))
    assert n_qps >= 2000
    assert n_optimal >= 1000


@pytest.mark.parametrize("jitter", [0.0, 1e-7, 1e-3])
def test_duplicate_rows_match_clarabel(jitter):
    """Two neighbours at the same state give aircraft i two identical (or nearly) rows."""
    rng = np.random.default_rng(7)
    duplicated_active = capped_total = 0
    for _ in range(30):
        rows = dense_fleet_batch(rng, copies=8, jitter=jitter)
        count = len(rows.row_start) - 1
        u_hat = random_commands(rng, count)
        sol, capped = assert_batch_matches_reference(u_hat, rows.A, rows.b, rows.row_start)
        capped_total += capped
        # Count active rows that have a (near) twin among the same aircraft's rows.
        for i in range(count):
            own = np.arange(rows.row_start[i], rows.row_start[i + 1])
            A_i = rows.A[own] / np.maximum(np.linalg.norm(rows.A[own], axis=1), 1e-300)[:, None]
            close = np.linalg.norm(A_i[:, None] - A_i[None], axis=2) < 1e-3
            twin = (close.sum(axis=1) > 1) & (np.linalg.norm(rows.A[own], axis=1) > 1e-12)
            duplicated_active += int(np.sum(twin & sol.active[own]))
    assert duplicated_active > 0
    assert capped_total <= 0.01 * 30 * 30  # clarabel's iteration cap: rare


def test_rows_through_box_corners_match_clarabel():
    """Real rows shifted to pass through a box corner, u_hat in that corner's normal cone:
    the answer is the corner (four active constraints in R^3, degenerate multipliers)."""
    rng = np.random.default_rng(11)
    checked = 0
    for k in range(40):
        rows = dense_fleet_batch(rng)
        count = len(rows.row_start) - 1
        A, b = rows.A, rows.b.copy()
        norms = np.linalg.norm(A, axis=1)
        u_hat = random_commands(rng, count, "box")
        corners = np.full((count, 3), np.nan)
        for i in range(count):
            own = np.arange(rows.row_start[i], rows.row_start[i + 1])
            real = own[norms[own] > 1e-12]
            if not real.size:
                continue
            upper = rng.uniform(size=3) < 0.5
            corner = np.where(upper, HI, LO)
            outward = np.where(upper, 1.0, -1.0)
            r = rng.choice(real)
            b[r] = A[r] @ corner  # the row passes exactly through the corner
            others = real[real != r]
            # Keep the corner strictly feasible for the other rows.
            inside = A[others] @ corner - rng.uniform(0.01, 1.0, others.size) * norms[others]
            b[others] = np.minimum(b[others], inside)
            weight = 0.0 if k % 3 == 0 else rng.uniform(0.01, 0.3)  # 0: weakly active row
            push = outward * rng.uniform(0.05, 2.0, 3) * (HI - LO)  # into the corner's normal cone
            u_hat[i] = corner + push - weight * A[r] / norms[r] ** 2
            corners[i] = corner
        sol, _ = assert_batch_matches_reference(u_hat, A, b, rows.row_start)
        at_corner = ~np.isnan(corners[:, 0])
        np.testing.assert_allclose(sol.u[at_corner], corners[at_corner], rtol=0, atol=1e-9)
        checked += int(at_corner.sum())
    assert checked >= 500


# --------------------------------------------------------------------------------------------
# 4. The split rows: they add up to the pair condition, and gamma meets all of them at h >= 0
# --------------------------------------------------------------------------------------------


@PROPERTY
@given(seed=SEEDS, count=st.integers(2, 50), plain=st.booleans())
def test_split_rows_add_up_to_the_pair_condition(seed, count, plain):
    rng = np.random.default_rng(seed)
    barrier = TURN if plain else SAFE
    states = random_fleet(rng, count, side=rng.choice([50.0, 400.0, 1000.0]))
    terms, rows = fleet_rows(states, barrier=barrier)
    n_pairs = len(terms.pairs)
    # Structure: two rows per pair, one per aircraft, packed by owner then neighbour id.
    assert rows.A.shape == (2 * n_pairs, 3) and rows.b.shape == (2 * n_pairs,)
    np.testing.assert_array_equal(np.bincount(rows.pair_index, minlength=n_pairs), np.full(n_pairs, 2))
    per_owner = np.bincount(rows.owner, minlength=count)
    np.testing.assert_array_equal(rows.row_start, np.concatenate([[0], np.cumsum(per_owner)]))
    order = np.lexsort((rows.neighbour, rows.owner))
    np.testing.assert_array_equal(order, np.arange(2 * n_pairs))
    pair_of_row = terms.pairs[rows.pair_index]
    first = rows.owner == pair_of_row[:, 0]
    assert np.all(first ^ (rows.owner == pair_of_row[:, 1]))
    np.testing.assert_array_equal(rows.neighbour, np.where(first, pair_of_row[:, 1], pair_of_row[:, 0]))
    np.testing.assert_array_equal(
        rows.A, np.where(first[:, None], terms.a_first[rows.pair_index], terms.a_second[rows.pair_index])
    )
    # The identity, for any commands of both aircraft.
    u = random_commands(rng, count)
    summed = np.zeros(n_pairs)
    np.add.at(summed, rows.pair_index, row_margins(rows, u))
    full = pair_margins(terms, u)
    scale = 1.0 + np.abs(terms.alpha)
    scale += np.einsum("pk,pk->p", np.abs(terms.a_first), np.abs(u[terms.pairs[:, 0]]))
    scale += np.einsum("pk,pk->p", np.abs(terms.a_second), np.abs(u[terms.pairs[:, 1]]))
    tol = 1e-9 if not plain else 1e-13 * scale + 1e-9  # plain h_turn: alpha up to ~1e7
    assert np.all(np.abs(summed - full) <= tol), np.max(np.abs(summed - full))


@PROPERTY
@given(seed=SEEDS, count=st.integers(2, 50), plain=st.booleans())
def test_gamma_meets_every_row_when_h_is_nonnegative(seed, count, plain):
    rng = np.random.default_rng(seed)
    barrier, sensing = (TURN, RANGE) if plain else (SAFE, RANGE)
    states = separated_fleet(rng, count, side=rng.choice([120.0, 400.0, 900.0]), barrier=barrier)
    terms, rows = fleet_rows(states, barrier=barrier, sensing_range=sensing)
    assert np.all(terms.h >= 0.0)
    # Along gamma_turn, L_g h . gamma = 0 (h_turn is invariant along its own manoeuvre).
    drift = np.einsum("pk,pk->p", terms.a_first, terms.gamma_first) + np.einsum(
        "pk,pk->p", terms.a_second, terms.gamma_second
    )
    assert np.all(np.abs(drift) <= 1e-9), np.max(np.abs(drift))
    filt = make_filter(barrier=barrier, sensing_range=sensing)
    out = filt(states, random_commands(rng, count))
    gamma = out.gamma
    sensing_aircraft = np.unique(terms.pairs)
    assert not np.any(np.isnan(gamma[sensing_aircraft]))
    margin = row_margins(rows, np.nan_to_num(gamma))
    assert np.all(margin >= -1e-9), np.min(margin)
    # So every local QP is feasible: no fallback whatever the nominal commands ...
    assert not np.any(np.isin(out.status, [FALLBACK, INFEASIBLE])), out.counts()
    # ... and the decentralised commands together meet every full pair condition.
    norm = np.linalg.norm(terms.a_first, axis=1) + np.linalg.norm(terms.a_second, axis=1)
    assert np.all(pair_margins(terms, out.u) >= -1e-8 * (1.0 + norm))


# --------------------------------------------------------------------------------------------
# 5. Sensing is structural: moving an unsensed aircraft changes nothing for aircraft i
# --------------------------------------------------------------------------------------------


def own_rows(rows, i):
    block = slice(rows.row_start[i], rows.row_start[i + 1])
    return rows.A[block], rows.b[block], rows.neighbour[block]


@PROPERTY
@given(seed=SEEDS, count=st.integers(3, 60), movers=st.integers(1, 5))
def test_moving_an_unsensed_aircraft_leaves_the_command_bit_identical(seed, count, movers):
    rng = np.random.default_rng(seed)
    side = math.sqrt(count * math.pi * RANGE**2 / 4.0)  # each aircraft senses a few neighbours
    states = random_fleet(rng, count, side)
    u_hat = random_commands(rng, count)
    i = int(rng.integers(count))
    position = states[:, [0, 1, 3]]
    far = np.flatnonzero(np.linalg.norm(position - position[i], axis=1) > RANGE)
    if not far.size:
        return
    moved = states.copy()
    for k in rng.choice(far, min(movers, far.size), replace=False):
        while True:  # a new place, still out of i's range (maybe near i's neighbours)
            candidate = random_fleet(rng, 1, side)[0]
            if np.linalg.norm(candidate[[0, 1, 3]] - position[i]) > RANGE:
                break
        moved[k] = candidate
    filt = make_filter()
    before, after = filt(states, u_hat), filt(moved, u_hat)
    assert np.array_equal(before.u[i], after.u[i])
    assert before.status[i] == after.status[i]
    for old, new in zip(own_rows(before.rows, i), own_rows(after.rows, i), strict=True):
        assert np.array_equal(old, new)
    assert np.array_equal(before.gamma[i], after.gamma[i], equal_nan=True)


# --------------------------------------------------------------------------------------------
# 6. Unlimited sensing, symmetric encounter: decentralised = centralised
# --------------------------------------------------------------------------------------------


ENCOUNTERS = [
    # (half separation d, lateral offset e, altitude offset z, u_hat of aircraft 0)
    (21.0, 0.0, 0.0, [20.0, 0.0, 0.0]),
    (23.0, 0.0, 0.0, [25.0, -0.2, 1.0]),
    (25.0, 0.0, 0.0, [15.0, -0.2, 0.0]),
    (30.0, 0.0, 0.0, [25.0, -0.2, 1.0]),
    (35.0, 5.0, 0.0, [20.0, 0.0, 0.0]),
    (22.0, 0.0, 2.0, [20.0, 0.0, 1.0]),
    (26.0, 2.0, 0.0, [22.0, 0.1, -2.0]),
    (24.0, 0.0, 0.0, [30.0, 0.5, 5.0]),  # u_hat outside the box
]


@pytest.mark.parametrize("delta", [1e-6, 1e-8])
@pytest.mark.parametrize("d, e, z, command", ENCOUNTERS)
def test_symmetric_encounter_decentralized_equals_centralized(delta, d, e, z, command):
    # Rotation by pi about the z axis, with the mirror z -> -z, maps aircraft 0 onto aircraft 1
    # (and its climb rate onto minus itself). The delta phase of h_turn follows the lower id,
    # which breaks the symmetry by O(delta) (about 4e-5 m/s at the paper's delta = 0.01, see the
    # next test), so a tiny delta is used for the 1e-6 comparison.
    barrier = sw.TurnBarrier(LIMITS, d_safe=5.0, delta=delta, margin=0.1)
    states = np.array([[-d, -e, 0.0, -z], [d, e, math.pi, z]])
    mirror = np.array([1.0, 1.0, -1.0])
    u_hat = np.array([command, mirror * command])
    dec = make_filter(barrier=barrier, sensing_range=math.inf)(states, u_hat)
    cen = make_filter("centralized", barrier=barrier, sensing_range=math.inf)(states, u_hat)
    assert dec.status.tolist() == [OPTIMAL, OPTIMAL]
    assert cen.status.tolist() == [OPTIMAL, OPTIMAL]
    np.testing.assert_allclose(dec.u, cen.u, rtol=0, atol=1e-6)
    np.testing.assert_allclose(dec.u[0], mirror * dec.u[1], rtol=0, atol=1e-6)


def test_symmetric_encounter_gap_scales_with_delta():
    states = np.array([[-23.0, 0.0, 0.0, 0.0], [23.0, 0.0, math.pi, 0.0]])
    u_hat = np.array([[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    gaps = []
    for delta in (1e-2, 1e-4):
        barrier = sw.TurnBarrier(LIMITS, d_safe=5.0, delta=delta, margin=0.1)
        dec = make_filter(barrier=barrier, sensing_range=math.inf)(states, u_hat)
        cen = make_filter("centralized", barrier=barrier, sensing_range=math.inf)(states, u_hat)
        gaps.append(np.max(np.abs(dec.u - cen.u)))
    assert gaps[0] < 1e-4
    assert gaps[1] == pytest.approx(gaps[0] / 100.0, rel=0.05)


# --------------------------------------------------------------------------------------------
# 7. Centralised: pair rows hold, box holds, and the cost matches an independent clarabel solve
# --------------------------------------------------------------------------------------------


def centralized_rows(terms, count):
    """The unsplit pair rows ``R u >= -alpha`` over all commands (u stacked per aircraft)."""
    rows = np.zeros((len(terms.pairs), 3 * count))
    for p, (i, j) in enumerate(terms.pairs):
        rows[p, 3 * i : 3 * i + 3] = terms.a_first[p]
        rows[p, 3 * j : 3 * j + 3] = terms.a_second[p]
    return rows


def clarabel_centralized(u_hat, terms):
    """Solve min 1/2 |u - u_hat|^2 s.t. a_ij.u_i + a_ji.u_j + alpha(h_ij) >= 0 and the box,
    all aircraft at once, with clarabel (rows scaled to unit norm, zero rows dropped)."""
    import clarabel
    from scipy import sparse

    count = len(u_hat)
    size = 3 * count
    rows = centralized_rows(terms, count)
    norm = np.linalg.norm(rows, axis=1)
    keep = norm > 1e-12
    assert np.all(terms.alpha[~keep] >= 0.0)  # a dropped zero row must hold
    rows, bound, norm = rows[keep], -terms.alpha[keep], norm[keep]
    eye = np.eye(size)
    G = sparse.csc_matrix(np.vstack([-rows / norm[:, None], -eye, eye]))
    h = np.concatenate([-bound / norm, -np.tile(LO, count), np.tile(HI, count)])
    options = clarabel.DefaultSettings()
    options.verbose = False
    for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_infeas_abs", "tol_infeas_rel"):
        setattr(options, name, 1e-10)
    options.tol_ktratio = 1e-8
    cones = [clarabel.NonnegativeConeT(G.shape[0])]
    hessian = sparse.identity(size, format="csc")
    result = clarabel.DefaultSolver(hessian, -u_hat.ravel(), G, h, cones, options).solve()
    assert result.status == clarabel.SolverStatus.Solved, result.status
    return np.asarray(result.x).reshape(count, 3)


def centralized_kkt_residual(u_hat, terms, u):
    """Stationarity residual of the centralised QP at ``u`` with the best non-negative
    multipliers on the rows and bounds active at ``u`` (a solver-free optimality certificate)."""
    from scipy.optimize import nnls

    count = len(u_hat)
    rows = centralized_rows(terms, count)
    norm = np.maximum(np.linalg.norm(rows, axis=1), 1e-300)
    active = (np.abs(pair_margins(terms, u)) <= 1e-7 * (1.0 + norm)) & (norm > 1e-12)
    columns = [rows[active].T / norm[active]]
    flat = u.ravel()
    eye = np.eye(3 * count)
    at_lower = np.abs(flat - np.tile(LO, count)) <= 1e-12
    at_upper = np.abs(flat - np.tile(HI, count)) <= 1e-12
    columns += [eye[:, at_lower], -eye[:, at_upper]]
    basis = np.hstack(columns)
    target = flat - u_hat.ravel()  # = sum lambda_p n_p + mu_lo e - mu_hi e, all multipliers >= 0
    if basis.shape[1] == 0:
        return float(np.max(np.abs(target), initial=0.0))
    weights, _ = nnls(basis, target, maxiter=50 * basis.shape[1])
    return float(np.max(np.abs(basis @ weights - target)))


@PROPERTY
@given(seed=SEEDS, count=st.integers(2, 20), spread=st.sampled_from(["box", "wide"]))
def test_centralized_is_feasible_and_optimal(seed, count, spread):
    rng = np.random.default_rng(seed)
    states = separated_fleet(rng, count, side=rng.choice([100.0, 300.0]))
    u_hat = random_commands(rng, count, spread)
    out = make_filter("centralized")(states, u_hat)
    terms = out.terms
    assert out.rows is None
    assert np.all(in_box(out.u))
    assert not np.any(np.isin(out.status, [FALLBACK, INFEASIBLE]))
    margins = pair_margins(terms, out.u)
    assert np.all(margins >= -1e-7), np.min(margins)
    assert centralized_kkt_residual(u_hat, terms, out.u) <= 1e-8
    # An independent clarabel solve of the same QP: same optimal cost. clarabel stops a little
    # inside the feasible set (seen: 2.5e-7 of slack, 6e-8 of cost), never below the optimum.
    cost = 0.5 * np.sum((out.u - u_hat) ** 2)
    reference = clarabel_centralized(u_hat, terms)
    ref_cost = 0.5 * np.sum((reference - u_hat) ** 2)
    assert cost == pytest.approx(ref_cost, rel=1e-6, abs=1e-6)
    assert pair_margins(terms, reference).min() >= -1e-7
    assert cost <= ref_cost + 1e-9 * (1.0 + ref_cost)
    # Strong convexity: |u - u*|^2 / 2 <= f(u) - f(u*) for a feasible u.
    assert 0.5 * np.sum((reference - out.u) ** 2) <= (ref_cost - cost) + 1e-9 * (1.0 + ref_cost)
    # The decentralised commands are feasible for the centralised QP: never cheaper.
    dec = make_filter()(states, u_hat)
    assert cost <= 0.5 * np.sum((dec.u - u_hat) ** 2) + 1e-9
    # Active pair rows are tight, and their aircraft are reported optimal.
    scale = np.linalg.norm(np.hstack([terms.a_first, terms.a_second]), axis=1)
    assert np.all(np.abs(margins[out.row_active]) <= 1e-7 * (1.0 + scale[out.row_active]))
    assert np.all(out.status[np.unique(terms.pairs[out.row_active])] == OPTIMAL)


# --------------------------------------------------------------------------------------------
# 8. Statuses
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["decentralized", "centralized"])
def test_status_unconstrained_when_nobody_is_sensed(mode):
    rng = np.random.default_rng(3)
    states = np.column_stack([np.arange(6) * 1000.0, np.zeros(6), rng.uniform(-3, 3, 6), np.zeros(6)])
    u_hat = random_commands(rng, 6)
    out = make_filter(mode)(states, u_hat)
    assert len(out.pairs) == 0 and out.min_barrier == math.inf
    assert np.all(out.status == UNCONSTRAINED)
    assert np.array_equal(out.u, np.clip(u_hat, LO, HI))
    assert np.all(np.isnan(out.gamma))
    assert out.counts() == {"unconstrained": 6, "optimal": 0, "fallback": 0, "infeasible": 0, "recovery": 0}


@pytest.mark.parametrize("mode", ["decentralized", "centralized"])
def test_status_optimal_when_a_row_is_active(mode):
    # Head-on, 50 m apart: h~ = h = 2.78 m (below beta xi), the nominal straight flight is unsafe.
    states = np.array([[-25.0, 0.0, 0.0, 0.0], [25.0, 0.0, math.pi, 0.0]])
    u_hat = np.array([[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    out = make_filter(mode)(states, u_hat)
    assert [STATUS_NAMES[s] for s in out.status] == ["optimal", "optimal"]
    assert np.all(out.row_active)
    assert not np.allclose(out.u, u_hat)
    if mode == "decentralized":
        margin = row_margins(out.rows, out.u) / np.linalg.norm(out.rows.A, axis=1)
        np.testing.assert_allclose(margin, 0.0, atol=1e-9)
    else:
        np.testing.assert_allclose(pair_margins(out.terms, out.u), 0.0, atol=1e-7)


def test_docstring_example_reports_optimal():
    limits = sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)
    safe = sw.SensorCompatible(sw.TurnBarrier(limits), sensing_range=350.0)
    filt = sw.SafetyFilter(safe, alpha=sw.Cubic(0.1), limits=limits)
    states = np.array([[-25.0, 0.0, 0.0, 0.0], [25.0, 0.0, math.pi, 0.0]])
    out = filt(states, np.array([[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]]))
    assert [sw.filters.STATUS_NAMES[s] for s in out.status] == ["optimal", "optimal"]


@PROPERTY
@given(seed=SEEDS, count=st.integers(1, 40))
def test_status_matches_the_active_rows(seed, count):
    rng = np.random.default_rng(seed)
    states = random_fleet(rng, count, side=rng.choice([60.0, 500.0]))
    out = make_filter()(states, random_commands(rng, count))
    solved = np.isin(out.status, [UNCONSTRAINED, OPTIMAL])
    has_active = np.zeros(count, dtype=bool)
    np.logical_or.at(has_active, out.rows.owner, out.row_active)
    np.testing.assert_array_equal(out.status[solved] == OPTIMAL, has_active[solved])
    assert not np.any(has_active[~solved])
    assert sum(out.counts().values()) == count
    assert out.min_barrier == (out.h.min() if out.h.size else math.inf)


def overlapping_cluster(rng, count):
    """Aircraft within a few metres of each other (every pair h < 0)."""
    return np.column_stack(
        [rng.uniform(0.0, 3.0, (count, 2)), rng.uniform(-np.pi, np.pi, count), rng.uniform(0.0, 1.0, count)]
    )


def test_infeasible_local_qps_fly_gamma():
    rng = np.random.default_rng(5)
    cluster = overlapping_cluster(rng, 6)
    bystanders = np.column_stack(
        [5000.0 + np.arange(4) * 60.0, np.zeros(4), rng.uniform(-np.pi, np.pi, 4), np.zeros(4)]
    )
    states = np.vstack([cluster, bystanders])
    u_hat = random_commands(rng, len(states))
    filt = make_filter()
    out = filt(states, u_hat)
    assert np.all(out.h[np.all(out.pairs < 6, axis=1)] < 0.0)
    failed = np.isin(out.status, [FALLBACK, INFEASIBLE])
    assert failed[:6].all() and not failed[6:].any()
    assert np.array_equal(out.u[failed], out.gamma[failed])
    assert sum(out.counts().values()) == len(states)
    # clarabel confirms that these local QPs have no solution.
    rows = out.rows
    ref = qp_reference.solve_reference(u_hat, LO, HI, rows.A, rows.b, rows.row_start)
    assert np.all(ref.status[failed] == qp.INFEASIBLE)
    # INFEASIBLE exactly when gamma itself violates one of the aircraft's rows.
    violated = np.zeros(len(states), dtype=bool)
    np.logical_or.at(violated, rows.owner, row_margins(rows, np.nan_to_num(out.gamma)) < -1e-7)
    np.testing.assert_array_equal(out.status[failed] == INFEASIBLE, violated[failed])
    assert not np.any(out.row_active[np.isin(rows.owner, np.flatnonzero(failed))])
    # The bystanders get the same commands as without the cluster.
    alone = filt(bystanders, u_hat[6:])
    assert np.array_equal(out.u[6:], alone.u)


def test_centralized_infeasible_flies_gamma():
    rng = np.random.default_rng(5)
    states = overlapping_cluster(rng, 6)
    out = make_filter("centralized")(states, random_commands(rng, 6))
    assert np.all(np.isin(out.status, [FALLBACK, INFEASIBLE]))
    assert np.array_equal(out.u, out.gamma)
    assert not np.any(out.row_active)
    counts = out.counts()
    assert sum(counts.values()) == 6 and counts["fallback"] + counts["infeasible"] == 6


# --------------------------------------------------------------------------------------------
# 9. Validation
# --------------------------------------------------------------------------------------------

STATES3 = np.array([[0.0, 0.0, 0.0, 0.0], [100.0, 0.0, 1.0, 0.0], [0.0, 100.0, 2.0, 0.0]])
U3 = np.full((3, 3), 20.0)


@pytest.mark.parametrize(
    "states, u_hat, name",
    [
        (STATES3[:, :3], U3, "states"),
        (STATES3, U3[:, :2], "u_hat"),
        (STATES3, U3[:2], "u_hat"),
        (STATES3[None], U3[None], "states"),
        (STATES3[0], U3[0], "states"),
        (np.where(np.eye(3, 4, dtype=bool), np.nan, STATES3), U3, "states"),
        (STATES3, np.where(np.eye(3, dtype=bool), np.nan, U3), "u_hat"),
        (STATES3, np.where(np.eye(3, dtype=bool), np.inf, U3), "u_hat"),
    ],
)
@pytest.mark.parametrize("mode", ["decentralized", "centralized"])
def test_bad_inputs_raise_naming_the_argument(states, u_hat, name, mode):
    with pytest.raises(ValueError, match=name):
        make_filter(mode)(states, u_hat)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"mode": "central"}, "mode"),
        ({"mode": None}, "mode"),
        ({"alpha": lambda h: 0.1 * h**3}, "alpha"),
        ({"alpha": 0.1}, "alpha"),
        ({"barrier": "turn"}, "barrier"),
        ({"sensing_range": 349.0}, "sensing_range"),
        ({"sensing_range": -1.0}, "sensing_range"),
        ({"sensing_range": float("nan")}, "sensing_range"),
    ],
)
def test_bad_parameters_raise_naming_the_argument(kwargs, name):
    with pytest.raises(ParameterError, match=name) as info:
        make_filter(**kwargs)
    assert isinstance(info.value, ValueError)


def test_limits_must_be_fixed_wing_limits():
    with pytest.raises(ValueError, match="limits"):
        sw.SafetyFilter(SAFE, alpha=ALPHA, limits=(15.0, 25.0))


def test_sensing_range_above_the_barrier_range_is_allowed():
    filt = make_filter(sensing_range=400.0)
    states = np.array([[0.0, 0.0, 0.0, 0.0], [380.0, 0.0, 0.0, 0.0]])
    out = filt(states, np.full((2, 3), 20.0))
    assert len(out.pairs) == 1 and out.h[0] == pytest.approx(SAFE.plateau)
    assert np.all(out.status == UNCONSTRAINED)


@pytest.mark.parametrize("mode", ["decentralized", "centralized"])
def test_turn_barrier_without_shared_manoeuvre_raises(mode):
    barrier = sw.SensorCompatible(sw.TurnBarrier(LIMITS, sigma=0.5), sensing_range=RANGE)
    filt = make_filter(mode, barrier=barrier)
    with pytest.raises(ParameterError, match="evading manoeuvre"):
        filt(STATES3, U3)
    # Two aircraft: each has one pair, so each has one manoeuvre; that is allowed.
    assert filt(STATES3[:2], U3[:2]).status.shape == (2,)


@pytest.mark.parametrize("mode", ["decentralized", "centralized"])
def test_straight_barrier_with_fleet_speeds_works(mode):
    count = 5
    barrier = sw.StraightBarrier(5.0, fleet_speeds=sw.StraightBarrier.speed_schedule(16.0, count))
    rng = np.random.default_rng(2)
    states = separated_fleet(rng, count, side=200.0, barrier=barrier, sensing_range=1000.0)
    u_hat = random_commands(rng, count)
    out = make_filter(mode, barrier=barrier, sensing_range=1000.0)(states, u_hat)
    assert len(out.pairs) == count * (count - 1) // 2
    np.testing.assert_allclose(out.gamma[:, 0], 16.0 * (1.0 + 0.01 * np.arange(count)))
    np.testing.assert_array_equal(out.gamma[:, 1:], 0.0)
    assert np.all(in_box(out.u))
    assert not np.any(np.isin(out.status, [FALLBACK, INFEASIBLE]))


def test_straight_barrier_with_fixed_speeds_refuses_a_fleet():
    barrier = sw.StraightBarrier(5.0, 16.0, 16.16)
    filt = make_filter(barrier=barrier, sensing_range=1000.0)
    with pytest.raises(ParameterError, match="fleet_speeds"):
        filt(STATES3, U3)
    assert filt(STATES3[:2], U3[:2]).status.shape == (2,)  # one pair is what it describes


@pytest.mark.parametrize(
    "barrier, kwargs",
    [
        (TURN, {"sensing_range": math.inf}),
        (TURN, {}),
        (sw.StraightBarrier(5.0, fleet_speeds=sw.StraightBarrier.speed_schedule(16.0, 3)), {}),
    ],
    ids=["turn-inf", "turn-default", "straight-fleet-default"],
)
def test_unlimited_sensing_range_is_accepted(barrier, kwargs):
    filt = make_filter(barrier=barrier, **kwargs)
    assert filt.sensing_range == math.inf
    far = STATES3 * 1e4
    assert len(filt(far, U3).pairs) == 3


def test_manoeuvre_that_differs_between_pairs_of_the_lower_id_raises():
    def maneuver(x1, x2):
        # Vehicle 1 turns away from vehicle 2 (state feedback); vehicle 2 flies straight.
        side = np.where(x2[..., 1] >= x1[..., 1], 1.0, -1.0)
        u1 = np.stack([np.full(side.shape, 16.0), -0.2 * side, np.zeros(side.shape)], axis=-1)
        u2 = np.broadcast_to(np.array([16.0, 0.0, 0.0]), u1.shape).copy()
        return u1, u2

    barrier = sw.ManeuverBarrier(
        rho=lambda a, b: rho_distance(a, b, 5.0),
        maneuver=maneuver,
        horizon=10.0,
        samples=50,
        refine_iterations=5,
    )
    filt = make_filter(barrier=barrier, sensing_range=200.0)
    # Aircraft 0 senses 1 (above) and 2 (below); 1 and 2 are 300 m apart and do not sense
    # each other. Aircraft 0's manoeuvre is omega = -0.2 in pair (0, 1), +0.2 in pair (0, 2).
    states = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 150.0, 0.0, 0.0], [0.0, -150.0, 0.0, 0.0]])
    with pytest.raises(ParameterError, match="evading manoeuvre"):
        filt(states, U3)


# --------------------------------------------------------------------------------------------
# 10. Sensing
# --------------------------------------------------------------------------------------------


def brute_force_pairs(states, sensing_range):
    position = states[:, [0, 1, 3]]
    count = len(states)
    return np.array(
        [
            (i, j)
            for i in range(count)
            for j in range(i + 1, count)
            if math.dist(position[i], position[j]) <= sensing_range
        ],
        dtype=np.int64,
    ).reshape(-1, 2)


@PROPERTY
@given(seed=SEEDS, count=st.integers(0, 60), sensing_range=st.sampled_from([5.0, 100.0, 350.0, 2000.0]))
def test_sensed_pairs_match_brute_force(seed, count, sensing_range):
    rng = np.random.default_rng(seed)
    states = random_fleet(rng, count, side=1000.0, altitude=rng.choice([0.0, 300.0]))
    pairs = sensed_pairs(states, sensing_range)
    assert pairs.dtype == np.int64 and pairs.shape[1:] == (2,)
    np.testing.assert_array_equal(pairs, brute_force_pairs(states, sensing_range))
    if len(pairs):
        assert np.all(pairs[:, 0] < pairs[:, 1])
        assert np.array_equal(np.lexsort((pairs[:, 1], pairs[:, 0])), np.arange(len(pairs)))


@pytest.mark.parametrize("count", [0, 1, 2, 7])
def test_unlimited_range_senses_every_pair(count):
    states = random_fleet(np.random.default_rng(count), count, side=1e6)
    pairs = sensed_pairs(states, math.inf)
    expected = np.array([(i, j) for i in range(count) for j in range(i + 1, count)], dtype=np.int64)
    expected = expected.reshape(-1, 2)
    assert pairs.dtype == np.int64
    np.testing.assert_array_equal(pairs, expected)


def test_sensing_uses_three_dimensional_distance_and_includes_the_boundary():
    states = np.array([[0.0, 0.0, 0.0, 0.0], [350.0, 0.0, 1.0, 0.0], [0.0, 0.0, 2.0, 350.0], [300.0, 0.0, 0.0, 200.0]])
    # 0-1 and 0-2 exactly at R; 0-3 at 360.6 m (within R in the plane, not in 3-D).
    # 1-3 at 206.2 m, 2-3 at 335.4 m, 1-2 at 495.0 m.
    np.testing.assert_array_equal(sensed_pairs(states, 350.0), [[0, 1], [0, 2], [1, 3], [2, 3]])


def test_nearest_distance_and_close_pairs_match_brute_force():
    from safewing.sensing import nearest_distance

    rng = np.random.default_rng(5)
    for count in (1, 2, 3, 40):
        states = random_fleet(rng, count, side=60.0)
        distance, close = nearest_distance(states, closer_than=10.0)
        p = states[:, [0, 1, 3]]
        gaps = np.linalg.norm(p[:, None] - p[None], axis=-1)
        first, second = np.triu_indices(count, 1)
        if count < 2:
            assert distance == math.inf and close.shape == (0, 2)
            continue
        assert distance == pytest.approx(gaps[first, second].min(), abs=1e-12)
        expected = {(int(i), int(j)) for i, j in zip(first, second, strict=True) if gaps[i, j] < 10.0}
        assert set(map(tuple, close.tolist())) == expected


# --------------------------------------------------------------------------------------------
# 10. Limits come from the barrier; the box holds on every status
# --------------------------------------------------------------------------------------------

OTHER_LIMITS = sw.FixedWingLimits(v_min=14.0, v_max=25.0, omega_max=math.radians(13.0), zeta_max=3.9)


@pytest.mark.parametrize("barrier", [TURN, SAFE], ids=["turn", "sensor-compatible"])
def test_limits_default_to_the_barriers(barrier):
    filt = sw.SafetyFilter(barrier, ALPHA)
    assert filt.limits == LIMITS
    states = np.array([[-25.0, 0.0, 0.0, 0.0], [25.0, 0.0, math.pi, 0.0]])
    u_hat = np.array([[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]])
    np.testing.assert_array_equal(filt(states, u_hat).u, make_filter(barrier=barrier)(states, u_hat).u)


@pytest.mark.parametrize(
    "barrier, limits, message",
    [
        (
            SAFE,
            OTHER_LIMITS,
            f"limits: expected the limits the barrier was built for, {LIMITS!r}, got {OTHER_LIMITS!r}",
        ),
        (
            TURN,
            OTHER_LIMITS,
            f"limits: expected the limits the barrier was built for, {LIMITS!r}, got {OTHER_LIMITS!r}",
        ),
        (
            sw.StraightBarrier(5.0, fleet_speeds=sw.StraightBarrier.speed_schedule(16.0, 3)),
            None,
            "limits: expected FixedWingLimits (StraightBarrier does not carry its limits), got None",
        ),
        (
            sw.StraightBarrier(5.0, fleet_speeds=sw.StraightBarrier.speed_schedule(10.0, 2)),
            LIMITS,
            "barrier: expected straight-manoeuvre speeds in [v_min, v_max] = [15.0, 25.0] m/s, got [10.0, 10.1]",
        ),
        (
            sw.StraightBarrier(5.0, 16.0, 30.0),
            LIMITS,
            "barrier: expected straight-manoeuvre speeds in [v_min, v_max] = [15.0, 25.0] m/s, got 30.0",
        ),
        (
            sw.StraightBarrier(5.0, 16.0, 17.0, zeta1=5.0),
            LIMITS,
            "barrier: expected straight-manoeuvre climb rates within +-zeta_max = 3.9 m/s, got 5.0",
        ),
        (SAFE, (15.0, 25.0), "limits: expected FixedWingLimits, got tuple"),
    ],
    ids=["sensor-compatible", "turn", "straight-without-limits", "slow-fleet", "fast-v2", "climb", "tuple"],
)
def test_inconsistent_limits_are_refused_in_one_line(barrier, limits, message):
    with pytest.raises(ParameterError) as info:
        sw.SafetyFilter(barrier, ALPHA, limits)
    assert str(info.value) == message


@pytest.mark.parametrize("mode", ["decentralized", "centralized"])
def test_fallback_outside_the_box_is_clipped_and_judged_by_the_command_flown(mode):
    # sigma = 0.5: aircraft 0's evading speed is 0.5 v = 8 m/s, below v_min = 15 m/s. Two
    # overlapping aircraft (h < 0) make many QPs infeasible: the fallback must still be in the box.
    barrier = sw.SensorCompatible(sw.TurnBarrier(LIMITS, sigma=0.5), sensing_range=RANGE)
    filt = make_filter(mode, barrier=barrier)
    outside = 0
    for seed in range(80):
        rng = np.random.default_rng(seed)
        states = overlapping_cluster(rng, 2)
        out = filt(states, random_commands(rng, 2, spread="wide"))
        assert np.all(in_box(out.u)), (seed, out.u)
        failed = np.isin(out.status, [FALLBACK, INFEASIBLE])
        np.testing.assert_array_equal(out.u[failed], np.clip(out.gamma[failed], LO, HI))
        outside += int(np.count_nonzero(failed & ~in_box(out.gamma)))
        if mode == "decentralized":
            violated = np.zeros(2, dtype=bool)
            np.logical_or.at(violated, out.rows.owner, row_margins(out.rows, out.u) < -1e-7)
        else:
            violated = np.zeros(2, dtype=bool)
            violated[out.pairs[pair_margins(out.terms, out.u) < -1e-7].ravel()] = True
        np.testing.assert_array_equal(out.status[failed] == INFEASIBLE, violated[failed])
    assert outside > 10  # the case this test is about did occur


def test_a_filter_call_refuses_what_it_cannot_fly():
    # Round 3: an observation dict and positions 1e300 apart were tracebacks deep inside.
    limits = sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)
    filt = sw.SafetyFilter(sw.TurnBarrier(limits), alpha=sw.Cubic(0.1), limits=limits)
    states = np.array([[0.0, 0.0, 0.0, 0.0], [60.0, 0.0, math.pi, 0.0]])
    u_hat = np.full((2, 3), 20.0)
    with pytest.raises(ParameterError, match="observations: expected safewing.sensing.Observations"):
        filt(states, u_hat, observations={"observer": [0]})
    far = states.copy()
    far[1, 0] = 1e300
    with pytest.raises(ParameterError, match="states: expected positions and headings within"):
        filt(far, u_hat)
