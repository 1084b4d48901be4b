"""Import of the authors' SCRIMMAGE missions (read in place from the shared reference folder)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from safewing.dynamics import FixedWingLimits
from safewing.errors import ScenarioError
from safewing.scenarios import load_mission, load_scenario, to_toml

MISSIONS = Path(__file__).resolve().parents[2].parent / "shared" / "reference" / "missions"
SENSING = MISSIONS / "barrier_certs_sensing.xml"
HEAD_ON = MISSIONS / "barrier_certs.xml"

pytestmark = pytest.mark.skipif(
    not SENSING.is_file() or not HEAD_ON.is_file(),
    reason=f"the authors' missions are not at {MISSIONS} (no ../shared beside the clone); "
    "test_scrimmage_own.py covers the same features with the project's own missions",
)


def edited(tmp_path: Path, source: Path, *replacements: tuple[str, str]) -> Path:
    """A copy of a reference mission in tmp_path with text replaced (each must occur)."""
    text = source.read_text(encoding="utf-8")
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / source.name
    path.write_text(text, encoding="utf-8")
    return path


def test_sensing_mission_is_the_twenty_vehicle_run():
    scenario, ignored = load_mission(SENSING)
    assert scenario.name == "barrier_certs_sensing"
    assert scenario.count == 20
    assert scenario.sensing.range == 350.0
    assert scenario.filter.mode == "decentralized"
    assert (scenario.sim.dt, scenario.sim.duration, scenario.sim.seed) == (0.005, 120.0, 1)
    assert scenario.vehicle == FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)
    b = scenario.barrier
    assert (b.kind, b.d_safe, b.delta, b.margin, b.sigma, b.beta, b.eps, b.sensor_compatible) == (
        "turn",
        5.0,
        0.01,
        0.1,
        1.0,
        0.5,
        0.0,
        True,
    )
    assert b.straight_speed_offset == 0.01
    assert (scenario.alpha.kind, scenario.alpha.gain) == ("cubic", 0.1)
    assert (scenario.nominal.kind, scenario.nominal.gain, scenario.nominal.offset) == ("point", 0.1, 1.0)
    second = scenario.aircraft[1]
    assert second.position == (-1426.58, -463.53, 0.0)
    assert second.heading == math.radians(18.0)
    assert second.goal == (1426.58477444, 463.525491562, 0.0)


def test_sensing_mission_matches_the_circle_builtin():
    mission, _ = load_mission(SENSING)
    builtin = load_scenario("circle-20")
    for ours, theirs in zip(builtin.aircraft, mission.aircraft, strict=True):
        assert ours.position == pytest.approx(theirs.position, abs=0.005)  # the mission rounds to 1 cm
        assert ours.goal == pytest.approx(theirs.goal, abs=1e-8)
        assert math.cos(ours.heading - theirs.heading) == pytest.approx(1.0, abs=1e-15)
    for field in ("vehicle", "barrier", "alpha", "sensing", "filter", "nominal", "sim"):
        assert getattr(mission, field) == getattr(builtin, field), field


def test_head_on_mission_is_centralized_and_unlimited():
    scenario, _ = load_mission(HEAD_ON)
    assert scenario.count == 2
    assert scenario.filter.mode == "centralized"
    assert scenario.sensing.range == math.inf
    assert scenario.sim.duration == 20.0
    first, second = scenario.aircraft
    assert first.position == (-200.0, 0.0, -1.0) and second.position == (200.0, -0.0, 1.0)  # z kept as given
    assert (first.heading, second.heading) == (0.0, math.pi)
    assert first.goal == (200.0, -2.4492935982947064e-14, 0.0)


@pytest.mark.parametrize("mission", [SENSING, HEAD_ON], ids=["sensing", "head-on"])
def test_ignored_list(mission):
    _, ignored = load_mission(mission)
    assert ignored and len(ignored) == len(set(ignored))
    for name in (
        "camera",
        "background_color",
        "log_dir",
        "entity_interaction[SimpleCollision]",
        "metrics[BarrierCertMetrics]",
        "run/@enable_gui",
        "entity/visual_model",
        "entity/team_id",
        "param_common/draw_h",
        "param_common/time_delay_eta",
        "param_common/log_delay",
        "param_common/d",
        "param_common/enable_roll",
        "param_common/enable_robustness",
        "param_common/clamp_actuators",
    ):
        assert name in ignored, name
    for used in ("param_common/Ds", "param_common/delta", "param_common/sensing_range", "seed", "run"):
        assert used not in ignored


def test_unused_entity_common_is_ignored():
    _, ignored = load_mission(SENSING)
    assert "entity_common[single_integrator]" in ignored
    assert "entity_common[fixed_wing]" not in ignored


def test_authors_delta():
    paper, _ = load_mission(SENSING)
    authors, _ = load_mission(SENSING, authors_delta=True)
    assert paper.barrier.delta == 0.01
    assert authors.barrier.delta == math.radians(0.01) == pytest.approx(1.7453292519943296e-4)


@pytest.mark.parametrize("mission", [SENSING, HEAD_ON], ids=["sensing", "head-on"])
def test_to_toml_round_trip(tmp_path, mission):
    scenario, _ = load_mission(mission)
    path = tmp_path / "mission.toml"
    path.write_text(to_toml(scenario), encoding="utf-8")
    assert load_scenario(path) == scenario


def test_entity_overrides_entity_common(tmp_path):
    path = edited(
        tmp_path,
        HEAD_ON,
        (
            '<entity entity_common="fixed_wing">\n    <x>-200.00</x>',
            '<entity entity_common="fixed_wing">\n    <controller param_common="params" gain="0.2" l="2">'
            'UnicycleControllerPoint</controller>\n    <controller param_common="params">UnicycleControllerBarrier'
            "</controller>\n    <x>-200.00</x>",
        ),
    )
    with pytest.raises(ScenarioError, match="UnicycleControllerPoint gains"):
        load_mission(path)  # entity 2 keeps the common gains: the two entities disagree
    text = path.read_text().replace(
        '<controller max_vel="50" param_common="params">UnicycleControllerPoint</controller>',
        '<controller param_common="params" gain="0.2" l="2">UnicycleControllerPoint</controller>',
    )
    path.write_text(text)
    scenario, _ = load_mission(path)
    assert (scenario.nominal.gain, scenario.nominal.offset) == (0.2, 2.0)


# --------------------------------------------------------------------------- refusals


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="nope.xml"):
        load_mission(tmp_path / "nope.xml")


def test_malformed_xml(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text(HEAD_ON.read_text()[:500], encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"broken.xml: malformed mission XML: .*line"):
        load_mission(path)


@pytest.mark.parametrize(
    "replacement, pattern",
    [
        (
            (
                '<run dt="0.005" enable_gui="true" end="20.0" network_gui="false" start="0.0" start_paused="true" '
                'time_warp="2" window_height="1026" window_width="1824" />',
                "",
            ),
            r"<run>",
        ),
        (('end="20.0"', ""), r"<run>.*'end'"),
        (("<x>-200.00</x>", ""), r"<entity> 1: missing required tag <x>"),
        (("<x>200.00</x>", "<x>east</x>"), r"<entity> 2 <x>: expected a number, got 'east'"),
        (("<calc_type>turn</calc_type>", "<calc_type>spiral</calc_type>"), r"<calc_type>.*'spiral'"),
        (("<calc_type>turn</calc_type>", ""), r"missing required parameter <calc_type>"),
        (("<is_3d>True</is_3d>", "<is_3d>False</is_3d>"), r"<is_3d> false: 2-D missions are not supported"),
        (("<count>1</count>", "<count>3</count>"), r"<count> 3 is not supported"),
        (
            ("<enable_robustness>false</enable_robustness>", "<enable_robustness>true</enable_robustness>"),
            r"<enable_robustness> true is not supported",
        ),
        (
            ("<clamp_actuators>False</clamp_actuators>", "<clamp_actuators>True</clamp_actuators>"),
            r"<clamp_actuators> true is not supported",
        ),
        (
            ("<centralized>True</centralized>", "<centralized>maybe</centralized>"),
            r"<centralized>: expected true or false",
        ),
        (
            (
                '<controller param_common="params">UnicycleControllerBarrier</controller>',
                '<controller param_common="params">SingleIntegratorControllerBarrier</controller>',
            ),
            r"<controller> 'SingleIntegratorControllerBarrier' is not supported",
        ),
        (
            (
                '<motion_model param_common="params">Unicycle</motion_model>',
                "<motion_model>SingleIntegrator</motion_model>",
            ),
            r"<motion_model> 'SingleIntegrator' is not supported",
        ),
        (
            ('exit_on_reaching_wpt="false" gain="1" wpt="200.0', 'exit_on_reaching_wpt="true" gain="1" wpt="200.0'),
            r"exit_on_reaching_wpt true is not supported",
        ),
        (('wpt="200.0,-2.4492935982947064e-14,0"', 'wpt="200.0,0"'), r"wpt expected 3 comma-separated numbers"),
        (("<variance_x>0</variance_x>", "<variance_x>10</variance_x>"), r"<variance_x> 10 \(random initial position\)"),
        (("<seed>1</seed>", "<seed>1</seed><wind>5</wind>"), r"<wind> is not known"),
        (("<d>0.001</d>", "<d>0.001</d><gravity>9.8</gravity>"), r"parameter <gravity> is not known"),
        (
            ("<end_condition>time</end_condition>", "<end_condition>all_dead</end_condition>"),
            r"<end_condition> 'all_dead'",
        ),
        (
            ('<entity_interaction param_common="params">BarrierCertCentralized</entity_interaction>', ""),
            r"<centralized> true needs the <entity_interaction> BarrierCertCentralized",
        ),
        (
            (
                '<entity entity_common="fixed_wing">\n    <x>200.00</x>',
                '<entity entity_common="plane">\n    <x>200.00</x>',
            ),
            r"entity_common 'plane' is not defined",
        ),
        (
            ("<Ds>5.0</Ds>", "<Ds>-5.0</Ds>"),
            r"barrier\.d_safe: expected a number > 0, got -5\.0 \(from the mission's <Ds>\)",
        ),
    ],
    ids=[
        "no-run",
        "no-end",
        "entity-without-x",
        "x-not-a-number",
        "unknown-calc-type",
        "no-calc-type",
        "2d",
        "count",
        "robustness",
        "clamp",
        "bad-bool",
        "single-integrator-barrier",
        "motion-model",
        "exit-on-wpt",
        "short-wpt",
        "variance",
        "unknown-tag",
        "unknown-param",
        "end-condition",
        "centralized-without-plugin",
        "unknown-entity-common",
        "bad-value",
    ],
)
def test_refusals_name_the_tag(tmp_path, replacement, pattern):
    path = edited(tmp_path, HEAD_ON, replacement)
    with pytest.raises(ScenarioError, match=pattern) as info:
        load_mission(path)
    assert "\n" not in str(info.value)
    assert str(info.value).startswith("barrier_certs.xml: ")


def test_sensing_range_below_r_min_is_refused(tmp_path):
    pytest.importorskip("safewing.barriers")
    path = edited(tmp_path, SENSING, ("<sensing_range>350.0</sensing_range>", "<sensing_range>300</sensing_range>"))
    with pytest.raises(ScenarioError, match=r"R_min = 318\.4168 m .*got 300\.0 \(from the mission's <sensing_range>\)"):
        load_mission(path)
