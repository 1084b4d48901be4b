"""Round 3 (issue #32) on the command line: each case exit 2 with one line, nothing written."""

from pathlib import Path

import pytest

from safewing.cli import main

PAIR = """\
[sim]
duration = 2.0
[[aircraft]]
position = [0, 0, 0]
heading_deg = 0
goal = [500, 0, 0]
[[aircraft]]
position = [400, 0, 0]
heading_deg = 180
goal = [-100, 0, 0]
"""
MISSION = Path(__file__).parents[1] / "data" / "missions" / "crossing_turn_centralized.xml"


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("aircraft[0].heading_deg=1e18", "aircraft[0].heading_deg"),
        ("sensing.update_rate_hz=1e-320", "sensing.update_rate_hz"),
        ("aircraft[0].spawn_time=2.0", "spawn_time"),
        ('aircraft[0].cooperative=["no", "no"]', "aircraft[0].cooperative"),
        ("aircraft[0].position=[true, 0, 0]", "aircraft[0].position"),
        ("barrier.straight_speed_offset=1e308", "barrier.straight_speed_offset"),
    ],
)
@pytest.mark.parametrize("command", ["check", "run"])
def test_a_bad_number_from_a_file_is_one_line_and_exit_2(tmp_path, capsys, override, key, command):
    scenario = tmp_path / "pair.toml"
    scenario.write_text(PAIR)
    if "spawn_time" in override:
        override = "aircraft[0].spawn_time=2.0"
        scenario.write_text(PAIR.replace("goal = [-100, 0, 0]", "goal = [-100, 0, 0]\nspawn_time = 3.0"))
    out = tmp_path / "out"
    argv = [command, str(scenario), "--set", override] + (["--out", str(out)] if command == "run" else [])
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("safewing: error: ") and key in lines[0], lines
    assert captured.out == "" and not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pair.toml"]


def test_a_flow_cut_at_100000_is_refused_on_the_command_line(tmp_path, capsys):
    scenario = tmp_path / "flow.toml"
    scenario.write_text(
        "[sim]\nduration = 500.0\n[[flow]]\norigin = [0, 0, 0]\ndestination = [5000, 0, 0]\nrate_per_hour = 1e6\n"
    )
    assert main(["check", str(scenario)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "flow[0]" in lines[0] and "100000" in lines[0] and "138889" in lines[0], lines


def test_a_mission_with_a_duplicated_tag_is_refused_on_the_command_line(tmp_path, capsys):
    mission = tmp_path / "dup.xml"
    mission.write_text(MISSION.read_text().replace("<x>-150.0</x>", "<x>-150.0</x><x>-90.0</x>", 1))
    target = tmp_path / "dup.toml"
    assert main(["convert", str(mission), "--out", str(target)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "<x>" in lines[0] and "appears 2 times" in lines[0], lines
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dup.xml"]
