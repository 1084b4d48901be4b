"""The settings of the JSBSim plant (scenario table ``[vehicle.jsbsim]``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import _validate
from ..errors import ParameterError
from .frames import LocalFrame

__all__ = ["DEFAULT_AIRCRAFT", "JSBSimConfig"]

#: The package's own UAV (``safewing/plants/aircraft/safewing_uav``).
DEFAULT_AIRCRAFT = "safewing_uav"


@dataclass(frozen=True)
class JSBSimConfig:
    """How the JSBSim plant flies a scenario (docs/real-aircraft.md).

    Parameters
    ----------
    rate_hz : float
        Plant rate, Hz: JSBSim and the autopilot run ``round(rate_hz * sim.dt)`` substeps per
        filter step (the filter runs at ``1 / sim.dt``).
    aircraft : str
        ``"safewing_uav"`` (the package's UAV), the name of an aircraft shipped with the jsbsim
        wheel (``"J3Cub"``, ``"c172p"``), or a folder holding ``<folder name>.xml``.
    bank_max_deg : float
        The autopilot's bank limit, degrees in (0, 80].
    load_factor_max : float
        The autopilot's load-factor limit (bank within ``acos(1 / load_factor_max)``), > 1.
    latitude_deg, longitude_deg, altitude_m : float
        The local frame's origin: geodetic degrees and height above the WGS84 ellipsoid, m
        (``pz = 0`` flies there; :class:`safewing.plants.frames.LocalFrame`).
    """

    rate_hz: float = 120.0
    aircraft: str = DEFAULT_AIRCRAFT
    bank_max_deg: float = 45.0
    load_factor_max: float = 2.0
    latitude_deg: float = 46.0
    longitude_deg: float = 7.0
    altitude_m: float = 1000.0

    def __post_init__(self) -> None:
        _validate.positive("rate_hz", self.rate_hz)
        _validate.at_most("rate_hz", self.rate_hz, 2000.0, "Hz")
        if not isinstance(self.aircraft, str) or not self.aircraft.strip():
            raise ParameterError(f"aircraft: expected an aircraft name or folder, got {self.aircraft!r}")
        _validate.positive("bank_max_deg", self.bank_max_deg)
        _validate.at_most("bank_max_deg", self.bank_max_deg, 80.0, "degrees")
        _validate.finite("load_factor_max", self.load_factor_max)
        if not self.load_factor_max > 1.0:
            raise ParameterError(f"load_factor_max: expected a number > 1, got {self.load_factor_max!r}")
        LocalFrame(self.latitude_deg, self.longitude_deg, self.altitude_m)  # checks the origin

    def substeps(self, dt: float) -> int:
        """Plant steps per filter step of ``dt`` s: ``max(1, round(rate_hz * dt))``."""
        return max(1, round(self.rate_hz * dt))

    def flown_rate_hz(self, dt: float) -> float:
        """The plant rate flown with a filter step of ``dt`` s, Hz: ``substeps(dt) / dt`` (``rate_hz``
        when ``rate_hz * dt`` is a whole number; what ``summary.json`` records as ``plant_rate_hz``)."""
        return self.substeps(dt) / dt

    @property
    def frame(self) -> LocalFrame:
        """The local metric frame at the origin (its latitude, longitude and altitude are checked there)."""
        return LocalFrame(self.latitude_deg, self.longitude_deg, self.altitude_m)

    @property
    def bank_limit(self) -> float:
        """The bank the autopilot commands at most, rad: ``min(bank_max, acos(1 / n_max))``."""
        return min(math.radians(self.bank_max_deg), math.acos(1.0 / self.load_factor_max))
