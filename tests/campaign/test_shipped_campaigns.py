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
    assert liveness.job_count == 9 * 2 * 20
    capacity = load_spec(CAMPAIGNS / "capacity.toml")
    rates = [c.law("rate_per_hour").values[0] for c in capacity.classes]
    assert rates == sorted(rates) and len(rates) >= 4
    for item in expand(capacity)[:: capacity.draws]:
        scenario = item.job.scenario
        assert scenario.mission.on_arrival == "remove"
        # stop_s = "due": no entry after the last time whose deadline falls within the run.
        assert max(c.spawn_time for c in scenario.aircraft) < item.parameters["stop_time_s"] < scenario.sim.duration
