"""N aircraft in JSBSim, one ``jsbsim.FGFDMExec`` each, flown by :class:`~safewing.plants.autopilot.Autopilot`.

:class:`Fleet` is the plant: it starts every aircraft trimmed at its initial state (position
and heading from the local frame, :class:`~safewing.plants.frames.LocalFrame`; airspeed, angle
of attack and controls from the trim table), then, for each filter step, holds the safe
commands ``[v, omega, zeta]`` while JSBSim and the autopilot run ``substeps`` plant steps of
``1 / rate_hz``, and reads the states ``[px, py, theta, pz]`` back: ``px``, ``py``, ``pz`` the
position (east, north, up, m) from ``position/lat-geod-rad``, ``position/long-gc-rad`` and
``position/h-sl-meters`` (height above the WGS84 ellipsoid, JSBSim's sea level), ``theta`` the
direction of the ground velocity (``velocities/v-east-fps``, ``v-north-fps``) from east towards
north, unwrapped so that it is continuous. :func:`trim_table` makes the trim table with JSBSim's
own trim (``simulation/do_simple_trim = 1``: full trim, level flight, wings level).

Aircraft (``aircraft``): ``"safewing_uav"``, the package's own (``plants/aircraft/``), any
aircraft of the jsbsim wheel by name (``"J3Cub"``, ``"c172p"``), or a folder with
``<folder name>.xml`` (and its ``Engines/``). This module imports jsbsim (``safewing[jsbsim]``).
"""

from __future__ import annotations

import functools
import math
from importlib import resources
from pathlib import Path

import jsbsim
import numpy as np

from ..errors import ParameterError
from .autopilot import Autopilot, AutopilotGains, Measured, TrimTable
from .config import DEFAULT_AIRCRAFT, JSBSimConfig
from .wind import TURBULENCE_W20_MPS, WIND_STREAM, Wind

__all__ = ["Fleet", "aircraft_location", "open_fdm", "trim_table"]

_FT = 0.3048
_KT = 1852.0 / 3600.0
_READ = (
    "position/lat-geod-rad",
    "position/long-gc-rad",
    "position/h-sl-meters",
    "velocities/v-east-fps",
    "velocities/v-north-fps",
    "velocities/vt-fps",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "aero/beta-rad",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "velocities/h-dot-fps",
)
_CONTROLS = ("fcs/aileron-cmd-norm", "fcs/elevator-cmd-norm", "fcs/rudder-cmd-norm")
#: ``atmosphere/turbulence/milspec/severity`` of each intensity (JSBSim: 3 light, 4 moderate, 6 severe).
_SEVERITY = {"light": 3, "moderate": 4, "severe": 6}


def aircraft_location(aircraft: str) -> tuple[str, str]:
    """``(aircraft folder's parent, model name)`` of a JSBSim aircraft (see the module docstring).

    Raises
    ------
    ParameterError
        Neither the package's UAV, an aircraft of the jsbsim wheel nor a folder with its XML.
    """
    if aircraft == DEFAULT_AIRCRAFT:
        return str(resources.files("safewing.plants").joinpath("aircraft")), DEFAULT_AIRCRAFT
    folder = Path(aircraft).expanduser()
    if folder.is_dir():
        if not (folder / f"{folder.name}.xml").is_file():
            raise ParameterError(f"aircraft: expected the folder {aircraft!r} to hold {folder.name}.xml, got none")
        return str(folder.resolve().parent), folder.name
    wheel = Path(jsbsim.get_default_root_dir()) / "aircraft"
    if (wheel / aircraft / f"{aircraft}.xml").is_file():
        return str(wheel), aircraft
    names = sorted(p.name for p in wheel.iterdir() if (p / f"{p.name}.xml").is_file())
    raise ParameterError(
        f"aircraft: expected {DEFAULT_AIRCRAFT!r}, a folder holding <name>/<name>.xml or one of the jsbsim "
        f"aircraft ({', '.join(names)}), got {aircraft!r}"
    )


def open_fdm(aircraft: str, rate_hz: float) -> jsbsim.FGFDMExec:
    """A silent ``FGFDMExec`` with the aircraft loaded and its time step ``1 / rate_hz``."""
    jsbsim.FGJSBBase().debug_lvl = 0  # JSBSim's banner and load report go to stdout otherwise
    path, name = aircraft_location(aircraft)
    fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
    fdm.set_debug_level(0)
    fdm.set_aircraft_path(path)
    if not fdm.load_model(name):
        raise ParameterError(f"aircraft: JSBSim could not load {aircraft!r} (from {path})")
    fdm.set_dt(1.0 / rate_hz)
    return fdm


def _node(manager: jsbsim.FGPropertyManager, name: str) -> jsbsim.FGPropertyNode:
    """The property node ``name`` (read and written without a lookup per call)."""
    node = manager.get_node(name, False)
    if node is None:
        raise ParameterError(f"aircraft: expected a JSBSim model with the property {name!r}, got none")
    return node


def _engines(fdm: jsbsim.FGFDMExec) -> int:
    manager = fdm.get_property_manager()
    count = 0
    while manager.hasNode(f"propulsion/engine[{count}]"):
        count += 1
    return count


@functools.lru_cache(maxsize=32)
def trim_table(aircraft: str, speeds: tuple[float, ...], altitude_m: float) -> TrimTable:
    """Level, wings-level trim at each airspeed (m/s) and height (m above the ellipsoid), by
    JSBSim's full trim (``simulation/do_simple_trim = 1``), one fresh instance per speed.

    Raises
    ------
    ParameterError
        JSBSim cannot trim the aircraft at one of the speeds (outside its envelope).
    """
    alpha, elevator, throttle = [], [], []
    for speed in speeds:
        fdm = open_fdm(aircraft, 120.0)
        fdm["ic/h-sl-ft"] = altitude_m / _FT
        fdm["ic/vt-kts"] = speed / _KT
        fdm["ic/gamma-deg"] = 0.0
        fdm.run_ic()
        fdm["propulsion/set-running"] = -1
        try:
            fdm["simulation/do_simple_trim"] = 1
        except RuntimeError as exc:  # JSBSim's "Trim Failed"
            raise ParameterError(
                f"vehicle.v_min, vehicle.v_max: expected speeds at which {aircraft!r} flies level, "
                f"got {speed!r} m/s, where JSBSim cannot trim it ({exc})"
            ) from exc
        alpha.append(fdm["aero/alpha-rad"])
        elevator.append(fdm["fcs/elevator-cmd-norm"] + fdm["fcs/pitch-trim-cmd-norm"])
        throttle.append(fdm["fcs/throttle-cmd-norm"])
    return TrimTable(np.array(speeds), np.array(alpha), np.array(elevator), np.array(throttle))


def _set_wind(fdm: jsbsim.FGFDMExec, wind: Wind, airspeed: float, theta: float, seeds: np.random.SeedSequence):
    """The initial condition's wind (JSBSim's ``ic/vw-dir-deg`` is where it blows *to*, from
    north clockwise) and ground velocity (level flight at ``airspeed`` along the air heading
    ``theta`` plus the wind), and the turbulence's seed."""
    east, north = float(wind.velocity[0]), float(wind.velocity[1])
    fdm["ic/vw-mag-fps"] = math.hypot(east, north) / _FT
    fdm["ic/vw-dir-deg"] = math.degrees(math.atan2(east, north))
    fdm["ic/vn-fps"] = (airspeed * math.sin(theta) + north) / _FT
    fdm["ic/ve-fps"] = (airspeed * math.cos(theta) + east) / _FT
    fdm["ic/vd-fps"] = 0.0
    fdm["atmosphere/randomseed"] = int(seeds.generate_state(1)[0] % 2**31)


class Fleet:
    """N aircraft in JSBSim (see the module docstring).

    Parameters
    ----------
    config : JSBSimConfig
    initial_states : ndarray (N, 4)
        ``[px, py, theta, pz]`` (m, m, rad, m) in the local frame.
    speeds : ndarray (N,)
        Initial airspeeds, m/s.
    envelope : tuple of float
        ``(v_min, v_max)``, m/s: the trim table spans them.
    gains : AutopilotGains, optional
    wind : Wind, optional
        The air mass's velocity (JSBSim's ``atmosphere/wind-*``, set through the initial
        condition) and turbulence (JSBSim's MIL-F-8785C Dryden model, ``atmosphere/turb-type =
        3``, ``windspeed_at_20ft_AGL-fps`` and ``severity`` of the intensity); each aircraft
        starts at its airspeed relative to the air and its ``theta`` is its *air* heading
        (the ground velocity minus the mean wind). None: calm air (the properties untouched).
    seed : int
        With turbulence: aircraft ``i`` seeds JSBSim's generator (``atmosphere/randomseed``)
        from ``SeedSequence([seed, WIND_STREAM, i])``.
    """

    def __init__(
        self,
        config: JSBSimConfig,
        initial_states: np.ndarray,
        speeds: np.ndarray,
        envelope: tuple[float, float],
        gains: AutopilotGains | None = None,
        wind: Wind | None = None,
        seed: int = 0,
    ):
        self.config = config
        self.frame = config.frame
        low, high = envelope
        grid = tuple(float(v) for v in np.linspace(low, high, 5)) if high > low else (float(low),)
        self.trim = trim_table(config.aircraft, grid, config.altitude_m)
        states = np.array(initial_states, dtype=float)
        count = len(states)
        self.autopilot = Autopilot(self.trim, config.bank_limit, count, gains)
        self.fdms = [open_fdm(config.aircraft, config.rate_hz) for _ in range(count)]
        self.throttles: list[int] = []
        lat, lon, height = self.frame.to_geodetic(states[:, 0], states[:, 1], states[:, 3])
        alpha, elevator, throttle = self.trim.at(np.asarray(speeds, dtype=float))
        for i, fdm in enumerate(self.fdms):
            v = float(speeds[i])
            fdm["ic/lat-geod-rad"] = float(lat[i])
            fdm["ic/long-gc-rad"] = float(lon[i])
            fdm["ic/h-sl-ft"] = float(height[i]) / _FT
            fdm["ic/psi-true-rad"] = (0.5 * math.pi - states[i, 2]) % (2.0 * math.pi)
            fdm["ic/u-fps"] = v * math.cos(alpha[i]) / _FT
            fdm["ic/v-fps"] = 0.0
            fdm["ic/w-fps"] = v * math.sin(alpha[i]) / _FT
            fdm["ic/theta-rad"] = float(alpha[i])
            fdm["ic/phi-rad"] = 0.0
            engines = _engines(fdm)
            for e in range(engines):
                fdm[f"fcs/throttle-cmd-norm[{e}]"] = float(throttle[i])
            fdm["fcs/elevator-cmd-norm"] = float(elevator[i])
            fdm["fcs/pitch-trim-cmd-norm"] = 0.0
            if wind is not None:
                _set_wind(fdm, wind, v, float(states[i, 2]), np.random.SeedSequence([seed, WIND_STREAM, i]))
            if not fdm.run_ic():
                raise ParameterError(f"aircraft: JSBSim refused the initial state of aircraft {i}")
            fdm["propulsion/set-running"] = -1
            if wind is not None and wind.gusty:
                fdm["atmosphere/turb-type"] = 3
                fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = (
                    TURBULENCE_W20_MPS[wind.turbulence] / _FT
                )
                fdm["atmosphere/turbulence/milspec/severity"] = _SEVERITY[wind.turbulence]
            self.throttles.append(engines)
        manager = [fdm.get_property_manager() for fdm in self.fdms]
        self._read = [[_node(m, name) for name in _READ] for m in manager]
        self._write = [
            [_node(m, name) for name in _CONTROLS] + [_node(m, f"fcs/throttle-cmd-norm[{e}]") for e in range(engines)]
            for m, engines in zip(manager, self.throttles, strict=True)
        ]
        self.theta = states[:, 2].copy()
        self.time_s = 0.0
        # The mean wind, ft/s east and north: theta is read relative to the air mass.
        self.wind_fps = (0.0, 0.0) if wind is None else (float(wind.velocity[0]) / _FT, float(wind.velocity[1]) / _FT)

    @property
    def count(self) -> int:
        """N."""
        return len(self.fdms)

    def _measure(self, ids: np.ndarray) -> np.ndarray:
        """The raw properties of ``_READ`` of aircraft ``ids``, (len(ids), 13)."""
        return np.array([[node.get_double_value() for node in self._read[i]] for i in ids])

    def positions(self, ids: np.ndarray) -> np.ndarray:
        """Local positions ``[px, py, pz]`` (m) of aircraft ``ids``, (len(ids), 3)."""
        raw = np.array([[self._read[i][k].get_double_value() for k in range(3)] for i in ids])
        east, north, up = self.frame.to_local(raw[:, 0], raw[:, 1], raw[:, 2])
        return np.stack([east, north, up], axis=1)

    def states(self, ids: np.ndarray) -> np.ndarray:
        """States ``[px, py, theta, pz]`` of aircraft ``ids``, (len(ids), 4) (theta unwrapped)."""
        raw = self._measure(ids)
        east, north, up = self.frame.to_local(raw[:, 0], raw[:, 1], raw[:, 2])
        track = np.arctan2(raw[:, 4] - self.wind_fps[1], raw[:, 3] - self.wind_fps[0])
        previous = self.theta[ids]
        theta = previous + (track - previous + math.pi) % (2.0 * math.pi) - math.pi
        self.theta[ids] = theta
        return np.stack([east, north, theta, up], axis=1)

    def run(self, command: np.ndarray, ids: np.ndarray) -> None:
        """One plant step of aircraft ``ids`` with commands ``[v, omega, zeta]`` (len(ids), 3)."""
        raw = self._measure(ids)
        measured = Measured(
            airspeed=raw[:, 5] * _FT,
            phi=raw[:, 6],
            theta=raw[:, 7],
            beta=raw[:, 8],
            p=raw[:, 9],
            q=raw[:, 10],
            r=raw[:, 11],
            climb_rate=raw[:, 12] * _FT,
        )
        controls = self.autopilot.controls(command, measured, 1.0 / self.config.rate_hz, ids)
        aileron, elevator, rudder, throttle = (controls[k] for k in ("aileron", "elevator", "rudder", "throttle"))
        for j, i in enumerate(ids):
            nodes = self._write[i]
            nodes[0].set_double_value(float(aileron[j]))
            nodes[1].set_double_value(float(elevator[j]))
            nodes[2].set_double_value(float(rudder[j]))
            for node in nodes[3:]:
                node.set_double_value(float(throttle[j]))
            if not self.fdms[i].run():
                raise ParameterError(f"aircraft {i}: JSBSim stopped (the run ended or the model failed)")
