"""compare with geofences: ORCA is given the regions as RVO2 obstacles, MVP is not (said in a line)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

import safewing as sw
from safewing.cli import main
from safewing.compare import COLUMNS
from safewing.compare.harness import GEOFENCE_COLUMNS, geofence_support
from safewing.methods.orca import CIRCLE_SIDES, orca_available, rvo_obstacles

pytestmark = pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")
needs_orca = pytest.mark.skipif(orca_available() is not None, reason=str(orca_available()))


def _signed_area(vertices) -> float:
    v = np.asarray(vertices)
    return 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))


def test_obstacles_keep_out_counter_clockwise_keep_in_clockwise():
    area, *zones = rvo_obstacles(sw.load_scenario("corridor"))
    assert len(area) == 4 and _signed_area(area) < 0  # the keep-in polygon, clockwise
    assert len(zones) == 2 and all(len(o) == CIRCLE_SIDES and _signed_area(o) > 0 for o in zones)
    (area,) = rvo_obstacles(sw.load_scenario("circle-keep-in"))
    assert len(area) == CIRCLE_SIDES and _signed_area(area) < 0  # a boundary: agents inside
    assert np.allclose(np.hypot(*np.array(area).T), 885.0)  # inside the keep-in circle
    box = sw.load_scenario("fenced-box")
    obstacles = rvo_obstacles(box)
    assert len(obstacles) == len(box.geofences)
    for item, vertices in zip(box.geofences, obstacles, strict=True):
        region = item.region
        if region.shape == "circle" and item.kind == "keep_out":  # the polygon around the disc
            reach = np.hypot(*(np.array(vertices) - region.center).T)
            assert np.all(reach > region.radius)
            assert np.all(region.clearance(np.column_stack([vertices, np.zeros(len(vertices))])) > 0.0)
    assert rvo_obstacles(sw.load_scenario("circle-20")) == []  # no geofences: no obstacles


@needs_orca
def test_an_orca_agent_stays_out_of_a_block_and_inside_the_area():
    import pyrvo

    from safewing.methods.orca import OrcaSettings, _new_simulator

    for name, start, wanted, limit in (
        ("corridor", (0.0, 0.0), (0.0, 25.0), lambda p: np.hypot(p[0], p[1] - 700.0) > 500.0),
        ("circle-keep-in", (0.0, 0.0), (25.0, 0.0), lambda p: np.hypot(*p) < 885.0),
    ):
        scenario = sw.load_scenario(name)
        simulator = _new_simulator(pyrvo, 0.1, np.array([start]), np.zeros((1, 2)), OrcaSettings(), scenario, 25.0)
        simulator.set_agent_pref_velocity(0, wanted)
        for _ in range(600):  # 60 s at 25 m/s straight at the region
            simulator.do_step()
            assert limit(simulator.get_agent_position(0).to_tuple()), name


def test_support_lines():
    assert "no geofences" in geofence_support("mvp") and "MVP" in geofence_support("mvp")
    assert "RVO2" in geofence_support("orca") and "QP" in geofence_support("safewing")


@needs_orca
def test_compare_adds_the_geofence_columns_and_says_who_was_given_them(tmp_path):
    out = tmp_path / "out"
    args = ["compare", "corridor", "--methods", "safewing,orca,unfiltered", "--out", str(out), "--quiet"]
    code = main([*args, "--set", "sim.duration=3", "--set", "sim.dt=0.02"])
    assert code in (0, 1)
    with open(out / "comparison.csv", newline="") as handle:
        reader = csv.DictReader(handle)
        rows = {row["method"]: row for row in reader}
        header = reader.fieldnames
    assert header[: len(COLUMNS) + 2] == [*COLUMNS, *GEOFENCE_COLUMNS]
    assert all(rows[m]["geofence_violations"] == "0" for m in rows)
    text = (out / "comparison.md").read_text()
    assert "## Geofences" in text and "- `orca`: keep-out zones and the keep-in area as RVO2" in text
