"""The authors' SCRIMMAGE missions through the command line (read from ../shared, skipped when absent)."""

import json
from pathlib import Path

import numpy as np
import pytest

from safewing.cli import main

MISSIONS = Path(__file__).resolve().parents[2].parent / "shared" / "reference" / "missions"
pytestmark = pytest.mark.skipif(not MISSIONS.is_dir(), reason="../shared/reference/missions is not present")


def test_sensing_mission_runs_safely(tmp_path, capsys):
    out = tmp_path / "sensing"
    assert (
        main(
            [
                "run",
                str(MISSIONS / "barrier_certs_sensing.xml"),
                "--out",
                str(out),
                "--no-plots",
                "--record-every",
                "50",
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["aircraft"] == 20 and summary["sensing_range_m"] == 350.0 and summary["steps"] == 24000
    assert summary["min_separation_m"] >= 5.0 and summary["infeasible_steps"] == 0
    warning = capsys.readouterr().err
    assert warning.count("warning: ignored mission tags") == 1


def test_converted_toml_reproduces_the_xml_run(tmp_path):
    mission = MISSIONS / "barrier_certs.xml"
    toml = tmp_path / "converted.toml"
    assert main(["convert", str(mission), "--out", str(toml)]) == 0
    common = ["--no-plots", "--set", "sim.duration=6"]
    assert main(["run", str(mission), "--out", str(tmp_path / "xml"), *common]) == 0
    assert main(["run", str(toml), "--out", str(tmp_path / "toml"), *common]) == 0
    with np.load(tmp_path / "xml" / "trajectory.npz") as a, np.load(tmp_path / "toml" / "trajectory.npz") as b:
        assert np.array_equal(a["states"], b["states"])
        assert np.array_equal(a["u_safe"], b["u_safe"])


@pytest.mark.parametrize(
    "text, expected",
    [
        ("<runscript><run dt='0.005' end='1'", "XML"),
        ("<runscript><seed>1</seed></runscript>", "run"),
        (None, "calc_type"),
    ],
)
def test_bad_missions_exit_2(tmp_path, capsys, text, expected):
    path = tmp_path / "bad.xml"
    if text is None:
        text = (
            (MISSIONS / "barrier_certs.xml")
            .read_text()
            .replace("<calc_type>turn</calc_type>", "<calc_type>spiral</calc_type>")
        )
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert expected.lower() in err.lower() and len(err.strip().splitlines()) == 1


#: Every mission of the authors' repository, what it is, and whether it makes a safety claim
#: (the example mission starts with h < 0 on all three pairs and two aircraft exactly D_s apart:
#: it needs --allow-unsafe-start and proves nothing; the two start_on_* missions never interact).
ALL_MISSIONS = {
    "barrier_certs.xml": ("claim", []),
    "barrier_certs_example.xml": ("no claim", ["--allow-unsafe-start"]),
    "barrier_certs_sensing.xml": ("claim", []),
    "barrier_certs_sensing_ex1.xml": ("claim", []),
    "barrier_certs_sensing_ex2.xml": ("claim", []),
    "barrier_certs_start_on_left.xml": ("claim", []),
    "barrier_certs_start_on_right.xml": ("claim", []),
}


def run_mission(tmp_path, name, extra, *more):
    out = tmp_path / name.removesuffix(".xml")
    code = main(["run", str(MISSIONS / name), "--out", str(out), "--no-plots", "--quiet", "--record-every", "100",
                 *extra, *more])  # fmt: skip
    return code, json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("name", sorted(ALL_MISSIONS))
def test_every_authors_mission_runs_briefly(tmp_path, name):
    claim, extra = ALL_MISSIONS[name]
    code, summary = run_mission(tmp_path, name, extra, "--set", "sim.duration=3")
    assert code in (0, 1) and summary["steps"] > 0
    if claim == "claim":
        assert code == 0 and summary["min_separation_m"] >= summary["d_safe_m"]


def test_the_example_mission_is_refused_without_the_unsafe_start_flag(tmp_path, capsys):
    assert main(["run", str(MISSIONS / "barrier_certs_example.xml"), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "expected a safe start" in err and "--allow-unsafe-start" in err


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(ALL_MISSIONS))
def test_every_authors_mission_runs_in_full(tmp_path, name):
    claim, extra = ALL_MISSIONS[name]
    code, summary = run_mission(tmp_path, name, extra)
    if claim == "claim":
        assert code == 0 and summary["min_separation_m"] >= summary["d_safe_m"]
