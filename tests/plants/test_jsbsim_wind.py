"""The [wind] on the JSBSim plant: JSBSim's atmosphere, its turbulence, the air heading, seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest

jsbsim = pytest.importorskip("jsbsim", reason="the JSBSim plant needs the extra safewing[jsbsim]")

import safewing  # noqa: E402
from safewing.plants import JSBSimConfig  # noqa: E402
from safewing.plants.jsbsim import Fleet  # noqa: E402
from safewing.plants.wind import Wind, wind_velocity  # noqa: E402
from safewing.scenarios import load_scenario  # noqa: E402

FT = 0.3048
ONE = np.arange(1)


def fleet(wind, seed=0, heading=0.5 * math.pi):
    return Fleet(
        JSBSimConfig(), np.array([[0.0, 0.0, heading, 0.0]]), np.array([20.0]), (15.0, 25.0), wind=wind, seed=seed
    )


def test_the_aircraft_starts_at_its_airspeed_in_the_moving_air_and_reads_its_air_heading():
    # A west wind of 8 m/s (blowing east) across an aircraft flying north at 20 m/s.
    wind = Wind(wind_velocity(8.0, math.radians(270.0)))
    plant = fleet(wind)
    fdm = plant.fdms[0]
    assert fdm["atmosphere/wind-east-fps"] * FT == pytest.approx(8.0, abs=1e-9)
    assert fdm["atmosphere/wind-north-fps"] * FT == pytest.approx(0.0, abs=1e-9)
    assert fdm["velocities/vt-fps"] * FT == pytest.approx(20.0, abs=1e-6)
    assert fdm["velocities/v-east-fps"] * FT == pytest.approx(8.0, abs=1e-6)
    assert fdm["velocities/v-north-fps"] * FT == pytest.approx(20.0, abs=1e-6)
    assert plant.states(ONE)[0, 2] == pytest.approx(0.5 * math.pi, abs=1e-9)  # the air heading, not the track
    start = plant.positions(ONE)[0]
    for _ in range(240):  # 2 s holding the heading
        plant.run(np.array([[20.0, 0.0, 0.0]]), ONE)
    moved = plant.positions(ONE)[0] - start
    assert moved[0] == pytest.approx(16.0, abs=1.0) and moved[1] == pytest.approx(40.0, abs=1.5)
    assert plant.states(ONE)[0, 2] == pytest.approx(0.5 * math.pi, abs=0.05)


def test_jsbsim_turbulence_is_its_dryden_model_and_the_seed_gives_the_same_bits():
    wind = Wind(wind_velocity(8.0, math.radians(250.0)), "moderate")

    def gusts(seed):
        plant = fleet(wind, seed)
        fdm = plant.fdms[0]
        assert fdm["atmosphere/turb-type"] == 3 and fdm["atmosphere/turbulence/milspec/severity"] == 4
        assert fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] * FT == pytest.approx(30 * 1852 / 3600)
        out = []
        for _ in range(360):
            plant.run(np.array([[20.0, 0.0, 0.0]]), ONE)
            out.append([fdm["atmosphere/total-wind-east-fps"], fdm["atmosphere/total-wind-north-fps"]])
        return np.array(out) * FT, plant.states(ONE)

    first, states = gusts(3)
    again, same = gusts(3)
    other, _ = gusts(4)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(states, same)
    assert not np.array_equal(first, other)
    assert first[:, 0].std() > 0.1  # the gusts are there, around the mean wind
    assert abs(first[:, 0].mean() - wind.velocity[0]) < 3.0


@pytest.mark.slow
def test_a_head_on_in_wind_and_moderate_turbulence_on_jsbsim_keeps_separation():
    scenario = load_scenario(
        "head-on",
        [
            "sensing.range=350", "sim.duration=50", "sim.dt=0.05", 'vehicle.model="jsbsim"', "wind.speed_mps=8",
            "wind.from_deg=250", 'wind.turbulence="moderate"', 'robustness.margin="auto"',
        ],
    )  # fmt: skip
    result = safewing.simulate(scenario)
    assert result.stats["engine"] == "jsbsim"
    assert result.stats["pairs_below_d_safe"] == 0
    assert np.isfinite(result.stats["arrived_at_s"]).all()
    np.testing.assert_array_equal(result.states, safewing.simulate(scenario).states)
