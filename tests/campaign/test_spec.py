"""Campaign files: validation (one line, exit 2), digests, generators, deterministic draws."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safewing.campaign import Job
from safewing.campaign.driver import expand
from safewing.campaign.encounters import draw_rng, encounter
from safewing.campaign.spec import load_spec, override_spec, spec_from_dict, spec_to_toml
from safewing.errors import ScenarioError
from safewing.scenarios.build import aircraft_speeds, build_barrier, resolve

from .campaign_helpers import SMALL_SPEC, cli, main_in_process

BAD_SPECS = [
    ("draws = 100", "draws = 0", "draws: expected an integer >= 1, got 0"),
    ("draws = 100", 'draws = "many"', "draws: expected an integer >= 1, got 'many'"),
    ("seed = 11", "seed = -3", "seed: expected an integer >= 0, got -3"),
    ("baseline = true", "baseline = 1", "baseline: expected true or false, got 1"),
    ("batch = 4", "batch = 0", 'batch: expected an integer >= 1 or "auto", got 0'),
    ('name = "small"', 'name = "small"\nbogus = 1', "bogus: unknown key"),
    ("sensing.range = 350.0", "sensing.range = 300.0", "base.sensing.range: expected a range above"),
    ("sensing.range = 350.0", "sensing.rnage = 350.0", "base.sensing.rnage: unknown key"),
    ("sensing.range = 350.0", "aircraft = 3", "base.aircraft: unknown key"),
    ('generator = "pair"', 'generator = "flows"', "classes.pairs.miss_distance: unknown key for generator 'flows'"),
    ('generator = "pair"', 'generator = "pear"', "classes.pairs.generator: expected one of 'pair'"),
    ("time_to_cpa = 0.3", "time_to_cpa = -1.0", "classes.pairs.time_to_cpa: expected a number > 0, got -1.0"),
    (
        "time_to_cpa = 0.3",
        "time_to_cpa = { uniform = [1.0] }",
        "classes.pairs.time_to_cpa.uniform: expected [low, high]",
    ),
    ("time_to_cpa = 0.3", "time_to_cpa = { uniform = [2.0, 1.0] }", "expected low <= high"),
    (
        "time_to_cpa = 0.3",
        "time_to_cpa = { normal = [2.0, 1.0] }",
        "classes.pairs.time_to_cpa: expected a value or a table",
    ),
    ("time_to_cpa = 0.3", "time_to_cpa = 0.3\nspeed = 3", "classes.pairs.speed: unknown key for generator 'pair'"),
    ("out_of_range = false", "out_of_range = 0", "classes.pairs.out_of_range: expected true or false, got 0"),
    ("batch = 4", 'batch = 4\n[grid]\n"sim.dt" = [0.05, 0.05]', "grid.sim.dt: expected distinct values"),
    ("batch = 4", 'batch = 4\n[grid]\n"sim.dt" = [0.05, -1.0]', "grid.sim.dt: expected a number > 0, got -1.0"),
    ("batch = 4", 'batch = 4\n[[variants]]\nname = "x"\nfilter = { mode = "central" }', "variants.x.filter.mode"),
    ('name = "small"', 'name = "small"\n[broken', "invalid TOML"),
]


@pytest.mark.parametrize(("old", "new", "message"), BAD_SPECS)
def test_bad_spec_refused_in_one_line(tmp_path, old, new, message):
    assert old in SMALL_SPEC
    path = tmp_path / "bad.toml"
    path.write_text(SMALL_SPEC.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_spec(path)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_bad_spec_cli_exit_2_and_nothing_written(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(SMALL_SPEC.replace("draws = 100", "draws = 0"), encoding="utf-8")
    done = cli("campaign", "run", str(path), "--out", str(tmp_path / "out"))  # the real command, in a child
    assert done.returncode == 2, done.stderr
    assert done.stderr == "safewing: error: draws: expected an integer >= 1, got 0\n"
    code, _, err = main_in_process(capsys, "campaign", "check", str(path))
    assert code == 2 and err == "safewing: error: draws: expected an integer >= 1, got 0\n"
    code, _, err = main_in_process(capsys, "campaign", str(path), "--out", "x")
    assert code == 2 and err.count("\n") == 1 and "invalid choice" in err
    assert not (tmp_path / "out").exists() and not (tmp_path / "x").exists()


def test_digest_ignores_spelling_and_roundtrips(small_spec):
    respelled = SMALL_SPEC.replace("sim = { duration = 0.5, dt = 0.05 }", '"sim.dt" = 0.05\n"sim.duration" = 0.5')
    respelled = "# a comment\n" + respelled
    assert spec_from_dict(tomllib.loads(respelled)).digest == small_spec.digest
    assert spec_from_dict(tomllib.loads(spec_to_toml(small_spec))).digest == small_spec.digest
    changed = spec_from_dict(tomllib.loads(SMALL_SPEC.replace("seed = 11", "seed = 12")))
    assert changed.digest != small_spec.digest


def test_expansion_counts_order_and_twins(small_spec):
    text = SMALL_SPEC.replace("draws = 100", "draws = 3") + '\n[grid]\n"sensing.range" = [340.0, 400.0]\n'
    text += '\n[[variants]]\nname = "product"\n\n[[variants]]\nname = "paper"\nfilter = { weights = "identity" }\n'
    spec = spec_from_dict(tomllib.loads(text))
    jobs = expand(spec)
    assert len(jobs) == spec.job_count == 1 * 4 * 3 * 2
    assert spec.labels() == [
        "product sensing.range=340.0", "product sensing.range=400.0", "paper sensing.range=340.0",
        "paper sensing.range=400.0",
    ]  # fmt: skip
    assert [(j.point, j.draw, j.job.filtered) for j in jobs[:4]] == [
        (0, 0, True),
        (0, 0, False),
        (0, 1, True),
        (0, 1, False),
    ]
    assert jobs[-1].job.scenario.filter.weights == "identity" and jobs[-1].job.scenario.sensing.range == 400.0
    assert len({j.key for j in jobs}) == len(jobs)
    # Common random numbers: draw k is the same encounter geometry at every grid point.
    by = {(j.point, j.draw, j.job.filtered): j for j in jobs}
    assert by[(0, 2, True)].parameters["crossing_angle_deg"] == by[(3, 2, True)].parameters["crossing_angle_deg"]
    assert by[(0, 2, True)].job.scenario.aircraft == by[(1, 2, True)].job.scenario.aircraft


def test_any_draw_recreated_alone(small_spec):
    jobs = expand(small_spec)
    encounter_class = small_spec.classes[0]
    for item in (jobs[0], jobs[77], jobs[-1]):
        scenario, parameters = encounter(small_spec, encounter_class, small_spec.points()[item.point], item.draw)
        assert Job(scenario, filtered=item.job.filtered).key == item.key
        assert parameters == item.parameters
    # The draw's parameters come from SeedSequence(seed, spawn_key=(crc32(class), draw)).
    rng = draw_rng(small_spec.seed, "pairs", 5)
    assert jobs[10].parameters["crossing_angle_deg"] == pytest.approx(rng.uniform(0.0, 180.0))


def _pair_spec(**parameters) -> str:
    lines = [f"{k} = {v}" for k, v in parameters.items()]
    return (
        'name = "geo"\ndraws = 1\n[base]\nsim = { duration = 60.0 }\nsensing.range = 350.0\n'
        '[[classes]]\nname = "p"\ngenerator = "pair"\n' + "\n".join(lines) + "\n"
    )


def _straight_cpa(scenario, horizon: float):
    """Closest approach of the straight constant-speed nominal paths, sampled every 1 ms."""
    t = np.arange(0.0, horizon, 1e-3)
    paths = []
    for craft, speed in zip(scenario.aircraft, aircraft_speeds(scenario), strict=True):
        direction = np.array([math.cos(craft.heading), math.sin(craft.heading), 0.0])
        paths.append(np.asarray(craft.position) + speed * t[:, None] * direction)
    gap = np.linalg.norm(paths[1] - paths[0], axis=1)
    k = int(np.argmin(gap))
    return t[k], gap[k]


@settings(max_examples=25, deadline=None)
@given(
    st.floats(5.0, 180.0), st.floats(-40.0, 40.0), st.floats(-5.0, 5.0), st.floats(20.0, 40.0),
    st.floats(-180.0, 180.0), st.booleans(), st.sampled_from([1.0, 0.62, 0.8, 1.25, 1.6]),
)  # fmt: skip
def test_pair_nominal_paths_meet_as_drawn(angle, miss, dz, tcpa, heading, out_of_range, ratio):
    text = _pair_spec(
        crossing_angle_deg=angle, miss_distance=miss, vertical_offset=dz, time_to_cpa=tcpa, heading_deg=heading,
        out_of_range=str(out_of_range).lower(), speed_ratio=ratio,
    )  # fmt: skip
    spec = spec_from_dict(tomllib.loads(text))
    scenario, parameters = encounter(spec, spec.classes[0], (), 0)
    speed = parameters["speed"]
    assert speed == scenario.vehicle.v_max  # point controller with far goals
    # The faster aircraft flies the cruise speed, the slower one its own speed key.
    speeds = aircraft_speeds(scenario)
    assert speeds[1] / speeds[0] == pytest.approx(ratio, rel=1e-12) and speeds.max() == speed
    assert [craft.speed is None for craft in scenario.aircraft] == [s == speed for s in speeds]
    flown = parameters["time_to_cpa_flown"]
    assert flown >= tcpa
    start = np.linalg.norm(np.subtract(scenario.aircraft[1].position, scenario.aircraft[0].position))
    if out_of_range:
        assert start > scenario.sensing.range
        states = scenario.initial_states()
        h, _ = build_barrier(resolve(scenario)).value_and_grad(states[0], states[1])
        assert h >= 0.0
    else:
        assert flown == tcpa
    t, gap = _straight_cpa(scenario, flown + 5.0)
    assert t == pytest.approx(flown, abs=2e-3)
    assert gap == pytest.approx(math.hypot(miss, dz), abs=1e-3 + 1e-3 * speed * 2)
    # Goals lie ahead on each path, far enough for the point controller to stay at v_max.
    for craft in scenario.aircraft:
        ahead = np.subtract(craft.goal, craft.position)[:2]
        assert ahead @ np.array([math.cos(craft.heading), math.sin(craft.heading)]) > 0.99 * np.linalg.norm(ahead)
        assert np.linalg.norm(ahead) > speed * 60.0 + 250.0


def test_circle_and_box_generators():
    text = (
        'name = "g"\ndraws = 4\n[base]\nsim = { duration = 1.0 }\n'
        '[[classes]]\nname = "c"\ngenerator = "circle"\ncount = { integers = [3, 6] }\nradius = 200.0\n'
        "position_jitter = 5.0\nheading_jitter_deg = 3.0\n"
        '[[classes]]\nname = "b"\ngenerator = "box"\ncount = 12\ndensity = 20.0\nmin_spacing = 60.0\n'
    )
    spec = spec_from_dict(tomllib.loads(text))
    for item in expand(spec):
        scenario = item.job.scenario
        positions = np.array([c.position for c in scenario.aircraft])
        gaps = np.linalg.norm(positions[:, None] - positions[None], axis=-1)[np.triu_indices(len(positions), 1)]
        if item.encounter_class == "c":
            assert 3 <= scenario.count <= 6
            assert np.allclose([c.goal for c in scenario.aircraft], positions * [-1, -1, 1])
            assert np.all(np.abs(np.linalg.norm(positions[:, :2], axis=1) - 200.0) <= 5.0 * math.sqrt(2) + 1e-9)
        else:
            side = 1000.0 * math.sqrt(12 / 20.0)
            assert scenario.count == 12 and np.all(np.abs(positions[:, :2]) <= side / 2)
            assert gaps.min() >= 60.0
    bad = text.replace("radius = 200.0", "radius = 1.0")
    with pytest.raises(ScenarioError, match=r"classes.c draw 0: radius: expected a circle"):
        expand(spec_from_dict(tomllib.loads(bad)))


def test_shipped_example_spec_is_valid():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "campaigns" / "pairs.toml"
    spec = load_spec(path)
    assert [(c.name, c.generator) for c in spec.classes] == [("pairs", "pair"), ("overtaking", "pair")]
    assert spec.baseline
    assert spec.labels() == ["product", "paper"]
    paper = spec.frame(spec.points()[1])
    assert (paper.filter.weights, paper.filter.clip_nominal, paper.barrier.eps) == ("identity", False, 0.0)
    assert spec.job_count == 2 * 2 * spec.draws * 2 == 20000  # classes x variants x draws x twins


SHIPPED = sorted((Path(__file__).resolve().parents[2] / "campaigns").glob("*.toml"))
#: Files whose full expansion takes 10-60 s (thousands of boxes checked for safe starts): CI's slow step.
LONG_TO_EXPAND = ("liveness-heading.toml", "robustness-dense.toml", "robustness-tracks.toml", "robustness.toml")


#: Files whose full expansion takes far longer (campaigns/geofence.toml: 1002 boxes with zones, about
#: 5 min): expanded at three draws a class here, their generators tested on their own.
EXPANDED_AT_FEW_DRAWS = ("geofence.toml",)


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=pytest.mark.slow) if p.name in LONG_TO_EXPAND else p for p in SHIPPED],
    ids=[p.name for p in SHIPPED],
)
def test_every_shipped_campaign_file_is_valid(path):
    spec = load_spec(path)
    if path.name in EXPANDED_AT_FEW_DRAWS:
        spec = override_spec(spec, draws=3)
    assert spec.job_count == len(expand(spec)) > 0


def test_the_robustness_campaign_pairs_each_departure_with_its_margin():
    spec = load_spec(Path(__file__).resolve().parents[2] / "campaigns" / "robustness.toml")
    labels = spec.labels()
    assert "ideal" in labels and "noise 1 m, margin" in labels
    margined = spec.frame(spec.points()[labels.index("noise 1 m, margin")])
    assert resolve(margined).robustness.margin > 0


def test_the_dense_robustness_campaign_flies_the_pair_campaigns_departures():
    # docs/robustness.md compares the dense rows with the pair rows of the same name: each dense
    # variant must be the pair variant of that name, override for override; every departure with
    # a declared bound has its margin twin but for the two that cannot have one in dense boxes,
    # and dropouts (no bound) have none, as for pairs.
    campaigns = Path(__file__).resolve().parents[2] / "campaigns"
    pairs, dense = load_spec(campaigns / "robustness.toml"), load_spec(campaigns / "robustness-dense.toml")
    pair_points = dict(zip(pairs.labels(), pairs.points(), strict=True))
    labels = dense.labels()
    for label, point in zip(labels, dense.points(), strict=True):
        assert pair_points[label] == point
    departures = [label for label in labels if label != "ideal" and not label.endswith(", margin")]
    kinds = {" ".join(label.split()[:2]) if label.startswith("heading") else label.split()[0] for label in departures}
    assert kinds == {"noise", "heading noise", "latency", "autopilot", "dropout", "falloff"}
    without = {"autopilot lag 0.5 s", "falloff 150 m to 0"}
    for label in departures:
        assert (f"{label}, margin" in labels) == (not label.startswith("dropout") and label not in without)
    assert (dense.seed, dense.draws, [c.name for c in dense.classes]) == (14, 1000, ["boxes"])
    # Why those two have no margin twin: the certain range of falloff 150 m (300 m) is below
    # R_min, and lag 0.5 s's margin (81 m) leaves no safe start in a box of this density.
    falloff = (*pair_points["falloff 150 m to 0"], ("robustness.margin", "auto"))
    with pytest.raises(ScenarioError, match=r"^sensing\.falloff_m: expected"):
        build_barrier(resolve(dense.frame(falloff)))
    lag = pair_points["autopilot lag 0.5 s, margin"]
    with pytest.raises(ScenarioError, match=r"classes\.boxes draw 4: min_spacing: expected a spacing"):
        encounter(dense, dense.classes[0], lag, 4, dense.frame(lag))


def test_overtaking_pairs_keep_separation_and_their_unfiltered_twins_do_not():
    # A faster aircraft catching a slower one on (nearly) the same track: the closing speed is
    # the speed difference, the geometry the equal-speed pair generator could not make.
    from safewing.campaign.jobs import run_job_batch

    text = _pair_spec(
        crossing_angle_deg="{ uniform = [0.0, 8.0] }", miss_distance="{ uniform = [-3.0, 3.0] }", time_to_cpa=30.0,
        speed_ratio="{ uniform = [1.3, 1.6] }",
    ).replace("draws = 1", "draws = 6").replace("[base]", "baseline = true\n[base]")  # fmt: skip
    jobs = [item.job for item in expand(spec_from_dict(tomllib.loads(text)))]
    summaries = run_job_batch(jobs)
    filtered = [s["min_separation_m"] for job, s in zip(jobs, summaries, strict=True) if job.filtered]
    twins = [s["min_separation_m"] for job, s in zip(jobs, summaries, strict=True) if not job.filtered]
    assert len(filtered) == len(twins) == 6
    assert min(filtered) >= 5.0
    assert sum(d < 5.0 for d in twins) >= 4  # without the filter the overtaker runs into the slower one


def test_a_speed_ratio_that_needs_a_speed_below_v_min_is_refused():
    text = _pair_spec(speed_ratio=2.0)
    with pytest.raises(ScenarioError, match=r"classes.p draw 0: aircraft\[0\].speed: expected a speed in"):
        expand(spec_from_dict(tomllib.loads(text)))


def test_box_starts_are_safe_for_the_barrier_flown_margin_included():
    # A margin inflates D_s: starts safe at the paper's D_s can be unsafe for the run's barrier;
    # the box generator draws again (and records how often), so no box starts unsafe.
    from safewing.scenarios import unsafe_start_pairs

    text = (
        'name = "boxes"\ndraws = 12\n[base]\nsim = { duration = 1.0 }\nsensing.range = 450.0\n'
        '[[variants]]\nname = "plain"\n[[variants]]\nname = "margin"\nrobustness = { margin = 40.0 }\n'
        '[[classes]]\nname = "b"\ngenerator = "box"\ncount = 20\ndensity = 5.0\nmin_spacing = 200.0\n'
    )
    jobs = expand(spec_from_dict(tomllib.loads(text)))
    attempts = {}
    for item in jobs:
        scenario = item.job.scenario
        assert not unsafe_start_pairs(scenario, build_barrier(scenario))
        attempts.setdefault(item.point_label, []).append(item.parameters["start_attempts"])
    assert max(attempts["margin"]) > 1  # the inflated D_s refused some first draws ...
    too_tight = text.replace("min_spacing = 200.0", "min_spacing = 6.0").replace("density = 5.0", "density = 500.0")
    with pytest.raises(
        ScenarioError, match=r"classes.b draw 0: min_spacing: expected a spacing at which random starts"
    ):
        expand(spec_from_dict(tomllib.loads(too_tight)))


def test_expansion_draws_a_box_once_for_the_grid_points_that_agree_and_equals_drawing_alone():
    # expand() keeps each box draw for the grid points whose barrier and sensing range agree
    # ("noise" changes neither; "margin" changes the barrier): the same aircraft objects there,
    # and at every point exactly what encounter() draws alone, parameters included.
    text = (
        'name = "boxes"\ndraws = 4\n[base]\nsim = { duration = 1.0 }\nsensing.range = 450.0\n'
        '[[variants]]\nname = "plain"\n[[variants]]\nname = "noise"\nsensing = { position_noise_m = 1.0 }\n'
        '[[variants]]\nname = "margin"\nrobustness = { margin = 40.0 }\n'
        '[[classes]]\nname = "b"\ngenerator = "box"\ncount = 20\ndensity = 5.0\nmin_spacing = 200.0\n'
    )
    spec = spec_from_dict(tomllib.loads(text))
    jobs = expand(spec)
    by = {(item.point_label, item.draw): item for item in jobs}
    for item in jobs:
        alone, parameters = encounter(spec, spec.classes[0], spec.points()[item.point], item.draw)
        assert resolve(alone).aircraft == item.job.scenario.aircraft and parameters == item.parameters
    for draw in range(4):
        assert by[("noise", draw)].job.scenario.aircraft is by[("plain", draw)].job.scenario.aircraft
        assert by[("margin", draw)].job.scenario.aircraft is not by[("plain", draw)].job.scenario.aircraft


def test_draws_and_set_make_a_smaller_campaign(small_spec):
    from safewing.campaign.spec import override_spec

    small = override_spec(small_spec, draws=3, overrides=["sim.duration=0.25", 'nominal.kind="heading"'])
    assert small.draws == 3 and small.job_count == 3 * 2
    assert dict(small.base)["sim.duration"] == 0.25 and dict(small.base)["nominal.kind"] == "heading"
    assert small.digest != small_spec.digest
    fewer = override_spec(small_spec, draws=3)
    assert [job.key for job in expand(fewer)] == [job.key for job in expand(small_spec)[: len(expand(fewer))]]
    assert override_spec(small_spec) == small_spec


@pytest.mark.parametrize(
    ("draws", "overrides", "message"),
    [
        (0, (), "draws: expected an integer >= 1, got 0"),
        (None, ("sim.duration",), "--set: expected 'dotted.key=value', got 'sim.duration'"),
        (None, ("bogus.key=1",), "bogus.key: unknown key"),
        (None, ("sim.dt=-1",), "sim.dt"),
    ],
)
def test_draws_and_set_refuse_bad_values_in_one_line(small_spec, draws, overrides, message):
    from safewing.campaign.spec import override_spec

    with pytest.raises(ScenarioError) as info:
        override_spec(small_spec, draws=draws, overrides=overrides)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_class_and_variant_fly_part_of_a_campaign_with_the_same_job_keys(tmp_path, capsys):
    from safewing.campaign.spec import override_spec

    text = SMALL_SPEC.replace("draws = 100", "draws = 3").replace(
        "[[classes]]", '[[variants]]\nname = "plain"\n[[variants]]\nname = "far"\nsensing.range = 400.0\n\n[[classes]]'
    )
    text += text[text.index("[[classes]]") :].replace('name = "pairs"', 'name = "others"')
    spec = spec_from_dict(tomllib.loads(text))
    part = override_spec(spec, classes=["others"], variants=["far"])
    assert [c.name for c in part.classes] == ["others"] and part.labels() == ["far"]
    whole = {job.key for job in expand(spec) if job.encounter_class == "others" and job.point_label == "far"}
    assert {job.key for job in expand(part)} == whole and len(whole) == 3 * 2
    with pytest.raises(ScenarioError) as info:
        override_spec(spec, variants=["near"])
    assert str(info.value) == "--variant: expected one of the campaign's variants ('plain', 'far'), got 'near'"
    path = tmp_path / "two.toml"
    path.write_text(text, encoding="utf-8")
    code, out, err = main_in_process(capsys, "campaign", "check", str(path), "--class", "pears", "--no-calibrate")
    assert code == 2 and err.count("\n") == 1 and "--class: expected one of the campaign's classes" in err
    code, out, err = main_in_process(
        capsys, "campaign", "check", str(path), "--class", "others", "--variant", "plain", "--no-calibrate"
    )
    assert code == 0 and "1 classes x 1 grid points x 3 draws" in out


def test_set_refuses_a_key_the_grid_varies(tmp_path, capsys):
    path = tmp_path / "grid.toml"
    path.write_text(SMALL_SPEC.replace("[base]", '[grid]\n"sim.dt" = [0.05, 0.025]\n\n[base]'), encoding="utf-8")
    code, out, err = main_in_process(capsys, "campaign", "check", str(path), "--set", "sim.dt=0.01", "--no-calibrate")
    assert code == 2 and err.count("\n") == 1 and "--set sim.dt: the campaign's [grid]" in err
    code, out, err = main_in_process(capsys, "campaign", "check", str(path), "--draws", "2", "--no-calibrate")
    assert code == 0 and "x 2 draws" in out
