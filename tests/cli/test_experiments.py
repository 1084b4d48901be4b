"""The commands over ``safewing.experiments`` (``safewing.cli.experiments``)."""

import json

import pytest

from safewing import experiments
from safewing.cli import main


@pytest.fixture
def fake_experiments(monkeypatch):
    """``reproduce`` over stand-in experiments whose runs report a chosen D_s and minimum separation."""
    flown = {}

    def sensing_sweep(out, executor=None, progress=None):
        unlimited = {"min_separation_m": 10.0, "d_safe_m": flown["d_safe"]}
        (out / "sensing_sweep_unlimited.json").write_text(json.dumps(unlimited))
        return [{"min_separation_m": 10.0}, {"min_separation_m": flown["separation"]}]

    def twenty(out, executor=None, progress=None):
        limited = {"min_separation_m": flown["separation"], "d_safe_m": flown["d_safe"]}
        return {"limited": limited, "unlimited": {"min_separation_m": 10.0, "d_safe_m": flown["d_safe"]}}

    def write_report(out, *numbers):
        (out / "report.md").write_text("report\n")
        return out / "report.md"

    monkeypatch.setattr(experiments, "sensing_sweep", sensing_sweep)
    monkeypatch.setattr(experiments, "twenty", twenty)
    monkeypatch.setattr(experiments, "write_report", write_report)
    return flown


@pytest.mark.parametrize("experiment", ["sensing-sweep", "twenty"])
@pytest.mark.parametrize(
    "d_safe, separation, code",
    [
        (3.0, 4.0, 0),  # below 5 m but above this scenario's D_s: safe
        (8.0, 6.0, 1),  # above 5 m but below this scenario's D_s: unsafe
        (5.0, 4.9, 1),
        (5.0, 5.0, 0),
    ],
)
def test_reproduce_judges_separation_against_the_runs_d_safe(
    fake_experiments, tmp_path, capsys, experiment, d_safe, separation, code
):
    fake_experiments.update(d_safe=d_safe, separation=separation)
    assert main(["reproduce", experiment, "--out", str(tmp_path / "out"), "--quiet", "--workers", "1"]) == code
    assert capsys.readouterr().out == f"wrote {tmp_path / 'out' / 'report.md'}\n"
