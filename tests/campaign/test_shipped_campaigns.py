"""The campaign files shipped in campaigns/ validate and expand to the jobs their comments promise."""

from __future__ import annotations

from pathlib import Path

import pytest

from safewing.campaign.driver import expand
from safewing.campaign.spec import load_spec

CAMPAIGNS = Path(__file__).resolve().parents[2] / "campaigns"


@pytest.mark.parametrize("name", sorted(p.name for p in CAMPAIGNS.glob("*.toml")))
def test_shipped_campaign_validates(name):
    spec = load_spec(CAMPAIGNS / name)
    assert spec.job_count >= 1


def test_liveness_and_capacity_flows_classes():
    liveness = load_spec(CAMPAIGNS / "liveness.toml")
    assert [c.name for c in liveness.classes][:5] == ["crossing", "opposing", "box-40", "box-100", "circle-200"]
    assert liveness.job_count == 9 * 4 * 20  # classes x (point, heading) x (layers, level) x draws
    assert liveness.labels() == ["layers", "level", "heading", "heading-level"]
    # Issue 31: both nominals, on layers and in level flight, with the arc approach; boxes of 40-120.
    held_out = load_spec(CAMPAIGNS / "liveness-heading.toml")
    assert held_out.labels() == ["point-layers", "point-level", "heading-layers", "heading-level"]
    frames = [held_out.frame(point) for point in held_out.points()]
    assert [(f.nominal.kind, f.nominal.layer_spacing) for f in frames] == [
        ("point", 15.0), ("point", 0.0), ("heading", 15.0), ("heading", 0.0)
    ]  # fmt: skip
    assert all(f.nominal.approach == "arc" and f.mission.on_arrival == "remove" for f in frames)
    boxes = sorted(c.law("count").values[0] for c in held_out.classes if c.generator == "box")
    assert boxes == [40, 60, 80, 100, 120]
    assert {"crossing", "opposing"} <= {c.name for c in held_out.classes}
    capacity = load_spec(CAMPAIGNS / "capacity.toml")
    rates = [c.law("rate_per_hour").values[0] for c in capacity.classes]
    assert rates == sorted(rates) and len(rates) >= 4
    for item in expand(capacity)[:: capacity.draws]:
        scenario = item.job.scenario
        assert scenario.mission.on_arrival == "remove"
        # stop_s = "due": no entry after the last time whose deadline falls within the run.
        assert max(c.spawn_time for c in scenario.aircraft) < item.parameters["stop_time_s"] < scenario.sim.duration
