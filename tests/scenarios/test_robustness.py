"""The robustness margin and the certain range: the declared bounds' numbers and what they buy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from safewing.barriers import SensorCompatible
from safewing.cli import main
from safewing.errors import ScenarioError
from safewing.scenarios import load_scenario
from safewing.scenarios.build import build_filter, certain_range, resolve, robust_margin
from safewing.sim import simulate


def head_on(*settings: str):
    """The built-in head-on pair at R = 450 m with ``key=value`` overrides."""
    return load_scenario("head-on", overrides=["sensing.range=450", *settings])


def test_auto_margin_is_the_sum_of_the_declared_bounds():
    # docs/robustness.md: m = e_p + 2 r e_th, written out here from the table, not the code.
    scenario = head_on(
        "sensing.position_noise_m=0.5", "sensing.heading_noise_deg=0.2", "sensing.latency_s=0.05",
        "sensing.update_rate_hz=20", "vehicle.autopilot_lag_s=0.1", "robustness.margin=auto",
    )  # fmt: skip
    limits, dt = scenario.vehicle, scenario.sim.dt
    age = 0.05 + 1.0 / 20.0
    e_p = 3.0 * math.sqrt(3.0) * 0.5 + limits.v_max * (age + dt) + 2.0 * (limits.v_max - limits.v_min) * 0.1
    e_th = 3.0 * math.radians(0.2) + limits.omega_max * (age + dt) + 2.0 * (2.0 * limits.omega_max) * 0.1
    margin = scenario.barrier.margin
    speed = limits.v_min + margin * (limits.v_max - limits.v_min)
    radius = speed / ((1.0 - margin) * limits.omega_max)
    expected = e_p + 2.0 * radius * e_th
    assert robust_margin(scenario) == pytest.approx(expected, rel=1e-12)
    assert resolve(scenario).robustness.margin == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(
    ("settings", "expected"),
    [
        ((), 450.0),  # ideal sensor, no margin
        (("sensing.falloff_m=100", "sensing.edge_probability=0"), 450.0),  # the paper's barrier: R
        (("sensing.falloff_m=100", "sensing.edge_probability=1", "robustness.margin=auto"), 450.0),  # no miss
        (("sensing.falloff_m=100", "sensing.edge_probability=0.5", "robustness.margin=auto"), 350.0),
        (("sensing.falloff_m=60", "sensing.edge_probability=0", "robustness.margin=2"), 390.0),
    ],
)
def test_the_band_is_built_for_the_range_where_every_neighbour_is_reported(settings, expected):
    scenario = head_on(*settings)
    assert certain_range(scenario) == expected
    barrier = build_filter(scenario).barrier
    assert isinstance(barrier, SensorCompatible) and barrier.sensing_range == expected
    assert build_filter(scenario).sensing_range == 450.0  # the sensor's reports still reach R


def test_a_pair_where_reports_may_be_missed_sits_on_the_plateau():
    # The point of the certain range: h~ is constant (zero gradient) for every pair farther than
    # R - falloff, so a missed report there takes nothing from the filter.
    scenario = head_on("sensing.falloff_m=100", "sensing.edge_probability=0", "robustness.margin=auto")
    barrier = build_filter(scenario).barrier
    rng = np.random.default_rng(5)
    count = 2000
    distance = rng.uniform(350.0, 450.0, count)
    bearing = rng.uniform(-np.pi, np.pi, count)
    first = np.column_stack([np.zeros(count), np.zeros(count), rng.uniform(-np.pi, np.pi, count), np.zeros(count)])
    second = np.column_stack(
        [distance * np.cos(bearing), distance * np.sin(bearing), rng.uniform(-np.pi, np.pi, count), np.zeros(count)]
    )
    h, grad = barrier.value_and_grad(first, second)
    np.testing.assert_array_equal(h, np.full(count, barrier.plateau))
    assert not np.any(grad)
    # ... and is not for the barrier built for the whole range (the paper's).
    paper = build_filter(head_on("sensing.falloff_m=100", "sensing.edge_probability=0")).barrier
    assert np.any(paper.value(first, second) < paper.plateau)


def test_a_certain_range_below_r_min_is_refused_in_one_line(capsys):
    scenario = head_on("sensing.falloff_m=140", "sensing.edge_probability=0", "robustness.margin=auto")
    with pytest.raises(
        ScenarioError, match=r"^sensing\.falloff_m: expected sensing\.range - sensing\.falloff_m .* 450\.0 - 140\.0"
    ):
        build_filter(scenario)
    code = main(["check", "head-on", "--set", "sensing.range=450", "--set", "sensing.falloff_m=140",
                 "--set", "sensing.edge_probability=0", "--set", "robustness.margin=auto"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "sensing.falloff_m" in err and "Traceback" not in err


@pytest.mark.slow
def test_head_on_with_a_sensor_blind_near_its_edge_keeps_separation_with_the_margin():
    scenario = head_on(
        "sensing.falloff_m=100", "sensing.edge_probability=0", "robustness.margin=auto", "sim.duration=30"
    )
    result = simulate(scenario)
    assert result.min_separation.min() >= scenario.barrier.d_safe
