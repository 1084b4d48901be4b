r"""``safewing identify``: the step and reversal responses of a scenario's plant, and the
``[vehicle]`` and ``[alpha]`` settings they call for.

:func:`identify` flies one aircraft of the scenario, unfiltered (the commands go to the plant
as given, clipped to the actuator box), through a fixed protocol of commanded steps, on the
scenario's own plant: the kinematic model (with its declared ``vehicle.autopilot_lag_s`` when
there is one) or JSBSim (``[vehicle] model = "jsbsim"``: the aircraft behind the package's
autopilot). It is flown by :func:`safewing.simulate` like any run, at the identification step
``sample_dt`` (JSBSim: one plant step, ``1 / vehicle.jsbsim.rate_hz``; the kinematic model:
``min(sim.dt, 0.01)`` s), so the responses are the plant's alone, with no filter in the loop.

The protocol, starting trimmed (the first command held for ``SETTLE_S``), ``v_c`` the middle of
``[v_min, v_max]``:

* **turn rate**: ``0 -> +omega_max`` (step), then ``+omega_max -> -omega_max`` (reversal), at
  ``v_c``, each held ``hold_s``;
* **speed**: ``v_min -> v_max`` (up), then ``v_max -> v_min`` (down), each held ``2 hold_s``
  (the aircraft starts at ``v_min``);
* **climb rate**: ``0 -> +zeta_max`` (step), then ``+zeta_max -> -zeta_max`` (reversal), at
  ``v_c``, each held ``hold_s``.

The measured signals come from the recorded states ``[px, py, theta, pz]`` at every sample:
turn rate ``d theta / dt`` (the ground track's rate), speed ``|d(px, py) / dt|`` (horizontal
ground speed) and climb rate ``d pz / dt``, each a difference quotient placed at the middle of
its sample interval. Of each response (:class:`StepResponse`), normalised from the value held
before the step (``initial``, the mean over the last 0.5 s) to the value reached at the end of
the hold (``final``, the mean over its last 10 %): with ``t10`` and ``t63`` the first times the
normalised response reaches 10 % and 63.2 % (linear interpolation between samples), the
first-order-plus-dead-time fit through those two points gives

.. math::  \tau = \frac{t_{63} - t_{10}}{1 - \ln(1/0.9)}, \qquad L = \max(0,\ t_{63} - \tau)

(``lag_s`` is ``t63 - L``, the equivalent first-order lag, ``dead_time_s`` is ``L``); a pure
first-order lag ``tau`` gives ``L = 0`` and ``tau`` back (tested against
:class:`safewing.dynamics.FirstOrderLag`). ``overshoot`` is the largest excursion beyond
``final``, as a fraction of ``final - initial``; ``settled`` says whether the response moved
less than 2 % of its amplitude over the last 20 % of the hold (a False ``settled`` means the hold
was too short and the numbers understate the lag).

The achievable limits (:class:`Limits`) are the steady values reached at the box's corners:
turn rate and the coordinated-turn bank ``atan(v omega / g)`` it takes at ``v_c``, the speed
range, the climb and descent rates. The recommendation (:meth:`Identification.vehicle_toml`):
``vehicle.autopilot_lag_s`` = the turn channel's ``t63`` (dead time plus lag; the evading
manoeuvre is a turn, and today's one lag key is a first-order lag on every channel), the
per-channel values named in a comment, and a linear class-K function ``alpha(h) = gain h`` with
``gain = 0.5 / autopilot_lag_s`` (issue: with a linear alpha of gain at most ``0.5 / tau``
every JSBSim run kept separation with no infeasible step; the cubic default engages where its
slope is far above ``1 / tau``), and the limits where the aircraft falls short of the box by
more than 2 %.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..dynamics import FixedWingLimits
from ..errors import ParameterError
from ..filters import Unfiltered
from ..plots import new_figure, save_figure
from ..scenarios import AircraftConfig, Scenario, SensingConfig
from ..sim import simulate

__all__ = [
    "IDENTIFY_FILES",
    "SETTLE_S",
    "Identification",
    "Limits",
    "StepResponse",
    "identify",
    "measure_step",
    "write_identification",
]

#: How long the first command is held before the first step, s.
SETTLE_S = 3.0
#: What :func:`write_identification` writes into its folder.
IDENTIFY_FILES = ("identify.json", "vehicle.toml", "turn_rate.png", "speed.png", "climb_rate.png")
_GRAVITY = 9.80665
_LOW, _HIGH = 0.10, 1.0 - math.exp(-1.0)
_SHORTFALL = 0.02  # a limit short of the box by more than this fraction is recommended as flown
_UNITS = {"turn_rate": "rad/s", "speed": "m/s", "climb_rate": "m/s"}


@dataclass(frozen=True)
class StepResponse:
    """One commanded step of one channel and what the plant did (see the module docstring).

    Attributes
    ----------
    channel : str
        ``"turn_rate"`` (rad/s), ``"speed"`` (m/s) or ``"climb_rate"`` (m/s).
    kind : str
        ``"step"``, ``"reversal"``, ``"up"`` or ``"down"``.
    command_from, command_to : float
        The commands before and after the step (SI).
    step_time_s, hold_s : float
        When the step was commanded and how long the new command was held, s.
    initial, final : float
        The measured value before the step and at the end of the hold (SI).
    t10_s, t63_s : float
        Time from the step to 10 % and 63.2 % of ``final - initial``, s.
    dead_time_s, lag_s : float
        ``L`` and the equivalent first-order lag ``t63 - L``, s.
    overshoot : float
        Largest excursion beyond ``final`` over ``|final - initial|`` (0 without one).
    settled : bool
        Whether the response had settled by the end of the hold.
    times, values : ndarray (K,)
        The measured response from ``SETTLE_S`` before the step to the end of the hold (s, SI).
    """

    channel: str
    kind: str
    command_from: float
    command_to: float
    step_time_s: float
    hold_s: float
    initial: float
    final: float
    t10_s: float
    t63_s: float
    dead_time_s: float
    lag_s: float
    overshoot: float
    settled: bool
    times: np.ndarray = dataclasses.field(repr=False, compare=False)
    values: np.ndarray = dataclasses.field(repr=False, compare=False)

    def to_data(self) -> dict[str, Any]:
        """The numbers, JSON-ready (no traces)."""
        data = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("times", "values")}
        data["unit"] = _UNITS[self.channel]
        return data


@dataclass(frozen=True)
class Limits:
    """The steady values the plant reached at the box's corners (SI units, rad).

    Attributes
    ----------
    turn_rate_max : float
        The smaller of the steady turn rates reached at ``+omega_max`` and ``-omega_max``, rad/s.
    bank_max : float
        The coordinated-turn bank of that turn at ``v_c``, ``atan(v_c turn_rate_max / g)``, rad.
    v_min, v_max : float
        The steady speeds reached at ``v_min`` and ``v_max``, m/s.
    climb_rate_max, descent_rate_max : float
        The steady climb rate reached at ``+zeta_max`` and the descent rate (positive) at
        ``-zeta_max``, m/s.
    """

    turn_rate_max: float
    bank_max: float
    v_min: float
    v_max: float
    climb_rate_max: float
    descent_rate_max: float


@dataclass(frozen=True)
class Identification:
    """What :func:`identify` measured on a scenario's plant.

    Attributes
    ----------
    scenario : str
        The scenario's name.
    plant : dict
        ``model`` (``"kinematic"`` or ``"jsbsim"``), and ``aircraft`` and ``rate_hz`` on JSBSim,
        ``autopilot_lag_s`` (the declared lag) on the kinematic model.
    box : FixedWingLimits
        The declared actuator box.
    sample_dt : float
        The identification step, s.
    cruise_speed : float
        ``v_c``, m/s.
    responses : tuple of StepResponse
        Turn step and reversal, speed up and down, climb step and reversal, in that order.
    limits : Limits
    """

    scenario: str
    plant: dict[str, Any]
    box: FixedWingLimits
    sample_dt: float
    cruise_speed: float
    responses: tuple[StepResponse, ...]
    limits: Limits

    def response(self, channel: str, kind: str) -> StepResponse:
        """The response of one channel and kind (``("speed", "down")``)."""
        for item in self.responses:
            if (item.channel, item.kind) == (channel, kind):
                return item
        raise ParameterError(f"channel, kind: expected one of {[(r.channel, r.kind) for r in self.responses]}, "
                             f"got {(channel, kind)!r}")  # fmt: skip

    @property
    def acts_at_once(self) -> bool:
        """Whether the turn step reached 63 % within two samples: a plant without lag (the paper's
        model), for which nothing is recommended beyond the scenario's own settings."""
        return self.response("turn_rate", "step").t63_s <= 2.0 * self.sample_dt

    @property
    def autopilot_lag_s(self) -> float:
        """The recommended ``vehicle.autopilot_lag_s``: the turn step's ``t63`` (dead time plus lag),
        rounded up to 0.01 s; 0 for a plant that acts at once (:attr:`acts_at_once`)."""
        if self.acts_at_once:
            return 0.0
        t63 = self.response("turn_rate", "step").t63_s
        return max(0.01, math.ceil(round(t63 * 100.0, 6)) / 100.0)

    @property
    def alpha_gain(self) -> float | None:
        """The recommended linear class-K gain ``0.5 / autopilot_lag_s``, 1/s (3 digits, rounded
        down); None for a plant that acts at once (the scenario's class-K function stands)."""
        if self.acts_at_once:
            return None
        gain = 0.5 / self.autopilot_lag_s
        digits = 2 - math.floor(math.log10(gain))
        return math.floor(gain * 10**digits) / 10**digits

    def recommended_limits(self) -> dict[str, float]:
        """Box keys (file spelling) the aircraft falls short of by more than 2 %, at the values flown."""
        box, got = self.box, self.limits
        out: dict[str, float] = {}
        span = box.v_max - box.v_min
        if got.turn_rate_max < (1.0 - _SHORTFALL) * box.omega_max:
            out["turn_rate_max_deg"] = math.floor(math.degrees(got.turn_rate_max) * 100.0) / 100.0
        if got.v_max < box.v_max - _SHORTFALL * span:
            out["v_max"] = math.floor(got.v_max * 100.0) / 100.0
        if got.v_min > box.v_min + _SHORTFALL * span:
            out["v_min"] = math.ceil(got.v_min * 100.0) / 100.0
        climb = min(got.climb_rate_max, got.descent_rate_max)
        if climb < (1.0 - _SHORTFALL) * box.zeta_max:
            out["climb_rate_max"] = math.floor(climb * 100.0) / 100.0
        return out

    def to_data(self) -> dict[str, Any]:
        """``identify.json``: every number, JSON-ready (SI and rad, with degrees where named so)."""
        box, got = self.box, self.limits
        return {
            "scenario": self.scenario,
            "plant": self.plant,
            "sample_dt_s": self.sample_dt,
            "cruise_speed_m_s": self.cruise_speed,
            "box": {
                "v_min": box.v_min,
                "v_max": box.v_max,
                "turn_rate_max_deg": math.degrees(box.omega_max),
                "climb_rate_max": box.zeta_max,
            },
            "responses": [r.to_data() for r in self.responses],
            "limits": {
                "turn_rate_max_deg": math.degrees(got.turn_rate_max),
                "bank_max_deg": math.degrees(got.bank_max),
                "v_min": got.v_min,
                "v_max": got.v_max,
                "climb_rate_max": got.climb_rate_max,
                "descent_rate_max": got.descent_rate_max,
            },
            "recommended": {
                "vehicle.autopilot_lag_s": self.autopilot_lag_s,
                **({} if self.alpha_gain is None else {"alpha.kind": "linear", "alpha.gain": self.alpha_gain}),
                **{f"vehicle.{key}": value for key, value in self.recommended_limits().items()},
            },
        }

    def vehicle_toml(self) -> str:
        """``vehicle.toml``: a ready ``[vehicle]`` block and the ``[alpha]`` it calls for."""
        turn, reversal = self.response("turn_rate", "step"), self.response("turn_rate", "reversal")
        up, down = self.response("speed", "up"), self.response("speed", "down")
        climb = self.response("climb_rate", "step")
        where = self.plant["model"]
        if where == "jsbsim":
            where += f" {self.plant['aircraft']} at {self.plant['rate_hz']:g} Hz"
        elif self.plant.get("autopilot_lag_s"):
            where += f" with autopilot_lag_s = {self.plant['autopilot_lag_s']:g} s"
        lines = [
            f"# safewing identify: scenario {self.scenario!r} on the {where} plant "
            f"(sampled every {self.sample_dt:g} s).",
            f"# turn rate: dead time {turn.dead_time_s:.3f} s, lag {turn.lag_s:.3f} s, t63 {turn.t63_s:.3f} s, "
            f"overshoot {100 * turn.overshoot:.1f} % (reversal: lag {reversal.lag_s:.3f} s)",
            f"# speed: up lag {up.lag_s:.3f} s (dead time {up.dead_time_s:.3f} s), down lag {down.lag_s:.3f} s "
            f"(dead time {down.dead_time_s:.3f} s); climb rate: lag {climb.lag_s:.3f} s "
            f"(dead time {climb.dead_time_s:.3f} s)",
            "# vehicle.autopilot_lag_s is the turn channel's t63 (dead time + lag), the one-value shorthand;",
            "# the per-channel keys below take its place on each channel (the kinematic plant flies them,",
            '# barrier.lag = "states" builds the barrier from them; on the JSBSim plant they act only in',
            '# robustness.margin = "auto" and the class-K rule). The dead time is the turn step\'s.',
            "[vehicle]",
            f"autopilot_lag_s = {self.autopilot_lag_s:g}",
        ]
        if not self.acts_at_once:
            lines += [
                f"turn_lag_s = {turn.lag_s:.3f}",
                f"speed_up_lag_s = {up.lag_s:.3f}",
                f"slow_down_lag_s = {down.lag_s:.3f}",
                f"climb_lag_s = {climb.lag_s:.3f}",
                f"dead_time_s = {turn.dead_time_s:.3f}",
            ]
        for key, value in self.recommended_limits().items():
            lines.append(f"{key} = {value:g}  # reached in the identification (the declared box is more)")
        if self.alpha_gain is None:
            lines += ["", "# The plant acts at once (the paper's model): the scenario's class-K function stands."]
        else:
            lines += [
                "",
                "# The class-K function for a lagged aircraft: linear, gain 0.5 / autopilot_lag_s (1/s).",
                "[alpha]",
                'kind = "linear"',
                f"gain = {self.alpha_gain:g}",
            ]
        return "\n".join(lines) + "\n"


def _first_crossing(times: np.ndarray, normalised: np.ndarray, level: float) -> float:
    """The first time the normalised response reaches ``level`` (linear interpolation), or inf."""
    above = np.flatnonzero(normalised >= level)
    if not len(above):
        return math.inf
    k = int(above[0])
    if k == 0:
        return float(times[0])
    t0, t1, y0, y1 = times[k - 1], times[k], normalised[k - 1], normalised[k]
    return float(t0 + (level - y0) / (y1 - y0) * (t1 - t0))


def measure_step(
    times: np.ndarray, values: np.ndarray, step_time_s: float, hold_s: float
) -> tuple[float, float, float, float, float, float, float, bool]:
    """Dead time, lag, overshoot and more of one step response (the module docstring's rules).

    Parameters
    ----------
    times, values : ndarray (K,)
        The measured signal, s and SI, covering at least 0.5 s before the step and the hold.
    step_time_s, hold_s : float
        When the step was commanded and how long it was held, s.

    Returns
    -------
    tuple
        ``(initial, final, t10_s, t63_s, dead_time_s, lag_s, overshoot, settled)``.

    Raises
    ------
    ParameterError
        The response did not move (final equals initial) or never reached 63 %.
    """
    times, values = np.asarray(times, dtype=float), np.asarray(values, dtype=float)
    before = (times < step_time_s) & (times >= step_time_s - 0.5)
    during = (times >= step_time_s) & (times <= step_time_s + hold_s)
    if not before.any() or not during.any():
        raise ParameterError(f"times: expected samples before and after the step at {step_time_s!r} s, got none")
    initial = float(values[before].mean())
    t, y = times[during] - step_time_s, values[during]
    tail = t >= 0.9 * hold_s
    final = float(y[tail].mean())
    amplitude = final - initial
    if not abs(amplitude) > 1e-9 * max(1.0, abs(initial)):
        raise ParameterError(f"response: expected the plant to respond to the step at {step_time_s!r} s, got none")
    normalised = (y - initial) / amplitude
    t10, t63 = _first_crossing(t, normalised, _LOW), _first_crossing(t, normalised, _HIGH)
    if not math.isfinite(t63):
        raise ParameterError(f"response: expected the step at {step_time_s!r} s to reach 63 % within the hold")
    tau = (t63 - t10) / (1.0 + math.log(1.0 - _LOW))
    dead = max(0.0, t63 - tau)
    overshoot = max(0.0, float(normalised.max()) - 1.0)
    late = normalised[t >= 0.8 * hold_s]
    settled = bool(late.max() - late.min() < 0.02)
    return initial, final, t10, t63, dead, t63 - dead, overshoot, settled


def _signals(times: np.ndarray, states: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Turn rate, horizontal speed and climb rate of one aircraft's states (K, 4), at mid-samples."""
    dt = np.diff(times)
    middle = times[:-1] + 0.5 * dt
    step = np.diff(states, axis=0)
    return {
        "turn_rate": (middle, step[:, 2] / dt),
        "speed": (middle, np.hypot(step[:, 0], step[:, 1]) / dt),
        "climb_rate": (middle, step[:, 3] / dt),
    }


def _schedule(commands: Sequence[tuple[float, np.ndarray]]):
    """A nominal controller that flies ``commands`` ((from time s, [v, omega, zeta]), in order)."""
    starts = np.array([start for start, _ in commands])
    values = np.array([command for _, command in commands], dtype=float)

    def controller(t: float, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        k = int(np.searchsorted(starts, t + 1e-9, side="right")) - 1
        return np.repeat(values[max(k, 0)][None, :], len(states), axis=0)

    return controller


def _sample_dt(scenario: Scenario) -> float:
    if scenario.plant.model == "jsbsim":
        return 1.0 / scenario.plant.jsbsim.rate_hz
    return min(scenario.sim.dt, 0.01)


def _fly(scenario: Scenario, speed: float, commands, duration: float, sample_dt: float):
    """One aircraft of ``scenario`` flying ``commands`` unfiltered: (times, states (K, 4))."""
    craft = AircraftConfig((0.0, 0.0, 0.0), 0.0, (1.0e6, 0.0, 0.0), speed=speed)
    sim = dataclasses.replace(scenario.sim, dt=sample_dt, duration=duration)
    alone = dataclasses.replace(scenario, aircraft=(craft,), formation=None, flows=(), sim=sim, sensing=SensingConfig())
    result = simulate(alone, controller=_schedule(commands), safety_filter=Unfiltered(alone.vehicle))
    return result.times, result.states[:, 0, :]


def identify(scenario: Scenario, hold_s: float = 10.0) -> Identification:
    """Fly the identification protocol on the scenario's plant (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        Its ``[vehicle]`` (box, lag, plant) and any section the plant reads are used; its
        aircraft, sensing and filter are not (one aircraft flies unfiltered).
    hold_s : float
        How long each turn and climb command is held, s (speed commands: twice that), >= 2.

    Returns
    -------
    safewing.experiments.identification.Identification

    Raises
    ------
    ParameterError
        A bad ``hold_s``, or a channel that did not respond.
    """
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario: expected a Scenario (safewing.load_scenario), got {type(scenario).__name__}")
    if isinstance(hold_s, bool) or not isinstance(hold_s, (int, float)) or not (2.0 <= hold_s <= 600.0):
        raise ParameterError(f"hold_s: expected a number of seconds in [2, 600], got {hold_s!r}")
    box = scenario.vehicle
    sample_dt = _sample_dt(scenario)
    v_c = 0.5 * (box.v_min + box.v_max)
    protocols = (
        ("turn_rate", 1, v_c, hold_s, (("step", 0.0, box.omega_max), ("reversal", box.omega_max, -box.omega_max))),
        ("speed", 0, box.v_min, 2.0 * hold_s, (("up", box.v_min, box.v_max), ("down", box.v_max, box.v_min))),
        ("climb_rate", 2, v_c, hold_s, (("step", 0.0, box.zeta_max), ("reversal", box.zeta_max, -box.zeta_max))),
    )
    responses = []
    for channel, index, speed, hold, ((kind_1, start, middle), (kind_2, _, end)) in protocols:
        step_times = (SETTLE_S, SETTLE_S + hold)
        commands = []
        for at, value in ((0.0, start), (step_times[0], middle), (step_times[1], end)):
            command = np.array([speed, 0.0, 0.0])
            command[index] = value
            commands.append((at, command))
        times, states = _fly(scenario, speed, commands, SETTLE_S + 2.0 * hold, sample_dt)
        t, signal = _signals(times, states)[channel]
        for kind, before, after, step_time in ((kind_1, start, middle, step_times[0]),
                                               (kind_2, middle, end, step_times[1])):  # fmt: skip
            numbers = measure_step(t, signal, step_time, hold)
            window = (t >= step_time - SETTLE_S) & (t <= step_time + hold)
            responses.append(
                StepResponse(
                    channel,
                    kind,
                    float(before),
                    float(after),
                    step_time,
                    hold,
                    *numbers,
                    times=t[window] - step_time,
                    values=signal[window],
                )
            )
    by = {(r.channel, r.kind): r for r in responses}
    turn = min(by["turn_rate", "step"].final, -by["turn_rate", "reversal"].final)
    limits = Limits(
        turn_rate_max=turn,
        bank_max=math.atan(v_c * turn / _GRAVITY),
        v_min=by["speed", "down"].final,
        v_max=by["speed", "up"].final,
        climb_rate_max=by["climb_rate", "step"].final,
        descent_rate_max=-by["climb_rate", "reversal"].final,
    )
    plant: dict[str, Any] = {"model": scenario.plant.model}
    if scenario.plant.model == "jsbsim":
        plant.update(aircraft=scenario.plant.jsbsim.aircraft, rate_hz=1.0 / sample_dt)
    else:
        plant["autopilot_lag_s"] = box.autopilot_lag_s
    return Identification(scenario.name, plant, box, sample_dt, v_c, tuple(responses), limits)


_TITLES = {"turn_rate": ("turn rate [deg/s]", math.degrees(1.0)), "speed": ("speed [m/s]", 1.0),
           "climb_rate": ("climb rate [m/s]", 1.0)}  # fmt: skip


def _figure(path: Path, identification: Identification, channel: str) -> None:
    label, scale = _TITLES[channel]
    pair = [r for r in identification.responses if r.channel == channel]
    fig = new_figure(figsize=(9.0, 3.6), layout="constrained")
    axes = fig.subplots(1, len(pair), squeeze=False)[0]
    for ax, r in zip(axes, pair, strict=True):
        command = np.where(r.times < 0.0, r.command_from, r.command_to)
        ax.plot(r.times, command * scale, color="0.5", ls="--", lw=1.0, label="command")
        ax.plot(r.times, r.values * scale, color="C0", lw=1.2, label="measured")
        level = r.initial + (1.0 - math.exp(-1.0)) * (r.final - r.initial)
        ax.plot([r.t63_s], [level * scale], "o", color="C3", ms=4, label=f"t63 {r.t63_s:.2f} s")
        ax.axvline(r.dead_time_s, color="C2", lw=0.8, ls=":", label=f"dead time {r.dead_time_s:.2f} s")
        ax.set_title(f"{channel.replace('_', ' ')} {r.kind}: lag {r.lag_s:.2f} s, overshoot {100 * r.overshoot:.1f} %",
                     fontsize=9)  # fmt: skip
        ax.set_xlabel("time from the step [s]")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    plant = identification.plant["model"]
    fig.suptitle(f"{identification.scenario} on the {plant} plant", fontsize=10, parse_math=False)
    save_figure(fig, path)


def write_identification(identification: Identification, out: str | Path) -> list[Path]:
    """Write ``identify.json``, ``vehicle.toml`` and one figure per channel into a folder (made if
    missing); the paths written, in :data:`IDENTIFY_FILES` order."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / name for name in IDENTIFY_FILES]
    paths[0].write_text(json.dumps(identification.to_data(), indent=2) + "\n", encoding="utf-8")
    paths[1].write_text(identification.vehicle_toml(), encoding="utf-8")
    for path, channel in zip(paths[2:], ("turn_rate", "speed", "climb_rate"), strict=True):
        _figure(path, identification, channel)
    return paths
