"""Peers on traffic flows: spawns and removals in the comparison harness (MVP, ORCA) and campaigns.

Oracle: an aircraft that is not yet in the airspace must not exist for anyone. A later spawn
placed head-on in A's path must leave A's track, until the spawn, exactly what A flies alone;
an aircraft removed at its goal must be gone from BlueSky (MVP would keep resolving against it).
"""

from __future__ import annotations

import numpy as np
import pytest

import safewing as sw
from safewing.adapters.bluesky_bridge import bluesky_available
from safewing.campaign import driver
from safewing.campaign.jobs import Job, run_job
from safewing.campaign.spec import spec_from_dict
from safewing.cli import main
from safewing.dynamics import step
from safewing.errors import ParameterError, ScenarioError
from safewing.methods import get_method
from safewing.methods.base import fly
from safewing.methods.orca import orca_available
from safewing.scenarios import scenario_from_dict, to_toml

pytestmark = pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")

SPAWN_AT = 8.0


def encounter(with_b: bool = True, with_c: bool = True) -> sw.Scenario:
    """A flies +x; B spawns at 8 s 400 m ahead of A's start, head-on; C starts 60 m short of
    its goal, far away, and is removed at once."""
    aircraft = [{"position": [0.0, 0.0, 0.0], "heading_deg": 0.0, "goal": [3000.0, 0.0, 0.0]}]
    if with_b:
        aircraft.append({"position": [400.0, 0.0, 0.0], "heading_deg": 180.0, "goal": [-3000.0, 0.0, 0.0],
                         "spawn_time": SPAWN_AT})  # fmt: skip
    if with_c:
        aircraft.append({"position": [0.0, 5000.0, 0.0], "heading_deg": 0.0, "goal": [60.0, 5000.0, 0.0]})
    return scenario_from_dict(
        {
            "name": "late-head-on",
            "sensing": {"range": 350.0},
            "nominal": {"kind": "heading", "speed": 20.0, "layer_spacing": 0.0},
            "mission": {"on_arrival": "remove"},
            "sim": {"dt": 0.02, "duration": 20.0},
            "aircraft": aircraft,
        }
    )


def straight(scenario: sw.Scenario):
    """A stepper that flies the clipped nominal (no avoidance), recording the masks it gets."""
    limits, dt = scenario.vehicle, scenario.sim.dt
    masks: list[np.ndarray | None] = []

    def stepper(t, states, u_hat, active):
        masks.append(None if active is None else active.copy())
        u = limits.clip(u_hat)
        return step(states, u, dt), u

    return stepper, masks


def test_fly_holds_spawns_and_removes_as_simulate_does():
    scenario = encounter()
    stepper, masks = straight(scenario)
    result = fly(scenario, stepper)
    dt = scenario.sim.dt
    spawn_step = round(SPAWN_AT / dt)
    # B is outside the airspace, held at its entry state, until its spawn; C leaves at its goal.
    assert all(mask is not None and not mask[1] for mask in masks[:spawn_step])
    assert all(mask is not None and mask[1] for mask in masks[spawn_step:])
    np.testing.assert_array_equal(result.states[:spawn_step, 1], np.tile(scenario.initial_states()[1], (spawn_step, 1)))
    liveness = result.stats
    assert liveness["spawned_at_s"][1] == pytest.approx(SPAWN_AT)
    removed = np.flatnonzero([mask is not None and not mask[2] for mask in masks])
    assert removed.size and liveness["arrived_at_s"][2] == pytest.approx(removed[0] * dt)
    # The unfiltered simulate flies the same missions step for step.
    alone = sw.simulate(scenario, safety_filter=sw.Unfiltered(scenario.vehicle))
    np.testing.assert_allclose(result.states, alone.states, atol=1e-9)


def test_a_spawn_is_held_while_closer_than_d_safe():
    # B asks to enter at 0.1 s where A is passing; it waits until A is D_s away.
    scenario = encounter(with_c=False)
    spec = scenario_from_dict(
        {**_data(scenario), "aircraft": [
            {"position": [0.0, 0.0, 0.0], "heading_deg": 0.0, "goal": [3000.0, 0.0, 0.0]},
            {"position": [0.0, 0.0, 0.0], "heading_deg": 90.0, "goal": [0.0, 3000.0, 0.0], "spawn_time": 0.1},
        ]}
    )  # fmt: skip
    stepper, _ = straight(spec)
    result = fly(spec, stepper)
    spawned = result.stats["spawned_at_s"][1]
    d_safe, dt = spec.barrier.d_safe, spec.sim.dt
    # A flies +x at 20 m/s from the origin: the first step at which it is at least D_s away.
    first = np.flatnonzero(np.linalg.norm(result.states[:, 0, :2], axis=1) >= d_safe)[0] * dt
    assert spawned == pytest.approx(max(first, 0.1))
    assert spawned > 0.1


def _data(scenario: sw.Scenario) -> dict:
    import tomllib

    return tomllib.loads(to_toml(scenario))


def _track_before_spawn(method: str):
    alone = get_method(method).run(encounter(with_b=False)).result
    both = get_method(method).run(encounter()).result  # last: BlueSky's traffic is this run's
    recorded = np.flatnonzero(both.times < SPAWN_AT - 1e-9)
    return both, alone, recorded


@pytest.mark.skipif(orca_available() is not None, reason="pyrvo is not installed")
@pytest.mark.parametrize("method", ["orca", "orca-native"])
def test_orca_does_not_see_an_aircraft_before_its_spawn(method):
    both, alone, before = _track_before_spawn(method)
    np.testing.assert_allclose(both.states[before, 0], alone.states[before, 0], atol=1e-6)
    assert_avoided_once_spawned(both)


def assert_avoided_once_spawned(result):
    """B flew once spawned, and the head-on pair (on one line: straight flight collides) passed
    with someone leaving the line."""
    assert result.states[-1, 1, 0] < 400.0 - 100.0
    assert np.abs(result.states[:, :2, 1]).max() > 1.0
    assert result.stats["pairs_below_d_safe"] == 0


@pytest.mark.skipif(bluesky_available() is not None, reason="bluesky-simulator is not installed")
def test_mvp_creates_at_spawn_and_deletes_at_removal():
    import bluesky as bs

    both, alone, before = _track_before_spawn("mvp")
    np.testing.assert_allclose(both.states[before, 0], alone.states[before, 0], atol=1e-6)
    # C was deleted from BlueSky at its goal; A and B are the traffic at the end.
    assert bs.traf.ntraf == 2 and sorted(bs.traf.id) == ["SW0000", "SW0001"]
    assert both.stats["arrived_at_s"][2] < 5.0
    assert_avoided_once_spawned(both)


# --------------------------------------------------------------------------- campaigns

SPEC = {
    "name": "peers",
    "seed": 5,
    "draws": 1,
    "baseline": False,
    "batch": 2,
    "base": {"sim": {"duration": 30.0, "dt": 0.05}, "sensing": {"range": 350.0}},
    "variants": [{"name": "safewing"}, {"name": "orca", "method": "orca-native"}],
    "classes": [{"name": "pairs", "generator": "pair", "time_to_cpa": 15.0}],
}


def test_a_variant_method_is_validated_in_one_line():
    for bad in ("bluesky", 3, "safewing-defaults", ["mvp"]):
        spec = {**SPEC, "variants": [{"name": "x", "method": bad}]}
        with pytest.raises(ScenarioError, match=r"^variants\.x\.method: expected one of 'scenario', 'safewing', "):
            spec_from_dict(spec)
    with pytest.raises(ParameterError, match="^method: expected one of"):
        Job(encounter(), method="rvo")


def test_scenario_job_keys_are_unchanged_and_a_method_makes_another_job():
    scenario = encounter()
    assert Job(scenario).key == Job(scenario, method="scenario").key
    assert Job(scenario, method="safewing").key != Job(scenario).key  # the product defaults forced
    assert Job(scenario, method="mvp").key != Job(scenario).key
    assert Job(scenario, method="mvp").key != Job(scenario, method="orca").key
    # A spec without methods has the digest and job keys it had (no pseudo-key added).
    plain = spec_from_dict({**SPEC, "variants": [{"name": "safewing"}]})
    assert plain.points() == [(("variant", "safewing"),)]
    explicit = spec_from_dict({**SPEC, "variants": [{"name": "safewing", "method": "scenario"}]})
    assert explicit.points() == plain.points() and explicit.digest == plain.digest


@pytest.mark.skipif(orca_available() is not None, reason="pyrvo is not installed")
def test_a_campaign_flies_the_peer_of_its_variant(tmp_path):
    spec = spec_from_dict(SPEC)
    jobs = driver.expand(spec)
    assert [item.job.method for item in jobs] == ["scenario", "orca-native"]
    outcome = driver.run_campaign(spec, tmp_path / "run", executor="serial")
    assert outcome.failed == 0
    import sqlite3

    with sqlite3.connect(tmp_path / "run" / "campaign.sqlite") as db:
        rows = dict(db.execute("select point_label, min_separation_m from jobs"))
    peer = get_method("orca-native").run(jobs[1].job.scenario).summary
    assert rows["orca"] == pytest.approx(peer["min_separation_m"], abs=1e-12)
    assert rows["safewing"] == pytest.approx(run_job(jobs[0].job)["min_separation_m"], abs=1e-12)
    assert rows["orca"] != rows["safewing"]
    # A re-run flies the job's method again, into an ordinary run folder.
    summary, item = driver.rerun(tmp_path / "run", jobs[1].key[:12], tmp_path / "again", figures=False)
    assert item.job.method == "orca-native"
    assert summary["min_separation_m"] == pytest.approx(rows["orca"], abs=1e-12)


def test_a_campaign_refuses_a_method_that_cannot_fly_here(tmp_path, monkeypatch, capsys):
    from safewing.methods import orca

    monkeypatch.setattr(orca, "orca_available", lambda: "pyrvo is not installed (test)")
    spec_path = tmp_path / "peers.toml"
    spec_path.write_text(
        'name = "peers"\ndraws = 1\nbaseline = false\n[base]\nsim.duration = 30.0\n'
        '[[variants]]\nname = "orca"\nmethod = "orca"\n'
        '[[classes]]\nname = "pairs"\ngenerator = "pair"\n'
    )
    code = main(["campaign", "run", str(spec_path), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err == ["safewing: error: variants.orca.method: 'orca' cannot fly here: pyrvo is not installed (test)"]
    assert not (tmp_path / "run" / "campaign.sqlite").exists()
