"""N aircraft in JSBSim, one ``jsbsim.FGFDMExec`` each, flown by safewing's autopilot.

:class:`Fleet` is the plant: it starts every aircraft trimmed at its initial state (position
and heading from the local frame, :class:`~safewing.plants.frames.LocalFrame`; airspeed, angle
of attack and controls from the trim table), then, for each filter step, holds the safe
commands ``[v, omega, zeta]`` while JSBSim and the autopilot run ``substeps`` plant steps of
``1 / rate_hz`` (:meth:`Fleet.fly`), and reads the states ``[px, py, theta, pz]`` back: ``px``,
``py``, ``pz`` the position (east, north, up, m) from ``position/lat-geod-rad``,
``position/long-gc-rad`` and ``position/h-sl-meters`` (height above the WGS84 ellipsoid,
JSBSim's sea level), ``theta`` the direction of the ground velocity (``velocities/v-east-fps``,
``v-north-fps``) from east towards north, unwrapped so that it is continuous.
:func:`trim_table` makes the trim table with JSBSim's own trim (``simulation/do_simple_trim = 1``:
full trim, level flight, wings level).

Two implementations of the one autopilot (:mod:`safewing.plants.autopilot` has its loops):

* **in JSBSim** (``autopilot = "jsbsim"``), for an aircraft that attaches safewing's system
  ``Systems/safewing_autopilot.xml`` (the package's UAV does): the loops are JSBSim flight
  controls, run in C++ in every plant step; Python writes the held command and the trim values
  at the commanded airspeed once per filter step and reads the positions after each plant step,
  one aircraft at a time (its ``substeps`` plant steps in a row, which keeps its JSBSim
  instance in the processor's cache). JSBSim runs its flight controls after its integration
  step, so the loops read that step's attitude and body rates (and the airspeed and sideslip of
  the step before, JSBSim's own order);
* **in Python** (``autopilot = "python"``), for any other aircraft (the jsbsim wheel's, a
  folder without the system): :class:`~safewing.plants.autopilot.Autopilot` on every aircraft
  at once in each plant step, on the states JSBSim reports after the previous one.

``"auto"`` (the default) picks the first when the aircraft attaches the system. The two agree to
within the one-step difference of what they read (tests/plants/test_jsbsim.py).

Aircraft (``aircraft``): ``"safewing_uav"``, the package's own (``plants/aircraft/``), any
aircraft of the jsbsim wheel by name (``"J3Cub"``, ``"c172p"``), or a folder with
``<folder name>.xml`` (and its ``Engines/``, ``Systems/``). This module imports jsbsim
(``safewing[jsbsim]``).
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

__all__ = ["AUTOPILOTS", "Fleet", "aircraft_location", "open_fdm", "trim_table"]

_FT = 0.3048
_KT = 1852.0 / 3600.0
#: Where the autopilot runs (see the module docstring).
AUTOPILOTS = ("auto", "jsbsim", "python")
_POSITION = ("position/lat-geod-rad", "position/long-gc-rad", "position/h-sl-meters")
_TRACK = ("velocities/v-east-fps", "velocities/v-north-fps")
_READ = (
    *_POSITION,
    *_TRACK,
    "velocities/vt-fps",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "aero/beta-rad",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "velocities/h-dot-fps",
)
# safewing_autopilot.xml: its switch, its inputs (the held command and the trim at its airspeed),
# and the properties of its limit and gains (AutopilotGains field -> property)
_ENGAGED = "safewing/autopilot/engaged"
_HOLD = (
    "safewing/command/airspeed-mps",
    "safewing/command/turn-rate-rad_sec",
    "safewing/command/climb-rate-mps",
    "safewing/trim/alpha-rad",
    "safewing/trim/elevator-norm",
    "safewing/trim/throttle-norm",
)
_BANK_LIMIT = "safewing/limit/bank-rad"
_GAINS = {
    "bank": "safewing/gain/bank",
    "roll_rate": "safewing/gain/roll-rate",
    "turn_integral": "safewing/gain/turn-integral",
    "sideslip": "safewing/gain/sideslip",
    "yaw_rate": "safewing/gain/yaw-rate",
    "pitch": "safewing/gain/pitch",
    "pitch_rate": "safewing/gain/pitch-rate",
    "path_integral": "safewing/gain/path-integral",
    "turn_pitch": "safewing/gain/turn-pitch",
    "speed": "safewing/gain/speed",
    "speed_integral": "safewing/gain/speed-integral",
}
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
    autopilot : str
        ``"auto"`` (default), ``"jsbsim"`` or ``"python"``: where the autopilot runs (the module
        docstring); ``"jsbsim"`` needs an aircraft that attaches ``safewing_autopilot.xml``.
    wind : Wind, optional
        The air mass's velocity (JSBSim's ``atmosphere/wind-*``, set through the initial
        condition) and turbulence (JSBSim's MIL-F-8785C Dryden model, ``atmosphere/turb-type =
        3``, ``windspeed_at_20ft_AGL-fps`` and ``severity`` of the intensity); each aircraft
        starts at its airspeed relative to the air and its ``theta`` is its *air* heading
        (the ground velocity minus the mean wind). None: calm air (the properties untouched).
    seed : int
        With turbulence: aircraft ``i`` seeds JSBSim's generator (``atmosphere/randomseed``)
        from ``SeedSequence([seed, WIND_STREAM, i])``.

    Attributes
    ----------
    in_jsbsim : bool
        The autopilot runs in JSBSim's flight controls.
    autopilot : Autopilot or None
        The Python autopilot and its integrators (None when it runs in JSBSim).
    """

    def __init__(
        self,
        config: JSBSimConfig,
        initial_states: np.ndarray,
        speeds: np.ndarray,
        envelope: tuple[float, float],
        gains: AutopilotGains | None = None,
        autopilot: str = "auto",
        wind: Wind | None = None,
        seed: int = 0,
    ):
        if autopilot not in AUTOPILOTS:
            raise ParameterError(f"autopilot: expected one of {', '.join(AUTOPILOTS)}, got {autopilot!r}")
        self.config = config
        self.frame = config.frame
        low, high = envelope
        grid = tuple(float(v) for v in np.linspace(low, high, 5)) if high > low else (float(low),)
        self.trim = trim_table(config.aircraft, grid, config.altitude_m)
        states = np.array(initial_states, dtype=float)
        count = len(states)
        gains = gains if gains is not None else AutopilotGains()
        self.fdms = [open_fdm(config.aircraft, config.rate_hz) for _ in range(count)]
        manager = [fdm.get_property_manager() for fdm in self.fdms]
        attached = bool(count) and manager[0].hasNode(_ENGAGED)
        if autopilot == "jsbsim" and not attached:
            raise ParameterError(
                f"autopilot: expected an aircraft that attaches safewing_autopilot.xml for 'jsbsim', "
                f"got {config.aircraft!r} without it"
            )
        self.in_jsbsim = attached and autopilot != "python"
        self.autopilot = None if self.in_jsbsim else Autopilot(self.trim, config.bank_limit, count, gains)
        self.throttles: list[int] = []
        lat, lon, height = self.frame.to_geodetic(states[:, 0], states[:, 1], states[:, 3])
        speeds = np.asarray(speeds, dtype=float)
        alpha, elevator, throttle = self.trim.at(speeds)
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
            if self.in_jsbsim and engines != 1:
                raise ParameterError(
                    f"aircraft: expected one engine for safewing_autopilot.xml (it drives "
                    f"fcs/throttle-cmd-norm[0]), got {engines} in {config.aircraft!r}"
                )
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
        self._read = [[_node(m, name) for name in _READ] for m in manager]
        self._write = [
            [_node(m, name) for name in _CONTROLS] + [_node(m, f"fcs/throttle-cmd-norm[{e}]") for e in range(engines)]
            for m, engines in zip(manager, self.throttles, strict=True)
        ]
        # bound methods, called in the inner loops without an attribute lookup
        self._runs = [fdm.run for fdm in self.fdms]
        self._get_position = [[node.get_double_value for node in nodes[:3]] for nodes in self._read]
        self._get_track = [[node.get_double_value for node in nodes[3:5]] for nodes in self._read]
        self._set_hold: list[list] = []
        if self.in_jsbsim:
            for m in manager:
                _node(m, _BANK_LIMIT).set_double_value(config.bank_limit)
                for field, name in _GAINS.items():
                    _node(m, name).set_double_value(float(getattr(gains, field)))
                self._set_hold.append([_node(m, name).set_double_value for name in _HOLD])
            # held until the first filter step: the initial airspeed, straight and level
            self._hold(np.column_stack([speeds, np.zeros(count), np.zeros(count)]), np.arange(count))
            for m in manager:  # after run_ic, whose run (dt = 0) must not move the integrators
                _node(m, _ENGAGED).set_double_value(1.0)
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

    def _local(self, raw: np.ndarray) -> np.ndarray:
        """Local positions (..., 3) of raw ``[lat, lon, h]`` (..., 3)."""
        east, north, up = self.frame.to_local(raw[..., 0], raw[..., 1], raw[..., 2])
        return np.stack([east, north, up], axis=-1)

    def positions(self, ids: np.ndarray) -> np.ndarray:
        """Local positions ``[px, py, pz]`` (m) of aircraft ``ids``, (len(ids), 3)."""
        get = self._get_position
        return self._local(np.array([[read() for read in get[i]] for i in ids]).reshape(-1, 3))

    def states(self, ids: np.ndarray) -> np.ndarray:
        """States ``[px, py, theta, pz]`` of aircraft ``ids``, (len(ids), 4) (theta unwrapped)."""
        east, north, up = self.positions(ids).T
        return np.stack([east, north, self.headings(ids), up], axis=1)

    def headings(self, ids: np.ndarray) -> np.ndarray:
        """``theta`` of aircraft ``ids`` (len(ids),), rad: the direction of the velocity relative to
        the air mass (the ground velocity minus the mean wind) from east towards north, unwrapped
        (continuous from the previous call's)."""
        get = self._get_track
        raw = np.array([[read() for read in get[i]] for i in ids]).reshape(-1, 2)
        track = np.arctan2(raw[:, 1] - self.wind_fps[1], raw[:, 0] - self.wind_fps[0])
        previous = self.theta[ids]
        theta = previous + (track - previous + math.pi) % (2.0 * math.pi) - math.pi
        self.theta[ids] = theta
        return theta

    def inputs(self, ids: np.ndarray) -> np.ndarray:
        """The actual ``[v, omega, zeta]`` of aircraft ``ids`` (len(ids), 3): the horizontal speed
        relative to the air mass (m/s), minus the Euler heading rate ``(q sin phi + r cos phi) / cos theta``
        (rad/s, the track's rate in coordinated flight) and the climb rate (m/s), what
        ``barrier.lag = "states"`` starts the evading manoeuvre from."""
        raw = self._measure(ids)
        v = np.hypot(raw[:, 3] - self.wind_fps[0], raw[:, 4] - self.wind_fps[1]) * _FT
        phi, pitch, q, r = raw[:, 6], raw[:, 7], raw[:, 10], raw[:, 11]
        omega = -(q * np.sin(phi) + r * np.cos(phi)) / np.cos(pitch)  # psi clockwise, theta counter-clockwise
        return np.column_stack([v, omega, raw[:, 12] * _FT])

    def _hold(self, command: np.ndarray, ids: np.ndarray) -> None:
        """Write commands ``[v, omega, zeta]`` (len(ids), 3) and the trim at ``v`` to the
        autopilot in JSBSim of aircraft ``ids``."""
        alpha, elevator, throttle = self.trim.at(command[:, 0])
        rows = np.column_stack([command, alpha, elevator, throttle]).tolist()
        for i, row in zip(ids.tolist(), rows, strict=True):
            for write, value in zip(self._set_hold[i], row, strict=True):
                write(value)

    def _control(self, command: np.ndarray, ids: np.ndarray, raw: np.ndarray) -> None:
        """The Python autopilot: the controls of aircraft ``ids`` from their ``_READ`` values ``raw``."""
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
        assert self.autopilot is not None
        controls = self.autopilot.controls(command, measured, 1.0 / self.config.rate_hz, ids)
        rows = np.column_stack([controls[k] for k in ("aileron", "elevator", "rudder", "throttle")]).tolist()
        for i, (aileron, elevator, rudder, throttle) in zip(ids.tolist(), rows, strict=True):
            nodes = self._write[i]
            nodes[0].set_double_value(aileron)
            nodes[1].set_double_value(elevator)
            nodes[2].set_double_value(rudder)
            for node in nodes[3:]:
                node.set_double_value(throttle)

    def _step(self, i: int) -> None:
        if not self._runs[i]():
            raise ParameterError(f"aircraft {i}: JSBSim stopped (the run ended or the model failed)")

    def run(self, command: np.ndarray, ids: np.ndarray) -> None:
        """One plant step of aircraft ``ids`` with commands ``[v, omega, zeta]`` (len(ids), 3)."""
        if self.in_jsbsim:
            self._hold(command, ids)
        else:
            self._control(command, ids, self._measure(ids))
        for i in ids.tolist():
            self._step(i)

    def fly(self, command: np.ndarray, ids: np.ndarray, substeps: int) -> np.ndarray:
        """``substeps`` plant steps of aircraft ``ids`` holding commands ``[v, omega, zeta]``
        (len(ids), 3); the local positions ``[px, py, pz]`` after each, (substeps, len(ids), 3).

        The same bits as ``substeps`` calls of :meth:`run`, each followed by :meth:`positions`.
        """
        count = len(ids)
        if not self.in_jsbsim:  # every aircraft at once in each plant step (the autopilot is vectorised)
            raw = self._measure(ids)
            flown = []
            for _ in range(substeps):
                self._control(command, ids, raw)
                for i in ids.tolist():
                    self._step(i)
                raw = self._measure(ids)
                flown.append(raw[:, :3])
            return self._local(np.stack(flown) if flown else np.empty((0, count, 3)))
        self._hold(command, ids)
        values: list[float] = []
        append = values.append
        for i in ids.tolist():  # one aircraft's plant steps in a row: its JSBSim instance stays in cache
            run = self._runs[i]
            lat, lon, height = self._get_position[i]
            for _ in range(substeps):
                if not run():
                    raise ParameterError(f"aircraft {i}: JSBSim stopped (the run ended or the model failed)")
                append(lat())
                append(lon())
                append(height())
        raw = np.array(values, dtype=float).reshape(count, substeps, 3)
        return self._local(raw.transpose(1, 0, 2))
