"""The replay draws the geofences: keep-in outlined, keep-out filled, names as text (issue 29)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from safewing.cli import main
from safewing.replay.html import replay_data
from safewing.runs import load_run

from .replay_support import HOSTILE_NAME


@pytest.fixture(scope="module")
def corridor_run(tmp_path_factory) -> Path:
    """The corridor for 2 s, its keep-in area named with markup (an untrusted string)."""
    folder = tmp_path_factory.mktemp("replay") / "corridor"
    name = json.dumps(HOSTILE_NAME)
    code = main(["run", "corridor", "--set", "sim.duration=2", "--set", f"geofence[0].name={name}",
                 "--out", str(folder), "--quiet", "--no-plots", "--replay"])  # fmt: skip
    assert code == 0
    return folder


def test_page_data_lists_the_regions_and_a_run_without_has_none(corridor_run):
    result = load_run(corridor_run)
    meta, _ = replay_data(result)
    area, north, south = meta["regions"]
    assert area["kind"] == "keep_in" and north["kind"] == south["kind"] == "keep_out"
    assert area["label"] == HOSTILE_NAME and (north["label"], south["label"]) == ("north", "south")
    assert area["polygon"] == [[-3000.0, -2000.0], [3000.0, -2000.0], [3000.0, 2000.0], [-3000.0, 2000.0]]
    assert (area["floor"], area["ceiling"]) == (20.0, 400.0) and north["circle"] == [0.0, 700.0, 500.0]
    x0, y0, x1, y1 = meta["bounds"]
    assert (x0, y0, x1, y1) == (-3000.0, -2000.0, 3000.0, 2000.0)  # the view takes in the area
    plain, _ = replay_data(dataclasses.replace(result, scenario=dataclasses.replace(result.scenario, geofences=())))
    assert "regions" not in plain and plain["bounds"] != meta["bounds"]


def test_regions_are_drawn_and_a_hostile_name_is_only_text(corridor_run, open_page):
    html = (corridor_run / "replay.html").read_text()
    assert HOSTILE_NAME not in html and html.count("</script>") == 3
    page = open_page(corridor_run / "replay.html")
    page.page.wait_for_timeout(200)
    assert page.dialogs == [] and page.errors == [] and page.foreign_requests() == []
    assert page.eval("document.scripts.length") == 3
    assert page.eval("safewingReplay.regionLabels") == [HOSTILE_NAME, "north", "south"]
    pixel = (
        "([x, y]) => { const v = safewingReplay.view; const map = document.getElementById('map');"
        " const box = map.getBoundingClientRect(); const dpr = map.width / box.width;"
        " const sx = (box.width / 2 + (x - v.cx) * v.scale) * dpr, sy = (box.height / 2 - (y - v.cy) * v.scale) * dpr;"
        " return Array.from(map.getContext('2d').getImageData(Math.round(sx), Math.round(sy), 1, 1).data); }"
    )
    inside = page.eval(pixel, [0.0, 700.0])  # in the north zone: filled red over the dark map
    gap = page.eval(pixel, [0.0, 0.0])  # in the gap, nothing drawn there at the start
    assert inside[0] > inside[2] + 20 and inside[0] > gap[0] + 20
    assert gap[:3] == [15, 20, 26]  # the map's background #0f141a


def test_the_animation_draws_the_regions(corridor_run, tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from safewing.replay import animate

    drawn = []
    original = animate.plot_regions

    def spy(ax, regions):
        original(ax, regions)
        drawn.append((ax, list(regions)))

    monkeypatch.setattr(animate, "plot_regions", spy)
    frames = animate.write_animation(load_run(corridor_run), tmp_path / "corridor.gif", max_frames=3)
    assert frames == 3 and (tmp_path / "corridor.gif").stat().st_size > 0
    ((ax, regions),) = drawn
    assert isinstance(ax.figure, Figure) and [r.name for r in regions] == [HOSTILE_NAME, "north", "south"]
    assert len(ax.patches) == 3 and ax.get_ylim()[1] >= 2000.0
