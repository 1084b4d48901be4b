r"""A local metric frame on the WGS84 ellipsoid: east-north-up about an origin.

JSBSim reports an aircraft's position as geodetic latitude and longitude on the WGS84 ellipsoid
(``position/lat-geod-rad``, ``position/long-gc-rad``; JSBSim's ellipsoid is WGS84:
a = 20925646.3255 ft = 6378137 m, b = 20855486.5951 ft) and its height above that ellipsoid
(``position/h-sl-meters``, JSBSim's "sea level" is the ellipsoid). safewing's states are
``[px, py, theta, pz]`` in a flat metric frame; :class:`LocalFrame` maps one to the other
exactly, through Earth-centred Earth-fixed (ECEF) coordinates:

* geodetic -> ECEF: :math:`X = (N + h)\cos\varphi\cos\lambda`, :math:`Y = (N + h)\cos\varphi\sin\lambda`,
  :math:`Z = (N (1 - e^2) + h)\sin\varphi`, :math:`N = a / \sqrt{1 - e^2 \sin^2\varphi}` (closed form);
* ECEF -> east, north, up: the rotation of the tangent plane at the origin (closed form);
* the inverse: the transposed rotation, then ECEF -> geodetic by the fixed-point iteration
  :math:`\varphi \leftarrow \operatorname{atan2}(Z, p (1 - e^2 N / (N + h)))` (Bowring's form),
  iterated to a change below 1e-14 rad (round trip local -> geodetic -> local below 1 mm
  over 20 km: tests/plants/test_frames.py).

``px`` is east, ``py`` north, ``pz`` up (m) from the origin; the heading ``theta`` is measured
from east towards north (``theta = pi/2 - psi`` for a true heading ``psi`` from north, clockwise).
Over the few kilometres of an encounter the plane is the tangent plane, so straight lines in
it are not great circles: the difference is below 1 cm over 20 km at the origin's height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _validate
from ..errors import ParameterError

__all__ = ["WGS84_A", "WGS84_F", "LocalFrame"]

#: WGS84 semi-major axis, m.
WGS84_A = 6378137.0
#: WGS84 flattening.
WGS84_F = 1.0 / 298.257223563
_E2 = WGS84_F * (2.0 - WGS84_F)


def _ecef(lat: np.ndarray, lon: np.ndarray, h: np.ndarray) -> np.ndarray:
    """(..., 3) ECEF coordinates, m, of geodetic latitude, longitude (rad) and height (m)."""
    sin_lat = np.sin(lat)
    n = WGS84_A / np.sqrt(1.0 - _E2 * sin_lat**2)
    return np.stack(
        [(n + h) * np.cos(lat) * np.cos(lon), (n + h) * np.cos(lat) * np.sin(lon), (n * (1.0 - _E2) + h) * sin_lat],
        axis=-1,
    )


def _geodetic(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Latitude, longitude (rad) and height (m) of ECEF points (..., 3)."""
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1.0 - _E2))
    h = np.zeros_like(p)
    for _ in range(20):
        n = WGS84_A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
        h = p / np.cos(lat) - n
        new = np.arctan2(z, p * (1.0 - _E2 * n / (n + h)))
        done = bool(np.all(np.abs(new - lat) < 1e-14))
        lat = new
        if done:
            break
    n = WGS84_A / np.sqrt(1.0 - _E2 * np.sin(lat) ** 2)
    return lat, lon, p / np.cos(lat) - n


@dataclass(frozen=True)
class LocalFrame:
    """East-north-up about a geodetic origin (see the module docstring).

    Parameters
    ----------
    latitude_deg, longitude_deg : float
        The origin, degrees (geodetic latitude in [-89, 89], longitude in [-180, 180]).
    altitude_m : float
        Its height above the WGS84 ellipsoid, m (``pz = 0`` flies there).

    Examples
    --------
    >>> frame = LocalFrame(46.0, 7.0, 1000.0)
    >>> lat, lon, h = frame.to_geodetic([1000.0], [-2000.0], [50.0])
    >>> east, north, up = frame.to_local(lat, lon, h)
    >>> bool(abs(east[0] - 1000.0) < 1e-6 and abs(north[0] + 2000.0) < 1e-6 and abs(up[0] - 50.0) < 1e-6)
    True
    """

    latitude_deg: float = 46.0
    longitude_deg: float = 7.0
    altitude_m: float = 1000.0

    def __post_init__(self) -> None:
        _validate.finite("latitude_deg", self.latitude_deg)
        _validate.finite("longitude_deg", self.longitude_deg)
        _validate.finite("altitude_m", self.altitude_m)
        if not -89.0 <= self.latitude_deg <= 89.0:
            raise ParameterError(f"latitude_deg: expected a latitude in [-89, 89] degrees, got {self.latitude_deg!r}")
        if not -180.0 <= self.longitude_deg <= 180.0:
            raise ParameterError(
                f"longitude_deg: expected a longitude in [-180, 180] degrees, got {self.longitude_deg!r}"
            )

    @property
    def _rotation(self) -> np.ndarray:
        """Rows: the east, north and up unit vectors at the origin, in ECEF."""
        lat, lon = math.radians(self.latitude_deg), math.radians(self.longitude_deg)
        return np.array(
            [
                [-math.sin(lon), math.cos(lon), 0.0],
                [-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon), math.cos(lat)],
                [math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)],
            ]
        )

    @property
    def _origin(self) -> np.ndarray:
        return _ecef(
            np.array(math.radians(self.latitude_deg)), np.array(math.radians(self.longitude_deg)),
            np.array(self.altitude_m),
        )  # fmt: skip

    def to_local(self, latitude_rad, longitude_rad, height_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """East, north, up (m) of geodetic points (rad, rad, m above the ellipsoid), arrays (N,)."""
        xyz = _ecef(np.asarray(latitude_rad, float), np.asarray(longitude_rad, float), np.asarray(height_m, float))
        d = xyz - self._origin
        # the rotation written out: each point's bits do not depend on how many are converted at once
        (e, n, u) = self._rotation.tolist()
        x, y, z = d[..., 0], d[..., 1], d[..., 2]
        return e[0] * x + e[1] * y + e[2] * z, n[0] * x + n[1] * y + n[2] * z, u[0] * x + u[1] * y + u[2] * z

    def to_geodetic(self, east_m, north_m, up_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Latitude, longitude (rad) and height above the ellipsoid (m) of local points (N,)."""
        enu = np.stack([np.asarray(east_m, float), np.asarray(north_m, float), np.asarray(up_m, float)], axis=-1)
        return _geodetic(enu @ self._rotation + self._origin)
