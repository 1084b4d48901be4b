r"""safewing as a BlueSky conflict-resolution method: sensor-compatible control barrier functions.

Every conflict-resolution update, this method builds the fleet's states from BlueSky's traffic
arrays (positions in a local plane around the fleet, track, altitude), takes each aircraft's
autopilot command as the nominal command, runs safewing's decentralised safety filter (each
aircraft knows only the aircraft within the sensing range) and hands the safe commands back to
BlueSky as track, speed, vertical speed and altitude. A BlueSky user types::

    PLUGINS LOAD SAFEWING
    RESO SAFEWING
    SAFEWINGRANGE 350            ; sensing range, m (default 350)
    SAFEWINGLIMITS 12 18 13 3    ; optional: v_min v_max (m/s), turn rate (deg/s), climb rate (m/s)
    SAFEWING                     ; status: limits, D_s, range, filter statuses so far

Safe distance D_s is BlueSky's protected-zone radius (``ZONER``, in NM). The limits are the
fleet's performance envelope when it is usable (the largest minimum speed, the smallest maximum
speed and climb rate over the fleet, TAS; the turn rate ``g tan(bank) / v_max`` of the smallest
bank), otherwise (a rotorcraft envelope with ``v_min <= 0``, or after ``SAFEWINGLIMITS``) the
configured ones, by default the paper's 15-25 m/s, 13 deg/s, 3.9 m/s. The barrier is ``h~`` around
``h_turn`` with safewing's product defaults (``eps`` for the resolution interval and range, range
weights, clipped nominal). The guarantee assumes commands updated often: set the resolution
interval short (``DT ASAS 0.05``; BlueSky's default is 1 s).

Nominal command from BlueSky's autopilot (``ap.tas``, ``ap.trk``, ``ap.alt``, ``ap.vs``): speed
``ap.tas``; turn rate toward ``ap.trk`` that reaches it within one interval, capped at the turn
rate; climb rate toward ``ap.alt`` at ``ap.vs``, capped likewise. Safe command back to BlueSky:
track ``trk + omega dt``, speed ``v``, vertical speed ``|zeta|`` toward ``alt + zeta dt`` (over one
interval ``dt``).

Make this file findable: copy or link it into the ``plugins`` folder of BlueSky's work folder
(``ln -s "$(safewing bluesky-plugin-path)" ~/bluesky/plugins/safewing_plugin.py``), or start BlueSky
from Python with :func:`safewing.adapters.bluesky_bridge.start_bluesky`, which adds this folder.
"""

import math

import numpy as np
from bluesky import stack
from bluesky.tools.aero import g0
from bluesky.traffic.asas import ConflictResolution

import safewing as sw
from safewing.adapters import bluesky_bridge as bridge
from safewing.errors import SafewingError


def init_plugin():
    """BlueSky's plugin entry point: create the method (its stack commands) and describe it."""
    Safewing()
    config = {"plugin_name": "SAFEWING", "plugin_type": "sim"}
    return config


#: The configured limits when the envelope is unusable (the paper's aircraft).
DEFAULT_LIMITS = sw.FixedWingLimits(v_min=15.0, v_max=25.0, omega_max=math.radians(13.0), zeta_max=3.9)


def envelope_limits(traffic) -> sw.FixedWingLimits | None:
    """The fleet's limits from BlueSky's performance envelope, None when it is unusable."""
    perf = traffic.perf
    try:
        v_min, v_max, vs_min, vs_max = (np.asarray(a, dtype=float) for a in perf.currentlimits())
    except (AttributeError, TypeError):
        return None
    if traffic.ntraf == 0:
        return None
    low, high = float(np.max(v_min)), float(np.min(v_max))
    climb = float(min(np.min(vs_max), np.min(-vs_min)))
    bank = float(np.min(traffic.ap.bankdef))
    if not (0.0 < low < high and climb > 0.0 and 0.0 < bank < math.pi / 2):
        return None
    return sw.FixedWingLimits(v_min=low, v_max=high, omega_max=g0 * math.tan(bank) / high, zeta_max=climb)


class Safewing(ConflictResolution):
    """The safewing conflict-resolution method (``RESO SAFEWING``)."""

    def __init__(self):
        super().__init__()
        self.sensing_range = 350.0
        self.configured: sw.FixedWingLimits | None = None
        self._key = None
        self._filter = None
        self.limits: sw.FixedWingLimits | None = None
        self.status_counts = np.zeros(len(sw.FilterStatus), dtype=np.int64)
        self.min_barrier = math.inf

    def reset(self):
        super().reset()
        self._key, self._filter = None, None
        self.status_counts[:] = 0
        self.min_barrier = math.inf

    def _safety_filter(self, traffic, conf, interval: float):
        limits = self.configured or envelope_limits(traffic) or DEFAULT_LIMITS
        d_safe = float(conf.rpz_def)
        key = (limits, d_safe, self.sensing_range, interval)
        if key != self._key:
            plain = sw.TurnBarrier(limits, d_safe=d_safe)
            eps = sw.recommended_eps(plain, interval, self.sensing_range)
            barrier = sw.SensorCompatible(sw.TurnBarrier(limits, d_safe=d_safe, eps=eps), self.sensing_range)
            self._filter = sw.SafetyFilter(
                barrier, alpha=sw.Cubic(0.1), limits=limits, weights="range", clip_nominal=True
            )
            self._key, self.limits = key, limits
        return self._filter

    def update(self, conf, ownship, intruder):
        """Every resolution update: filter every aircraft's autopilot command."""
        import bluesky as bs

        if ConflictResolution.selected() is not Safewing or ownship.ntraf == 0:
            return
        interval = float(bs.traf.asastimer.dt_act)
        safety_filter = self._safety_filter(ownship, conf, interval)
        limits = safety_filter.limits  # the filter's own box (set with it)
        reference = (float(np.mean(ownship.lat)), float(np.mean(ownship.lon)))
        states = bridge.traffic_states(ownship, reference)
        ap = ownship.ap
        turn_needed = np.radians((np.asarray(ap.trk) - np.asarray(ownship.trk) + 180.0) % 360.0 - 180.0)
        climb_needed = np.asarray(ap.alt) - np.asarray(ownship.alt)
        u_hat = np.column_stack(
            [
                np.asarray(ap.tas, dtype=float),
                -np.clip(turn_needed / interval, -limits.omega_max, limits.omega_max),  # clockwise hdg
                np.sign(climb_needed) * np.minimum(np.abs(climb_needed) / interval, np.abs(ap.vs)),
            ]
        )
        out = safety_filter(states, u_hat)
        self.status_counts += np.bincount(out.status, minlength=len(self.status_counts))
        self.min_barrier = min(self.min_barrier, out.min_barrier)
        u = out.u
        self.trk = np.mod(np.asarray(ownship.trk) - np.degrees(u[:, 1] * interval), 360.0)
        self.tas = u[:, 0]
        self.vs = np.abs(u[:, 2])
        self.alt = np.asarray(ownship.alt) + u[:, 2] * interval
        self.active[:] = True

    @stack.command(name="SAFEWINGRANGE")
    def set_range(self, metres: float = -1.0):
        """SAFEWINGRANGE [metres]: the sensing range of every aircraft (default 350 m)."""
        if metres < 0:
            return True, f"SAFEWINGRANGE [m]: sensing range is {self.sensing_range:g} m"
        if not math.isfinite(metres) or metres <= 0:
            return False, f"SAFEWINGRANGE: expected a range > 0 m, got {metres!r}"
        self.sensing_range = float(metres)
        self._key = None
        return True, f"safewing sensing range set to {metres:g} m"

    @stack.command(name="SAFEWINGLIMITS")
    def set_limits(self, v_min: float = -1.0, v_max: float = -1.0, turn_rate_deg: float = -1.0,
                   climb_rate: float = -1.0):  # fmt: skip
        """SAFEWINGLIMITS [v_min v_max turn_rate_deg climb_rate]: fleet limits (m/s, deg/s, m/s)."""
        if v_min < 0 and v_max < 0:
            source = "configured" if self.configured else "envelope or default"
            return True, f"SAFEWINGLIMITS v_min v_max turn_rate_deg climb_rate: limits are {source}: {self.limits}"
        try:
            self.configured = sw.FixedWingLimits(v_min, v_max, math.radians(turn_rate_deg), climb_rate)
        except SafewingError as exc:
            return False, f"SAFEWINGLIMITS: {exc}"
        self._key = None
        return True, f"safewing limits set to {self.configured}"

    @stack.command(name="SAFEWING")
    def status(self):
        """SAFEWING: the method's limits, D_s, range and the filter statuses counted so far."""
        counts = ", ".join(
            f"{name} {int(n)}" for name, n in zip(sw.FilterStatus.names(), self.status_counts, strict=True)
        )
        d_safe = self._key[1] if self._key else float("nan")
        return True, (
            f"safewing: limits {self.limits}, D_s {d_safe:.4g} m, range {self.sensing_range:g} m, "
            f"min barrier {self.min_barrier:.4g}; aircraft-updates: {counts}"
        )
