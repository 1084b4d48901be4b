"""Bad input, as a new user would type it: one line naming the key, exit 2, nothing changed.

Every command-line case asserts the exit code, a one-line message on stderr that names the key
or file, no traceback, and that no file in the working folder changed (an existing run folder,
the mission, the scenario files). Library cases assert the exception type and the key named.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

import safewing as sw
from safewing.campaign import Job
from safewing.cli import main
from safewing.errors import ParameterError, RunFolderError, ScenarioError, SensingRangeError
from safewing.runs import load_run
from safewing.scenarios import load_scenario

MISSION = """<?xml version="1.0"?>
<runscript name="tiny">
  <run start="0.0" end="2" dt="0.005" time_warp="0" enable_gui="false"/>
  <entity>
    <team_id>1</team_id>
    <x>-100</x><y>0</y><z>0</z><heading>0</heading>
    <autonomy>WaypointDispatcher</autonomy>
  </entity>
</runscript>
"""

#: (argv with {tmp} placeholders, the text the one-line message must contain)
CLI_CASES = [
    # scenario sources
    (["run", "no-such-scenario"], "no-such-scenario"),
    (["run", "{tmp}"], "no such file"),
    (["run", "{tmp}/syntax.toml"], "invalid TOML"),
    (["run", "{tmp}/unknown-section.toml"], "colours: unknown section"),
    (["run", "{tmp}/empty.toml"], "aircraft"),
    (["run", "{tmp}/same-position.toml"], "distinct"),
    (["run", "{tmp}/binary.toml"], "binary.toml"),
    (["check", "no-such-scenario"], "no-such-scenario"),
    # overrides: sections, keys, syntax
    (["run", "head-on", "--set", "nosection.key=1"], "unknown section"),
    (["run", "head-on", "--set", "sim.nokey=1"], "sim.nokey"),
    (["run", "head-on", "--set", "noequals"], "override"),
    (["run", "head-on", "--set", "aircraft[5].position=[0, 0, 0]"], "aircraft[5]"),
    (["run", "head-on", "--set", "aircraft[0].position=[0, 0]"], "aircraft[0].position"),
    (["run", "head-on", "--set", "aircraft[0].heading_deg=abc"], "heading_deg"),
    (["run", "head-on", "--set", 'name=""'], "name"),
    # values of every section
    (["run", "head-on", "--set", "sensing.range=300"], "318.4168"),
    (["run", "head-on", "--set", "sensing.range=-5"], "sensing.range"),
    (["run", "head-on", "--set", "sensing.range=far"], "sensing.range"),
    (["run", "head-on", "--set", "sim.dt=-1"], "sim.dt"),
    (["run", "head-on", "--set", "sim.dt=2", "--set", "sim.duration=1"], "sim.dt"),
    (["run", "head-on", "--set", "sim.duration=1e308"], "sim.duration"),
    (["run", "head-on", "--set", "sim.seed=99999999999999999999"], "sim.seed"),
    (["run", "head-on", "--set", "sim.seed=-1"], "sim.seed"),
    (["run", "head-on", "--set", "sim.seed=1.5"], "sim.seed"),
    (["run", "circle-20", "--set", "formation.radius=1e308"], "formation.radius"),
    (["run", "circle-20", "--set", "vehicle.climb_rate_max=1e308"], "vehicle.climb_rate_max"),
    (["run", "circle-20", "--set", "formation.count=1"], "formation.count"),
    (["run", "circle-20", "--set", "formation.kind=square"], "formation.kind"),
    (["run", "circle-20", "--set", "formation.size=100"], "formation.size"),
    (["run", "head-on", "--set", "barrier.kind=wiggle"], "barrier.kind"),
    (["run", "head-on", "--set", "barrier.delta=0"], "barrier.delta"),
    (["run", "head-on", "--set", "barrier.margin=1"], "barrier.margin"),
    (["run", "head-on", "--set", "barrier.sigma=0"], "barrier.sigma"),
    (["run", "head-on", "--set", "barrier.beta=1"], "barrier.beta"),
    (["run", "head-on", "--set", "barrier.eps=-1"], "barrier.eps"),
    (["run", "head-on", "--set", "barrier.eps=fast"], "barrier.eps"),
    (["run", "head-on", "--set", "barrier.d_safe=0"], "barrier.d_safe"),
    (["run", "head-on", "--set", "alpha.kind=quartic"], "alpha.kind"),
    (["run", "head-on", "--set", "alpha.gain=0"], "alpha.gain"),
    (["run", "head-on", "--set", "nominal.kind=zigzag"], "nominal.kind"),
    (["run", "head-on", "--set", "nominal.gain=0"], "nominal.gain"),
    (["run", "head-on", "--set", "nominal.speed=100"], "nominal.speed"),
    (["run", "head-on", "--set", "filter.mode=global"], "filter.mode"),
    (["run", "head-on", "--set", "filter.weights=heavy"], "filter.weights"),
    (["run", "head-on", "--set", "filter.clip_nominal=1"], "filter.clip_nominal"),
    (["run", "head-on", "--set", "vehicle.v_min=30"], "vehicle.v_min"),
    (["run", "head-on", "--set", "vehicle.turn_rate_max_deg=0"], "vehicle.turn_rate_max_deg"),
    (["run", "head-on", "--set", "vehicle.turn_rate_max_deg=nan"], "vehicle.turn_rate_max_deg"),
    # options
    (["run", "head-on", "--record-every", "0"], "--record-every"),
    (["run", "head-on", "--record-every", "x"], "--record-every: expected 'auto' or an integer >= 1, got 'x'"),
    (["run"], "required"),
    (["frobnicate"], "invalid choice"),
    # output folders
    (["run", "head-on", "--out", "{tmp}/previous"], "exists and is not empty"),
    (["run", "head-on", "--out", ""], "--out"),
    (["run", "head-on", "--out", "{tmp}/syntax.toml"], "expected a folder"),
    (["stress", "--quick", "--out", "{tmp}/previous"], "exists and is not empty"),
    (["stress", "--quick", "--out", "{tmp}/fresh", "--set", "sim.dt=0"], "sim.dt"),
    (["reproduce", "bogus", "--out", "{tmp}/fresh"], "invalid choice"),
    # sweeps
    (["sweep", "head-on", "--set", "sensing.range=330:340", "--out", "{tmp}/sweep"], "start:stop:count"),
    (["sweep", "head-on", "--set", "sensing.range=a:b:3", "--out", "{tmp}/sweep"], "numbers"),
    (["sweep", "head-on", "--set", "sensing.range=330:340:0", "--out", "{tmp}/sweep"], "count >= 1"),
    (["sweep", "head-on", "--set", "sensing.range=300:310:2", "--out", "{tmp}/sweep"], "sensing.range"),
    (["sweep", "head-on", "--set", "sensing.range=330:340:2", "--out", "{tmp}/sweep", "--workers", "0"], "--workers"),
    (["sweep", "head-on", "--set", "sensing.range=330:340:2"], "required"),
    # reading run folders
    (["plot", "{tmp}/nothing-here"], "expected"),
    (["plot", "{tmp}/damaged"], "damaged"),
    (["plot", "{tmp}/mismatched"], "does not match"),
    # missions
    (["convert", "{tmp}/syntax.toml", "--out", "{tmp}/x.toml"], "SOURCE"),
    (["convert", "{tmp}/tiny.xml", "--out", "{tmp}/tiny.xml"], "is the mission itself"),
    (["convert", "{tmp}/tiny.xml", "--out", "{tmp}/syntax.toml"], "exists"),
    (["convert", "{tmp}/broken.xml", "--out", "{tmp}/new.toml"], "broken.xml"),
    (["diagnose", "head-on", "--out", "{tmp}/fresh", "--window", "-1"], "--window"),
    (["diagnose", "head-on", "--out", "{tmp}/fresh", "--coupling-distance", "-5"], "--coupling-distance: expected"),
    (["diagnose", "head-on", "--out", "{tmp}/fresh", "--coupling-distance", "nan"], "got nan"),
    (["diagnose", "head-on", "--out", "{tmp}/fresh", "--coupling-time", "-1"], "--coupling-time: expected"),
    # runs the guarantee does not cover, or that would not fit
    (["run", "{tmp}/too-close.toml"], "--allow-unsafe-start"),
    (["run", "circle-200", "--set", "sim.duration=1e6"], "sim.duration"),
]


def snapshot(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.rglob("*") if p.is_file()
    }


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad-inputs")
    (tmp / "syntax.toml").write_text("[vehicle\n")
    (tmp / "unknown-section.toml").write_text("[colours]\nsky = 1\n")
    (tmp / "empty.toml").write_text("[sim]\nduration = 1.0\n")
    craft = "[[aircraft]]\nposition = [0.0, 0.0, 0.0]\nheading_deg = 0.0\ngoal = [100.0, 0.0, 0.0]\n"
    (tmp / "same-position.toml").write_text(craft + craft)
    (tmp / "too-close.toml").write_text(craft + craft.replace("[0.0, 0.0, 0.0]\nheading", "[3.0, 0.0, 0.0]\nheading"))
    (tmp / "binary.toml").write_bytes(bytes(range(256)))
    (tmp / "broken.xml").write_text("<runscript><entity>")
    (tmp / "tiny.xml").write_text(MISSION)
    assert main(["run", "head-on", "--out", str(tmp / "previous"), "--set", "sim.duration=1", "--quiet"]) == 0
    for name in ("damaged", "mismatched"):
        main(["run", "head-on", "--out", str(tmp / name), "--no-plots", "--set", "sim.duration=1", "--quiet"])
    data = (tmp / "damaged" / "trajectory.npz").read_bytes()
    (tmp / "damaged" / "trajectory.npz").write_bytes(data[: len(data) // 3])
    toml = tmp / "mismatched" / "scenario.toml"
    toml.write_text(toml.read_text().replace("duration = 1.0", "duration = 2.0"))
    return tmp


def test_there_are_at_least_sixty_command_line_cases():
    assert len(CLI_CASES) >= 60


@pytest.mark.parametrize("argv, expected", CLI_CASES, ids=[" ".join(a)[:60] for a, _ in CLI_CASES])
def test_bad_command_line_input(argv, expected, workspace, capsys, monkeypatch):
    monkeypatch.chdir(workspace)  # default run folders (runs/NAME) land here, not in the checkout
    argv = [a.replace("{tmp}", str(workspace)) for a in argv]
    before = snapshot(workspace)
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert expected in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert snapshot(workspace) == before
    assert not (workspace / "fresh").exists() and not (workspace / "sweep").exists()


PAPER = sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)


def _filter(**kwargs):
    turn = sw.TurnBarrier(PAPER)
    return sw.SafetyFilter(sw.SensorCompatible(turn, sensing_range=350.0), alpha=sw.Cubic(0.1), limits=PAPER, **kwargs)


LIBRARY_CASES = [
    (lambda: sw.FixedWingLimits(20.0, 10.0, 0.2, 3.9), ParameterError, "v_min"),
    (lambda: sw.TurnBarrier(PAPER, d_safe=-1.0), ParameterError, "d_safe"),
    (lambda: sw.SensorCompatible(sw.TurnBarrier(PAPER), sensing_range=300.0), SensingRangeError, "318.4168"),
    (lambda: sw.Cubic(-1.0), ParameterError, "gain"),
    (lambda: _filter(mode="global"), ParameterError, "mode"),
    (lambda: _filter()(np.zeros((2, 3)), np.zeros((2, 3))), ParameterError, "states"),
    (lambda: _filter()(np.full((2, 4), np.nan), np.zeros((2, 3))), ParameterError, "states"),
    (lambda: sw.step(np.zeros((2, 4)), np.full((2, 3), np.nan), 0.005), ParameterError, "inputs"),
    (lambda: sw.step(np.zeros((2, 4)), np.zeros((2, 3)), -1.0), ParameterError, "dt"),
    (
        lambda: sw.SafetyFilter(
            sw.TurnBarrier(PAPER), alpha=sw.Cubic(0.1), limits=sw.FixedWingLimits(10.0, 30.0, 0.3, 3.9)
        ),
        ParameterError,
        "limits",
    ),
    (lambda: sw.simulate(load_scenario("head-on"), record_every=0), ParameterError, "record_every"),
    (lambda: sw.simulate(load_scenario("head-on"), recorders=[object()]), ParameterError, "recorders"),
    (lambda: Job("head-on"), ParameterError, "scenario"),
    (lambda: load_run("/nonexistent/run"), RunFolderError, "run folder"),
    (lambda: load_scenario("head-on", ["sim.duration=abc"]), ScenarioError, "sim.duration"),
]


@pytest.mark.parametrize("call, error, key", LIBRARY_CASES, ids=[c[2] for c in LIBRARY_CASES])
def test_bad_library_input(call, error, key):
    with pytest.raises(error) as info:
        call()
    text = str(info.value)
    assert key in text and "\n" not in text
    assert isinstance(info.value, ValueError)
