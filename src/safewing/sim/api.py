"""The user entry points: :func:`simulate` (one run) and :func:`simulate_many` (many, packed).

Both build each run's :class:`~safewing.scenarios.build.Plan` once (:func:`safewing.scenarios.build.plan`,
the only reader of a scenario for a run) and fly it with :func:`safewing.sim.fly`. ``simulate``
is one world; ``simulate_many`` groups the plans by their packing key and flies each group as
the worlds of one fleet (no aircraft senses another world), so its results are exactly those of
``simulate`` of each scenario alone (``wall_time_s`` aside).
"""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate
from ..controllers import Controller
from ..errors import ParameterError
from ..filters import SafetyFilterLike, Unfiltered
from ..results import SimResult
from ..scenarios import Scenario, check_run_size, load_scenario
from ..scenarios.build import MAX_PACKED_AIRCRAFT, packed_controller, plan
from ..scenarios.checks import MAX_RUN_BYTES
from ..sensing import SensorModel
from .loop import fly
from .recorders import Recorder

__all__ = ["MAX_PACKED_AIRCRAFT", "memory_ceiling", "simulate", "simulate_many"]


def memory_ceiling() -> int:
    """The most bytes of result arrays a library run may allocate: this machine's physical memory.

    ``check_run_size`` refuses a run above it before anything is allocated (the command line
    keeps its own, smaller ceiling). Where the memory size is unknown, ``MAX_RUN_BYTES`` (4 GiB).
    """
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return MAX_RUN_BYTES


def _scenario(name: str, value: Any) -> Scenario:
    """A Scenario, or a built-in name or TOML path loaded with :func:`safewing.load_scenario`."""
    if isinstance(value, Scenario):
        return value
    if isinstance(value, (str, Path)):
        return load_scenario(value)
    raise ParameterError(
        f"{name}: expected a Scenario, a built-in name or a TOML path, got {type(value).__name__} {value!r}"[:200]
    )


def _record_every(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ParameterError(f"record_every: expected an integer >= 1, got {value!r}")
    return int(value)


def _check_arguments(controller, safety_filter, progress, sensor, cooperative, autopilot_lag_s) -> None:
    """Refuse an argument of the wrong type here, with its name, rather than deep in a run."""
    for name, value in (("controller", controller), ("progress", progress)):
        if value is not None and not callable(value):
            raise ParameterError(f"{name}: expected a callable or None, got {type(value).__name__} {value!r}")
    if safety_filter is not None and not (
        callable(safety_filter) and hasattr(safety_filter, "limits") and hasattr(safety_filter, "sensing_range")
    ):
        raise ParameterError(
            "safety_filter: expected a SafetyFilter, Unfiltered(limits) or None (the scenario's), "
            f"got {type(safety_filter).__name__} {safety_filter!r}"
        )
    if sensor is not None and not isinstance(sensor, SensorModel):
        raise ParameterError(
            f"sensor: expected a safewing.sensing.SensorModel or None, got {type(sensor).__name__} {sensor!r}"
        )
    # cooperative flags are checked by plan() (booleans only, one per aircraft)
    if autopilot_lag_s is not None:
        _validate.nonnegative("autopilot_lag_s", autopilot_lag_s)


def simulate(
    scenario: Scenario,
    seed: int | None = None,
    *,
    controller: Controller | None = None,
    safety_filter: SafetyFilterLike | None = None,
    record_every: int = 1,
    recorders: Sequence[Recorder] = (),
    progress: Callable[[int, int], None] | None = None,
    sensor: SensorModel | None = None,
    cooperative: np.ndarray | None = None,
    autopilot_lag_s: float | None = None,
) -> SimResult:
    """Run a scenario in closed loop.

    Parameters
    ----------
    scenario : Scenario or str or Path
        Resolved here (:func:`safewing.scenarios.build.resolve`): the result records the
        numbers flown. A string or path is a built-in name or a TOML file, loaded with
        :func:`safewing.load_scenario` (as the environments do).
    seed : int, optional
        Overrides ``scenario.sim.seed``. It seeds the scenario's random generators (formation
        noise, random traffic): a scenario with a formation is re-expanded with it.
    controller : callable (t, states, goals) -> u_hat, optional
        A user's nominal controller; default: the scenario's.
    safety_filter : SafetyFilter or Unfiltered, optional
        Default: the scenario's (:func:`~safewing.scenarios.build.build_filter`).
        ``Unfiltered(limits)`` flies the nominal commands clipped to the box.
    record_every : int
        Record states and commands every this many steps (metrics still see every step).
    recorders : sequence of Recorder
        Extra per-step measurements; their arrays land in ``SimResult.extras`` as
        ``"name.key"`` and their statistics in ``SimResult.stats`` as ``"name.key"``.
    progress : callable (step, steps), optional
        Called about a hundred times during the run.
    sensor : SensorModel, optional
        Noise, missed detections, latency, update rate (:mod:`safewing.sensing.models`); default: the
        scenario's ``[sensing]`` keys. Its random draws are hashes of the run's seed, the step,
        the observer and the target (:class:`safewing.sensing.models.Sensor`). Metrics measure the truth.
    cooperative : array_like (N,) bool, optional
        False for aircraft that fly their nominal and ignore the others; default: the
        aircraft's ``cooperative`` keys.
    autopilot_lag_s : float, optional
        Time constant of a first-order autopilot between the safe command and the aircraft;
        default ``vehicle.autopilot_lag_s`` (0: none).

    Raises
    ------
    ParameterError
        An argument of the wrong type or value, named (``safety_filter: expected a SafetyFilter,
        ...``).
    ScenarioError
        The run's arrays would exceed this machine's memory (:func:`memory_ceiling`,
        estimated by :func:`safewing.scenarios.check_run_size` before anything is allocated).

    Notes
    -----
    Missions (``[mission]``, the aircraft's ``waypoints`` and ``spawn_time``) decide the goal
    the controller is given at every step and which aircraft are in the airspace
    (:class:`safewing.missions.Missions`); an aircraft enters only where every pair it would
    form with the aircraft in range has ``h >= 0`` (and distance >= D_s).
    """
    scenario = _scenario("scenario", scenario)
    record_every = _record_every(record_every)
    _check_arguments(controller, safety_filter, progress, sensor, cooperative, autopilot_lag_s)
    if isinstance(recorders, (str, bytes)) or not isinstance(recorders, Sequence):
        raise ParameterError(f"recorders: expected a sequence of Recorder, got {type(recorders).__name__}")
    check_run_size(scenario, record_every, max_bytes=memory_ceiling())
    run = plan(
        scenario,
        seed,
        controller=controller,
        safety_filter=safety_filter,
        sensor=sensor,
        cooperative=cooperative,
        autopilot_lag_s=autopilot_lag_s,
    )
    return fly([run], record_every=record_every, recorders=recorders, progress=progress)[0]


def simulate_many(
    scenarios: Sequence[Scenario],
    seeds: Sequence[int | None] | None = None,
    *,
    record_every: int = 1,
    filtered: bool | Sequence[bool] = True,
) -> list[SimResult]:
    """Run independent scenarios together; the results are those of running each alone.

    Scenarios whose plans share a packing key (every setting but their aircraft, seed and
    duration; loitering missions without spawns; at most :data:`MAX_PACKED_AIRCRAFT` aircraft)
    fly packed as the worlds of one fleet, with one stepper call per step; the others fly alone.
    ``SimResult.stats["engine"]`` says which stepper flew each.

    Parameters
    ----------
    scenarios : sequence of Scenario or str
        Scenarios, or built-in names and TOML paths (loaded as :func:`simulate` loads them).
    seeds : sequence of int or None, optional
        One per scenario (overrides its ``sim.seed``, as :func:`simulate` does).
    record_every : int
        As for :func:`simulate`.
    filtered : bool or sequence of bool
        One for all or one per scenario. False flies the nominal commands clipped to the box
        (``simulate(scenario, safety_filter=Unfiltered(scenario.vehicle))``).

    Returns
    -------
    list of SimResult
        In the order of ``scenarios``, one for each.
    """
    if isinstance(scenarios, (str, bytes, Path, Scenario)) or not isinstance(scenarios, Sequence):
        raise ParameterError(f"scenarios: expected a sequence of Scenario, got {type(scenarios).__name__}")
    scenarios = [_scenario(f"scenarios[{index}]", scenario) for index, scenario in enumerate(scenarios)]
    if seeds is None:
        seeds = [None] * len(scenarios)
    if isinstance(seeds, (str, bytes)) or not isinstance(seeds, Sequence):
        raise ParameterError(f"seeds: expected a sequence of int or None, got {type(seeds).__name__}")
    seeds = list(seeds)
    if len(seeds) != len(scenarios):
        raise ParameterError(f"seeds: expected one per scenario ({len(scenarios)}), got {len(seeds)}")
    record_every = _record_every(record_every)
    total = sum(check_run_size(scenario, record_every, max_bytes=memory_ceiling()).bytes for scenario in scenarios)
    if total > memory_ceiling():
        raise ParameterError(
            f"scenarios: expected runs of at most {memory_ceiling() / 1e9:.3g} GB of arrays in all "
            f"(this machine's memory), got an estimated {total / 1e9:.3g} GB"
        )
    flags = [filtered] * len(scenarios) if isinstance(filtered, bool) else list(filtered)
    if len(flags) != len(scenarios) or not all(isinstance(flag, (bool, np.bool_)) for flag in flags):
        raise ParameterError(
            f"filtered: expected True, False or one bool per scenario ({len(scenarios)}), got {filtered!r}"
        )
    plans = []
    for scenario, seed, flag in zip(scenarios, seeds, flags, strict=True):
        plans.append(plan(scenario, seed, safety_filter=None if flag else Unfiltered(scenario.vehicle)))
    results: list[SimResult | None] = [None] * len(plans)
    groups: dict[tuple, list[int]] = defaultdict(list)
    for index, run in enumerate(plans):
        if run.packing_key is None:
            results[index] = fly([run], record_every=record_every)[0]
        else:
            groups[run.packing_key].append(index)
    for members in groups.values():
        batch = [plans[i] for i in members]
        if len(batch) == 1:
            flown = fly(batch, record_every=record_every)
        else:
            flown = fly(batch, record_every=record_every, controller=packed_controller(batch))
        for index, result in zip(members, flown, strict=True):
            results[index] = result
    missing = [index for index, result in enumerate(results) if result is None]
    if missing:  # every plan is flown above; a gap would misattribute results
        raise RuntimeError(f"simulate_many: no result for scenarios {missing}")
    return [result for result in results if result is not None]
