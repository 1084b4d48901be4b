"""The comparison harness: `safewing compare` on a small circle, its specs, skips and errors."""

from __future__ import annotations

import csv

import pytest

import safewing as sw
from safewing.adapters.bluesky_bridge import bluesky_available
from safewing.cli import main
from safewing.compare import COLUMNS, GROUPS, compare, load_specs
from safewing.methods import METHODS
from safewing.methods.orca import OrcaMethod, orca_available
from safewing.methods.registry import with_settings

# BlueSky's state-based conflict detection builds numpy matrices (its code, not safewing's).
pytestmark = pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")

SMALL_CIRCLE = """\
name = "small-circle"
[sensing]
range = 350.0
[nominal]
kind = "heading"
speed = 20.0
[sim]
dt = 0.02
duration = 24.0
[formation]
kind = "circle"
count = 8
radius = 200.0
"""

ALL = ["safewing", "safewing-paper", "orca", "orca-native", "mvp", "unfiltered"]


@pytest.fixture(scope="module")
def small_circle(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "small-circle.toml"
    path.write_text(SMALL_CIRCLE)
    return path


@pytest.fixture(scope="module")
def compared(small_circle, tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "out"
    code = main(["compare", str(small_circle), "--methods", ",".join(ALL), "--out", str(out), "--quiet"])
    with open(out / "comparison.csv", newline="") as handle:
        reader = csv.DictReader(handle)
        rows = {row["method"]: row for row in reader}
        header = reader.fieldnames
    return code, out, header, rows


def _available(name):
    return METHODS[name]().available() is None


def test_compare_writes_one_row_per_available_method_with_the_table_columns(compared):
    code, out, header, rows = compared
    assert code == 0  # no safewing method below D_s
    assert header == [*COLUMNS, "notes"]
    expected = [m for m in ALL if _available(m)]
    assert list(rows) == expected
    assert {row["scenario"] for row in rows.values()} == {"small-circle"}
    text = (out / "comparison.md").read_text()
    assert "| scenario | method |" in text and "safewing compare" in text
    assert (out / "separation-small-circle.png").stat().st_size > 0
    for method in ALL:
        if not _available(method):
            assert f"skipped `{method}`" in text


@pytest.mark.parametrize(
    "method, eps, weights, clip, level, fallback",
    [("safewing", "auto", "range", True, False, None), ("safewing-paper", 0.0, "identity", False, True, "hold")],
)
def test_each_safewing_method_matches_a_direct_simulate_run(
    compared, small_circle, method, eps, weights, clip, level, fallback
):
    _, _, _, rows = compared
    scenario = with_settings(sw.load_scenario(str(small_circle)), eps, weights, clip, level, fallback)
    direct = sw.simulate(scenario)
    assert float(rows[method]["min_separation_m"]) == pytest.approx(float(direct.min_separation.min()), rel=1e-12)
    assert int(rows[method]["pairs_below_d_safe"]) == direct.stats["pairs_below_d_safe"] == 0


def test_unfiltered_circle_collides_and_arrives_on_time(compared):
    # Nominal flight points straight at the antipode at the cruise speed: delay ~ 0 (one step).
    _, _, _, rows = compared
    row = rows["unfiltered"]
    assert float(row["min_separation_m"]) < 1e-6 and int(row["pairs_below_d_safe"]) == 28
    assert float(row["arrival_fraction"]) == 1.0
    assert abs(float(row["max_delay_s"])) <= 0.021


@pytest.mark.skipif(orca_available() is not None, reason="pyrvo not installed")
def test_orca_rows_say_what_the_methods_are(compared):
    _, _, _, rows = compared
    assert int(rows["orca"]["actuator_violations"]) == 0  # projected onto the box
    assert int(rows["orca-native"]["actuator_violations"]) > 0  # holonomic
    assert float(rows["orca-native"]["arrival_fraction"]) == 0.0  # symmetric deadlock


def test_a_method_without_its_package_is_skipped_with_a_line(small_circle, monkeypatch):
    monkeypatch.setattr(OrcaMethod, "available", lambda self: "pyrvo is not installed (test)")
    scenario = sw.load_scenario(str(small_circle), ["sim.duration=1.0"])
    comparison = compare([scenario], ["unfiltered", "orca"])
    assert comparison.skipped == {"orca": "pyrvo is not installed (test)"}
    assert [row["method"] for row in comparison.rows] == ["unfiltered"]


def test_specs_groups_files_and_errors(small_circle):
    table = load_specs("table")
    assert [s.name for s in table] == list(GROUPS["table"])
    assert [s.count for s in table] == [20, 50, 100, 200, 100, 100, 100]
    assert {s.nominal.kind for s in table} == {"heading"} and {s.nominal.speed for s in table} == {20.0}
    assert [s.name for s in load_specs(f"circle-20, {small_circle}")] == ["circle-20", "small-circle"]
    with pytest.raises(sw.ScenarioError):
        load_specs(" , ")
    with pytest.raises(sw.ScenarioError):
        load_specs("circle-20,circle-20")


def test_cli_refuses_an_unknown_method(small_circle, tmp_path, capsys):
    assert main(["compare", str(small_circle), "--methods", "safewing,magic", "--out", str(tmp_path / "x")]) == 2
    assert "magic" in capsys.readouterr().err


@pytest.mark.skipif(bluesky_available() is not None, reason="bluesky-simulator not installed")
def test_mvp_row_has_the_same_summary_keys(compared):
    _, _, header, rows = compared
    row = rows["mvp"]
    assert all(row[key] != "" for key in ("min_separation_m", "pairs_below_d_safe", "throughput"))
    assert "zone 5 m" in row["notes"]


def test_bluesky_plugin_path_command_prints_the_plugin_file(capsys):
    assert main(["bluesky-plugin-path"]) == 0
    printed = capsys.readouterr().out.strip()
    assert printed.endswith("bluesky_plugin.py") and "def init_plugin" in open(printed).read()


def test_a_name_means_one_scenario_in_compare_and_run():
    from safewing.compare.harness import GROUPS, shipped_specs
    from safewing.scenarios import builtin_names, load_scenario

    assert not set(shipped_specs()) & set(builtin_names())  # no shipped spec shadows a built-in
    assert all(name in shipped_specs() for names in GROUPS.values() for name in names)
    (flown,) = load_specs("circle-20")
    assert flown == load_scenario("circle-20")
    (own,) = load_specs("cmp-circle-20")
    assert own.name == "cmp-circle-20" and own != flown


def test_a_scenario_name_from_someone_elses_file_names_no_path_and_is_drawn_as_text(tmp_path):
    # The name is untrusted: a "/" must not name a folder, a "$" must not reach mathtext (an
    # unbalanced \frac raised from savefig). The figure's file name keeps the safe characters and
    # a hash; a safe name keeps its file name.
    text = SMALL_CIRCLE.replace('name = "small-circle"', 'name = "../up/$\\\\frac{$ b"').replace(
        "duration = 24.0", "duration = 1.0"
    )
    spec = tmp_path / "odd.toml"
    spec.write_text(text)
    out = tmp_path / "out"
    assert main(["compare", str(spec), "--methods", "safewing", "--out", str(out), "--quiet"]) == 0
    figures = sorted(path.name for path in out.glob("separation-*.png"))
    assert len(figures) == 1 and figures[0].startswith("separation-_up__") and figures[0].endswith(".png")
    assert not (tmp_path / "up").exists()
