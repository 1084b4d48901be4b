"""The one loop: :func:`fly` advances W worlds (one run, or many packed) with a stepper.

Each step: the missions spawn, pass waypoints and remove aircraft; the nominal controller gives
``u_hat`` at the current states; the stepper advances every aircraft
(:class:`safewing.sim.Stepper`); every recorder sees the step (:class:`safewing.sim.StepData`).
Worlds of different durations fly together until the longest ends; a world's recorders stop
counting at its own last step, and its final state is taken there. The loop reads the plans
(:class:`safewing.scenarios.build.Plan`), never a scenario section.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..controllers import Controller
from ..errors import ParameterError
from ..missions import Missions
from ..results import SimResult
from ..sensing import Worlds, positions
from .recorders import (
    Recorder,
    RecorderOutput,
    RunInfo,
    SeparationRecorder,
    StepData,
    default_recorders,
)
from .step import Stepper, stepper_for

if TYPE_CHECKING:  # the plan's type only
    from ..scenarios.build import Plan

__all__ = ["fly", "safe_spawn_check"]


def fly(
    plans: Sequence[Plan],
    stepper: Stepper | None = None,
    *,
    record_every: int = 1,
    recorders: Sequence[Recorder] = (),
    controller: Controller | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[SimResult]:
    """Fly plans as the worlds of one fleet; the results are those of flying each alone.

    Parameters
    ----------
    plans : sequence of Plan
        One plan (a run) or several with equal ``packing_key`` (packed worlds).
    stepper : Stepper, optional
        Default: :func:`safewing.sim.stepper_for` of the plans.
    record_every : int
        Record states and commands every this many steps (metrics see every step).
    recorders : sequence of Recorder
        Extra measurements (their arrays land in ``SimResult.extras`` as ``"name.key"``); with
        several worlds each must be world-aware (``worlds_aware``).
    controller : Controller, optional
        The nominal controller of the whole fleet; default: the plan's (one plan only).
    progress : callable (step, steps), optional
        Called about a hundred times during the run.

    Returns
    -------
    list of SimResult
        One per plan, in order.
    """
    plans = list(plans)
    if not plans:
        raise ParameterError("plans: expected at least one plan, got none")
    if not isinstance(record_every, int) or isinstance(record_every, bool) or record_every < 1:
        raise ParameterError(f"record_every: expected an integer >= 1, got {record_every!r}")
    for extra in recorders:
        if not isinstance(extra, Recorder):
            raise ParameterError(f"recorders: expected objects with name, start, record and finish, got {extra!r}")
        if len(plans) > 1 and not getattr(extra, "worlds_aware", False):
            raise ParameterError(
                f"recorders: {extra.name!r} measures single runs; packed worlds need worlds_aware ones"
            )
    first = plans[0]
    if len(plans) > 1 and (controller is None or any(p.packing_key != first.packing_key for p in plans)):
        raise ParameterError("plans: expected one plan, or plans with one packing key and their fleet's controller")
    control = controller if controller is not None else first.controller
    if stepper is None:
        wants_internals = any(getattr(r, "needs_filter_result", False) for r in recorders)
        stepper = stepper_for(plans, wants_internals)
    dt = first.dt
    worlds = Worlds([p.count for p in plans])
    world_steps = np.array([p.steps for p in plans], dtype=np.int64)
    horizon = int(world_steps.max())
    x = np.concatenate([p.initial_states for p in plans]) if len(plans) > 1 else first.initial_states.copy()
    count = len(x)
    spawns = len(plans) == 1 and bool(np.any(first.spawn_times > 0))
    missions = Missions(
        [route for p in plans for route in p.routes],
        first.arrival_radius,
        first.on_arrival,
        np.concatenate([p.spawn_times for p in plans]) if spawns else None,
    )
    spawn_check = (
        safe_spawn_check(first.d_safe, first.spawn_barrier, first.safety_filter.sensing_range) if spawns else None
    )
    core = default_recorders()
    separation = next(r for r in core if isinstance(r, SeparationRecorder))
    everyone = [*core, *recorders]
    info = RunInfo(
        first.scenario,
        count,
        horizon,
        dt,
        record_every,
        first.limits,
        missions,
        np.concatenate([p.cruise_speeds for p in plans]),
        d_safe=first.d_safe,
        worlds=worlds,
        world_steps=world_steps,
        start_states=x.copy() if len(plans) > 1 else first.initial_states,
        scenarios=tuple(p.scenario for p in plans),
        regions=first.regions,
    )
    for recorder in everyone:
        recorder.start(info)
    final_states: list[np.ndarray] = [np.empty((0, 4))] * len(plans)
    ends: dict[int, list[int]] = {}  # the worlds whose last step is each step
    for w, steps in enumerate(world_steps.tolist()):
        ends.setdefault(steps - 1, []).append(w)
    report_every = max(1, horizon // 100)
    always = np.ones(1, dtype=bool) if len(plans) == 1 else None  # one world runs at every step of the run
    start = time.perf_counter()
    for k in range(horizon):
        t = k * dt
        missions.update_states(t, x, functools.partial(spawn_check, states=x) if spawn_check else None)
        active = None if missions.everyone_active else missions.active.copy()
        u_hat = np.asarray(control(t, x, missions.goals), dtype=float)
        if u_hat.shape != (count, 3):
            raise ParameterError(f"controller: expected commands of shape ({count}, 3), got {u_hat.shape}")
        outcome = stepper.step(k, t, x, u_hat, active)
        running = always if always is not None else k < world_steps
        data = StepData(
            k,
            t,
            x,
            u_hat,
            outcome.result if outcome.result is not None else outcome,
            active,
            float(outcome.world_min_separation[0]),
            outcome.close_pairs,
            outcome,
            running,
        )
        for recorder in everyone:
            recorder.record(data)
        x = outcome.next_states
        ending = ends.get(k, [])
        for w in ending:
            final_states[w] = x[worlds.block(w)].copy()
        if len(ending) > 1 and active is None and hasattr(stepper, "final_worlds"):
            # Packed worlds ending together, everyone in the airspace: their final separations in one call.
            for w, (distance, close) in zip(
                ending, stepper.final_worlds([final_states[w] for w in ending]), strict=True
            ):
                separation.measured_final(w, k + 1, distance, close)
            ending = []
        for w in ending:
            own_active = None if active is None else active[worlds.block(w)]
            distance, close = stepper.final(final_states[w], own_active)
            separation.measured_final(w, k + 1, distance, close)
        if progress is not None and (k % report_every == 0 or k == horizon - 1):
            progress(k + 1, horizon)
    wall = time.perf_counter() - start
    outputs = [_finish(recorder, final_states) for recorder in everyone]
    results = []
    for w, p in enumerate(plans):
        arrays: dict[str, np.ndarray] = {}
        stats: dict = {}
        for output in outputs[: len(core)]:
            arrays.update(output[w].arrays)
            stats.update(output[w].stats)
        extras = _namespaced(recorders, [output[w] for output in outputs[len(core) :]], stats)
        stats["engine"] = stepper.name
        results.append(
            SimResult(
                scenario=p.scenario,
                seed=p.seed,
                record_every=record_every,
                stats=stats,
                extras=extras,
                wall_time_s=wall if len(plans) == 1 else wall * p.count / count,
                **arrays,
            )
        )
    return results


def _finish(recorder: Recorder, final_states: list[np.ndarray]) -> list[RecorderOutput]:
    if len(final_states) == 1:
        return [recorder.finish(final_states[0])]
    return recorder.finish_worlds(final_states)  # type: ignore[attr-defined]


def safe_spawn_check(d_safe: float, barrier=None, sensing_range: float = math.inf):
    """``check(i, active, states)``: may aircraft ``i`` enter now? Distance >= D_s to everyone and,
    with a barrier, ``h >= 0`` in every pair it would form within sensing range.

    :func:`fly` holds a spawn with the plan's ``spawn_barrier`` (the barrier of the filter it
    flies; none for a filter without one, or a method with its own dynamics: the distance alone).

    Parameters
    ----------
    d_safe : float
        m.
    barrier : safewing.PairBarrier, optional
        Checked on the pairs the new aircraft would form within ``sensing_range``.
    sensing_range : float
        m.
    """

    def check(i: int, active: np.ndarray, states: np.ndarray) -> bool:
        others = np.flatnonzero(active)
        if not others.size:
            return True
        distance = np.linalg.norm(positions(states)[others] - positions(states)[i], axis=1)
        if np.any(distance < d_safe):
            return False
        near = others[distance <= sensing_range]
        if barrier is None or not near.size:
            return True
        first, second = np.minimum(near, i), np.maximum(near, i)
        h = barrier.for_pairs(first, second).value(states[first], states[second])
        return bool(np.all(h >= 0.0))

    return check


def _namespaced(recorders: Sequence[Recorder], outputs: list[RecorderOutput], stats: dict) -> dict:
    extras: dict[str, np.ndarray] = {}
    for recorder, output in zip(recorders, outputs, strict=True):
        for key, value in output.arrays.items():
            extras[f"{recorder.name}.{key}"] = np.asarray(value)
        for key, value in output.stats.items():
            stats[f"{recorder.name}.{key}"] = value
    return extras
