"""The ``flows`` campaign generator: stream geometry, entry times, seeds, bad keys, a campaign."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from safewing.campaign import Job
from safewing.campaign.driver import expand, run_campaign
from safewing.campaign.encounters import GENERATORS, draw_rng, encounter
from safewing.campaign.ledger import LEDGER_NAME, read_rows
from safewing.campaign.report import write_report
from safewing.campaign.spec import spec_from_dict
from safewing.errors import ScenarioError


def _spec(draws: int = 3, duration: float = 400.0, grid: str = "", **parameters) -> str:
    lines = [f"{k} = {v}" for k, v in parameters.items()]
    return (
        f'name = "streams"\nseed = 5\ndraws = {draws}\nbaseline = false\n'
        f'[base]\nsim.duration = {duration}\nsensing.range = 350.0\nmission.on_arrival = "remove"\n{grid}'
        '[[classes]]\nname = "f"\ngenerator = "flows"\n' + "\n".join(lines) + "\n"
    )


def _load(text: str):
    return spec_from_dict(tomllib.loads(text))


def _streams(scenario) -> dict[tuple, list]:
    """Aircraft grouped by (rounded start, rounded goal): one group per point-to-point stream."""
    groups: dict[tuple, list] = {}
    for craft in scenario.aircraft:
        key = (tuple(np.round(craft.position, 6)), tuple(np.round(craft.goal, 6)))
        groups.setdefault(key, []).append(craft)
    return groups


@pytest.mark.parametrize(("layout", "count"), [("crossing", 4), ("opposing", 2)])
def test_streams_geometry_and_regular_entries(layout, count):
    heading, chi, offset, length = 30.0, 80.0, 100.0, 3000.0
    spec = _load(
        _spec(
            layout=f'"{layout}"', length=length, heading_deg=heading, crossing_angle_deg=chi,
            lateral_offset=offset, spacing_m=500.0,
        )
    )  # fmt: skip
    scenario, parameters = encounter(spec, spec.classes[0], (), 0)
    groups = _streams(scenario)
    assert len(groups) == count == parameters["streams"]
    v = scenario.vehicle.v_max  # the point controller's cruise speed
    direct = (length - scenario.mission.arrival_radius) / v
    stop = 400.0 - (1.5 * direct + 60.0)
    assert parameters["stop_time_s"] == pytest.approx(stop)
    gap = 500.0 / v
    expected_times = np.arange(0.0, stop, gap)
    psi, chi_r = math.radians(heading), math.radians(chi)
    directions = [psi, psi + math.pi, psi + chi_r, psi + chi_r + math.pi][:count]
    found = []
    for (start, goal), members in groups.items():
        start, goal = np.array(start), np.array(goal)
        leg = goal - start
        assert np.linalg.norm(leg) == pytest.approx(length)
        angle = math.atan2(leg[1], leg[0])
        k = int(np.argmin([abs(math.remainder(angle - d, 2 * math.pi)) for d in directions]))
        assert abs(math.remainder(angle - directions[k], 2 * math.pi)) < 1e-8  # positions rounded to 1e-6 m
        found.append(k)
        # Signed distance of the stream's line from the centre, along its partner's left normal.
        partner = directions[k - 1] if k % 2 else directions[k]
        left = np.array([-math.sin(partner), math.cos(partner)])
        assert float(start[:2] @ left) == pytest.approx(offset if k % 2 else 0.0, abs=1e-5)
        assert np.allclose(0.5 * (start + goal)[:2] @ np.array([math.cos(angle), math.sin(angle)]), 0.0, atol=1e-5)
        times = sorted(c.spawn_time for c in members)
        assert np.allclose(times, expected_times)
        assert all(c.heading == pytest.approx(angle, abs=1e-8) for c in members)
    assert sorted(found) == list(range(count))
    assert len(scenario.aircraft) == parameters["entries"] == count * len(expected_times)


def test_every_entry_is_due_and_arrivals_are_reported(tmp_path):
    # Short streams (800 m, 200 m apart) so that the whole campaign flies in seconds.
    text = _spec(
        draws=2, duration=120.0, grid="[grid]\n\"nominal.layer_spacing\" = [0.0, 15.0]\n", length=800.0,
        spacing_m=200.0, lateral_offset=60.0, angle_jitter_deg=5.0, heading_deg='{ uniform = [0.0, 360.0] }',
    )  # fmt: skip
    text = text.replace("sim.duration = 120.0", "sim = { duration = 120.0, dt = 0.02 }")
    spec = _load(text)
    outcome = run_campaign(spec, tmp_path / "c", executor="serial")
    assert outcome.ran == outcome.total == 4 and outcome.failed == 0
    _, rows = read_rows(tmp_path / "c" / LEDGER_NAME)
    assert len(rows) == 4
    for row in rows:
        metrics = row["metrics"]
        entries = row["parameters"]["entries"]
        assert row["status"] == "done" and row["aircraft"] == entries == 8
        # stop_s = "due": every entry's deadline (1.5 x direct + 60 s) falls within the run.
        assert metrics["due_aircraft"] == entries
        assert metrics["arrivals"] == entries and metrics["on_time_fraction"] == 1.0
        assert metrics["pairs_below_d_safe"] == 0
        assert metrics["delay_max_s"] is not None and metrics["delay_max_s"] >= 0.0
        assert metrics["throughput_per_hour"] == pytest.approx(entries / 120.0 * 3600.0)
    # The report's liveness table sums the two draws of each grid point.
    text = write_report(tmp_path / "c").read_text()
    for label in ("nominal.layer_spacing=0.0", "nominal.layer_spacing=15.0"):
        line = next(line for line in text.splitlines() if line.startswith(f"| {label} | 2 |"))
        assert "| 16/16 (100.0 %) | 2/2 = 1.0000 [" in line and "| 16/16 | 0/2 |" in line


def test_draws_are_deterministic_and_recreated_alone():
    text = _spec(
        draws=6, grid='[grid]\n"sensing.range" = [350.0, 400.0]\n', layout='{ choice = ["crossing", "opposing"] }',
        rate_per_hour="{ uniform = [100.0, 300.0] }", spacing_m=0.0, poisson="true", angle_jitter_deg=4.0,
        width=50.0,
    )  # fmt: skip
    spec = _load(text)
    jobs = expand(spec)
    again = expand(_load(text))
    assert [j.key for j in jobs] == [j.key for j in again]
    by = {(j.point, j.draw): j for j in jobs}
    for draw in range(6):
        # Common random numbers: the same streams at both grid points.
        assert by[(0, draw)].job.scenario.aircraft == by[(1, draw)].job.scenario.aircraft
        scenario, parameters = encounter(spec, spec.classes[0], spec.points()[1], draw)
        assert Job(scenario).key == by[(1, draw)].key and parameters == by[(1, draw)].parameters
    assert len({by[(0, d)].job.scenario.aircraft for d in range(6)}) == 6
    # The laws are drawn first, in the generator's order, from the draw's own generator.
    rng = draw_rng(5, "f", 3)
    layout = ["crossing", "opposing"][int(rng.integers(2))]
    assert by[(0, 3)].parameters["layout"] == layout
    assert by[(0, 3)].parameters["rate_per_hour"] == rng.uniform(100.0, 300.0)


def test_poisson_gaps_have_the_mean_of_the_rate():
    spec = _load(_spec(draws=1, duration=40000.0, layout='"opposing"', rate_per_hour=360.0, spacing_m=0.0,
                       poisson="true", width=100.0))  # fmt: skip
    scenario, parameters = encounter(spec, spec.classes[0], (), 0)
    assert parameters["mean_gap_s"] == 10.0
    for members in _by_origin_side(scenario):
        times = np.sort([c.spawn_time for c in members])
        gaps = np.diff(times)
        # ~3900 exponential gaps of mean 10 s: the sample mean within 5 standard errors, and
        # the coefficient of variation near 1 (a regular stream has 0).
        assert abs(gaps.mean() - 10.0) < 5 * 10.0 / math.sqrt(gaps.size)
        assert 0.9 < gaps.std() / gaps.mean() < 1.1
        starts = np.array([c.position for c in members])
        assert np.ptp(starts[:, 1]) > 90.0  # spread over the 100 m entry segment


def _by_origin_side(scenario):
    sides: dict[bool, list] = {}
    for craft in scenario.aircraft:
        sides.setdefault(craft.position[0] < 0.0, []).append(craft)
    return list(sides.values())


BAD = [
    ({"layout": '"diagonal"'}, "classes.f.layout: expected one of 'crossing', 'opposing', got 'diagonal'"),
    ({"rate_per_hour": 100.0}, "classes.f.rate_per_hour: expected exactly one of rate_per_hour and spacing_m above 0"),
    ({"spacing_m": 0.0}, "classes.f.rate_per_hour: expected exactly one of rate_per_hour and spacing_m above 0"),
    (
        {"rate_per_hour": "{ uniform = [0.0, 100.0] }", "spacing_m": 0.0},
        "classes.f.rate_per_hour: expected exactly one of rate_per_hour and spacing_m above 0 (the other 0, over "
        "their whole ranges), got {'uniform': [0.0, 100.0]} and 0.0",
    ),
    ({"spacing_m": -5.0}, "classes.f.spacing_m: expected a number >= 0, got -5.0"),
    ({"length": 0.0}, "classes.f.length: expected a number > 0, got 0.0"),
    ({"stop_s": '"soon"'}, "classes.f.stop_s: expected a time > 0 (s) or \"due\", got 'soon'"),
    ({"stop_s": -1.0}, "classes.f.stop_s: expected a number > 0, got -1.0"),
    ({"poisson": 1}, "classes.f.poisson: expected true or false, got 1"),
    ({"crossing_angle_deg": 400.0}, "classes.f.crossing_angle_deg: expected an angle in [-360, 360] degrees"),
    ({"count": 3}, "classes.f.count: unknown key for generator 'flows'"),
]


@pytest.mark.parametrize(("parameters", "message"), BAD)
def test_bad_keys_refused_in_one_line(parameters, message):
    with pytest.raises(ScenarioError) as info:
        expand(_load(_spec(**parameters)))
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_a_run_too_short_for_due_entries_is_refused():
    with pytest.raises(ScenarioError) as info:
        expand(_load(_spec(duration=200.0)))
    text = str(info.value)
    assert text.startswith("classes.f draw 0: stop_s: expected a run long enough") and "sim.duration = 200.0" in text
    assert "\n" not in text
    # A fixed stop time inside such a run is fine (the late aircraft are simply not due).
    (item,) = expand(_load(_spec(draws=1, duration=200.0, stop_s=30.0)))
    assert max(c.spawn_time for c in item.job.scenario.aircraft) < 30.0


def test_flows_registered_with_documented_defaults():
    table = GENERATORS["flows"].parameters
    assert table["layout"].default == "crossing" and table["stop_s"].default == "due"
    assert table["spacing_m"].default > 0.0 and table["rate_per_hour"].default == 0.0
