"""Per-channel lag keys of [vehicle] and [barrier] lag = "states" (h_lag from the lag plant's states)."""

import numpy as np
import pytest

import safewing as sw
from safewing.scenarios.build import channel_lags, robust_margin
from safewing.scenarios.io import load_scenario, scenario_from_dict, scenario_to_dict, to_toml

LAGGED = ["vehicle.turn_lag_s=0.7", "vehicle.speed_up_lag_s=1.0", "vehicle.slow_down_lag_s=3.0"]
# The head-on at a 20 Hz filter and a range that leaves h~ room for the lagged transient.
HEAD_ON = ["sim.dt=0.05", "sensing.range=500", *LAGGED]


def test_keys_round_trip_and_are_written_only_when_set():
    scenario = load_scenario("head-on", [*LAGGED, "vehicle.dead_time_s=0.02", 'barrier.lag="states"'])
    assert scenario_from_dict(scenario_to_dict(scenario)) == scenario
    text = to_toml(scenario)
    assert "turn_lag_s = 0.7" in text and 'lag = "states"' in text and "climb_lag_s" not in text
    plain = to_toml(load_scenario("head-on"))
    assert "turn_lag_s" not in plain and "lag =" not in plain
    lags = channel_lags(scenario)
    got = (lags.turn_s, lags.speed_up_s, lags.slow_down_s, lags.climb_s, lags.dead_time_s)
    assert got == (0.7, 1.0, 3.0, 0.0, 0.02)


def test_autopilot_lag_s_is_the_shorthand_of_every_channel():
    # The one key and the four keys at its value fly the same bits (FirstOrderLag vs ChannelLag).
    one = sw.simulate(load_scenario("head-on", ["sim.duration=8", "vehicle.autopilot_lag_s=0.7"]))
    four = sw.simulate(
        load_scenario(
            "head-on",
            ["sim.duration=8", *(f"vehicle.{k}=0.7" for k in ("turn_lag_s", "speed_up_lag_s", "slow_down_lag_s"))]
            + ["vehicle.climb_lag_s=0.7"],
        )
    )
    assert np.array_equal(one.states, four.states)


def test_margin_auto_keeps_only_the_dead_time_with_h_lag():
    auto = [*LAGGED, 'robustness.margin="auto"']
    base = load_scenario("head-on", auto)
    states = load_scenario("head-on", [*auto, 'barrier.lag="states"'])
    delayed = load_scenario("head-on", [*auto, 'barrier.lag="states"', "vehicle.dead_time_s=0.1"])
    lag_free = load_scenario("head-on", ['robustness.margin="auto"'])
    assert robust_margin(states) == pytest.approx(robust_margin(lag_free))
    assert robust_margin(lag_free) < robust_margin(delayed) < robust_margin(base)
    assert robust_margin(base) > 100.0 and robust_margin(states) < 15.0


def test_h_lag_keeps_the_lagged_head_on_separated():
    # The lag-free barrier loses separation behind the lags (today's defaults, no margin);
    # h_lag, whose evading turn starts from the actual rate and speed, keeps it with no margin
    # and no infeasible step. Both aircraft arrive.
    off = sw.simulate(load_scenario("head-on", HEAD_ON))
    on = sw.simulate(load_scenario("head-on", [*HEAD_ON, 'barrier.lag="states"']))
    assert off.min_separation.min() < 5.0 and off.stats["infeasible_steps"] > 0
    assert on.min_separation.min() >= 5.0 and on.min_barrier.min() >= 0.0
    assert on.stats["engine"] == "reference" and on.stats["infeasible_steps"] == 0
    assert np.all(np.isfinite(on.stats["arrived_at_s"]))


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["vehicle.turn_lag_s=-1"], "vehicle.turn_lag_s: expected"),
        (["vehicle.dead_time_s=20"], "vehicle.dead_time_s: expected"),
        (['barrier.lag="maybe"'], "barrier.lag: expected one of 'off', 'states', got 'maybe'"),
        (['barrier.lag="states"'], "barrier.lag: expected 'off' or a lagged vehicle"),
        ([*LAGGED, 'barrier.lag="states"', 'sim.engine="compiled"'], "barrier.lag: expected 'off' or sim.engine"),
        ([*LAGGED, 'barrier.lag="states"', 'filter.mode="centralized"'], "barrier.lag: expected 'off' or filter.mode"),
        ([*LAGGED, 'barrier.lag="states"', "sensing.position_noise_m=1"], "barrier.lag: expected 'off' or an ideal"),
        (
            [*LAGGED, 'barrier.lag="states"', "aircraft[1].cooperative=false"],
            "barrier.lag: expected 'off' or cooperative aircraft",
        ),
        (
            ["vehicle.speed_up_lag_s=1.0", 'barrier.lag="states"', "vehicle.turn_lag_s=0.5"],
            "vehicle.speed_up_lag_s, vehicle.slow_down_lag_s: expected both > 0 or both 0",
        ),
    ],
)
def test_bad_lag_settings_are_refused_in_one_line(overrides, message):
    with pytest.raises(sw.ScenarioError, match=message.replace("(", r"\(").replace(")", r"\)")) as info:
        load_scenario("head-on", overrides)
    assert "\n" not in str(info.value)


def test_a_range_too_short_for_the_transient_is_refused():
    with pytest.raises(sw.ParameterError, match="sensing_range: expected a range whose xi"):
        sw.build_filter(load_scenario("head-on", [*LAGGED, 'barrier.lag="states"']))
