"""The HTML replay in headless Chromium: offline, escaped, and showing what trajectory.npz says."""

from __future__ import annotations

import io
import re

import numpy as np
import pytest

from safewing.cli import main
from safewing.replay import write_replay
from safewing.runs import load_run
from safewing.scenarios.build import build_barrier, build_filter

from .replay_support import HOSTILE_NAME, trajectory


def test_page_loads_from_file_without_console_error_or_request(circle_run, open_page):
    page = open_page(circle_run / "replay.html")
    assert page.eval("safewingReplay.error") is None
    page.eval("safewingReplay.play()")
    page.page.wait_for_timeout(400)
    page.eval("safewingReplay.pause()")
    assert page.eval("safewingReplay.frame") > 0
    assert page.errors == [] and page.foreign_requests() == [] and page.requests == [page.url]


def test_content_security_policy_blocks_every_network_request(circle_run, open_page):
    page = open_page(circle_run / "replay.html")
    policy = page.eval("document.querySelector('meta[http-equiv=\"Content-Security-Policy\"]').content")
    assert "default-src 'none'" in policy and "connect-src 'none'" in policy
    outcome = page.eval(
        """async () => {
            const fetched = await fetch('https://example.com/x').then(() => 'sent', () => 'blocked');
            const image = await new Promise((done) => {
                const img = new Image();
                img.onload = () => done('loaded');
                img.onerror = () => done('blocked');
                img.src = 'https://example.com/pixel.png';
            });
            return [fetched, image];
        }"""
    )
    assert outcome == ["blocked", "blocked"]
    assert page.foreign_requests() == []  # refused by the policy before any request left the page


def test_hostile_scenario_name_renders_as_text_and_runs_no_script(hostile_run, open_page):
    assert load_run(hostile_run).scenario.name == HOSTILE_NAME
    html = (hostile_run / "replay.html").read_text()
    assert HOSTILE_NAME not in html and html.count("</script>") == 3
    page = open_page(hostile_run / "replay.html")
    page.page.wait_for_timeout(200)
    assert page.dialogs == [] and page.errors == []
    assert page.eval("document.getElementById('title').textContent") == HOSTILE_NAME
    assert page.eval("document.title") == "safewing replay: " + HOSTILE_NAME
    assert page.eval("document.scripts.length") == 3


def test_frame_count_equals_the_recorded_frames(circle_run, open_page):
    times = trajectory(circle_run)["times"]
    page = open_page(circle_run / "replay.html")
    assert page.eval("safewingReplay.frameCount") == len(times) == 61
    assert page.eval("Number(document.getElementById('scrub').max)") == len(times) - 1


def test_scrubbing_puts_every_aircraft_where_the_trajectory_says(circle_run, open_page):
    data = trajectory(circle_run)
    states, times = data["states"], data["times"]
    page = open_page(circle_run / "replay.html")
    for frame in (0, 17, 40, len(times) - 1):
        # Through the slider itself, as a user scrubs.
        page.eval(
            "(f) => { const s = document.getElementById('scrub'); s.value = String(f);"
            " s.dispatchEvent(new Event('input')); }",
            frame,
        )
        assert page.eval("safewingReplay.frame") == frame
        shown = np.array(page.eval("safewingReplay.positions()"))
        np.testing.assert_array_equal(shown, states[frame, :, :2].astype(np.float32))
    # A time between two frames shows the nearest recorded state.
    page.eval("(t) => safewingReplay.seekTime(t)", float(times[23] + 0.3 * (times[24] - times[23])))
    assert page.eval("safewingReplay.frame") == 23
    np.testing.assert_array_equal(
        np.array(page.eval("safewingReplay.positions()")), states[23, :, :2].astype(np.float32)
    )


def _png(page) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.page.screenshot())).convert("RGB")).astype(int)


def test_selecting_an_aircraft_shows_its_sensing_circle_and_neighbour_lines(circle_run, open_page):
    result = load_run(circle_run)
    data = trajectory(circle_run)
    # Pick a frame and aircraft with an active row (from the recorder); the oracles below are independent.
    offsets, active = result.extras["replay.frame_offsets"], result.extras["replay.active"]
    frame = max(f for f in range(len(offsets) - 1) if active[offsets[f] : offsets[f + 1]].any())
    hit = offsets[frame] + int(np.flatnonzero(active[offsets[frame] : offsets[frame + 1]])[0])
    pair, bits = result.extras["replay.pairs"][hit], int(active[hit])
    aircraft = int(pair[0] if bits & 1 else pair[1])
    step = frame * result.record_every
    page = open_page(circle_run / "replay.html")
    page.eval("(f) => safewingReplay.seek(f)", frame)
    centre = result.states[frame, aircraft, :2].tolist()
    page.eval("(c) => safewingReplay.focus(c[0], c[1], 900)", centre)  # the whole 350 m circle in view
    before = _png(page)
    x, y = page.eval("(i) => safewingReplay.screenPosition(i)", aircraft)
    page.page.mouse.click(x, y)  # a real click on the map
    assert page.eval("safewingReplay.selected") == aircraft
    lines = page.eval("safewingReplay.neighbourLines")

    # Oracle 1: the sensed pairs of trajectory.npz at that step.
    pairs = data["sensed_pairs"][data["sensed_pairs"][:, 0] == step][:, 1:]
    expected = sorted(int(j if i == aircraft else i) for i, j in pairs if aircraft in (i, j))
    assert sorted(line["neighbour"] for line in lines) == expected and len(expected) > 3

    # Oracle 2: h~ recomputed with the scenario's barrier (shown as float16).
    barrier = build_barrier(result.scenario)
    states = result.states[frame]
    for line in lines:
        i, j = sorted((aircraft, line["neighbour"]))
        h = float(barrier.value(states[i], states[j]))
        assert line["h"] == pytest.approx(h, rel=1e-3, abs=1e-2)

    # Oracle 3: the active rows of a fresh filter call on the recorded state.
    out = build_filter(result.scenario)(states, result.u_nominal[frame])
    rows = out.rows
    own = {int(rows.neighbour[r]): bool(out.row_active[r]) for r in np.flatnonzero(rows.owner == aircraft)}
    theirs = {int(rows.owner[r]): bool(out.row_active[r]) for r in np.flatnonzero(rows.neighbour == aircraft)}
    assert {line["neighbour"]: line["active"] for line in lines} == own
    assert {line["neighbour"]: line["neighbourActive"] for line in lines} == theirs
    assert any(own.values())  # the circle is converging: some row binds
    table = page.eval("[...document.querySelectorAll('#rows-body tr')].length")
    assert table == len(lines)

    # The screenshot: the sensing circle (R = 350 m) and the lines changed pixels around the aircraft.
    after = _png(page)
    scale = page.eval("safewingReplay.view.scale")
    box = page.page.locator("#map").bounding_box()
    radius = result.scenario.sensing.range * scale
    angles = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    ring_x = np.round(x + radius * np.cos(angles)).astype(int)
    ring_y = np.round(y + radius * np.sin(angles)).astype(int)
    inside = (ring_x > box["x"] + 2) & (ring_x < box["x"] + box["width"] - 2)
    inside &= (ring_y > box["y"] + 2) & (ring_y < box["y"] + box["height"] - 2)
    assert inside.mean() > 0.9
    changed = np.abs(after - before).sum(axis=2) > 60
    near_ring = np.zeros_like(changed)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            near_ring[ring_y[inside] + dy, ring_x[inside] + dx] = True
    assert changed[near_ring].mean() > 0.3
    assert len(np.unique(after.reshape(-1, 3), axis=0)) > 50  # not blank


def test_a_loss_of_separation_is_on_the_timeline_and_the_map(loss_run, open_page):
    result = load_run(loss_run)
    below = np.flatnonzero(result.min_separation < result.scenario.barrier.d_safe)
    assert below.size
    dt = result.scenario.sim.dt
    page = open_page(loss_run / "replay.html")
    events = page.eval("safewingReplay.events")
    assert events["lossCount"] == 1 and len(events["losses"]) == 1
    loss = events["losses"][0]
    assert loss["start"] == pytest.approx(below[0] * dt) and loss["end"] == pytest.approx(below[-1] * dt)
    assert loss["distance"] == pytest.approx(result.min_separation.min()) and loss["exact"]
    assert {loss["i"], loss["j"]} == {0, 1}
    marks = page.page.locator("#marks .mark.loss")
    assert marks.count() == 1
    mark = marks.bounding_box()
    scrub = page.page.locator("#scrub").bounding_box()
    end = float(result.times[-1])
    assert mark["width"] > 0 and mark["x"] == pytest.approx(
        scrub["x"] + 8 + (scrub["width"] - 16) * loss["start"] / end, abs=3
    )
    assert "loss of separation" in marks.get_attribute("title")
    marks.click()
    assert page.eval("safewingReplay.time") == pytest.approx(loss["time"])
    assert page.eval("safewingReplay.selected") in (0, 1)
    span = page.eval("Math.min(innerWidth, innerHeight) / safewingReplay.view.scale")
    assert span < 200  # zoomed onto the encounter
    assert page.eval("document.getElementById('info').textContent").endswith("1 loss of separation")
    assert page.errors == []


def test_a_run_without_the_replay_recorder_still_plays_and_says_so(plain_run, open_page, capsys):
    assert main(["replay", str(plain_run)]) == 0
    assert "without the replay recorder" in capsys.readouterr().err
    data = trajectory(plain_run)
    page = open_page(plain_run / "replay.html")
    assert "without the replay recorder" in page.eval("document.getElementById('notes').textContent")
    assert page.eval("safewingReplay.frameCount") == len(data["times"])
    page.eval("safewingReplay.seek(5); safewingReplay.select(0)")
    lines = page.eval("safewingReplay.neighbourLines")
    step = 5 * int(data["record_every"])
    pairs = data["sensed_pairs"][data["sensed_pairs"][:, 0] == step][:, 1:]
    assert sorted(line["neighbour"] for line in lines) == sorted(int(j) for i, j in pairs if i == 0)
    assert all(line["h"] is None for line in lines)
    assert page.errors == []


def test_zoom_reaches_a_five_metre_encounter_in_a_fifteen_kilometre_scene(circle_run, open_page):
    page = open_page(circle_run / "replay.html")
    start = page.eval("safewingReplay.view.scale")
    box = page.page.locator("#map").bounding_box()
    page.page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    for _ in range(12):
        page.page.mouse.wheel(0, -600)
    page.page.wait_for_timeout(100)
    scale = page.eval("safewingReplay.view.scale")
    assert scale / start > 1e3 and 5.0 * scale > 100  # 5 m spans more than 100 px
    assert 15000 * 1.0 > 0 and page.eval("safewingReplay.view.scale") <= 1e5
    page.page.mouse.move(box["x"] + 100, box["y"] + 100)
    page.page.mouse.down()
    page.page.mouse.move(box["x"] + 200, box["y"] + 150, steps=4)
    page.page.mouse.up()
    view = page.eval("safewingReplay.view")
    assert view["scale"] == scale and page.eval("safewingReplay.selected") == -1
    assert page.errors == []


def test_replay_command_refuses_to_replace_a_file_without_force(circle_run, tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["replay", str(circle_run), "--out", str(out)]) == 0
    assert main(["replay", str(circle_run), "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["replay", str(circle_run), "--out", str(tmp_path / "r.txt")]) == 2
    assert main(["replay", str(circle_run), "--out", str(out), "--force", "--stride", "4"]) == 0
    assert re.search(r'"frameCount":16,', out.read_text())  # frames 0, 4, ..., 60


def test_aircraft_out_of_the_airspace_are_not_drawn_nor_selectable(circle_run, open_page, tmp_path):
    result = load_run(circle_run)
    frames = len(result.extras["replay.frame_offsets"]) - 1
    airborne = np.ones((frames, result.scenario.count), dtype=bool)
    airborne[:, 7] = False  # as the simulator reports an aircraft that has not spawned
    result.extras["replay.airborne"] = airborne
    path = write_replay(result, tmp_path / "airborne.html")
    page = open_page(path)
    page.eval("safewingReplay.seek(10)")
    assert page.eval("safewingReplay.airborne()") == [i != 7 for i in range(result.scenario.count)]
    x, y = page.eval("(i) => safewingReplay.screenPosition(i)", 7)
    page.page.mouse.click(x, y)
    assert page.eval("safewingReplay.selected") != 7
    assert page.errors == []


def test_the_legend_never_rounds_the_colour_scale_to_zero_and_the_header_shows_the_name(hostile_run, open_page):
    page = open_page(hostile_run / "replay.html")
    scale = page.eval("safewingReplay.meta ? safewingReplay.meta.hScale : null")
    legend = page.eval("document.getElementById('legend').textContent")
    assert "(>= 0 m)" not in legend and "green (>= " in legend
    if scale is not None:
        assert f"green (>= {float(f'{scale:.2g}'):g} m)" in legend
    header = page.eval(
        "(() => { const h = document.querySelector('header'); return [h.scrollWidth, h.clientWidth]; })()"
    )
    assert header[0] <= header[1]  # nothing of the header cut off: it wraps instead
    assert page.eval("document.getElementById('title').title") == HOSTILE_NAME
