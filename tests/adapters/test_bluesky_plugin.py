"""safewing inside BlueSky: the plugin on a converging circle, MVP on the same file beside it."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from safewing.adapters import bluesky_bridge as bridge
from safewing.adapters import bluesky_plugin_path
from safewing.sensing import nearest_distance

pytestmark = [
    pytest.mark.skipif(bridge.bluesky_available() is not None, reason="bluesky-simulator not installed"),
    pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning"),  # BlueSky's own code
]

D_SAFE = 5.0
README = Path(__file__).resolve().parents[2] / "README.md"


def readme_scenario() -> str:
    """The BlueSky scenario file shown in the README."""
    blocks = re.findall(r"```text\n(00:00:00.00>.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) == 1
    return blocks[0]


def circle_scenario_file(path, count=8, radius=400.0, speed=15.0):
    """A BlueSky scenario: ``count`` M600s on a circle, all heading through its centre, with safewing."""
    lines = [
        "00:00:00.00>DT 0.05",
        f"00:00:00.00>ZONER {D_SAFE / bridge.NAUTICAL_MILE:.10f}",
        f"00:00:00.00>ZONEDH {D_SAFE / bridge.FOOT:.6f}",
        "00:00:00.00>PLUGINS LOAD SAFEWING",
        "00:00:00.00>RESO SAFEWING",
        "00:00:00.00>SAFEWINGLIMITS 12 18 13 3",
        "00:00:00.00>SAFEWINGRANGE 350",
    ]
    for k in range(count):
        angle = 2.0 * math.pi * k / count
        lat, lon = bridge.xy_to_latlon(-radius * math.cos(angle), -radius * math.sin(angle))
        heading = float(bridge.theta_to_heading(angle))
        lines.append(
            f"00:00:00.00>CRE UAV{k:02d} M600 {float(lat):.9f} {float(lon):.9f} {heading:.4f} 1000 "
            f"{speed / bridge.KNOT:.4f}"
        )
    path.write_text("\n".join(lines) + "\n")
    return path


def fly_file(bs, path, seconds, after_start=()):
    """Run a scenario file for ``seconds``; the smallest separation (m) and the CR method's name."""
    bridge.command(f"IC {path}")
    bs.sim.step()  # processes the file's t = 0 commands
    for line in after_start:
        bridge.command(line)
    smallest = math.inf
    while bs.sim.simt < seconds:
        bs.sim.step()
        smallest = min(smallest, nearest_distance(bridge.traffic_states())[0])
    return smallest, type(bs.traf.cr._refobj).__name__


@pytest.fixture(scope="module")
def bluesky():
    return bridge.start_bluesky()


def test_readme_scenario_is_the_documented_circle(tmp_path):
    assert circle_scenario_file(tmp_path / "circle.scn").read_text() == readme_scenario()


@pytest.mark.filterwarnings("ignore:divide by zero:RuntimeWarning")  # inside BlueSky's MVP
def test_plugin_keeps_a_converging_circle_apart_and_mvp_flies_the_same_file(bluesky, tmp_path, record_property):
    path = tmp_path / "circle.scn"
    path.write_text(readme_scenario())
    # Unresolved, the eight aircraft meet at the centre after 400 m / 15 m/s = 27 s.
    smallest, method = fly_file(bluesky, path, 60.0)
    assert method == "Safewing"
    assert bluesky.traf.ntraf == 8
    assert smallest >= D_SAFE
    status = bridge.command("SAFEWING")
    assert "optimal" in status and "D_s 5 m" in status
    record_property("safewing_min_separation_m", smallest)
    mvp_smallest, mvp = fly_file(bluesky, path, 60.0, after_start=("ASAS ON", "RESO MVP"))
    assert mvp == "MVP"
    record_property("mvp_min_separation_m", mvp_smallest)  # reported, not asserted safe
    print(f"safewing plugin: {smallest:.3f} m, MVP: {mvp_smallest:.3f} m (D_s = {D_SAFE} m)")


def test_without_resolution_the_same_circle_collides(bluesky, tmp_path):
    # The oracle that the file is a real encounter: with RESO OFF the aircraft meet.
    path = circle_scenario_file(tmp_path / "circle.scn")
    smallest, method = fly_file(bluesky, path, 35.0, after_start=("RESO OFF",))
    assert method == "ConflictResolution"
    assert smallest < 1.0


def test_bluesky_frame_matches_bluesky_integration(bluesky):
    # An aircraft flying north-east for 20 s moves TAS * 20 s along theta = pi/4 in safewing's frame
    # (CRE takes CAS: 15 m/s CAS is 15.22 m/s TAS at 1000 ft).
    bridge.reset()
    lat, lon = bridge.xy_to_latlon(100.0, -50.0)
    bridge.command("DT 0.05")
    bridge.command(f"CRE ONE M600 {float(lat):.10f} {float(lon):.10f} 45 1000 {15.0 / bridge.KNOT:.8f}")
    bluesky.traf.perf.vmin[:] = 12.0  # the rotorcraft would otherwise be free to hover
    bluesky.traf.perf.vmax[:] = 18.0
    start = bridge.traffic_states()[0]
    assert start[:2] == pytest.approx([100.0, -50.0], abs=1e-3)
    assert start[2] == pytest.approx(math.pi / 4)
    while bluesky.sim.simt < 20.0 - 1e-9:
        bluesky.sim.step()
    end = bridge.traffic_states()[0]
    moved = end[:2] - start[:2]
    tas = float(bluesky.traf.tas[0])
    assert tas == pytest.approx(15.22, abs=0.01)
    assert np.hypot(*moved) == pytest.approx(tas * bluesky.sim.simt, rel=1e-6)
    assert math.atan2(moved[1], moved[0]) == pytest.approx(math.pi / 4, abs=1e-4)


def test_unit_conversions_round_trip():
    x, y = np.array([-12000.0, 0.0, 5000.0]), np.array([300.0, -7000.0, 12000.0])
    lat, lon = bridge.xy_to_latlon(x, y)
    back = bridge.latlon_to_xy(lat, lon)
    assert np.allclose(back, (x, y), atol=1e-6)
    theta = np.array([0.0, math.pi / 2, -math.pi / 2, 3.0])
    assert bridge.theta_to_heading(theta) == pytest.approx([90.0, 0.0, 180.0, (90.0 - math.degrees(3.0)) % 360])
    assert bridge.heading_to_theta(bridge.theta_to_heading(theta)) == pytest.approx(theta)
    from bluesky.tools.aero import Rearth, g0

    assert Rearth == bridge.EARTH_RADIUS
    # BlueSky turns at g tan(bank) / V: the bank for 13 deg/s at 20 m/s.
    bank = bridge.bank_for_turn_rate(math.radians(13.0), 20.0)
    assert g0 * math.tan(math.radians(bank)) / 20.0 == pytest.approx(math.radians(13.0))


def test_plugin_path_is_a_bluesky_plugin_file():
    text = bluesky_plugin_path().read_text()
    assert "def init_plugin" in text and "'plugin_type': 'sim'" in text.replace('"', "'")


def _plugin_module():
    import sys

    from bluesky.core.plugin import Plugin

    Plugin.load("SAFEWING")  # (False, "already loaded") the second time: fine
    return sys.modules["bluesky.plugins.bluesky_plugin"]


class _Envelope:
    def __init__(self, v_min, v_max, vs_min, vs_max, bank_deg):
        self.ntraf = len(v_min)
        self.perf = self
        self.ap = self
        self.limits = tuple(np.asarray(a, dtype=float) for a in (v_min, v_max, vs_min, vs_max))
        self.bankdef = np.radians(np.asarray(bank_deg, dtype=float))

    def currentlimits(self):
        return self.limits


def test_plugin_limits_come_from_the_fleet_envelope_when_it_is_usable(bluesky):
    plugin = _plugin_module()
    fleet = _Envelope([14.0, 16.0], [30.0, 26.0], [-4.0, -5.0], [6.0, 5.0], [30.0, 25.0])
    limits = plugin.envelope_limits(fleet)
    # The most restrictive envelope: largest v_min, smallest v_max and climb rate, and the turn
    # rate g tan(bank) / v_max of the smallest bank at the fleet's v_max.
    assert (limits.v_min, limits.v_max, limits.zeta_max) == (16.0, 26.0, 4.0)
    assert limits.omega_max == pytest.approx(9.80665 * math.tan(math.radians(25.0)) / 26.0)
    rotorcraft = _Envelope([-18.0], [18.0], [-5.0], [5.0], [25.0])
    assert plugin.envelope_limits(rotorcraft) is None  # can hover: the configured limits apply
