"""The local frame on WGS84 (safewing.plants.frames): closed forms and round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest

from safewing.errors import ParameterError
from safewing.plants.frames import WGS84_A, WGS84_F, LocalFrame

ORIGINS = [(46.0, 7.0, 1000.0), (0.0, 0.0, 0.0), (-33.9, 151.2, 50.0), (78.0, -120.0, 3000.0)]


@pytest.mark.parametrize("origin", ORIGINS)
def test_round_trip_local_geodetic_local_below_a_millimetre_over_20_km(origin):
    frame = LocalFrame(*origin)
    rng = np.random.default_rng(1)
    east, north = rng.uniform(-20e3, 20e3, 200), rng.uniform(-20e3, 20e3, 200)
    up = rng.uniform(-500.0, 3000.0, 200)
    back = frame.to_local(*frame.to_geodetic(east, north, up))
    error = np.max(np.abs(np.stack(back) - np.stack([east, north, up])))
    assert error < 1e-3


def test_the_origin_is_zero_and_up_is_the_height():
    frame = LocalFrame(46.0, 7.0, 1000.0)
    east, north, up = frame.to_local([math.radians(46.0)], [math.radians(7.0)], [1234.5])
    assert abs(east[0]) < 1e-9 and abs(north[0]) < 1e-9 and abs(up[0] - 234.5) < 1e-9


def test_north_and_east_arcs_match_the_ellipsoid_radii():
    # A small step in latitude is M dphi north, in longitude N cos(phi) dlambda east (closed forms
    # of the meridian and prime-vertical radii of curvature).
    lat0 = math.radians(46.0)
    e2 = WGS84_F * (2.0 - WGS84_F)
    prime = WGS84_A / math.sqrt(1.0 - e2 * math.sin(lat0) ** 2)
    meridian = WGS84_A * (1.0 - e2) / (1.0 - e2 * math.sin(lat0) ** 2) ** 1.5
    frame = LocalFrame(46.0, 7.0, 0.0)
    d = 1e-6
    east, north, _ = frame.to_local([lat0 + d, lat0], [math.radians(7.0), math.radians(7.0) + d], [0.0, 0.0])
    assert north[0] == pytest.approx(meridian * d, rel=1e-6)
    assert east[1] == pytest.approx(prime * math.cos(lat0) * d, rel=1e-6)


@pytest.mark.parametrize(("key", "value"), [("latitude_deg", 90.0), ("longitude_deg", 200.0), ("altitude_m", math.nan)])
def test_bad_origins_are_refused(key, value):
    values = dict(zip(("latitude_deg", "longitude_deg", "altitude_m"), ORIGINS[0], strict=True))
    values[key] = value
    with pytest.raises(ParameterError, match=key):
        LocalFrame(**values)
