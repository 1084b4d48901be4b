"""The encounters that lose separation or deadlock on the JSBSim plant with the cubic class-K
function and the paper's fallback, flown with the product defaults: the class-K function the
plant's lag selects (alpha = 0.5 h / tau) and the recovery (docs/real-aircraft.md).

Each failed on the main branch before the rule and the recovery (numbers in the comments)."""

from __future__ import annotations

import pytest

pytest.importorskip("jsbsim", reason="the JSBSim plant needs the extra safewing[jsbsim]")

import safewing
from safewing.metrics import summarize
from safewing.scenarios import scenario_from_dict
from safewing.scenarios.build import resolve

pytestmark = pytest.mark.slow


def circle(count: int, radius: float, extra: dict | None = None, duration: float = 80.0):
    """A converging circle on JSBSim, R = 350 m, a 20 Hz filter, product defaults otherwise."""
    data: dict = {
        "vehicle": {"model": "jsbsim"},
        "sensing": {"range": 350.0},
        "sim": {"dt": 0.05, "duration": duration},
        "formation": {"kind": "circle", "count": count, "radius": radius},
    }
    for section, values in (extra or {}).items():
        data.setdefault(section, {}).update(values)
    return scenario_from_dict(data, f"circle-{count}-jsbsim")


def test_the_product_defaults_on_jsbsim_pick_the_linear_class_k_function():
    alpha = resolve(circle(8, 500.0)).alpha
    assert (alpha.kind, alpha.gain) == ("linear", pytest.approx(0.5 / 0.7))


#: Not guaranteed on a 6-DOF plant (docs/real-aircraft.md): with the arc approach to the goal
#: (``nominal.approach = "arc"``, the product default since the goal-orbit fix) these two circles
#: dip below D_s on JSBSim again (4.84 m and 3.97 m; 5.88 m and 6.11 m with ``"direct"``). The
#: lag-aware barrier (``barrier.lag = "states"``) keeps them apart, but its h~ needs a longer
#: range than 350 m for the airframe's lags (about 460 m, docs/math.md): its twins below fly
#: R = 500 m. Strict, so the day these keep D_s this marker has to go.
_BELOW_D_S_WITH_THE_ARC = pytest.mark.xfail(
    strict=True, reason="JSBSim circle below D_s with the arc approach at R = 350 m (h_lag needs ~460 m)"
)

#: ``safewing identify``'s per-channel lags of the package's UAV on JSBSim and its class-K gain.
IDENTIFIED = {
    "vehicle": {
        "autopilot_lag_s": 0.69,
        "turn_lag_s": 0.657,
        "speed_up_lag_s": 1.67,
        "slow_down_lag_s": 4.42,
        "climb_lag_s": 0.29,
        "dead_time_s": 0.025,
    },
    "alpha": {"kind": "linear", "gain": 0.724},
    "sensing": {"range": 500.0},
}


@pytest.mark.parametrize(
    ("count", "radius"),
    [
        (8, 500.0),  # main (cubic 0.1 h^3, hold): 4.33 m, 20 infeasible aircraft-steps
        pytest.param(8, 400.0, marks=_BELOW_D_S_WITH_THE_ARC),  # main: 3.14 m, 13 infeasible aircraft-steps
        pytest.param(10, 400.0, marks=_BELOW_D_S_WITH_THE_ARC),  # main: 3.01 m
    ],
)
def test_converging_circles_keep_separation(count, radius):
    summary = summarize(safewing.simulate(circle(count, radius)))
    assert summary["min_separation_m"] >= 5.0
    assert summary["infeasible_steps"] == 0
    assert summary["arrived_fraction"] == 1.0


@pytest.mark.parametrize(("count", "radius"), [(8, 400.0), (10, 400.0)])
def test_the_same_circles_keep_separation_with_the_barrier_of_the_lagged_aircraft(count, radius):
    # identify's lags declared per channel, R = 500 m: the lag-free barrier loses 10 on 400 m
    # (3.29 m; 8 on 400 m keeps 5.85 m); h_lag, from the airframe's actual speed, heading rate and
    # climb rate, keeps 10.14 m and 7.64 m (a few recovery steps, no infeasible one).
    extra = {**IDENTIFIED, "vehicle": {"model": "jsbsim", **IDENTIFIED["vehicle"]}, "barrier": {"lag": "states"}}
    summary = summarize(safewing.simulate(circle(count, radius, extra)))
    assert summary["min_separation_m"] >= 5.0
    assert summary["infeasible_steps"] == 0
    assert summary["arrived_fraction"] == 1.0


def test_the_lag_free_barrier_loses_the_circle_of_10_with_the_same_lags():
    # The twin of the test above without h_lag (what the lag-aware barrier is measured against).
    extra = {**IDENTIFIED, "vehicle": {"model": "jsbsim", **IDENTIFIED["vehicle"]}}
    assert summarize(safewing.simulate(circle(10, 400.0, extra)))["min_separation_m"] < 5.0


@pytest.mark.parametrize(("count", "radius"), [(8, 400.0), (10, 400.0)])
def test_the_same_circles_keep_separation_with_the_nominals_own_approach(count, radius):
    summary = summarize(safewing.simulate(circle(count, radius, {"nominal": {"approach": "direct"}})))
    assert summary["min_separation_m"] >= 5.0
    assert summary["infeasible_steps"] == 0
    assert summary["arrived_fraction"] == 1.0


def head_on_lagged():
    """Head-on at 1200 m, R = 500 m, with vehicle.autopilot_lag_s = 0.7 and the "auto" margin."""
    return scenario_from_dict(
        {
            "alpha": {"kind": "cubic", "gain": 0.1},
            "vehicle": {"model": "jsbsim", "autopilot_lag_s": 0.7},
            "robustness": {"margin": "auto"},
            "sensing": {"range": 500.0},
            "sim": {"dt": 0.05, "duration": 90.0},
            "aircraft": [
                {"position": [-600.0, 0.0, 0.0], "heading_deg": 0.0, "goal": [600.0, 0.0, 0.0]},
                {"position": [600.0, 0.0, 0.0], "heading_deg": 180.0, "goal": [-600.0, 0.0, 0.0]},
            ],
        },
        "head-on-jsbsim-lagged",
    )


def test_the_lag_margin_no_longer_deadlocks_on_jsbsim():
    # main: the 116.6 m margin's barrier was crossed, the fallback held h below it: 2806
    # infeasible aircraft-steps, no aircraft arrived (closest 79.1 m). The recovery raises h back.
    scenario = head_on_lagged()
    assert resolve(scenario).robustness.margin == pytest.approx(116.583, abs=1e-3)
    summary = summarize(safewing.simulate(scenario))
    assert summary["arrived_fraction"] == 1.0
    assert summary["min_separation_m"] >= 5.0
    assert summary["infeasible_steps"] == 0 and summary["recovery_steps"] > 0
