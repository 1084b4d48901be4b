"""Campaign twins: a variant with ``vehicle.model = "jsbsim"`` flies the same draws on JSBSim, and
the report pairs them draw by draw (safewing.campaign.report.twin_points, twin_statistics)."""

from __future__ import annotations

import csv
import dataclasses
import tomllib
from pathlib import Path

import pytest

from safewing.campaign.driver import expand, run_campaign
from safewing.campaign.ledger import LEDGER_NAME, read_rows
from safewing.campaign.report import TWIN_COLUMNS, twin_points, write_report
from safewing.campaign.spec import load_spec, spec_from_dict
from safewing.errors import ScenarioError

CAMPAIGNS = Path(__file__).resolve().parents[2] / "campaigns"

TINY = """
name = "tiny-twins"
seed = 3
draws = 2
baseline = false
batch = 1

[base]
sim = { duration = 16.0, dt = 0.05 }
sensing.range = 350.0

[[variants]]
name = "kinematic"

[[variants]]
name = "jsbsim"
vehicle = { model = "jsbsim", jsbsim = { rate_hz = 100.0 } }

[[classes]]
name = "pairs"
generator = "pair"
crossing_angle_deg = { uniform = [120.0, 180.0] }
miss_distance = { uniform = [-10.0, 10.0] }
time_to_cpa = 10.0
out_of_range = false

[[classes]]
name = "circles"
generator = "circle"
count = 4
radius = 150.0
heading_jitter_deg = { uniform = [0.0, 3.0] }
"""


def test_the_shipped_twin_campaign_flies_the_same_draws_on_both_plants():
    spec = load_spec(CAMPAIGNS / "jsbsim-twins.toml")
    assert [c.name for c in spec.classes] == ["pairs", "circles"] and spec.labels() == ["kinematic", "jsbsim"]
    assert twin_points(spec) == [(0, 1)]
    jobs = expand(spec)
    assert len(jobs) == 2 * 2 * spec.draws
    by = {(item.encounter_class, item.point, item.draw): item.job.scenario for item in jobs}
    for (name, point, draw), kinematic in by.items():
        if point:
            continue
        jsbsim = by[name, 1, draw]
        assert kinematic.sensing.range == jsbsim.sensing.range == 350.0
        # the same geometry and seed; only the plant differs
        assert kinematic.aircraft == jsbsim.aircraft and kinematic.sim == jsbsim.sim
        assert (kinematic.plant.model, jsbsim.plant.model) == ("kinematic", "jsbsim")
        # each plant flies its own product default of the class-K function (docs/real-aircraft.md):
        # the paper's cubic without a lag, linear 0.5 / 0.7 s on the JSBSim plant
        assert (kinematic.alpha.kind, jsbsim.alpha.kind) == ("cubic", "linear")
        assert dataclasses.replace(jsbsim, plant=kinematic.plant, alpha=kinematic.alpha) == kinematic


def test_twin_points_pair_only_points_that_differ_in_the_plant():
    data = tomllib.loads(TINY)
    assert twin_points(spec_from_dict(data)) == [(0, 1)]
    data["grid"] = {"sensing.range": [340.0, 350.0]}
    assert twin_points(spec_from_dict(data)) == [(0, 2), (1, 3)]  # same range, other plant
    del data["variants"][1]
    assert twin_points(spec_from_dict(data)) == []


def test_a_jsbsim_table_key_in_a_variant_is_checked_with_its_name():
    data = tomllib.loads(TINY)
    data["variants"][1]["vehicle"]["jsbsim"] = {"rate_hz": -1.0}
    with pytest.raises(ScenarioError, match=r"variants\.jsbsim\.vehicle\.jsbsim\.rate_hz"):
        spec_from_dict(data)
    data["variants"][1]["vehicle"]["jsbsim"] = {"no_such_key": 1.0}
    with pytest.raises(ScenarioError, match="no_such_key"):
        spec_from_dict(data)


@pytest.mark.slow  # 20-40 s of JSBSim
def test_a_tiny_twin_campaign_and_its_paired_report(tmp_path):
    pytest.importorskip("jsbsim", reason="the JSBSim plant needs the extra safewing[jsbsim]")
    spec = spec_from_dict(tomllib.loads(TINY))
    folder = tmp_path / "twins"
    outcome = run_campaign(spec, folder, executor="serial")
    assert outcome.failed == 0
    _, rows = read_rows(folder / LEDGER_NAME)
    assert {(r["point_label"], r["metrics"]["plant"]) for r in rows} == {
        ("kinematic", "kinematic"),
        ("jsbsim", "jsbsim"),
    }
    assert {r["metrics"]["plant_rate_hz"] for r in rows if r["point_label"] == "jsbsim"} == {100.0}
    text = write_report(folder).read_text()
    assert "## Kinematic and JSBSim twins" in text
    with open(folder / "twins.csv", newline="", encoding="utf-8") as handle:
        lines = list(csv.DictReader(handle))
    assert tuple(lines[0]) == TWIN_COLUMNS and len(lines) == 2 * 2
    ledger = {(r["class"], r["point_label"], r["draw"]): r for r in rows}
    for line in lines:
        kinematic = ledger[line["class"], "kinematic", int(line["draw"])]
        jsbsim = ledger[line["class"], "jsbsim", int(line["draw"])]
        assert float(line["min_separation_kinematic_m"]) == kinematic["min_separation_m"]
        assert float(line["min_separation_jsbsim_m"]) == jsbsim["min_separation_m"]
        assert int(line["infeasible_steps_jsbsim"]) == jsbsim["infeasible_steps"]
        assert int(line["arrivals_kinematic"]) == kinematic["metrics"]["arrivals"]
        assert kinematic["seed"] == jsbsim["seed"] and kinematic["parameters"] == jsbsim["parameters"]
    for name in ("pairs", "circles"):
        mine = [r for r in rows if r["class"] == name]
        kin = sorted(r["min_separation_m"] for r in mine if r["point_label"] == "kinematic")
        jsb = sorted(r["min_separation_m"] for r in mine if r["point_label"] == "jsbsim")
        los = (sum(s < 5.0 for s in kin), sum(s < 5.0 for s in jsb))
        assert f"| {name} | kinematic / jsbsim | 2 | {los[0]} / {los[1]} | {kin[0]:.4g} / " in text
        assert f"{jsb[0]:.4g} / " in text
