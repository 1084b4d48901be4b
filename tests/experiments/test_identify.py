"""``safewing identify`` (safewing.experiments.identification): the estimator against closed forms, the
kinematic plant against its own FirstOrderLag, the package's UAV on JSBSim within stated bounds,
the files it writes and the command line's refusals."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

from safewing.cli import main
from safewing.experiments import IDENTIFY_FILES, identify, write_identification
from safewing.experiments.identification import measure_step
from safewing.scenarios import load_scenario

CHANNELS = [("turn_rate", "step"), ("turn_rate", "reversal"), ("speed", "up"), ("speed", "down"),
            ("climb_rate", "step"), ("climb_rate", "reversal")]  # fmt: skip


@pytest.mark.parametrize(("dead", "tau", "overshoot"), [(0.0, 0.7, 0.0), (0.24, 0.6, 0.0), (0.1, 2.0, 0.0)])
def test_the_estimator_returns_the_dead_time_and_lag_of_a_first_order_plus_dead_time_response(dead, tau, overshoot):
    # Oracle: y = y0 + A (1 - exp(-(t - L) / tau)) after the dead time L, sampled at 1 kHz.
    times = np.arange(-3.0, 25.0, 0.001)
    values = 2.0 - 5.0 * np.where(times > dead, 1.0 - np.exp(-(times - dead) / tau), 0.0)
    initial, final, t10, t63, dead_time, lag, found_overshoot, settled = measure_step(times, values, 0.0, 25.0)
    assert initial == pytest.approx(2.0) and final == pytest.approx(-3.0, abs=1e-3)
    assert dead_time == pytest.approx(dead, abs=2e-3) and lag == pytest.approx(tau, abs=2e-3)
    assert t63 == pytest.approx(dead + tau, abs=2e-3) and t10 == pytest.approx(dead + tau * math.log(1 / 0.9), abs=2e-3)
    assert found_overshoot == pytest.approx(overshoot, abs=1e-3) and settled


def test_the_estimator_measures_the_overshoot_and_refuses_a_step_without_response():
    times = np.arange(-1.0, 10.0, 0.001)
    # a second-order step, damping 0.5: overshoot exp(-pi 0.5 / sqrt(0.75)) = 16.3 %
    wn, zeta = 4.0, 0.5
    wd = wn * math.sqrt(1 - zeta**2)
    after = 1 - np.exp(-zeta * wn * times) * (np.cos(wd * times) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * times))
    values = np.where(times > 0, after, 0.0)
    assert measure_step(times, values, 0.0, 10.0)[6] == pytest.approx(
        math.exp(-math.pi * zeta / math.sqrt(0.75)), abs=1e-3
    )
    with pytest.raises(ValueError, match="expected the plant to respond"):
        measure_step(times, np.zeros_like(times), 0.0, 10.0)


@pytest.mark.parametrize("tau", [0.3, 0.7])
def test_the_kinematic_plant_with_a_first_order_lag_gives_its_tau_back_and_no_dead_time(tau):
    # Oracle: safewing.dynamics.FirstOrderLag(tau) on every channel (vehicle.autopilot_lag_s).
    # Tolerance: tau within 0.6 sample steps (the difference quotient flown over a sample is placed
    # at its middle, dt / 2 early for the zero-order-hold lag), dead time below 0.2 sample steps.
    scenario = load_scenario("head-on", [f"vehicle.autopilot_lag_s={tau}", "sim.dt=0.01"])
    found = identify(scenario, hold_s=6.0)
    assert found.sample_dt == 0.01 and found.plant == {"model": "kinematic", "autopilot_lag_s": tau}
    assert [(r.channel, r.kind) for r in found.responses] == CHANNELS
    for r in found.responses:
        assert abs(r.lag_s - tau) <= 0.6 * found.sample_dt, (r.channel, r.kind, r.lag_s)
        assert 0.0 <= r.dead_time_s <= 0.2 * found.sample_dt, (r.channel, r.kind, r.dead_time_s)
        assert r.overshoot < 1e-3 and r.settled  # the tail of the hold is within exp(-5.4) of the end
    # the box's corners are reached (to the tail of the hold: 2 exp(-0.9 hold / tau) of the amplitude)
    box, got = scenario.vehicle, found.limits
    assert got.turn_rate_max == pytest.approx(box.omega_max, rel=2e-3)
    assert (got.v_min, got.v_max) == (pytest.approx(box.v_min, rel=2e-3), pytest.approx(box.v_max, rel=2e-3))
    assert got.climb_rate_max == pytest.approx(box.zeta_max, rel=2e-3)
    assert got.bank_max == pytest.approx(math.atan(20.0 * got.turn_rate_max / 9.80665), rel=1e-9)
    assert found.autopilot_lag_s == pytest.approx(tau) and found.alpha_gain == pytest.approx(0.5 / tau, rel=5e-3)
    assert found.recommended_limits() == {}


def test_a_plant_without_lag_acts_at_once_and_keeps_the_scenarios_class_k_function():
    found = identify(load_scenario("head-on", ["sim.dt=0.01"]), hold_s=2.0)
    assert found.acts_at_once and found.autopilot_lag_s == 0.0 and found.alpha_gain is None
    assert "[alpha]" not in found.vehicle_toml() and "alpha.gain" not in found.to_data()["recommended"]


def test_the_files_and_the_vehicle_block_a_scenario_reads(tmp_path):
    found = identify(load_scenario("head-on", ["vehicle.autopilot_lag_s=0.5", "sim.dt=0.01"]), hold_s=4.0)
    written = write_identification(found, tmp_path / "id")
    assert [p.name for p in written] == list(IDENTIFY_FILES) and all(p.stat().st_size > 0 for p in written)
    data = json.loads((tmp_path / "id" / "identify.json").read_text())
    assert data["plant"]["model"] == "kinematic" and len(data["responses"]) == 6
    assert data["recommended"] == {"vehicle.autopilot_lag_s": 0.5, "alpha.kind": "linear", "alpha.gain": 1.0}
    block = tomllib.loads((tmp_path / "id" / "vehicle.toml").read_text())
    assert block["alpha"] == {"kind": "linear", "gain": 1.0} and block["vehicle"]["autopilot_lag_s"] == 0.5
    # The per-channel keys (the first-order lag's 0.5 s on every channel, no dead time).
    channels = ("turn_lag_s", "speed_up_lag_s", "slow_down_lag_s", "climb_lag_s")
    assert set(block["vehicle"]) == {"autopilot_lag_s", *channels, "dead_time_s"}
    assert all(abs(block["vehicle"][key] - 0.5) < 0.02 for key in channels) and block["vehicle"]["dead_time_s"] == 0.0
    overrides = [f"{section}.{key}={value!r}" for section, table in block.items() for key, value in table.items()]
    scenario = load_scenario("head-on", [o.replace("'", '"') for o in overrides])
    assert scenario.vehicle.autopilot_lag_s == 0.5 and (scenario.alpha.kind, scenario.alpha.gain) == ("linear", 1.0)
    assert scenario.plant.turn_lag_s == block["vehicle"]["turn_lag_s"]


@pytest.mark.slow  # about 30 s of JSBSim
def test_the_packages_uav_on_jsbsim_within_the_stated_bounds():
    pytest.importorskip("jsbsim", reason="the JSBSim plant needs the extra safewing[jsbsim]")
    found = identify(load_scenario("head-on", ['vehicle.model="jsbsim"']))
    assert found.plant == {"model": "jsbsim", "aircraft": "safewing_uav", "rate_hz": pytest.approx(120.0)}
    by = {(r.channel, r.kind): r for r in found.responses}
    # Measured on safewing_uav (docs/real-aircraft.md): turn dead time 0.03 s, lag 0.66 s,
    # overshoot 7 %; speed up 1.7 s, down 4.4 s (drag-limited); climb 0.29 s. (The issue's
    # Rascal behind another autopilot: dead time 0.24 s, lag 0.58-0.69 s, overshoot 3-11 %.)
    bounds = {
        ("turn_rate", "step"): ((0.0, 0.1), (0.55, 0.75), (0.02, 0.12)),
        ("turn_rate", "reversal"): ((0.0, 0.1), (0.55, 0.75), (0.02, 0.12)),
        ("speed", "up"): ((0.0, 0.2), (1.2, 2.2), (0.0, 0.05)),
        ("speed", "down"): ((0.0, 0.2), (3.5, 5.5), (0.0, 0.05)),
        ("climb_rate", "step"): ((0.0, 0.15), (0.2, 0.4), (0.1, 0.3)),
        ("climb_rate", "reversal"): ((0.0, 0.15), (0.2, 0.4), (0.1, 0.3)),
    }
    for key, ((dead_low, dead_high), (lag_low, lag_high), (over_low, over_high)) in bounds.items():
        r = by[key]
        assert dead_low <= r.dead_time_s <= dead_high, (key, r.dead_time_s)
        assert lag_low <= r.lag_s <= lag_high, (key, r.lag_s)
        assert over_low <= r.overshoot <= over_high, (key, r.overshoot)
        assert r.settled, key
    got = found.limits
    assert math.degrees(got.turn_rate_max) > 12.9 and 20.0 < math.degrees(got.bank_max) < 32.0
    assert got.v_min < 15.1 and got.v_max > 24.9 and got.climb_rate_max > 3.85 and got.descent_rate_max > 3.85
    assert 0.6 <= found.autopilot_lag_s <= 0.8 and found.alpha_gain == pytest.approx(
        0.5 / found.autopilot_lag_s, rel=5e-3
    )


def test_identify_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "id"
    argv = ["identify", "head-on", "--set", "vehicle.autopilot_lag_s=0.4", "--set", "sim.dt=0.01", "--hold", "3",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "turn_rate step: dead time 0.000 s, lag 0.39" in printed and "autopilot_lag_s = 0.4" in printed
    assert sorted(p.name for p in out.iterdir()) == sorted(IDENTIFY_FILES)
    assert main(argv) == 2 and "pass --force" in capsys.readouterr().err  # never replaced without --force


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["identify", "no-such-scenario", "--out", "OUT"], "scenario: expected a .toml file or one of the built-ins"),
        (["identify", "head-on", "--out", "FILE/id"], "is not a folder"),
        (["identify", "head-on", "--out", "OUT", "--hold", "0"], "--hold: expected a number of seconds in [2, 600]"),
        (["identify", "head-on", "--out", "OUT", "--set", "vehicle.v_min=30"], "vehicle.v_min"),
    ],
)
def test_identify_refuses_bad_input_with_one_line_and_exit_2(argv, expected, tmp_path, capsys):
    (tmp_path / "FILE").write_text("a file")
    argv = [str(tmp_path / a) if a in ("OUT", "FILE/id") else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert expected in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "OUT").exists()
