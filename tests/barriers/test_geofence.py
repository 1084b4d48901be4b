"""Geofence regions and barriers: values against the flown-manoeuvre oracle, gradients against
finite differences, the invariance along the shared manoeuvre, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safewing.barriers.geofence import GeofenceBarrier, Region, geofence_reference
from safewing.dynamics import FixedWingLimits, step
from safewing.errors import ParameterError

LIMITS = FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)

REGIONS = {
    "keep_in polygon": Region(
        "keep_in", polygon=((-900, -700), (1000, -800), (1100, 900), (-800, 1000), (-1100, 100)), floor=0, ceiling=250
    ),
    "keep_in circle": Region("keep_in", center=(50.0, -20.0), radius=950.0),
    "keep_in altitude": Region("keep_in", floor=20.0, ceiling=300.0),
    "keep_out circle": Region("keep_out", center=(120.0, 40.0), radius=130.0),
    "keep_out small circle": Region("keep_out", center=(-30.0, 10.0), radius=25.0),
    "keep_out volume": Region("keep_out", center=(0.0, 0.0), radius=100.0, floor=50.0, ceiling=150.0),
    "keep_out polygon": Region("keep_out", polygon=((0, 0), (300, 0), (200, 250)), floor=-50, ceiling=80),
}

coords = st.floats(-800.0, 800.0)
angles = st.floats(-4.0, 4.0)
heights = st.floats(-100.0, 300.0)


def barrier_of(name: str, direction: int = 1, buffer_m: float = 0.0) -> GeofenceBarrier:
    return GeofenceBarrier(REGIONS[name], LIMITS, margin=0.1, direction=direction, buffer_m=buffer_m)


SAMPLES = 1024


def random_states(seed: int, count: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [
            rng.uniform(-800, 800, count),
            rng.uniform(-800, 800, count),
            rng.uniform(-4, 4, count),
            rng.uniform(-100, 300, count),
        ]
    )


@pytest.mark.parametrize("name", sorted(REGIONS))
@pytest.mark.parametrize("direction", [1, -1])
@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_the_closed_form_is_the_oracle_where_it_is_safe_and_never_above_it(name, direction, seed):
    barrier = barrier_of(name, direction, buffer_m=1.5)
    x = random_states(seed, 100)
    closed = barrier.value(x)
    oracle = geofence_reference(barrier, x, samples=SAMPLES)
    # The oracle samples the circle, so it sits above the true minimum by at most the distance
    # function's curvature along the circle (<= 1/rho + 1/D, D the distance to the region, a
    # vertex's or a disc's) times half the squared sample gap.
    gap = math.pi * abs(barrier.radius) / SAMPLES
    distance = np.maximum(closed + barrier.buffer_m, 1.0)
    tolerance = 0.5 * gap**2 * (1.0 / abs(barrier.radius) + 1.0 / distance) + 1e-9
    assert np.all(closed <= oracle + 1e-9)
    safe = closed >= 0.0
    assert np.all(np.abs(closed - oracle)[safe] <= tolerance[safe])
    clear = np.abs(closed) > 0.5 * gap**2 * (1.0 / abs(barrier.radius) + 1.0) + 1e-9
    mismatch = clear & ((closed >= 0.0) != (oracle >= 0.0))
    if name != "keep_out polygon":  # the sign is exact (the set h >= 0 is the oracle's)
        assert not mismatch.any()
    else:  # conservative: h < 0 <= oracle only where the flown circle encloses the polygon
        centres = barrier.circle_centres(x[mismatch])
        vertices = np.asarray(barrier.region.polygon)
        offsets = vertices[None, :, :] - centres[:, None, :]
        farthest = np.max(np.hypot(offsets[..., 0], offsets[..., 1]), axis=1)
        assert np.all(farthest < abs(barrier.radius))


@pytest.mark.parametrize("name", sorted(REGIONS))
@settings(max_examples=40, deadline=None)
@given(px=coords, py=coords, theta=angles, pz=heights)
def test_the_gradient_is_the_finite_difference_away_from_kinks(name, px, py, theta, pz):
    barrier = barrier_of(name)
    x = np.array([px, py, theta, pz])
    h, grad = barrier.value_and_grad(x)
    step_size = 1e-6
    numeric = np.empty_like(grad)
    for k in range(4):
        offset = np.zeros(4)
        offset[k] = step_size
        plus, _ = barrier.value_and_grad(x + offset)
        minus, _ = barrier.value_and_grad(x - offset)
        numeric[:, k] = (plus - minus) / (2 * step_size)
    # At a kink of a max composition (two pieces equal) the two one-sided slopes differ: the
    # analytic gradient is the active piece's, one of them. Skip states within 1e-3 m of one.
    kink = _near_kink(barrier, x, 1e-3)
    if not kink:
        np.testing.assert_allclose(grad, numeric, atol=5e-4, rtol=1e-6)


def _near_kink(barrier: GeofenceBarrier, x: np.ndarray, tolerance: float) -> bool:
    region = barrier.region
    centre = barrier.circle_centres(x)
    rho = abs(barrier.radius)
    near = False
    if region.shape == "circle":
        assert region.center is not None and region.radius is not None
        distance = math.hypot(centre[0] - region.center[0], centre[1] - region.center[1])
        near |= abs(distance - rho) < tolerance or distance < tolerance
    if region.shape == "polygon":
        sd, _ = region.planar_signed_distance(centre)
        inward = region.inward_distances(centre)
        near |= abs(float(sd)) < tolerance or np.sort(inward)[1] - np.sort(inward)[0] < tolerance
    if region.kind == "keep_out":
        pieces = [barrier.value_and_grad(x)[0][0]]
        for bound, sign in ((region.ceiling, 1.0), (region.floor, -1.0)):
            if bound is not None:
                pieces.append(sign * (x[3] - bound))
        planar = _planar_piece(barrier, x)
        near |= any(abs(piece - planar) < tolerance for piece in pieces[1:])
    return bool(near)


def _planar_piece(barrier: GeofenceBarrier, x: np.ndarray) -> float:
    region = barrier.region
    flat = Region("keep_out", center=region.center, radius=region.radius, polygon=region.polygon)
    return float(GeofenceBarrier(flat, LIMITS, margin=barrier.margin).value(x))


@pytest.mark.parametrize("name", sorted(REGIONS))
def test_every_row_is_constant_along_the_shared_manoeuvre(name):
    barrier = barrier_of(name)
    rng = np.random.default_rng(3)
    x = np.column_stack(
        [rng.uniform(-800, 800, 200), rng.uniform(-800, 800, 200), rng.uniform(-4, 4, 200), rng.uniform(-100, 300, 200)]
    )
    h0, _ = barrier.value_and_grad(x)
    gamma = barrier.evading_inputs(x)
    flown = x.copy()
    for _ in range(50):
        flown = step(flown, gamma, 0.05)
    h1, _ = barrier.value_and_grad(flown)
    np.testing.assert_allclose(h1, h0, atol=1e-8)
    # and the Lie derivative along gamma is zero: a . gamma = 0 for every row
    _, grad = barrier.value_and_grad(x)
    a_v = grad[..., 0] * np.cos(x[:, 2])[:, None] + grad[..., 1] * np.sin(x[:, 2])[:, None]
    rate = a_v * barrier.speed + grad[..., 2] * barrier.turn_rate
    np.testing.assert_allclose(rate, 0.0, atol=1e-9)


def test_the_zoh_bound_holds_for_held_commands_near_the_boundary():
    rng = np.random.default_rng(5)
    dt = 0.005
    worst = 0.0
    for name in ("keep_in polygon", "keep_out circle", "keep_in circle", "keep_out polygon"):
        barrier = barrier_of(name)
        x = np.column_stack(
            [rng.uniform(-800, 800, 4000), rng.uniform(-800, 800, 4000), rng.uniform(-4, 4, 4000), np.full(4000, 100.0)]
        )
        u = rng.uniform(LIMITS.lower, LIMITS.upper, size=(4000, 3))
        u[:, 2] = 0.0
        h, grad = barrier.value_and_grad(x)
        nxt, _ = barrier.value_and_grad(step(x, u, dt))
        lie = np.stack(
            [grad[..., 0] * np.cos(x[:, 2])[:, None] + grad[..., 1] * np.sin(x[:, 2])[:, None], grad[..., 2]], -1
        )
        predicted = h + dt * np.einsum("nkc,nc->nk", lie, u[:, :2])
        s = u[:, 0] - barrier.radius * u[:, 1]
        spread = LIMITS.v_max + abs(barrier.radius) * LIMITS.omega_max
        tau = barrier.zoh_coefficients(x, dt, spread)
        smooth = np.abs(nxt - h) < 0.5  # the same piece before and after (no switch of the max)
        error = (predicted - nxt)[smooth]
        bound = (tau * dt * np.abs(s)[:, None])[smooth]
        assert np.all(error <= bound + 1e-9), name
        worst = max(worst, float(np.max(error / np.maximum(bound, 1e-300))))
    assert 0.0 < worst <= 1.0  # the bound is attained in order of magnitude, never exceeded


def test_clearance_and_violations():
    out = REGIONS["keep_out volume"]
    assert out.clearance([0.0, 0.0, 100.0]) == pytest.approx(-50.0)  # 50 m to the floor and to the top
    assert out.clearance([0.0, 0.0, 170.0]) == pytest.approx(20.0)
    assert out.clearance([130.0, 0.0, 100.0]) == pytest.approx(30.0)
    assert out.violates(np.array([[0.0, 0.0, 100.0], [0.0, 0.0, 200.0]])).tolist() == [True, False]
    area = REGIONS["keep_in altitude"]
    assert area.violates(np.array([[1e6, 0.0, 100.0], [0.0, 0.0, 10.0]])).tolist() == [False, True]


def test_a_polygon_is_stored_counter_clockwise_and_its_inscribed_circle_is_exact():
    clockwise = Region("keep_in", polygon=((0, 0), (0, 100), (300, 100), (300, 0)))
    assert clockwise.polygon == ((300.0, 0.0), (300.0, 100.0), (0.0, 100.0), (0.0, 0.0))
    assert clockwise.largest_inscribed_radius() == pytest.approx(50.0)
    triangle = Region("keep_in", polygon=((0, 0), (3, 0), (0, 4)))
    assert triangle.largest_inscribed_radius() == pytest.approx(1.0)  # (a + b - c) / 2 of the 3-4-5 triangle


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (dict(kind="keep_out"), "circle: expected a circle or a polygon for a keep_out region"),
        (dict(kind="keep_in"), "floor: expected a shape (circle or polygon) or altitude bounds"),
        (dict(kind="keep_in", center=(0, 0)), "center: expected a circle with both a center and a radius"),
        (dict(kind="keep_in", center=(0, 0), radius=math.nan), "radius: expected a finite number"),
        (dict(kind="keep_in", polygon=((0, 0), (1, 0), (math.inf, 1))), "polygon: expected finite vertices"),
        (dict(kind="keep_out", center=(0, 0), radius=1.0, floor=5, ceiling=5), "ceiling: expected an altitude above"),
        (dict(kind="nearby", center=(0, 0), radius=1.0), "kind: expected one of 'keep_out', 'keep_in'"),
    ],
)
def test_bad_regions_are_refused(arguments, message):
    with pytest.raises(ParameterError, match="^" + message.replace("(", r"\(").replace(")", r"\)")):
        Region(**arguments)


def test_a_barrier_needs_a_region_and_a_proper_margin():
    with pytest.raises(ParameterError, match="^region: expected a Region"):
        GeofenceBarrier("zone", LIMITS)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=r"^margin: expected a number in \[0, 1\)"):
        GeofenceBarrier(REGIONS["keep_out circle"], LIMITS, margin=1.0)
    with pytest.raises(ParameterError, match="^direction: expected"):
        GeofenceBarrier(REGIONS["keep_out circle"], LIMITS, direction=0)
