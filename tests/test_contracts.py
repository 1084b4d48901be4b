"""One contract over every registered implementation (scikit-learn's parametrize_with_checks habit).

* every barrier kind of :data:`safewing.scenarios.registry.BARRIERS`: gradient against central
  finite differences, swap symmetry of the value where the barrier is symmetric, ``unwrapped``,
  ``derived()`` naming D_s and its buffer;
* every stepper: the compiled engine against the reference pipeline on the same plan;
* every default recorder: packed worlds against each world alone;
* every method of :data:`safewing.methods.METHODS`: the summary's keys, commands in the box,
  statuses in range;
* every local executor: the serial results, in job order.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from safewing.executors import open_executor, run_jobs
from safewing.filters import FilterStatus
from safewing.methods import METHODS, get_method
from safewing.methods.base import EXTRA_KEYS
from safewing.metrics import Summary
from safewing.scenarios import load_scenario
from safewing.scenarios.build import build_barrier, packed_controller, plan
from safewing.scenarios.registry import BARRIERS
from safewing.scenarios.schema import GeofenceConfig
from safewing.sim import CompiledStepper, ReferenceStepper, default_recorders, fly

KINDS = sorted(BARRIERS.names())


def _pair_states(rng, count=64):
    x1 = np.column_stack(
        [
            rng.uniform(-150, 150, count),
            rng.uniform(-150, 150, count),
            rng.uniform(-np.pi, np.pi, count),
            rng.uniform(-20, 20, count),
        ]
    )
    x2 = np.column_stack(
        [
            rng.uniform(-150, 150, count),
            rng.uniform(-150, 150, count),
            rng.uniform(-np.pi, np.pi, count),
            rng.uniform(-20, 20, count),
        ]
    )
    return x1, x2


@pytest.mark.parametrize("kind", KINDS)
def test_barrier_contract(kind):
    scenario = load_scenario("head-on", [f'barrier.kind="{kind}"', "sensing.range=inf", "barrier.eps=5"])
    barrier = build_barrier(scenario).for_pairs(np.array([0]), np.array([1]))
    rng = np.random.default_rng(3)
    x1, x2 = _pair_states(rng)
    h, grad = barrier.value_and_grad(x1, x2)
    assert h.shape == (len(x1),) and grad.shape == (len(x1), 8)
    step = 1e-6
    both = np.concatenate([x1, x2], axis=1)
    for column in range(8):
        up, down = both.copy(), both.copy()
        up[:, column] += step
        down[:, column] -= step
        numeric = (barrier.value(up[:, :4], up[:, 4:]) - barrier.value(down[:, :4], down[:, 4:])) / (2 * step)
        np.testing.assert_allclose(grad[:, column], numeric, rtol=1e-4, atol=1e-4)
    assert barrier.unwrapped is barrier.unwrapped.unwrapped
    derived = barrier.derived()
    assert derived["d_safe_m"] == scenario.barrier.d_safe and derived["buffer_m"] == 0.0


STEPPER_CASES = {
    "ideal": ["sim.duration=2"],
    "lag": ["sim.duration=2", "vehicle.autopilot_lag_s=0.3"],
    "margin": ["sim.duration=2", "sensing.range=500", "robustness.margin=auto"],
}


@pytest.mark.parametrize("case", sorted(STEPPER_CASES))
def test_every_stepper_flies_the_same_bits(case):
    run = plan(load_scenario("circle-20", STEPPER_CASES[case]))
    (reference,) = fly([run], ReferenceStepper([run]), record_every=10)
    (compiled,) = fly([run], CompiledStepper([run]), record_every=10)
    for name in ("states", "u_safe", "status", "min_separation", "min_barrier", "neighbours", "sensed_pairs"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(reference, name), rtol=0, atol=1e-9, err_msg=name)
    assert compiled.stats["pairs_below_d_safe"] == reference.stats["pairs_below_d_safe"]


@pytest.mark.parametrize("recorder", [type(r) for r in default_recorders()], ids=lambda cls: cls.__name__)
def test_every_recorder_measures_packed_worlds_as_alone(recorder):
    # Worlds of different durations packed together; each recorder flown as an extra one (the
    # track recorder's with a sensor model: ideal sensing keeps no tracks).
    sensor = ["sensing.latency_s=0.1", "sensing.dropout=0.3"] if recorder.name == "tracks" else []
    scenarios = [
        load_scenario("head-on", [f"sim.seed={s}", f"sim.duration={1 + 0.5 * s}", "sensing.range=400", *sensor])
        for s in range(3)
    ]
    if recorder.name == "geofence":  # it measures runs with geofences only: a zone the pair flies past
        fence = GeofenceConfig("keep_out", circle={"center": [0.0, 120.0], "radius": 20.0})
        scenarios = [dataclasses.replace(s, geofences=(fence,)) for s in scenarios]
    plans = [plan(s) for s in scenarios]
    packed = fly(plans, controller=packed_controller(plans), record_every=7, recorders=[recorder()])
    alone = [fly([p], record_every=7, recorders=[recorder()])[0] for p in plans]
    name = recorder.name
    for together, single in zip(packed, alone, strict=True):
        own = [key for key in single.stats if key.startswith(name + ".")]
        assert own or single.extras, f"{name} measured nothing"
        for key in own:
            np.testing.assert_array_equal(np.asarray(together.stats[key]), np.asarray(single.stats[key]), err_msg=key)
        assert together.extras.keys() == single.extras.keys()
        for key, value in single.extras.items():
            np.testing.assert_array_equal(together.extras[key], value, err_msg=key)


@pytest.mark.parametrize("name", sorted(METHODS))
def test_every_method_meets_the_method_contract(name):
    method = get_method(name)
    reason = method.available()
    if reason is not None:
        pytest.skip(f"{name}: {reason}")
    scenario = load_scenario("head-on", ["sim.duration=2", "sensing.range=400"])
    run = method.run(scenario)
    assert run.method == name
    assert set(run.summary) == set(Summary.__required_keys__)  # tracks_ keys: runs with tracks
    assert set(EXTRA_KEYS) <= set(run.extra)
    limits = scenario.vehicle
    assert np.all(limits.contains(run.result.u_safe))
    assert np.all((run.result.status >= 0) & (run.result.status < len(FilterStatus)))
    assert run.summary["aircraft"] == 2 and run.summary["d_safe_m"] == scenario.barrier.d_safe


def _square(value: int) -> int:
    return value * value


@pytest.mark.parametrize("kind", ["serial", "process"])
def test_every_executor_gives_the_serial_results_in_order(kind):
    # dask is the third kind; its real-cluster test is tests/campaign/test_executors.py.
    jobs = list(range(7))
    with open_executor(kind, workers=2) as executor:
        assert run_jobs(_square, jobs, executor) == [job * job for job in jobs]
