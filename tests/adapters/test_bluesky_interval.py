"""The plugin keeps the guarantee at any resolution interval BlueSky runs it, or says why not.

Head-on and a 20-aircraft circle in a headless BlueSky, at BlueSky's default resolution interval
(1 s) and at 0.05 s: the plugin's own barrier (evaluated on BlueSky's states at every base step)
stays >= 0 and no pair comes below D_s. A step too long, or BlueSky's default protected zone
(5 NM, far beyond what a 350 m sensor certifies), gives one console line and no exception.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

import safewing as sw
from safewing.adapters import bluesky_bridge as bridge
from safewing.sensing import nearest_distance

pytestmark = pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")  # BlueSky's own
needs_bluesky = pytest.mark.skipif(bridge.bluesky_available() is not None, reason="bluesky-simulator not installed")

D_SAFE = 5.0
SPEED = 15.0  # m/s CAS


def scenario_lines(points, base_step=0.05, limits="12 18 13 3", zone=True):
    """A BlueSky scenario: M600s at ``points`` (x, y, theta), safewing resolving."""
    lines = [f"00:00:00.00>DT {base_step}"]
    if zone:
        lines += [
            f"00:00:00.00>ZONER {D_SAFE / bridge.NAUTICAL_MILE:.10f}",
            f"00:00:00.00>ZONEDH {D_SAFE / bridge.FOOT:.6f}",
        ]
    lines += ["00:00:00.00>PLUGINS LOAD SAFEWING", "00:00:00.00>RESO SAFEWING", "00:00:00.00>SAFEWINGRANGE 350"]
    if limits:
        lines.append(f"00:00:00.00>SAFEWINGLIMITS {limits}")
    for k, (x, y, theta) in enumerate(points):
        lat, lon = bridge.xy_to_latlon(x, y)
        heading = float(bridge.theta_to_heading(theta))
        lines.append(
            f"00:00:00.00>CRE UAV{k:02d} M600 {float(lat):.9f} {float(lon):.9f} {heading:.4f} 1000 "
            f"{SPEED / bridge.KNOT:.4f}"
        )
    return "\n".join(lines) + "\n"


def head_on():
    return [(-300.0, 0.0, 0.0), (300.0, 0.0, math.pi)]


def circle(count=20, radius=500.0):
    angles = 2.0 * math.pi * np.arange(count) / count
    return [(-radius * math.cos(a), -radius * math.sin(a), a) for a in angles]


@pytest.fixture(scope="module")
def bluesky():
    return bridge.start_bluesky()


@pytest.fixture
def console(bluesky, monkeypatch):
    """The lines BlueSky's console would show (a detached BlueSky sends them nowhere)."""
    lines: list[str] = []
    send = bluesky.net.send

    def recording(topic, data="", to_group=b""):
        if topic == "ECHO":
            lines.append(data["text"])
        return send(topic, data, to_group)

    monkeypatch.setattr(bluesky.net, "send", recording)
    return lines


def method():
    return sys.modules["bluesky.plugins.bluesky_plugin"].Safewing()


def fly(bs, tmp_path, text, seconds, interval=None):
    """Fly a scenario; the smallest separation (m). ``interval``: BlueSky's resolution interval."""
    path = tmp_path / "scenario.scn"
    path.write_text(text)
    bridge.command(f"IC {path}")
    bs.sim.step()  # the file's t = 0 commands
    if interval is not None:
        bs.traf.asastimer.setdt(interval)  # what settings.cfg's asas_dt does at start
    smallest = math.inf
    while bs.sim.simt < seconds:
        bs.sim.step()
        smallest = min(smallest, nearest_distance(bridge.traffic_states())[0])
    return smallest


@pytest.mark.slow
@needs_bluesky
@pytest.mark.parametrize("geometry, seconds", [(head_on, 30.0), (circle, 60.0)], ids=["head-on", "circle-20"])
def test_guarantee_holds_at_the_default_interval_and_at_0_05_s(bluesky, tmp_path, geometry, seconds, console):
    outcomes = []
    for interval in (None, 0.05):  # BlueSky's default (1 s), then 0.05 s
        smallest = fly(bluesky, tmp_path, scenario_lines(geometry()), seconds, interval)
        expected = 1.0 if interval is None else 0.05
        assert float(bluesky.traf.asastimer.dt_act) == pytest.approx(expected)
        plugin = method()
        counts = dict(zip(sw.FilterStatus.names(), plugin.status_counts.tolist(), strict=True))
        assert counts["optimal"] > 0, counts  # the encounter made the filter act
        assert counts["infeasible"] == 0 and plugin.unresolved == 0
        assert plugin.min_barrier >= 0.0, plugin.min_barrier  # inside the certified set throughout
        assert smallest >= D_SAFE
        outcomes.append((smallest, plugin.min_barrier))
    # The filter runs at every base step whatever the interval: the same flight bit for bit.
    assert outcomes[0] == outcomes[1]
    assert not [line for line in console if line.startswith("SAFEWING")]


@pytest.mark.slow
@needs_bluesky
def test_a_step_too_long_is_refused_in_one_console_line(bluesky, tmp_path, console):
    # The paper's 15-25 m/s aircraft at R = 350 m need a base step of 0.037 s or less.
    fly(bluesky, tmp_path, scenario_lines(head_on(), base_step=0.05, limits="15 25 13 3.9"), 2.0)
    notices = [line for line in console if line.startswith("SAFEWING")]
    assert len(notices) == 1 and "\n" not in notices[0]
    assert "base step 0.05 s" in notices[0] and "set DT 0.02" in notices[0]
    assert not bluesky.traf.cr.active.any()  # the stated fallback: every aircraft on its autopilot
    assert method().unresolved > 0
    assert "set DT 0.02" in bridge.command("SAFEWING")
    # The fix named in the line works: the same aircraft at DT 0.02 keep the guarantee.
    console.clear()
    smallest = fly(bluesky, tmp_path, scenario_lines(head_on(), base_step=0.02, limits="15 25 13 3.9"), 30.0)
    assert method().min_barrier >= 0.0 and smallest >= D_SAFE
    assert not [line for line in console if line.startswith("SAFEWING")]


@pytest.mark.slow
@needs_bluesky
def test_default_protected_zone_gives_a_console_line_not_an_exception(bluesky, tmp_path, console):
    # No ZONER: BlueSky's 5 NM zone, R_min 9506.8 m against a 350 m sensor.
    fly(bluesky, tmp_path, scenario_lines(head_on(), zone=False), 3.0)  # sim.step() must not raise
    notices = [line for line in console if line.startswith("SAFEWING")]
    assert len(notices) == 1 and "\n" not in notices[0]
    assert "R_min 9506.8 m" in notices[0] and "ZONER below" in notices[0] and "SAFEWINGRANGE above" in notices[0]
    assert not bluesky.traf.cr.active.any()
    assert method().unresolved > 0 and method().status_counts.sum() == 0
    # ZONER before ASAS ON is lost (ASAS ON starts a new detection with the default zone): the same line.
    console.clear()
    text = scenario_lines(head_on()).replace("00:00:00.00>PLUGINS", "00:00:00.00>ASAS ON\n00:00:00.00>PLUGINS")
    fly(bluesky, tmp_path, text, 3.0)
    assert any("R_min 9506.8 m" in line for line in console)


def test_longest_step_bounds():
    slow = sw.TurnBarrier(sw.FixedWingLimits(12.0, 18.0, math.radians(13.0), 3.0), d_safe=D_SAFE)
    paper = sw.TurnBarrier(sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9), d_safe=D_SAFE)
    # 12-18 m/s: the closing bound, h* = (36 / 0.1)^(1/3) over 36 m/s.
    assert bridge.longest_step(slow, 350.0) == pytest.approx(360.0 ** (1 / 3) / 36.0)
    # 15-25 m/s: the eps bound, where the rule meets its cap (recommended_eps stops growing).
    longest = bridge.longest_step(paper, 350.0)
    assert longest == pytest.approx(0.03694, abs=1e-5)
    rule = sw.recommended_eps(paper, longest)  # uncapped
    assert sw.recommended_eps(paper, longest, 350.0) == pytest.approx(rule)
    assert sw.recommended_eps(paper, 1.01 * longest, 350.0) < sw.recommended_eps(paper, 1.01 * longest)
    plan = bridge.plan(paper.limits, D_SAFE, 350.0, 0.02)
    assert plan.safety_filter is not None and plan.eps == pytest.approx(sw.recommended_eps(paper, 0.02, 350.0))
    assert "set DT 0.02" in bridge.plan(paper.limits, D_SAFE, 350.0, 0.05).refusal
    # The largest zone a range certifies: just below it a filter, at it the R_min line.
    zone = bridge.largest_zone(paper, 350.0)
    assert bridge.plan(paper.limits, zone, 350.0, 1e-5).refusal.count("R_min") == 1
    assert bridge.plan(paper.limits, zone - 1e-3, 350.0, 1e-7).safety_filter is not None


@pytest.mark.slow
@needs_bluesky
@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # BlueSky's own arithmetic on the NaN
def test_a_filter_error_in_a_step_is_one_console_line_not_an_exception(bluesky, tmp_path, console):
    fly(bluesky, tmp_path, scenario_lines(head_on()), 1.0)
    bluesky.traf.lat[0] = math.nan  # a broken traffic state: the filter refuses non-finite input
    for _ in range(3):
        bluesky.sim.step()  # must not raise
    notices = [line for line in console if line.startswith("SAFEWING")]
    assert len(notices) == 1 and "\n" not in notices[0] and "resolution off at t = " in notices[0]
    assert not bluesky.traf.cr.active.any() and method().unresolved == 6
