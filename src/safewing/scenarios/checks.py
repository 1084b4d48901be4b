r"""Checks before a run: its size (memory and time) and aircraft that start unsafe.

:func:`estimate_run_size` gives the memory and time a run of a :class:`~safewing.scenarios.Scenario`
would take before anything is allocated, :func:`check_run_size` refuses one above a ceiling and
:func:`auto_record_every` picks the ``record_every`` that fits a budget. :func:`unsafe_start_pairs`
lists the pairs of aircraft that start closer than ``d_safe`` or outside the barrier's safe set.
The file's data model, with the cross-checks a scenario runs on itself (such as
:func:`~safewing.scenarios.check_sensing_range`), is :mod:`safewing.scenarios.schema`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ..errors import ParameterError, ScenarioError
from ..sensing import sensed_pairs
from .schema import Scenario, aircraft_columns

__all__ = [
    "RunSize",
    "UnsafePair",
    "auto_record_every",
    "check_run_size",
    "estimate_run_size",
    "unsafe_start_pairs",
]


# --------------------------------------------------------------------------- run size


#: Rough wall time of one simulation step, s: a fixed part and a part per aircraft, measured with
#: ``benchmarks/bench_step_cost.py`` (circles of 20-400 aircraft, 2 shared cores: 0.36-5 ms per
#: step, 7-18 us per aircraft-step). Dense traffic (many sensed pairs) costs more.
SECONDS_PER_STEP = 3e-4
SECONDS_PER_AIRCRAFT_STEP = 1.5e-5
#: Default ceiling of :func:`check_run_size`, bytes of result arrays.
MAX_RUN_BYTES = 4 * 2**30


class RunSize(NamedTuple):
    """What a run would allocate, from :func:`estimate_run_size`.

    Attributes
    ----------
    steps : int
        T, simulation steps.
    aircraft : int
        N.
    recorded : int
        K, recorded states (``ceil(T / record_every) + 1``).
    bytes : int
        Size of the result arrays, bytes (see :func:`estimate_run_size`).
    seconds : float
        Rough wall time, s (``T (SECONDS_PER_STEP + N SECONDS_PER_AIRCRAFT_STEP)``).
    """

    steps: int
    aircraft: int
    recorded: int
    bytes: int
    seconds: float


def estimate_run_size(scenario: Scenario, record_every: int = 1) -> RunSize:
    """Memory and time a run of ``scenario`` would take, before anything is allocated.

    The memory model is that of :class:`safewing.results.SimResult`: ``times`` (K,) and
    ``states`` (K, N, 4) float64, ``u_nominal`` and ``u_safe`` (K - 1, N, 3) float64,
    ``status`` (K - 1, N) int8, ``neighbours`` (K - 1, N) int16 (int32 above 32768 aircraft),
    ``min_separation`` (T + 1,) and
    ``min_barrier`` (T,) float64, with ``K = ceil(T / record_every) + 1``. ``sensed_pairs``
    depends on the traffic and is not counted.

    Parameters
    ----------
    scenario : Scenario
    record_every : int
        Record every this many steps (>= 1).

    Returns
    -------
    RunSize

    Examples
    --------
    >>> from safewing.scenarios import load_scenario
    >>> size = estimate_run_size(load_scenario("circle-20"), record_every=50)
    >>> size.steps, size.aircraft, size.recorded, size.bytes
    (24000, 20, 481, 1185296)
    """
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario: expected a Scenario, got {type(scenario).__name__}")
    if isinstance(record_every, bool) or not isinstance(record_every, (int, np.integer)) or record_every < 1:
        raise ParameterError(f"record_every: expected an integer >= 1, got {record_every!r}")
    steps, count = scenario.steps, scenario.count
    recorded = -(-steps // int(record_every)) + 1
    floats = recorded + recorded * count * 4 + 2 * (recorded - 1) * count * 3 + (steps + 1) + steps
    size = 8 * floats + (recorded - 1) * count * (1 + (2 if count <= 2**15 else 4))
    return RunSize(steps, count, recorded, size, steps * (SECONDS_PER_STEP + count * SECONDS_PER_AIRCRAFT_STEP))


def check_run_size(
    scenario: Scenario, record_every: int = 1, max_bytes: float = MAX_RUN_BYTES, max_seconds: float = math.inf
) -> RunSize:
    """:func:`estimate_run_size`, refusing a run above ``max_bytes`` or ``max_seconds``.

    Parameters
    ----------
    scenario : Scenario
    record_every : int
    max_bytes : float
        Ceiling of the result arrays, bytes (default 4 GiB).
    max_seconds : float
        Ceiling of the estimated wall time, s (default none).

    Raises
    ------
    ScenarioError
        One line naming ``sim.duration``, the estimate and the ceiling, e.g. ``sim.duration:
        expected a run of at most 4.29 GB of arrays, got an estimated 9.6 GB (1000000 steps x
        200 aircraft, record_every = 1)``.
    """
    size = estimate_run_size(scenario, record_every)
    shape = f"{size.steps} steps x {size.aircraft} aircraft, record_every = {record_every}"
    if size.bytes > max_bytes:
        raise ScenarioError(
            f"sim.duration: expected a run of at most {max_bytes / 1e9:.3g} GB of arrays, "
            f"got an estimated {size.bytes / 1e9:.3g} GB ({shape})"
        )
    if size.seconds > max_seconds:
        raise ScenarioError(
            f"sim.duration: expected a run of at most {max_seconds:.3g} s, "
            f"got an estimated {size.seconds:.3g} s ({shape})"
        )
    return size


#: What ``record_every = "auto"`` keeps of a run's recorded arrays, bytes (256 MiB).
AUTO_RECORD_BYTES = 256 * 2**20


def auto_record_every(scenario: Scenario, max_bytes: float = AUTO_RECORD_BYTES) -> int:
    """The smallest ``record_every`` whose run fits in ``max_bytes`` (:func:`estimate_run_size`).

    Small runs keep every step (1); a run of 1e5 aircraft for a minute at dt = 0.005 s keeps
    about every 400th. The every-step series (minimum separation and barrier, 16 B a step) are kept
    whatever it is, so a run longer than ``max_bytes / 16`` steps gets the one that records the
    fewest states (the whole run once).

    Parameters
    ----------
    scenario : Scenario
    max_bytes : float
        Ceiling of the recorded arrays, bytes (default ``AUTO_RECORD_BYTES``, 256 MiB).

    Returns
    -------
    int
        ``record_every`` >= 1.

    Examples
    --------
    >>> from safewing.scenarios import load_scenario
    >>> auto_record_every(load_scenario("circle-20"))
    1
    >>> big = ["formation.count=2000", "formation.radius=130000", "sim.duration=600"]
    >>> auto_record_every(load_scenario("circle-20", big))
    75
    """
    steps = scenario.steps
    low, high = 1, max(1, steps)
    if estimate_run_size(scenario, low).bytes <= max_bytes:
        return low
    while low < high:  # the size falls as record_every grows
        middle = (low + high) // 2
        if estimate_run_size(scenario, middle).bytes <= max_bytes:
            high = middle
        else:
            low = middle + 1
    return high


# --------------------------------------------------------------------------- unsafe starts


@dataclass(frozen=True)
class UnsafePair:
    """A pair of aircraft whose initial states are already unsafe (from :func:`unsafe_start_pairs`).

    Attributes
    ----------
    first, second : int
        Aircraft indices, ``first < second``.
    distance : float
        Initial 3-D distance, m.
    h : float
        The barrier's value at the initial states, m (NaN when no barrier was given or the pair
        is not sensed).
    too_close : bool
        ``distance < barrier.d_safe``.
    negative_barrier : bool
        ``h < 0``: the pair starts outside the safe set, where the theory promises nothing.
    """

    first: int
    second: int
    distance: float
    h: float
    too_close: bool
    negative_barrier: bool


def unsafe_start_pairs(scenario: Scenario, barrier: Any = None) -> tuple[UnsafePair, ...]:
    """Pairs that start closer than ``barrier.d_safe`` or, for ``barrier``, with ``h < 0``.

    Parameters
    ----------
    scenario : Scenario
    barrier : PairBarrier, optional
        The barrier the run will use (e.g. ``safewing.sim.build_barrier(scenario)``); ``h`` is
        evaluated on the pairs within ``sensing.range`` (the pairs the filter sees at the first
        step). None: only the distance check.

    Returns
    -------
    tuple of UnsafePair
        Sorted by ``(first, second)``; empty when the start is safe.

    Examples
    --------
    >>> import dataclasses
    >>> from safewing.scenarios import load_scenario
    >>> scenario = load_scenario("head-on", ["aircraft[1].position=[-197, 0, 0]"])
    >>> [(p.first, p.second, p.distance, p.too_close) for p in unsafe_start_pairs(scenario)]
    [(0, 1, 3.0, True)]
    """
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario: expected a Scenario, got {type(scenario).__name__}")
    states = scenario.initial_states()
    count, d_safe = len(states), scenario.barrier.d_safe
    close = np.asarray(sensed_pairs(states, d_safe), dtype=np.int64).reshape(-1, 2)
    sensed, h = np.empty((0, 2), dtype=np.int64), np.empty(0)
    if barrier is not None:
        sensed = np.asarray(sensed_pairs(states, scenario.sensing.range), dtype=np.int64).reshape(-1, 2)
        if len(sensed):
            h = np.atleast_1d(
                barrier.for_pairs(sensed[:, 0], sensed[:, 1]).value(states[sensed[:, 0]], states[sensed[:, 1]])
            )
    # Pairs as numbers i N + j (i < j), sorted: the candidates in (first, second) order.
    sensed_keys = sensed[:, 0] * count + sensed[:, 1]
    order = np.argsort(sensed_keys, kind="stable")
    sensed_keys, h = sensed_keys[order], np.asarray(h, dtype=float)[order]
    keys = np.union1d(close[:, 0] * count + close[:, 1], sensed_keys[h < 0.0])
    # Only the initial fleet starts together; later entries are checked when they enter.
    initial = aircraft_columns(scenario.aircraft).spawn_times <= 0.0
    keys = keys[initial[keys // count] & initial[keys % count]]
    at = np.minimum(np.searchsorted(sensed_keys, keys), max(len(sensed_keys) - 1, 0))
    known = sensed_keys[at] == keys if len(sensed_keys) else np.zeros(len(keys), dtype=bool)
    h_of: dict[tuple[int, int], float] = {
        divmod(key, count): float(h[k])
        for key, k, seen in zip(keys.tolist(), at.tolist(), known.tolist(), strict=True)
        if seen
    }
    found: dict[tuple[int, int], float] = {}
    for key in keys.tolist():
        i, j = divmod(key, count)
        found[(i, j)] = math.dist(states[i, [0, 1, 3]], states[j, [0, 1, 3]])
    return tuple(
        UnsafePair(
            i,
            j,
            distance,
            h_of.get((i, j), math.nan),
            distance < d_safe,
            h_of.get((i, j), math.nan) < 0.0,
        )
        for (i, j), distance in found.items()
    )
