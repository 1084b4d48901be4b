"""BlueSky scenario files: read, written, run; the same initial states in safewing and BlueSky."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safewing.cli import main
from safewing.errors import ScenarioError
from safewing.scenarios import load_bluesky_scenario, load_scenario, scenario_from_dict, to_scn
from safewing.scenarios.bluesky_scn import KNOT, cas_to_tas, read_scn_text, tas_to_cas

HAND_WRITTEN = Path(__file__).resolve().parents[1] / "data" / "bluesky_crossing.scn"


def test_hand_written_file_reads_every_aircraft_and_lists_what_it_ignores():
    scenario, ignored = load_bluesky_scenario(HAND_WRITTEN)
    assert len(scenario.aircraft) == 4
    assert ignored == ["line 4: ZONEDH", "line 5: PAN", "line 6: ZOOM", "line 18: OP", "line 19: FF"]
    assert scenario.barrier.d_safe == pytest.approx(0.0027 * 1852.0)
    assert scenario.sensing.range == 350.0 and scenario.sim.dt == 0.05
    assert (scenario.vehicle.v_min, scenario.vehicle.v_max) == (12.0, 18.0)
    first, second, third, late = scenario.aircraft
    assert first.heading == pytest.approx(0.0) and abs(second.heading) == pytest.approx(math.pi)
    assert third.heading == pytest.approx(math.pi / 2)
    assert second.goal[0] == pytest.approx(first.position[0] - 34.3, abs=0.5)  # ADDWPT 0.0005 deg west of UAV1
    assert third.position[2] == pytest.approx(1000 * 0.3048) and third.goal[1] > third.position[1]
    assert late.spawn_time == 5.0 and late.position[2] == pytest.approx(1200 * 0.3048)
    # 0.0045 deg of longitude at 52 deg N is 308.7 m on WGS84: UAV1 and UAV2 start twice that apart.
    assert second.position[0] - first.position[0] == pytest.approx(2 * 308.7, rel=2e-3)


def test_cas_tas_conversions_are_inverse_and_match_bluesky():
    aero = pytest.importorskip("bluesky.tools.aero")
    for cas, alt in [(15.0, 0.0), (15.0, 304.8), (120.0, 3000.0), (200.0, 12000.0)]:
        tas = cas_to_tas(cas, alt)
        assert tas == pytest.approx(float(aero.vcas2tas(cas, alt)), rel=1e-12)
        assert tas_to_cas(tas, alt) == pytest.approx(cas, rel=1e-12)


@pytest.mark.parametrize(
    "text, expected",
    [
        ("00:00:00.00>CRE A M600 52 4 90 1000\n", "line 1: CRE: expected acid,type,lat,lon,hdg,alt,spd"),
        ("00:00:00.00>CRE A M600 52 4 90 1000 abc\n", "line 1: CRE: expected a speed in knots CAS"),
        ("00:00:00.00>CRE A M600 52 4 90 FLx 30\n", "line 1: CRE: expected an altitude in ft or FLnnn"),
        ("00:00:00.00>CRE A M600 95 4 90 1000 30\n", "line 1: CRE: expected latitude in [-89, 89]"),
        ("00:00:00.00>CRE A M600 52 4 90 1000 0.8\n", "line 1: CRE: expected a speed in knots CAS > 1"),
        ("\n# c\nCRE A M600 52 4 90 1000 30\n", "line 3: expected 'HH:MM:SS.hh>COMMAND args'"),
        ("00:00:00.00>DEST B 52 4\n", "line 1: DEST: expected an aircraft created before, got 'B'"),
        ("00:00:00.00>CRE A M600 52 4 90 1000 30\n00:00:00.00>ADDWPT A EHAM\n", "line 2: ADDWPT: expected acid"),
        ("00:00:00.00>CRE A M600 52 4 90 1000 30\n00:00:00.00>ZONER x\n", "line 2: ZONER: expected a radius in NM"),
        ("00:00:00.00>CRE A M600 52 4 90 1000 30\n00:00:00.00>CRE A M600 52 4 90 1000 30\n", "got 'A' again"),
        ("00:00:00.00>PAN 52 4\n", "expected at least one CRE line"),
        ("00:00:00.00>CRE A M600 52 nan 90 1000 30\n", "line 1: CRE: expected a longitude"),
        ("00:00:00.00>CRE A M600 52 __import__('os') 90 1000 30\n", "line 1: CRE: expected a longitude"),
    ],
)
def test_bad_files_name_the_line_the_command_and_what_was_expected(text, expected):
    with pytest.raises(ScenarioError, match=None) as info:
        read_scn_text(text, "bad.scn")
    message = str(info.value)
    assert expected in message and "\n" not in message and message.startswith("bad.scn: ")


def test_cli_run_and_convert_both_ways(tmp_path, capsys):
    toml, scn = tmp_path / "crossing.toml", tmp_path / "crossing.scn"
    assert main(["convert", str(HAND_WRITTEN), "--out", str(toml)]) == 0
    assert "ignored BlueSky commands: line 4: ZONEDH" in capsys.readouterr().err
    assert main(["convert", str(toml), "--out", str(scn)]) == 0
    again, _ = load_bluesky_scenario(scn)
    assert len(again.aircraft) == 4
    assert main(["convert", "head-on", "--out", str(tmp_path / "h.scn"), "--origin", "52,4,100"]) == 0
    head_on = load_bluesky_scenario(tmp_path / "h.scn")[0]
    x, y, z = load_scenario("head-on").aircraft[0].position
    assert head_on.aircraft[0].position == pytest.approx((x, y, z + 100.0), abs=1e-3)  # read back at height 0
    bad = tmp_path / "bad.scn"
    bad.write_text("00:00:00.00>CRE A M600 52 4 90 1000\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "line 1: CRE: expected acid,type,lat,lon,hdg,alt,spd" in err[0]
    assert main(["convert", "head-on", "--out", str(tmp_path / "x.scn"), "--origin", "52"]) == 2
    assert main(["convert", "head-on", "--out", str(tmp_path / "x.toml")]) == 2
    run = tmp_path / "run2"
    assert main(["run", str(HAND_WRITTEN), "--out", str(run), "--set", "sim.duration=1", "--no-plots"]) == 0
    assert (run / "summary.json").is_file()


fleets = st.lists(
    st.tuples(
        st.floats(-3000, 3000), st.floats(-3000, 3000), st.floats(-50, 50), st.floats(-math.pi, math.pi),
        st.floats(12.0, 18.0), st.floats(0, 30).map(lambda t: round(t, 2)),
    ),
    min_size=1, max_size=8,
    unique_by=lambda a: (round(a[0]), round(a[1])),
)  # fmt: skip


@settings(max_examples=25, deadline=None)
@given(fleet=fleets, latitude=st.floats(-60, 60), longitude=st.floats(-179, 179))
def test_round_trip_toml_scn_toml_keeps_every_aircraft(tmp_path_factory, fleet, latitude, longitude):
    aircraft = [
        {"position": [x, y, z], "heading": theta, "goal": [x + 500.0, y - 200.0, z], "speed": speed,
         "spawn_time": spawn, "waypoints": [[x - 100.0, y + 100.0, z + 10.0]]}
        for x, y, z, theta, speed, spawn in fleet
    ]  # fmt: skip
    aircraft[0]["spawn_time"] = 0.0
    data = {
        "vehicle": {"v_min": 12.0, "v_max": 18.0, "jsbsim": {"latitude_deg": latitude, "longitude_deg": longitude,
                                                               "altitude_m": 500.0}},
        "sim": {"duration": 60.0},
        "aircraft": aircraft,
    }  # fmt: skip
    scenario = scenario_from_dict(data)
    path = tmp_path_factory.mktemp("scn") / "fleet.scn"
    path.write_text(to_scn(scenario))
    back, ignored = load_bluesky_scenario(path, origin=(latitude, longitude, 500.0))  # read in the same plane
    assert ignored == []
    assert len(back.aircraft) == len(scenario.aircraft)
    for old, new in zip(scenario.aircraft, back.aircraft, strict=True):
        assert new.position == pytest.approx(old.position, abs=1e-3)
        assert new.goal == pytest.approx(old.goal, abs=1e-3)
        assert len(new.waypoints) == len(old.waypoints)
        assert math.cos(new.heading - old.heading) == pytest.approx(1.0, abs=1e-9)
        assert new.speed == pytest.approx(old.speed, rel=1e-9)
        assert new.spawn_time == pytest.approx(old.spawn_time, abs=1e-9)
    assert back.barrier.d_safe == pytest.approx(scenario.barrier.d_safe)
    assert back.vehicle == scenario.vehicle and back.sim.dt == scenario.sim.dt


@pytest.mark.slow  # a BlueSky start
def test_hand_written_file_gives_bluesky_and_safewing_the_same_initial_states():
    bridge = pytest.importorskip("safewing.adapters.bluesky_bridge")
    if bridge.bluesky_available() is not None:
        pytest.skip("bluesky-simulator not installed")
    bs = bridge.start_bluesky()
    scenario, _ = load_bluesky_scenario(HAND_WRITTEN)
    bridge.command(f"IC {HAND_WRITTEN}")
    bs.stack.process()  # the t = 0 lines, before any step: three aircraft (UAV4 enters at 5 s)
    assert bs.sim.simt == 0.0
    assert bs.traf.ntraf == 3
    origin = scenario.plant.jsbsim
    # BlueSky's lat/lon in BlueSky's own (spherical) plane about safewing's origin: safewing reads
    # them on WGS84, which differs by under 0.6 % of the distance from the origin (< 2 m here).
    x, y = bridge.latlon_to_xy(bs.traf.lat, bs.traf.lon, (origin.latitude_deg, origin.longitude_deg))
    for k, craft in enumerate(scenario.aircraft[:3]):
        reach = math.hypot(*craft.position[:2])
        assert [x[k], y[k]] == pytest.approx(craft.position[:2], abs=0.006 * reach + 1e-3)
        assert float(bs.traf.alt[k]) - origin.altitude_m == pytest.approx(craft.position[2], abs=1e-6)
        assert math.radians(90.0 - float(bs.traf.hdg[k])) % (2 * math.pi) == pytest.approx(
            craft.heading % (2 * math.pi)
        )
        assert float(bs.traf.tas[k]) == pytest.approx(craft.speed, rel=1e-9)
    assert cas_to_tas(29 * KNOT, 1000 * 0.3048) == pytest.approx(scenario.aircraft[0].speed)


@pytest.mark.slow  # a BlueSky start
def test_a_written_file_gives_bluesky_the_scenario_s_initial_states(tmp_path):
    bridge = pytest.importorskip("safewing.adapters.bluesky_bridge")
    if bridge.bluesky_available() is not None:
        pytest.skip("bluesky-simulator not installed")
    bs = bridge.start_bluesky()
    scenario = load_scenario(
        "circle-20", overrides=["vehicle.jsbsim.latitude_deg=52.0", "vehicle.jsbsim.altitude_m=300"]
    )
    path = tmp_path / "circle.scn"
    path.write_text(to_scn(scenario))
    bridge.command(f"IC {path}")
    bs.stack.process()
    assert bs.traf.ntraf == 20
    origin = scenario.plant.jsbsim
    x, y = bridge.latlon_to_xy(bs.traf.lat, bs.traf.lon, (origin.latitude_deg, origin.longitude_deg))
    for k, craft in enumerate(scenario.aircraft):
        # 1500 m from the origin: BlueSky's sphere against WGS84, within 0.6 % (9 m).
        assert [x[k], y[k]] == pytest.approx(craft.position[:2], abs=0.006 * 1500.0)
        assert float(bs.traf.alt[k]) == pytest.approx(300.0 + craft.position[2], abs=1e-6)
        assert math.cos(math.radians(90.0 - float(bs.traf.hdg[k])) - craft.heading) == pytest.approx(1.0)
        assert float(bs.traf.tas[k]) == pytest.approx(25.0, rel=1e-9)  # the point nominal's cruise: v_max
    assert float(bs.traf.cd.rpz_def) == pytest.approx(5.0)
