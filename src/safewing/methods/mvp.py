r"""BlueSky's MVP (Modified Voltage Potential) conflict resolution, run inside BlueSky.

The scenario's aircraft are created in a headless BlueSky (``safewing.adapters.bluesky_bridge``
has the frames and units) with ``CRE``; BlueSky's own conflict detection (state-based) and
``RESO MVP`` resolve conflicts; BlueSky integrates the aircraft at the scenario's dt. The
scenario's nominal controller is the autopilot: every step its command is written into the
autopilot selections (heading target ``hdg(theta + clip(omega_hat) dt)``, speed ``clip(v_hat)``
as CAS, altitude ``goal z`` at ``|clip(zeta_hat)|``), which BlueSky follows whenever MVP is not
active for that aircraft. Positions are read back every step and measured in metres by the same
recorders as every other method.

Settings (:class:`MvpSettings`): ``ASAS ON``, ``RESO MVP``, ``ZONER`` = D_s (converted to
nautical miles), ``ZONEDH`` = D_s (in feet; MVP may also resolve vertically, as by default),
``DTLOOK`` = 300 s, BlueSky's default conflict-detection interval (``asas_dt`` = 1 s) and
resolution margin (``asas_marh`` = 1.05).

Scaling caveats
    * MVP was designed for airliners (5 NM zones, minutes of look-ahead). Here the zone is
      5 m, 1852 times smaller; MVP's head-on special case replaces a miss distance below 10 m
      by 10 m, which at this scale is twice the zone. With a 300 s look-ahead at 40 m/s closing
      speed nearly every pair of a converging circle is "in conflict" at once and MVP sums one
      resolution per pair.
    * BlueSky has no small fixed-wing performance model: aircraft are created as the OpenAP
      rotorcraft type ``M600`` (BlueSky keeps a rotorcraft's envelope as it is set) and the
      envelope is overwritten with the scenario's limits: speed ``[v_min, v_max]``, climb rate
      ``+-zeta_max``. BlueSky accelerates at 3.5 m/s^2 (its rotorcraft value) rather than
      instantly as safewing's model does.
    * BlueSky turns at ``g tan(bank) / V``. The bank is set (``BANK``) so that the turn rate is
      ``omega_max`` at the nominal cruise speed; below that speed BlueSky turns faster than
      ``omega_max`` (17 deg/s at 15 m/s for 13 deg/s at 20 m/s), an advantage to MVP.
    * The conflict detection and MVP run every ``asas_dt`` = 1 s, not every step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _validate
from ..adapters import bluesky_bridge as bridge
from ..errors import ParameterError
from ..scenarios import Scenario
from ..scenarios.build import build_controller, resolve
from .base import (
    MethodRun,
    MethodUnavailable,
    comparison_recorders,
    cruise_speed,
    fly,
    method_run,
    peer_refusal,
    record_every_for,
)

__all__ = ["MvpMethod", "MvpSettings", "bluesky_create", "bluesky_fleet", "callsign"]


@dataclass(frozen=True)
class MvpSettings:
    """MVP's settings (see the module docstring).

    Parameters
    ----------
    lookahead : float
        ``DTLOOK``, s, > 0.
    aircraft_type : str
        The BlueSky type created (its envelope is overwritten with the scenario's limits).
    """

    lookahead: float = 300.0
    aircraft_type: str = "M600"

    def __post_init__(self) -> None:
        object.__setattr__(self, "lookahead", _validate.positive("lookahead", self.lookahead))


def callsign(i: int, prefix: str = "SW") -> str:
    """BlueSky's name of safewing's aircraft ``i``."""
    return f"{prefix}{i:04d}"


def bluesky_create(
    states: np.ndarray, speeds: np.ndarray, ids, aircraft_type: str = "M600", prefix: str = "SW"
) -> list[str]:
    """``CRE`` commands for aircraft ``ids`` at ``states`` (N, 4) flying ``speeds`` (N,) m/s TAS.

    The speed goes as CAS in knots at the aircraft's altitude; altitudes in feet.
    """
    from bluesky.tools.aero import vtas2cas

    ids = np.asarray(ids, dtype=np.int64)
    lat, lon = bridge.xy_to_latlon(states[ids, 0], states[ids, 1])
    heading = bridge.theta_to_heading(states[ids, 2])
    altitude = states[ids, 3] + bridge.ALTITUDE_OFFSET
    cas = vtas2cas(np.asarray(speeds, dtype=float)[ids], altitude)
    return [
        f"CRE {callsign(int(i), prefix)} {aircraft_type} {lat[n]:.10f} {lon[n]:.10f} {heading[n]:.8f} "
        f"{altitude[n] / bridge.FOOT:.6f} {cas[n] / bridge.KNOT:.8f}"
        for n, i in enumerate(ids)
    ]


def bluesky_fleet(scenario: Scenario, aircraft_type: str = "M600", prefix: str = "SW") -> list[str]:
    """``CRE`` commands for the scenario's aircraft at their initial states (one per aircraft).

    The speed is the clipped nominal speed at t = 0, as CAS in knots; altitudes in feet.
    """
    states, goals = scenario.initial_states(), scenario.goals()
    u_hat = scenario.vehicle.clip(np.asarray(build_controller(scenario)(0.0, states, goals), dtype=float))
    return bluesky_create(states, u_hat[:, 0], range(len(states)), aircraft_type, prefix)


def set_envelope(scenario: Scenario, speed: float) -> None:
    """Overwrite BlueSky's performance envelope of every aircraft with the scenario's limits."""
    import bluesky as bs

    limits = scenario.vehicle
    perf = bs.traf.perf
    perf.vmin[:] = limits.v_min
    perf.vmax[:] = limits.v_max
    perf.vsmin[:] = -limits.zeta_max
    perf.vsmax[:] = limits.zeta_max
    bs.traf.ap.bankdef[:] = np.radians(bridge.bank_for_turn_rate(limits.omega_max, speed))


class MvpMethod:
    """BlueSky's MVP, headless (see the module docstring)."""

    name = "mvp"
    description = "BlueSky's MVP conflict resolution, run inside BlueSky (headless)"

    def __init__(self, settings: MvpSettings | None = None):
        self.settings = settings or MvpSettings()

    def available(self) -> str | None:
        return bridge.bluesky_available()

    def refuses(self, scenario: Scenario) -> str | None:
        return peer_refusal(scenario, self.name)

    def run(self, scenario: Scenario) -> MethodRun:
        reason = self.available()
        if reason is not None:
            raise MethodUnavailable(reason)
        scenario = resolve(scenario)
        refused = self.refuses(scenario)
        if refused is not None:
            raise ParameterError(f"method: {refused}")
        bs = bridge.start_bluesky()
        from bluesky.tools.aero import vtas2cas

        bridge.reset()
        limits, dt = scenario.vehicle, scenario.sim.dt
        d_safe = scenario.barrier.d_safe
        for line in (
            f"DT {dt!r}",
            "ASAS ON",
            "RESO MVP",
            f"ZONER {d_safe / bridge.NAUTICAL_MILE!r}",
            f"ZONEDH {d_safe / bridge.FOOT!r}",
            f"DTLOOK {self.settings.lookahead!r}",
        ):
            bridge.command(line)
        states = scenario.initial_states()
        count = len(states)
        names = [callsign(i) for i in range(count)]
        initial = np.array([craft.spawn_time <= 0.0 for craft in scenario.aircraft])
        u_start = limits.clip(np.asarray(build_controller(scenario)(0.0, states, scenario.goals()), dtype=float))
        kind = self.settings.aircraft_type
        for line in bluesky_create(states, u_start[:, 0], np.flatnonzero(initial), kind):
            bridge.command(line)
        speed = cruise_speed(scenario)
        set_envelope(scenario, speed)
        goals_altitude = scenario.goals()[:, 2] + bridge.ALTITUDE_OFFSET
        start = states.copy()
        if initial.any():
            start[initial] = bridge.traffic_states()
            start[:, 2] = states[:, 2] + np.angle(np.exp(1j * (start[:, 2] - states[:, 2])))
        traffic = bs.traf
        created = initial.copy()  # aircraft that are in BlueSky now
        rows = np.arange(int(initial.sum()))  # BlueSky's row of each of them, in id order

        def stepper(t: float, states: np.ndarray, u_hat: np.ndarray, active: np.ndarray | None):
            nonlocal rows
            inside = np.ones(count, dtype=bool) if active is None else active
            if np.any(inside != created):  # spawns and removals: CRE and DEL in BlueSky
                for i in np.flatnonzero(created & ~inside):
                    bridge.command(f"DEL {names[i]}")
                new = np.flatnonzero(inside & ~created)
                for line in bluesky_create(states, limits.clip(u_hat)[:, 0], new, kind):
                    bridge.command(line)
                if new.size:
                    set_envelope(scenario, speed)
                created[:] = inside
                row_of = {name: row for row, name in enumerate(traffic.id)}
                rows = np.array([row_of[names[i]] for i in np.flatnonzero(inside)], dtype=np.int64)
            ids = np.flatnonzero(inside)
            nominal = limits.clip(u_hat[ids])
            traffic.ap.trk[rows] = bridge.theta_to_heading(states[ids, 2] + nominal[:, 1] * dt)
            traffic.selspd[rows] = vtas2cas(nominal[:, 0], np.asarray(traffic.alt)[rows])
            traffic.selalt[rows] = goals_altitude[ids]
            traffic.selvs[rows] = np.maximum(np.abs(nominal[:, 2]), 0.11)
            traffic.swlnav[:] = False
            # MVP's vertical rule evaluates both branches of an np.where, dividing by a zero
            # vertical speed in the branch it then discards: silence that numpy warning only.
            with np.errstate(divide="ignore", invalid="ignore"):
                bs.sim.step()
            now = bridge.traffic_states(traffic)[rows]
            turn = np.angle(np.exp(1j * (now[:, 2] - states[ids, 2])))
            now[:, 2] = states[ids, 2] + turn
            following = states.copy()
            following[ids] = now
            applied = limits.clip(u_hat)  # outside the airspace: the clipped nominal (as simulate's)
            applied[ids] = np.column_stack([np.asarray(traffic.tas)[rows], turn / dt, np.asarray(traffic.vs)[rows]])
            return following, applied

        result = fly(
            scenario,
            stepper,
            initial_states=start,
            record_every=record_every_for(scenario),
            recorders=comparison_recorders(),
        )
        bank = bridge.bank_for_turn_rate(limits.omega_max, speed)
        notes = (
            f"BlueSky {self.settings.aircraft_type} with the scenario's envelope, bank {bank:.1f} deg, "
            f"zone {d_safe:g} m, lookahead {self.settings.lookahead:g} s, asas_dt {bs.settings.asas_dt:g} s"
        )
        return method_run(self.name, result, notes)
