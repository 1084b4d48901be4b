r"""safewing as a BlueSky conflict-resolution method: sensor-compatible control barrier functions.

Every base step of BlueSky's clock, this method builds the fleet's states from BlueSky's traffic
arrays (positions in a local plane around the fleet, track, altitude), takes each aircraft's
autopilot command as the nominal command, runs safewing's decentralised safety filter (each
aircraft knows only the aircraft within the sensing range) and hands the safe commands back to
BlueSky as track, speed, vertical speed and altitude. A BlueSky user types::

    PLUGINS LOAD SAFEWING
    RESO SAFEWING
    SAFEWINGRANGE 350            ; sensing range, m (default 350)
    SAFEWINGLIMITS 12 18 13 3    ; optional: v_min v_max (m/s), turn rate (deg/s), climb rate (m/s)
    SAFEWING                     ; status: limits, D_s, step, eps, range, min barrier, statuses

Safe distance D_s is BlueSky's protected-zone radius (``ZONER``, in NM; the largest one when
aircraft have their own). The limits are the fleet's performance envelope when it is usable (the
largest minimum speed, the smallest maximum speed and climb rate over the fleet, TAS; the turn
rate ``g tan(bank) / v_max`` of the smallest bank), otherwise (a rotorcraft envelope with
``v_min <= 0``, or after ``SAFEWINGLIMITS``) the configured ones, by default the paper's 15-25 m/s,
13 deg/s, 3.9 m/s. The barrier is ``h~`` around ``h_turn`` with safewing's product defaults
(``eps`` for the filter step and range, range weights, clipped nominal).

The resolution interval. BlueSky calls a resolution method every ``asas_dt`` (1 s by default;
``settings.cfg`` sets it, ``DT ASAS ...`` does not: BlueSky 1.1.1 upper-cases the timer name and
answers "Timer ASAS not found"). A command held for 1 s is far too long for the guarantee (head-on,
the barrier falls to -5 m). So the filter does not run at that interval: it runs at every base
step of BlueSky's clock (``DT``, 0.05 s by default), from a pre-update hook, whatever the resolution
interval is (sub-stepping inside the interval), and ``eps`` follows the rule of
docs/discrete-time.md for that step, :func:`safewing.recommended_eps`. A base step longer than
:func:`safewing.adapters.bluesky_bridge.longest_step` is refused (one line in BlueSky's console
naming the fix, ``DT ...``): there the rule's ``eps`` no longer fits the sensing range, or one
step carries a pair across the level where the barrier condition starts to act. (The paper's
15-25 m/s aircraft at R = 350 m need ``DT 0.02`` or shorter; 12-18 m/s ones accept BlueSky's
default 0.05 s.)

When the method cannot run (the step refused, or a protected zone too large for the sensing
range: BlueSky's default ``ZONER`` of 5 NM needs R_min of about 9.5 km; note that ``ASAS ON``
after ``ZONER`` starts a new detection method with the default zone), it says why in one console
line (once per setting) and falls back to no resolution: every aircraft follows its autopilot
(``active`` false), and ``SAFEWING`` reports the reason and the aircraft-steps left unresolved.
A safewing error during a step (non-finite traffic states, say) does the same for that step. It
never raises a safewing error out of BlueSky's ``sim.step``.

Nominal command from BlueSky's autopilot (``ap.tas``, ``ap.trk``, ``ap.alt``, ``ap.vs``): speed
``ap.tas``; turn rate toward ``ap.trk`` that reaches it within one step, capped at the turn rate;
climb rate toward ``ap.alt`` at ``ap.vs``, capped likewise. Safe command back to BlueSky: track
``trk + omega dt``, speed ``v``, vertical speed ``|zeta|`` toward ``alt + zeta dt`` (over one step
``dt``); BlueSky reaches such a track within the step when its bank allows the turn rate.

Make this file findable: copy or link it into the ``plugins`` folder of BlueSky's work folder
(``ln -s "$(safewing bluesky-plugin-path)" ~/bluesky/plugins/safewing_plugin.py``), or start BlueSky
from Python with :func:`safewing.adapters.bluesky_bridge.start_bluesky`, which adds this folder.
BlueSky's console shows the method's lines; a headless, detached BlueSky sends them nowhere, so
``SAFEWING`` repeats the last one.
"""

import math

import numpy as np
from bluesky import stack
from bluesky.core import timed_function
from bluesky.tools.aero import g0
from bluesky.traffic.asas import ConflictResolution

import safewing as sw
from safewing.adapters import bluesky_bridge as bridge
from safewing.errors import SafewingError


def init_plugin():
    """BlueSky's plugin entry point: create the method (its stack commands), hook the filter step."""
    method = Safewing()
    # Every base step (a timer of interval 0 fires at each step), before the traffic moves.
    timed_function(method.substep, name="SAFEWING.substep", dt=0, hook="preupdate")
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
        self.plan: bridge.Plan | None = None
        self.status_counts = np.zeros(len(sw.FilterStatus), dtype=np.int64)
        self.unresolved = 0
        self.min_barrier = math.inf
        self.notice = ""
        self._failure = ""

    @property
    def limits(self) -> sw.FixedWingLimits | None:
        """The limits of the current setting (None before the first step)."""
        return self.plan.limits if self.plan else None

    def reset(self):
        """BlueSky's reset (``IC``, ``RESET``): default range and limits, counts cleared."""
        super().reset()
        self.sensing_range = 350.0
        self.configured = None
        self.plan = None
        self.status_counts[:] = 0
        self.unresolved = 0
        self.min_barrier = math.inf
        self.notice = ""
        self._failure = ""

    def _current_plan(self, traffic, conf, step: float) -> bridge.Plan:
        limits = self.configured or envelope_limits(traffic) or DEFAULT_LIMITS
        zones = np.asarray(conf.rpz, dtype=float)
        d_safe = float(zones.max()) if zones.size == traffic.ntraf and zones.size else float(conf.rpz_def)
        current = self.plan
        if current is None or (current.limits, current.d_safe, current.sensing_range, current.step) != (
            limits, d_safe, self.sensing_range, step
        ):  # fmt: skip
            current = self.plan = bridge.plan(limits, d_safe, self.sensing_range, step)
            if current.refusal:
                self.notice = current.refusal
                stack.echo(current.refusal)
        return current

    def update(self, conf, ownship, intruder):
        """At BlueSky's resolution interval: nothing beyond the base steps (:meth:`substep`)."""

    def substep(self, dt: float):
        """Every base step ``dt`` (s): filter every aircraft's autopilot command (or follow the autopilot).

        BlueSky's timer passes ``dt``: the step about to be flown (``bs.sim.simdt`` is still the
        previous one in a pre-update hook).
        """
        import bluesky as bs

        ownship = bs.traf
        if ConflictResolution.selected() is not Safewing or ownship.ntraf == 0:
            return
        step = float(dt)
        current = self._current_plan(ownship, bs.traf.cd, step)
        if current.safety_filter is None:
            self.active[:] = False
            self.unresolved += ownship.ntraf
            return
        safety_filter = current.safety_filter
        limits = current.limits
        reference = (float(np.mean(ownship.lat)), float(np.mean(ownship.lon)))
        states = bridge.traffic_states(ownship, reference)
        ap = ownship.ap
        turn_needed = np.radians((np.asarray(ap.trk) - np.asarray(ownship.trk) + 180.0) % 360.0 - 180.0)
        climb_needed = np.asarray(ap.alt) - np.asarray(ownship.alt)
        u_hat = np.column_stack(
            [
                np.asarray(ap.tas, dtype=float),
                -np.clip(turn_needed / step, -limits.omega_max, limits.omega_max),  # clockwise hdg
                np.sign(climb_needed) * np.minimum(np.abs(climb_needed) / step, np.abs(ap.vs)),
            ]
        )
        try:
            out = safety_filter(states, u_hat)
        except SafewingError as exc:  # e.g. non-finite traffic states: say so, follow the autopilot
            if str(exc) != self._failure:  # one console line per distinct failure
                self._failure = str(exc)
                self.notice = f"SAFEWING: resolution off at t = {bs.sim.simt:g} s: {exc}"
                stack.echo(self.notice)
            self.active[:] = False
            self.unresolved += ownship.ntraf
            return
        self.status_counts += np.bincount(out.status, minlength=len(self.status_counts))
        self.min_barrier = min(self.min_barrier, out.min_barrier)
        u = out.u
        self.trk = np.mod(np.asarray(ownship.trk) - np.degrees(u[:, 1] * step), 360.0)
        self.tas = u[:, 0]
        self.vs = np.abs(u[:, 2])
        self.alt = np.asarray(ownship.alt) + u[:, 2] * step
        self.active[:] = True

    @stack.command(name="SAFEWINGRANGE")
    def set_range(self, metres: float = -1.0):
        """SAFEWINGRANGE [metres]: the sensing range of every aircraft (default 350 m)."""
        if metres < 0:
            return True, f"SAFEWINGRANGE [m]: sensing range is {self.sensing_range:g} m"
        if not math.isfinite(metres) or metres <= 0:
            return False, f"SAFEWINGRANGE: expected a range > 0 m, got {metres!r}"
        self.sensing_range = float(metres)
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
        return True, f"safewing limits set to {self.configured}"

    @stack.command(name="SAFEWING")
    def status(self):
        """SAFEWING: the method's setting, min barrier, statuses so far, and its last notice."""
        counts = ", ".join(
            f"{name} {int(n)}" for name, n in zip(sw.FilterStatus.names(), self.status_counts, strict=True)
        )
        current = self.plan
        d_safe, step, eps = (current.d_safe, current.step, current.eps) if current else (math.nan,) * 3
        text = (
            f"safewing: limits {self.limits}, D_s {d_safe:.4g} m, step {step:.4g} s, eps {eps:.4g} m^2, "
            f"range {self.sensing_range:g} m, min barrier {self.min_barrier:.4g}; aircraft-updates: {counts}, "
            f"unresolved {self.unresolved}"
        )
        return True, text + (f"; {self.notice}" if self.notice else "")
