"""Tests of the small-QP solver seam, safewing.filters.qp.

Oracles: clarabel one aircraft at a time (``solve_reference``), the KKT conditions
(``check_kkt``), and problems whose answer is known in closed form (no rows: the clip of
``u_hat``; rows built around a point ``p`` with ``u_hat = p - sum lambda_j n_j``: the answer is
``p``; a feasible set that is a single point).
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from safewing.errors import ParameterError, SafewingError
from safewing.filters import qp
from safewing.filters.qp import (
    INFEASIBLE,
    MAXITER,
    OPTIMAL,
    STATUS_NAMES,
    UNCONSTRAINED,
    QPBatchSolution,
    SolverError,
    solve_batch,
)
from safewing.filters.qp_reference import check_kkt, solve_reference

# The experiment's limits: v in [15, 25] m/s, |omega| <= 13 deg/s, |zeta| <= 3.9 m/s.
LO = np.array([15.0, -np.deg2rad(13.0), -3.9])
HI = np.array([25.0, np.deg2rad(13.0), 3.9])
UNIT_LO = np.array([-1.0, -2.0, -0.5])
UNIT_HI = np.array([1.0, 0.5, 2.0])

KKT_TOL = 1e-9


def pack(rows_per_aircraft):
    """CSR-pack a list of (A_i, b_i) into A, b, row_start."""
    counts = [len(b_i) for _, b_i in rows_per_aircraft]
    row_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    if row_start[-1]:
        A = np.vstack([np.reshape(A_i, (-1, 3)) for A_i, _ in rows_per_aircraft])
        b = np.concatenate([b_i for _, b_i in rows_per_aircraft])
    else:
        A, b = np.zeros((0, 3)), np.zeros(0)
    return A.astype(float), b.astype(float), row_start


def random_feasible_batch(rng, n_aircraft, lo, hi, max_rows, *, row_scales=(1.0,), min_slack=0.0):
    """Random rows that all hold at a random interior point x0 of the box.

    Slacks at x0 are ``min_slack + |N(0, 1)| * scale`` times the row norm, with some rows tight
    at x0 when ``min_slack`` is 0 and the random scale is 0.
    """
    counts = rng.integers(0, max_rows + 1, n_aircraft)
    row_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    n_rows = int(row_start[-1])
    owner = np.repeat(np.arange(n_aircraft), counts)
    width = hi - lo
    x0 = lo + width * rng.uniform(0.05, 0.95, size=(n_aircraft, 3))
    A = rng.normal(size=(n_rows, 3)) * rng.choice(row_scales, size=(n_rows, 1))
    slack = min_slack + np.abs(rng.normal(size=n_rows)) * rng.choice([0.05, 0.3, 1.0], size=n_rows)
    b = np.einsum("rk,rk->r", A, x0[owner]) - slack * np.linalg.norm(A, axis=1) * width.mean()
    u_hat = x0 + rng.normal(size=(n_aircraft, 3)) * width * rng.choice([0.1, 1.0, 3.0], size=(n_aircraft, 1))
    return u_hat, A, b, row_start


def assert_in_box(u, lo, hi, atol=1e-12):
    assert np.all(u >= lo - atol), np.min(u - lo)
    assert np.all(u <= hi + atol), np.max(u - hi)


def assert_matches_reference(problem, lo, hi, *, atol=1e-6, kkt_tol=KKT_TOL):
    """solve_batch agrees with clarabel on status and u, and its KKT residual is small.

    u must agree to ``atol`` (relative to the size of u_hat) or, where clarabel is less
    accurate, to twice clarabel's own KKT residual: the QP is strongly convex, so two points
    that both nearly satisfy KKT are close. clarabel's residual reaches a few 1e-5 near box
    faces and degenerate vertices; solve_batch's must stay below ``kkt_tol``.
    """
    u_hat, A, b, row_start = problem
    sol = solve_batch(u_hat, lo, hi, A, b, row_start)
    ref = solve_reference(u_hat, lo, hi, A, b, row_start)
    np.testing.assert_array_equal(sol.status, ref.status)
    feasible = sol.status <= OPTIMAL
    scale = 1.0 + np.abs(u_hat[feasible]).max(initial=0.0)
    ref_residual = check_kkt(u_hat, lo, hi, A, b, row_start, ref)[feasible]
    assert np.all(ref_residual <= 1e-4), ref_residual.max()  # the oracle itself is sound
    difference = np.abs(sol.u[feasible] - ref.u[feasible]).max(axis=1, initial=0.0)
    allowed = atol * scale + 2.0 * ref_residual
    assert np.all(difference <= allowed), (difference - allowed).max()
    residual = check_kkt(u_hat, lo, hi, A, b, row_start, sol)
    assert np.all(residual[feasible] <= kkt_tol * scale), residual[feasible].max()
    assert_in_box(sol.u, lo, hi)
    return sol, ref


# --------------------------------------------------------------------------------------------
# Random problems against clarabel
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_random_generic_problems_match_clarabel(seed):
    rng = np.random.default_rng(seed)
    problem = random_feasible_batch(rng, 600, UNIT_LO, UNIT_HI, 12, row_scales=(0.01, 1.0, 100.0), min_slack=1e-3)
    sol, _ = assert_matches_reference(problem, UNIT_LO, UNIT_HI)
    # the family really exercises the solver: most aircraft end constrained, some with 3 active
    assert np.mean(sol.status == OPTIMAL) > 0.75
    n_active = np.add.reduceat(sol.active.astype(int), problem[3][:-1]) * (np.diff(problem[3]) > 0)
    assert np.any(n_active + np.count_nonzero(sol.box_active, axis=1) == 3)


@pytest.mark.parametrize("seed", range(3))
def test_random_problems_with_rows_tight_at_a_point(seed):
    """Rows through a common point (slack 0) give degenerate vertices; compare loosely to clarabel."""
    rng = np.random.default_rng(100 + seed)
    problem = random_feasible_batch(rng, 500, UNIT_LO, UNIT_HI, 10, row_scales=(0.01, 1.0, 100.0))
    assert_matches_reference(problem, UNIT_LO, UNIT_HI)


def barrier_like_batch(rng, n_aircraft, max_rows):
    """Rows shaped like barrier rows L_g h: a_v ~ 1, a_omega ~ 100, a_zeta ~ 1.

    ``b`` keeps the evading input gamma = [v_min + 0.1 (v_max - v_min), 0.9 omega_max, 0]
    feasible, as the decentralised split of the pair condition does.
    """
    gamma = np.array([LO[0] + 0.1 * (HI[0] - LO[0]), 0.9 * HI[1], 0.0])
    counts = rng.integers(0, max_rows + 1, n_aircraft)
    n_rows = counts.sum()
    A = rng.normal(size=(n_rows, 3)) * np.array([1.0, 100.0, 1.0])
    b = A @ gamma - np.abs(rng.normal(size=n_rows)) * rng.choice([0.0, 0.1, 1.0, 10.0], size=n_rows)
    u_hat = np.column_stack(
        [
            rng.uniform(10.0, 30.0, n_aircraft),
            rng.normal(0.0, 0.3, n_aircraft),
            rng.normal(0.0, 3.0, n_aircraft),
        ]
    )
    row_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return u_hat, A, b, row_start


@pytest.mark.parametrize("seed", range(3))
def test_barrier_shaped_rows_match_clarabel(seed):
    rng = np.random.default_rng(200 + seed)
    problem = barrier_like_batch(rng, 700, 8)
    sol, _ = assert_matches_reference(problem, LO, HI)
    assert np.all(sol.status <= OPTIMAL)  # gamma is feasible for every aircraft


@st.composite
def feasible_problems(draw, interior):
    """One aircraft: up to 12 rows that hold at a point x0 of the box, any u_hat.

    ``interior``: x0 well inside the box and every row with positive slack at x0, so the
    feasible set has an interior (clarabel, an interior-point method, needs one). Otherwise x0
    may sit on a face or a corner with rows tight there: feasible sets without interior.
    """
    k = draw(st.integers(0, 12))
    # entries 0 or of magnitude >= 1e-4: rows whose tiny entries meet a box face exactly on an
    # edge have condition numbers beyond what tol = 1e-9 can resolve (status MAXITER)
    magnitude = st.one_of(st.just(0.0), st.floats(1e-4, 1.0))
    unit = st.tuples(magnitude, st.sampled_from([-1.0, 1.0])).map(lambda pair: pair[0] * pair[1])
    if interior:
        fraction = st.floats(0.05, 0.95)
    else:
        fraction = st.one_of(st.sampled_from([0.0, 1.0]), st.floats(0.0, 1.0))
    x0 = UNIT_LO + (UNIT_HI - UNIT_LO) * np.array(draw(st.lists(fraction, min_size=3, max_size=3)))
    A = np.array(draw(st.lists(st.lists(unit, min_size=3, max_size=3), min_size=k, max_size=k))).reshape(k, 3)
    A *= np.array(draw(st.lists(st.sampled_from([1e-2, 1.0, 1e2]), min_size=k, max_size=k))).reshape(k, 1)
    slacks = [1e-3, 0.1, 1.0] if interior else [0.0, 0.0, 1e-3, 0.1, 1.0]
    slack = np.array(draw(st.lists(st.sampled_from(slacks), min_size=k, max_size=k)), dtype=float)
    b = A @ x0 - slack
    u_hat = np.array(draw(st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3)))
    return u_hat[None, :], A, b, np.array([0, k])


def check_solution_properties(problem):
    """Feasible status, inside the box, KKT, and invariance under a permutation of the rows."""
    u_hat, A, b, row_start = problem
    sol = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    assert sol.status[0] in (UNCONSTRAINED, OPTIMAL)
    assert_in_box(sol.u, UNIT_LO, UNIT_HI)
    assert check_kkt(u_hat, UNIT_LO, UNIT_HI, A, b, row_start, sol)[0] <= KKT_TOL * (1 + np.abs(u_hat).max())
    order = np.random.default_rng(0).permutation(len(b))
    permuted = solve_batch(u_hat, UNIT_LO, UNIT_HI, A[order], b[order], row_start)
    assert permuted.status[0] in (UNCONSTRAINED, OPTIMAL)
    np.testing.assert_allclose(permuted.u, sol.u, rtol=0, atol=1e-8)
    return sol


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(feasible_problems(interior=True))
def test_hypothesis_feasible_problems_match_clarabel(problem):
    sol = check_solution_properties(problem)
    ref = solve_reference(*problem[:1], UNIT_LO, UNIT_HI, *problem[1:])
    assert ref.status[0] in (UNCONSTRAINED, OPTIMAL)
    allowed = 1e-6 + 2.0 * check_kkt(problem[0], UNIT_LO, UNIT_HI, *problem[1:], ref)[0]
    np.testing.assert_allclose(sol.u, ref.u, rtol=0, atol=allowed)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(feasible_problems(interior=False))
def test_hypothesis_degenerate_feasible_problems(problem):
    """Faces, corners, rows tight at x0: checked by KKT (clarabel is unreliable without interior)."""
    check_solution_properties(problem)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
    st.lists(st.floats(0.0, 5.0), min_size=1, max_size=6),
    st.integers(0, 2**32 - 1),
)
def test_hypothesis_u_hat_already_safe_is_returned_bit_for_bit(point, margins, seed):
    """Rows that u_hat satisfies (with any margin >= 0) leave u_hat untouched."""
    rng = np.random.default_rng(seed)
    u_hat = np.clip(np.array(point), UNIT_LO, UNIT_HI)[None, :]
    A = rng.normal(size=(len(margins), 3))
    b = A @ u_hat[0] - np.array(margins)
    sol = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, np.array([0, len(b)]))
    assert sol.status[0] == UNCONSTRAINED
    assert sol.u.tobytes() == u_hat.tobytes()
    assert sol.iterations[0] == 0
    assert not sol.active.any() and not sol.multipliers.any() and not sol.box_active.any()


# --------------------------------------------------------------------------------------------
# Closed-form answers and degenerate families
# --------------------------------------------------------------------------------------------


def test_no_rows_gives_the_clip_of_u_hat_exactly():
    rng = np.random.default_rng(7)
    u_hat = rng.normal(size=(500, 3)) * 2.0
    row_start = np.zeros(501, dtype=np.int64)
    sol = solve_batch(u_hat, UNIT_LO, UNIT_HI, np.zeros((0, 3)), np.zeros(0), row_start)
    expected = np.clip(u_hat, UNIT_LO, UNIT_HI)
    assert sol.u.tobytes() == expected.tobytes()
    inside = np.all((u_hat >= UNIT_LO) & (u_hat <= UNIT_HI), axis=1)
    assert inside.any() and not inside.all()
    np.testing.assert_array_equal(sol.status, np.where(inside, UNCONSTRAINED, OPTIMAL))
    np.testing.assert_array_equal(sol.box_active, np.where(u_hat < UNIT_LO, -1, np.where(u_hat > UNIT_HI, 1, 0)))


def test_unconstrained_case_is_bit_for_bit_in_a_batch():
    rng = np.random.default_rng(8)
    u_hat, A, b, row_start = barrier_like_batch(rng, 300, 6)
    u_hat = np.clip(u_hat, LO, HI)
    owner = np.repeat(np.arange(300), np.diff(row_start))
    # make every row hold at u_hat for the even aircraft
    even = owner % 2 == 0
    b[even] = np.minimum(b[even], np.einsum("rk,rk->r", A[even], u_hat[owner[even]]))
    sol = solve_batch(u_hat, LO, HI, A, b, row_start)
    assert np.all(sol.status[::2] == UNCONSTRAINED)
    assert sol.u[::2].tobytes() == u_hat[::2].tobytes()
    assert np.all(sol.iterations[::2] == 0)
    assert not sol.active[even].any()
    # and the reference agrees on which aircraft are unconstrained
    ref = solve_reference(u_hat, LO, HI, A, b, row_start)
    np.testing.assert_array_equal(sol.status, ref.status)
    assert np.any(sol.status[1::2] == OPTIMAL)


def apex_problems(rng, n_aircraft, n_rows, point_in_box, lo, hi, *, zero_fraction=0.3):
    """Rows n_j . u >= n_j . p all through p, u_hat = p - sum_j lambda_j n_j with lambda >= 0.

    KKT holds at p with multipliers lambda (plus none on the box when p is interior), so p is
    the answer. Many rows (more than 3) are active at p; some with lambda_j = 0.
    """
    rows, u_hats, points = [], [], []
    for _ in range(n_aircraft):
        p = point_in_box(rng)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        # normals within a cone around d, so the feasible cone at p has an interior
        normals = d + 0.6 * rng.normal(size=(n_rows, 3))
        lam = rng.exponential(size=n_rows) * (rng.uniform(size=n_rows) > zero_fraction)
        scale = rng.choice([0.01, 1.0, 100.0], size=(n_rows, 1))
        A = normals * scale
        b = A @ p
        u_hats.append(p - (lam[:, None] * normals).sum(axis=0))
        rows.append((A, b))
        points.append(p)
    A, b, row_start = pack(rows)
    return np.array(u_hats), A, b, row_start, np.array(points)


def test_many_rows_active_at_an_interior_point():
    rng = np.random.default_rng(9)
    interior = lambda g: UNIT_LO + (UNIT_HI - UNIT_LO) * g.uniform(0.3, 0.7, 3)  # noqa: E731
    for n_rows in (1, 2, 3, 4, 7, 15):
        u_hat, A, b, row_start, p = apex_problems(rng, 200, n_rows, interior, UNIT_LO, UNIT_HI)
        sol = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
        pulled = np.abs(u_hat - p).max(axis=1) > 0
        assert np.all(sol.status[pulled] == OPTIMAL)
        np.testing.assert_allclose(sol.u, p, rtol=0, atol=1e-9)
        assert check_kkt(u_hat, UNIT_LO, UNIT_HI, A, b, row_start, sol).max() <= 1e-9
        assert not sol.box_active.any()


def test_rows_through_a_box_corner():
    """Rows through the corner hi, u_hat pulled beyond it: the corner is the answer."""
    rng = np.random.default_rng(10)
    lo, hi = np.array([0.0, -1.0, -2.0]), np.array([1.0, 2.0, 0.0])
    rows, u_hats = [], []
    for _ in range(300):
        k = rng.integers(1, 7)
        # integer rows and corner, so A . corner == b exactly
        A = rng.integers(-3, 4, size=(k, 3)).astype(float)
        A[np.all(A == 0, axis=1)] = [1.0, 1.0, 1.0]
        b = A @ hi
        u_hats.append(hi + rng.uniform(0.1, 2.0, 3))  # beyond the corner in every coordinate
        rows.append((A, b))
    A, b, row_start = pack(rows)
    u_hat = np.array(u_hats)
    sol = solve_batch(u_hat, lo, hi, A, b, row_start)
    ref = solve_reference(u_hat, lo, hi, A, b, row_start)
    np.testing.assert_array_equal(sol.status, ref.status)
    # where the corner is the answer (KKT at the corner with only box multipliers when every
    # row holds there and u_hat is beyond hi) every solver must return it
    np.testing.assert_allclose(sol.u, np.broadcast_to(hi, u_hat.shape), rtol=0, atol=1e-14)
    np.testing.assert_allclose(ref.u, sol.u, atol=1e-6)
    assert check_kkt(u_hat, lo, hi, A, b, row_start, sol).max() <= 1e-12


def test_rows_touching_the_box_at_a_corner_only():
    """Feasible set = {corner}: (1,1,1) . u >= 3 on the unit cube leaves only (1, 1, 1)."""
    lo, hi = np.zeros(3), np.ones(3)
    rng = np.random.default_rng(11)
    u_hat = rng.normal(size=(50, 3)) * 3.0
    rows = []
    for i in range(50):
        scale = 10.0 ** rng.integers(-2, 3)
        copies = 1 + i % 3  # also duplicated
        rows.append((np.tile([1.0, 1.0, 1.0], (copies, 1)) * scale, np.full(copies, 3.0 * scale)))
    A, b, row_start = pack(rows)
    sol = solve_batch(u_hat, lo, hi, A, b, row_start)
    assert np.all(sol.status == OPTIMAL)
    np.testing.assert_allclose(sol.u, 1.0, rtol=0, atol=1e-12)
    assert check_kkt(u_hat, lo, hi, A, b, row_start, sol).max() <= 1e-9
    ref = solve_reference(u_hat, lo, hi, A, b, row_start)
    solved = ref.status == OPTIMAL
    assert solved.sum() >= 40  # clarabel can struggle on a feasible set without interior
    np.testing.assert_allclose(ref.u[solved], 1.0, atol=1e-5)


def test_six_rows_pinning_an_interior_point():
    """u_k >= p_k and -u_k >= -p_k for every k, duplicated: the answer is p whatever u_hat."""
    rng = np.random.default_rng(12)
    eye = np.eye(3)
    rows, points = [], []
    for _ in range(100):
        p = UNIT_LO + (UNIT_HI - UNIT_LO) * rng.uniform(0.1, 0.9, 3)
        A = np.vstack([eye, -eye, 2.0 * eye])
        rows.append((A, A @ p))
        points.append(p)
    A, b, row_start = pack(rows)
    u_hat = rng.normal(size=(100, 3)) * 3.0
    sol = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    assert np.all(sol.status == OPTIMAL)
    np.testing.assert_allclose(sol.u, np.array(points), rtol=0, atol=1e-12)
    assert check_kkt(u_hat, UNIT_LO, UNIT_HI, A, b, row_start, sol).max() <= 1e-9


def test_ill_conditioned_rows_meeting_the_box_on_an_edge():
    """Rows a tiny angle from a box face whose feasible set is an edge or a single point.

    Found by hypothesis: round-off in the nearly singular working set leaves the last row
    violated by ~2 tol at a dead end. Both problems are feasible; the answer must be optimal
    (the feasible set is {u1 = -2, u2 = 2} in the first, the point (1, 0.1875, 2) in the second).
    """
    u_hat = np.array([[0.0, 1.5, 1.0], [0.0, 0.0, 0.0]])
    A = np.array([[0.0, -0.01, 1e-9], [0.0, -0.01, 0.0], [1e-9, 0.0, 0.005], [-0.01, 0.005, 0.0]])
    b = np.array([0.020000002, -0.001875, 0.010000001, -0.0090625])
    row_start = np.array([0, 1, 4])
    sol = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    np.testing.assert_array_equal(sol.status, [OPTIMAL, OPTIMAL])
    np.testing.assert_allclose(sol.u, [[0.0, -2.0, 2.0], [1.0, 0.1875, 2.0]], rtol=0, atol=1e-8)
    assert check_kkt(u_hat, UNIT_LO, UNIT_HI, A, b, row_start, sol).max() <= 1e-8
    ref = solve_reference(u_hat[1:], UNIT_LO, UNIT_HI, A[1:], b[1:], row_start[1:] - 1)
    np.testing.assert_allclose(ref.u[0], sol.u[1], atol=1e-6)


def test_hopelessly_ill_conditioned_row_is_never_a_wrong_optimum():
    """0.01 u0 + 2e-5 u1 + 1e-14 u2 >= b holds only at the corner (1, 0.5, 2): condition ~1e12.

    tol = 1e-9 cannot resolve it; the solver may say MAXITER (numerical breakdown) but must not
    call it infeasible or return a wrong optimum.
    """
    u_hat = np.zeros((1, 3))
    A = np.array([[0.01, 1.953125e-05, 1e-14]])
    b = np.array([0.01000976562502])
    sol = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, np.array([0, 1]))
    assert sol.status[0] in (OPTIMAL, MAXITER)
    if sol.status[0] == OPTIMAL:
        np.testing.assert_allclose(sol.u[0], [1.0, 0.5, 2.0], atol=1e-6)
    assert_in_box(sol.u, UNIT_LO, UNIT_HI)


@pytest.mark.parametrize("scale", [1.0, 2.0, 1e-3, 1e3])
def test_duplicated_rows_change_nothing(scale):
    rng = np.random.default_rng(13)
    u_hat, A, b, row_start = random_feasible_batch(rng, 300, UNIT_LO, UNIT_HI, 6, min_slack=1e-3)
    base = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    # every row followed by a (scaled) copy of itself
    A2 = np.repeat(A, 2, axis=0)
    b2 = np.repeat(b, 2)
    A2[1::2] *= scale
    b2[1::2] *= scale
    dup = solve_batch(u_hat, UNIT_LO, UNIT_HI, A2, b2, 2 * row_start)
    np.testing.assert_array_equal(dup.status, base.status)
    np.testing.assert_allclose(dup.u, base.u, rtol=0, atol=1e-12)
    # the pull of each pair of copies equals the pull of the single row
    pull = dup.multipliers[0::2] + scale * dup.multipliers[1::2]
    np.testing.assert_allclose(pull, base.multipliers, rtol=1e-9, atol=1e-12)
    assert check_kkt(u_hat, UNIT_LO, UNIT_HI, A2, b2, 2 * row_start, dup).max() <= 1e-9
    # at most one copy of each pair is in the active set
    assert not np.any(dup.active[0::2] & dup.active[1::2])


def test_parallel_rows_only_the_tightest_counts():
    rng = np.random.default_rng(14)
    n = 300
    normals = rng.normal(size=(n, 3))
    offsets = rng.normal(size=(n, 4)) * 0.5  # four parallel rows per aircraft
    A = np.repeat(normals, 4, axis=0) * rng.choice([0.1, 1.0, 10.0], size=(4 * n, 1))
    b = offsets.ravel() * np.linalg.norm(A, axis=1)
    row_start = 4 * np.arange(n + 1)
    u_hat = rng.normal(size=(n, 3)) * 2.0
    sol = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    # tightest row only
    tight = np.argmax(offsets, axis=1)
    keep = 4 * np.arange(n) + tight
    single = solve_batch(u_hat, UNIT_LO, UNIT_HI, A[keep], b[keep], np.arange(n + 1))
    np.testing.assert_array_equal(sol.status, single.status)
    ok = sol.status <= OPTIMAL
    assert ok.sum() > n // 2
    np.testing.assert_allclose(sol.u[ok], single.u[ok], rtol=0, atol=1e-12)
    ref = solve_reference(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    np.testing.assert_array_equal(sol.status, ref.status)
    np.testing.assert_allclose(sol.u[ok], ref.u[ok], atol=1e-6)


@pytest.mark.parametrize("angle", [1e-2, 1e-4, 1e-6, 1e-8])
def test_nearly_parallel_rows(angle):
    """Two rows a small angle apart, both pulling: compare with clarabel and KKT."""
    rng = np.random.default_rng(15)
    n = 200
    rows = []
    for _ in range(n):
        n1 = rng.normal(size=3)
        n1 /= np.linalg.norm(n1)
        t = rng.normal(size=3)
        t -= (t @ n1) * n1
        t /= np.linalg.norm(t)
        n2 = np.cos(angle) * n1 + np.sin(angle) * t
        c = rng.uniform(-0.3, 0.3)
        A = np.vstack([n1, n2, rng.normal(size=3)]) * rng.choice([1.0, 100.0], size=(3, 1))
        b = np.array([c * np.linalg.norm(A[0]), (c + rng.normal() * angle) * np.linalg.norm(A[1]), -1e4])
        rows.append((A, b))
    A, b, row_start = pack(rows)
    u_hat = rng.normal(size=(n, 3)) * 2.0
    sol, _ = assert_matches_reference((u_hat, A, b, row_start), UNIT_LO, UNIT_HI)
    assert np.all(sol.status <= OPTIMAL)


def test_mixed_batch_zero_and_many_rows_is_independent_per_aircraft():
    rng = np.random.default_rng(16)
    rows = []
    u_hats = []
    for i in range(60):
        k = [0, 30, 1, 0, 17, 3][i % 6]
        x0 = UNIT_LO + (UNIT_HI - UNIT_LO) * rng.uniform(0.2, 0.8, 3)
        A = rng.normal(size=(k, 3)) * rng.choice([0.01, 1.0, 100.0], size=(k, 1))
        b = A @ x0 - np.abs(rng.normal(size=k)) * 0.2 * np.linalg.norm(A, axis=1)
        rows.append((A, b))
        u_hats.append(rng.normal(size=3) * 2.0)
    A, b, row_start = pack(rows)
    u_hat = np.array(u_hats)
    sol, _ = assert_matches_reference((u_hat, A, b, row_start), UNIT_LO, UNIT_HI)
    # solving each aircraft alone gives the same bits as in the batch
    for i in range(60):
        r = slice(row_start[i], row_start[i + 1])
        alone = solve_batch(u_hat[i : i + 1], UNIT_LO, UNIT_HI, A[r], b[r], np.array([0, r.stop - r.start]))
        assert alone.u.tobytes() == sol.u[i : i + 1].tobytes()
        assert alone.multipliers.tobytes() == sol.multipliers[r].tobytes()
        assert alone.status[0] == sol.status[i] and alone.iterations[0] == sol.iterations[i]
    assert np.max(np.add.reduceat(sol.active.astype(int), row_start[:-1])) >= 2


def test_multipliers_are_in_the_units_of_the_rows_given():
    rng = np.random.default_rng(17)
    u_hat, A, b, row_start = random_feasible_batch(rng, 200, UNIT_LO, UNIT_HI, 5, min_slack=1e-3)
    scale = rng.choice([1e-2, 3.0, 1e2], size=len(b))
    base = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    scaled = solve_batch(u_hat, UNIT_LO, UNIT_HI, A * scale[:, None], b * scale, row_start)
    np.testing.assert_allclose(scaled.u, base.u, atol=1e-12)
    np.testing.assert_array_equal(scaled.active, base.active)
    np.testing.assert_allclose(scaled.multipliers * scale, base.multipliers, rtol=1e-9, atol=1e-14)
    assert np.any(base.multipliers > 0.1)
    ref = solve_reference(u_hat, UNIT_LO, UNIT_HI, A * scale[:, None], b * scale, row_start)
    # compare with clarabel in normalised units (its absolute dual error is ~1e-7 there)
    norms = np.linalg.norm(A * scale[:, None], axis=1)
    np.testing.assert_allclose(scaled.multipliers * norms, ref.multipliers * norms, rtol=1e-5, atol=1e-5)
    # stationarity from the returned numbers alone, on aircraft without active box bounds
    owner = np.repeat(np.arange(200), np.diff(row_start))
    pull = np.zeros((200, 3))
    np.add.at(pull, owner, scaled.multipliers[:, None] * A * scale[:, None])
    free = ~scaled.box_active.any(axis=1)
    np.testing.assert_allclose((scaled.u - u_hat)[free], pull[free], atol=1e-9)


# --------------------------------------------------------------------------------------------
# Infeasible problems, zero rows, the iteration cap
# --------------------------------------------------------------------------------------------


def test_infeasible_families_are_reported_by_both_solvers():
    e0, e1 = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    rng = np.random.default_rng(18)
    n1, n2 = rng.normal(size=3), rng.normal(size=3)
    families = [
        (e0[None], np.array([UNIT_HI[0] + 0.5])),  # v beyond the box
        # misses the box by 0.1 / |A_r| = 1e-3 (clarabel hits its iteration cap any closer)
        (np.array([[100.0, 1.0, 0.0]]), np.array([100.0 * UNIT_HI[0] + UNIT_HI[1] + 0.1])),
        (np.array([e0, -e0]), np.array([0.3, -0.2])),  # u0 >= 0.3 and u0 <= 0.2
        (np.array([e0 * 5, -e0]), np.array([5 * 0.3, -0.3 + 1e-3])),  # a 1e-3 gap
        (np.array([n1, n2, -(n1 + n2)]), np.array([0.1, 0.2, -0.25])),  # Farkas: sum of rows 0 >= 0.05
        (np.array([e0 + e1, e1, e0]), np.array([1.6, 0.0, 0.0])),  # u0 + u1 <= 1.5 on the box
        (np.array([[1.0, 1.0, 1.0]]), np.array([UNIT_HI.sum() + 1e-3])),  # just beyond the corner
    ]
    A, b, row_start = pack(families)
    u_hat = rng.normal(size=(len(families), 3))
    sol = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    ref = solve_reference(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    assert sol.status.tolist() == [INFEASIBLE] * len(families)
    assert ref.status.tolist() == [INFEASIBLE] * len(families)
    assert_in_box(sol.u, UNIT_LO, UNIT_HI)  # the last iterate, clipped: usable as a fallback seed


@pytest.mark.parametrize("gap", [1e-3, 1e-6, 1e-8, 0.0, -1e-8, -1e-6])
@pytest.mark.parametrize("copies", [1, 3])
def test_row_just_beyond_or_just_reaching_a_corner(gap, copies):
    """(1,1,1) . u >= sum(hi) + gap: infeasible when the gap exceeds tol, else near the corner.

    clarabel cannot decide gaps below about 1e-4 (NumericalError), so this is checked against
    the closed form: the feasible set is empty, or the corner region of size |gap|.
    """
    A = np.tile([1.0, 1.0, 1.0], (copies, 1)) * np.array([[1.0], [2.0], [0.5]])[:copies]
    b = (UNIT_HI.sum() + gap) * A[:, 0]
    u_hat = np.array([[0.0, 0.0, 0.0], [3.0, 3.0, 3.0], [-3.0, 0.4, 1.9]])
    row_start = np.array([0, copies, 2 * copies, 3 * copies])
    A, b = np.tile(A, (3, 1)), np.tile(b, 3)
    sol = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    if gap / np.sqrt(3.0) > 1e-9:
        assert np.all(sol.status == INFEASIBLE)
    else:
        assert np.all(sol.status == OPTIMAL)
        np.testing.assert_allclose(sol.u, np.broadcast_to(UNIT_HI, (3, 3)), rtol=0, atol=2 * abs(gap) + 1e-12)
        assert check_kkt(u_hat, UNIT_LO, UNIT_HI, A, b, row_start, sol).max() <= 1e-9
    assert_in_box(sol.u, UNIT_LO, UNIT_HI)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-6, 1e-4])
def test_nearly_opposite_rows(angle):
    """n . u >= c and a row a small angle from -n: a thin slab (feasible) or a gap (infeasible).

    With a gap of 1e-3 the two half-spaces meet only where t . u >= 1e-3 / angle, far outside
    the box; with an overlap of 1e-3 the slab crosses the box.
    """
    rng = np.random.default_rng(21)
    rows, expected = [], []
    for i in range(120):
        n1 = rng.normal(size=3)
        n1 /= np.linalg.norm(n1)
        t = rng.normal(size=3)
        t -= (t @ n1) * n1
        t /= np.linalg.norm(t)
        n2 = -np.cos(angle) * n1 + np.sin(angle) * t
        c = rng.uniform(-0.3, 0.3)
        gap = 1e-3 if i % 2 else -1e-3
        s1, s2 = rng.choice([0.01, 1.0, 100.0], size=2)
        rows.append((np.vstack([s1 * n1, s2 * n2]), np.array([s1 * c, s2 * (-c + gap)])))
        expected.append(INFEASIBLE if gap > 0 else OPTIMAL)
    A, b, row_start = pack(rows)
    u_hat = rng.normal(size=(120, 3)) * 2.0
    sol, ref = assert_matches_reference((u_hat, A, b, row_start), UNIT_LO, UNIT_HI)
    feasible = np.array(expected) == OPTIMAL
    np.testing.assert_array_equal(sol.status == INFEASIBLE, ~feasible)
    owner = np.repeat(np.arange(120), 2)
    slack = np.einsum("rk,rk->r", A, sol.u[owner]) - b
    assert np.all(slack[np.repeat(feasible, 2)] / np.linalg.norm(A, axis=1)[np.repeat(feasible, 2)] >= -1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_random_infeasible_and_feasible_mixed(seed):
    """Random Farkas-infeasible aircraft mixed with feasible ones; both solvers agree."""
    rng = np.random.default_rng(300 + seed)
    u_hat, A, b, row_start = random_feasible_batch(rng, 200, UNIT_LO, UNIT_HI, 6, min_slack=1e-3)
    rows = [(A[row_start[i] : row_start[i + 1]], b[row_start[i] : row_start[i + 1]]) for i in range(200)]
    infeasible = rng.uniform(size=200) < 0.4
    for i in np.flatnonzero(infeasible):
        m = rng.integers(2, 5)
        normals = rng.normal(size=(m, 3))
        weights = rng.uniform(0.5, 2.0, m)
        normals[-1] = -(weights[:-1, None] * normals[:-1]).sum(axis=0) / weights[-1]
        offsets = rng.normal(size=m)
        # sum_j w_j n_j = 0, so sum_j w_j b_j > 0 makes the rows infeasible
        offsets[-1] = (-(weights[:-1] * offsets[:-1]).sum() + rng.uniform(0.01, 1.0)) / weights[-1]
        rows[i] = (np.vstack([rows[i][0].reshape(-1, 3), normals]), np.concatenate([rows[i][1], offsets]))
    A, b, row_start = pack(rows)
    sol, _ = assert_matches_reference((u_hat, A, b, row_start), UNIT_LO, UNIT_HI)
    np.testing.assert_array_equal(sol.status == INFEASIBLE, infeasible)


def test_zero_rows():
    u_hat = np.array([[2.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    A = np.array([[0.0, 0.0, 0.0], [1e-14, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    b = np.array([-1.0, 5e-10, 0.1, 0.2])
    row_start = np.array([0, 2, 3, 4])
    sol = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    # aircraft 0: zero rows with b <= tol are ignored -> the clip of u_hat
    assert sol.status[0] == OPTIMAL
    np.testing.assert_array_equal(sol.u[0], [1.0, 0.0, 0.0])
    # aircraft 1: 0 >= 0.1 cannot hold
    assert sol.status[1] == INFEASIBLE
    assert sol.status[2] == OPTIMAL and sol.u[2, 1] == pytest.approx(0.2, abs=1e-15)
    assert not sol.active[:3].any() and sol.active[3]
    ref = solve_reference(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    np.testing.assert_array_equal(ref.status, sol.status)
    np.testing.assert_allclose(ref.u[[0, 2]], sol.u[[0, 2]], atol=1e-7)


def test_iteration_cap_reports_maxiter():
    rng = np.random.default_rng(19)
    u_hat, A, b, row_start = random_feasible_batch(rng, 100, UNIT_LO, UNIT_HI, 8, min_slack=1e-3)
    full = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    capped = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, row_start, max_iterations=2)
    needs_more = full.iterations > 2
    assert needs_more.any()
    assert np.all(capped.status[needs_more] == MAXITER)
    np.testing.assert_array_equal(capped.status[~needs_more], full.status[~needs_more])
    assert np.all(capped.iterations <= 2)
    # the default cap is never reached on these problems
    assert np.all(full.status != MAXITER)


# --------------------------------------------------------------------------------------------
# The result object, validation, the oracle's own checks
# --------------------------------------------------------------------------------------------


def test_result_is_frozen_and_read_only():
    no_rows = np.zeros((0, 3)), np.zeros(0), np.zeros(3, dtype=np.int64)
    sol = solve_batch(np.zeros((2, 3)), UNIT_LO, UNIT_HI, *no_rows)
    with pytest.raises(dataclasses.FrozenInstanceError):
        sol.u = np.ones((2, 3))
    with pytest.raises(ValueError):
        sol.u[0, 0] = 1.0
    assert sol.u.dtype == np.float64 and sol.status.dtype == np.int8
    assert sol.box_active.dtype == np.int8 and sol.iterations.dtype == np.int32
    assert sol.active.dtype == np.bool_ and sol.multipliers.shape == (0,)
    assert sol.status_counts() == {"unconstrained": 2, "optimal": 0, "infeasible": 0, "maxiter": 0}
    assert STATUS_NAMES[UNCONSTRAINED] == "unconstrained" and STATUS_NAMES[MAXITER] == "maxiter"
    assert isinstance(sol, QPBatchSolution)


def test_empty_fleet():
    sol = solve_batch(np.zeros((0, 3)), UNIT_LO, UNIT_HI, np.zeros((0, 3)), np.zeros(0), [0])
    assert sol.u.shape == (0, 3) and sol.status.shape == (0,)


GOOD = dict(
    u_hat=np.zeros((2, 3)),
    lo=UNIT_LO,
    hi=UNIT_HI,
    A=np.ones((3, 3)),
    b=np.zeros(3),
    row_start=np.array([0, 1, 3]),
)


@pytest.mark.parametrize(
    "change, pattern",
    [
        (dict(u_hat=np.zeros((4, 2))), r"u_hat: expected shape \(N, 3\), got \(4, 2\)"),
        (dict(u_hat=np.zeros(3)), r"u_hat: expected shape \(N, 3\), got \(3,\)"),
        (
            dict(u_hat=np.array([[0.0, np.nan, 0.0], [0.0, 0.0, 0.0]])),
            r"u_hat: expected finite values, got nan at index \(0, 1\)",
        ),
        (dict(u_hat=np.array([["a", "b", "c"]] * 2)), r"u_hat: expected a real numeric array"),
        (dict(u_hat=np.zeros((2, 3), dtype=complex)), r"u_hat: expected a real numeric array.*complex"),
        (dict(lo=np.zeros(2)), r"lo: expected shape \(3,\), got \(2,\)"),
        (dict(hi=np.array([1.0, np.inf, 1.0])), r"hi: expected finite values, got inf"),
        (dict(lo=np.array([-1.0, 0.5, -0.5])), r"lo, hi: expected lo < hi componentwise"),
        (dict(A=np.ones((3, 2))), r"A: expected shape \(R, 3\), got \(3, 2\)"),
        (dict(A=np.full((3, 3), np.nan)), r"A: expected finite values"),
        (dict(b=np.zeros(2)), r"b: expected shape \(3,\) to match A, got \(2,\)"),
        (dict(b=np.array([0.0, 0.0, np.nan])), r"b: expected finite values, got nan at index \(2,\)"),
        (dict(row_start=np.array([0.0, 1.0, 3.0])), r"row_start: expected an integer array"),
        (dict(row_start=np.array([0, 3])), r"row_start: expected shape \(3,\) for N=2 aircraft, got \(2,\)"),
        (dict(row_start=np.array([1, 2, 3])), r"row_start: expected row_start\[0\] == 0"),
        (dict(row_start=np.array([0, 1, 2])), r"row_start\[-1\] == R == 3, got 0 and 2"),
        (dict(u_hat=[[0.0, 0.0, 0.0], [0.0, 0.0]]), r"u_hat: expected an array of shape \(N, 3\), got"),
        (
            dict(row_start=np.array([0, 4, 3])),
            r"row_start: expected a nondecreasing array, got row_start\[1\]=4 > row_start\[2\]=3",
        ),
    ],
)
def test_validation_errors_name_the_argument(change, pattern):
    args = {**GOOD, **change}
    with pytest.raises(ParameterError, match=pattern):
        solve_batch(**args)
    with pytest.raises(ValueError, match=pattern):  # ParameterError is also a ValueError
        solve_reference(**args)
    sol = solve_batch(**GOOD)
    with pytest.raises(ParameterError, match=pattern):
        check_kkt(**args, sol=sol)


@pytest.mark.parametrize("tol", [0.0, -1e-9, np.nan, np.inf, "x"])
def test_validation_of_tol(tol):
    with pytest.raises(ParameterError, match="tol: expected a positive finite float"):
        solve_batch(**GOOD, tol=tol)


@pytest.mark.parametrize("cap", [-1, 1.5, True, "3"])
def test_validation_of_max_iterations(cap):
    with pytest.raises(ParameterError, match="max_iterations: expected None or a non-negative int"):
        solve_batch(**GOOD, max_iterations=cap)


def test_solve_batch_accepts_lists_and_other_dtypes():
    as_lists = {key: np.asarray(value).tolist() for key, value in GOOD.items()}
    as_float32 = {
        **GOOD,
        "u_hat": GOOD["u_hat"].astype(np.float32),
        "row_start": GOOD["row_start"].astype(np.int32),
    }
    expected = solve_batch(**GOOD)
    for args in (as_lists, as_float32):
        got = solve_batch(**args)
        np.testing.assert_array_equal(got.u, expected.u)
        np.testing.assert_array_equal(got.status, expected.status)


def test_check_kkt_detects_wrong_solutions():
    """The KKT oracle must reject a perturbed point, flipped multipliers and dropped multipliers."""
    rng = np.random.default_rng(20)
    u_hat, A, b, row_start = random_feasible_batch(rng, 200, UNIT_LO, UNIT_HI, 6, min_slack=1e-3)
    sol = solve_batch(u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    args = (u_hat, UNIT_LO, UNIT_HI, A, b, row_start)
    assert check_kkt(*args, sol).max() <= 1e-9
    moved = dataclasses.replace(sol, u=np.clip(sol.u + 1e-4 * rng.normal(size=sol.u.shape), UNIT_LO, UNIT_HI))
    changed = np.abs(moved.u - sol.u).max(axis=1) > 1e-5
    assert changed.sum() > 150
    assert np.all(check_kkt(*args, moved)[changed] > 1e-7)
    has_multiplier = np.zeros(200, dtype=bool)
    normalised = sol.multipliers * np.linalg.norm(A, axis=1)
    has_multiplier[np.repeat(np.arange(200), np.diff(row_start))[normalised > 1e-3]] = True
    assert has_multiplier.sum() > 50
    flipped = dataclasses.replace(sol, multipliers=-sol.multipliers.copy())
    assert np.all(check_kkt(*args, flipped)[has_multiplier] > 1e-4)
    dropped = dataclasses.replace(sol, multipliers=np.zeros_like(sol.multipliers))
    assert np.all(check_kkt(*args, dropped)[has_multiplier] > 1e-6)
    # the unconstrained minimiser violates primal feasibility wherever a row is active
    unconstrained = dataclasses.replace(
        sol, u=np.clip(u_hat, UNIT_LO, UNIT_HI), multipliers=np.zeros_like(sol.multipliers)
    )
    assert np.all(check_kkt(*args, unconstrained)[has_multiplier] > 1e-6)


def test_check_kkt_rejects_a_non_solution():
    with pytest.raises(ParameterError, match="sol: expected a QPBatchSolution, got dict"):
        check_kkt(**GOOD, sol={"u": np.zeros((2, 3))})


def test_reference_needs_clarabel(monkeypatch):
    monkeypatch.setitem(sys.modules, "clarabel", None)  # import clarabel now raises ImportError
    with pytest.raises(SolverError, match="clarabel") as info:
        solve_reference(**GOOD)
    assert isinstance(info.value, SafewingError) and isinstance(info.value, RuntimeError)
    assert isinstance(info.value.__cause__, ImportError)


def test_reference_reraises_backend_errors(monkeypatch):
    import clarabel

    class Broken:
        def __init__(self, *args):
            raise RuntimeError("backend exploded")

    monkeypatch.setattr(clarabel, "DefaultSolver", Broken)
    with pytest.raises(SolverError, match="clarabel failed on aircraft 0: backend exploded"):
        solve_reference(**GOOD)


def test_module_constants():
    assert (UNCONSTRAINED, OPTIMAL, INFEASIBLE, MAXITER) == (0, 1, 2, 3)
    assert len(STATUS_NAMES) == 4 and STATUS_NAMES[INFEASIBLE] == "infeasible"
    assert qp.__all__ and all(hasattr(qp, name) for name in qp.__all__)
