r"""BlueSky's MVP (Modified Voltage Potential) conflict resolution, run inside BlueSky.

The scenario's aircraft are created in a headless BlueSky (:mod:`safewing.adapters.bluesky_bridge`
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
from ..scenarios import Scenario
from ..scenarios.build import build_controller, resolve
from .base import (
    MethodRun,
    MethodUnavailable,
    comparison_recorders,
    cruise_speed,
    fly,
    method_run,
    record_every_for,
)

__all__ = ["MvpMethod", "MvpSettings", "bluesky_fleet"]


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


def bluesky_fleet(scenario: Scenario, aircraft_type: str = "M600", prefix: str = "SW") -> list[str]:
    """``CRE`` commands for the scenario's aircraft at their initial states (one per aircraft).

    The speed is the clipped nominal speed at t = 0, as CAS in knots; altitudes in feet.
    """
    from bluesky.tools.aero import vtas2cas

    states, goals = scenario.initial_states(), scenario.goals()
    u_hat = scenario.vehicle.clip(np.asarray(build_controller(scenario)(0.0, states, goals), dtype=float))
    lat, lon = bridge.xy_to_latlon(states[:, 0], states[:, 1])
    heading = bridge.theta_to_heading(states[:, 2])
    altitude = states[:, 3] + bridge.ALTITUDE_OFFSET
    cas = vtas2cas(u_hat[:, 0], altitude)
    return [
        f"CRE {prefix}{i:04d} {aircraft_type} {lat[i]:.10f} {lon[i]:.10f} {heading[i]:.8f} "
        f"{altitude[i] / bridge.FOOT:.6f} {cas[i] / bridge.KNOT:.8f}"
        for i in range(len(states))
    ]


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

    def run(self, scenario: Scenario) -> MethodRun:
        reason = self.available()
        if reason is not None:
            raise MethodUnavailable(reason)
        scenario = resolve(scenario)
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
        for line in bluesky_fleet(scenario, self.settings.aircraft_type):
            bridge.command(line)
        speed = cruise_speed(scenario)
        set_envelope(scenario, speed)
        goals_altitude = scenario.goals()[:, 2] + bridge.ALTITUDE_OFFSET
        start = bridge.traffic_states()
        start[:, 2] = scenario.initial_states()[:, 2] + np.angle(
            np.exp(1j * (start[:, 2] - scenario.initial_states()[:, 2]))
        )
        traffic = bs.traf

        def stepper(t: float, states: np.ndarray, u_hat: np.ndarray):
            nominal = limits.clip(u_hat)
            traffic.ap.trk[:] = bridge.theta_to_heading(states[:, 2] + nominal[:, 1] * dt)
            traffic.selspd[:] = vtas2cas(nominal[:, 0], traffic.alt)
            traffic.selalt[:] = goals_altitude
            traffic.selvs[:] = np.maximum(np.abs(nominal[:, 2]), 0.11)
            traffic.swlnav[:] = False
            # MVP's vertical rule evaluates both branches of an np.where, dividing by a zero
            # vertical speed in the branch it then discards: silence that numpy warning only.
            with np.errstate(divide="ignore", invalid="ignore"):
                bs.sim.step()
            following = bridge.traffic_states(traffic)
            turn = np.angle(np.exp(1j * (following[:, 2] - states[:, 2])))
            following[:, 2] = states[:, 2] + turn
            applied = np.column_stack([np.asarray(traffic.tas), turn / dt, np.asarray(traffic.vs)])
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
