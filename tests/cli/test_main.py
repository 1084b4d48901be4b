"""The command line's entry point and error policy (``safewing.cli``): help, one-line bad input, exit 2."""

import subprocess
import sys

import pytest

from safewing.cli import main


def test_help_works_and_exits_zero(capsys):
    assert main(["--help"]) == 0
    assert "reproduce" in capsys.readouterr().out
    completed = subprocess.run([sys.executable, "-m", "safewing", "--help"], capture_output=True, text=True)
    assert completed.returncode == 0 and "run" in completed.stdout


BAD_INPUTS = [
    (["run", "no-such-scenario"], "no-such-scenario"),
    (["run", "head-on", "--set", "barrier.delta=-1"], "barrier.delta"),
    (["run", "head-on", "--set", "sensing.range=300"], "318.4168"),
    (["run", "head-on", "--set", "sim.dt=0"], "sim.dt"),
    (["run", "head-on", "--set", "vehicle.v_min=30"], "v_min"),
    (["run", "head-on", "--set", "barrier.colour=1"], "colour"),
    (["run", "head-on", "--set", "filter.mode=central"], "filter.mode"),
    (["check", "head-on", "--set", "barrier.kind=spiral"], "barrier.kind"),
    (["sweep", "head-on", "--set", "sensing.range=1:2", "--out", "/tmp/x"], "start:stop:count"),
    (["frobnicate"], "invalid choice"),
    (["run"], "required"),
]


@pytest.mark.parametrize("argv, expected", BAD_INPUTS)
def test_bad_input_exits_2_with_one_line(argv, expected, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert expected in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_bad_scenario_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle]\nv_min = 'fast'\n")
    assert main(["check", str(bad)]) == 2
    assert "vehicle.v_min" in capsys.readouterr().err
    broken = tmp_path / "broken.toml"
    broken.write_text("[vehicle\n")
    assert main(["check", str(broken)]) == 2


def test_ctrl_c_while_the_commands_load_is_one_line(monkeypatch, capsys):
    # The command groups (numpy, numba's cache set-up) load inside main's error policy.
    import importlib

    import safewing.cli as cli

    real = importlib.import_module

    def interrupted(name, package=None):
        if package == "safewing.cli":
            raise KeyboardInterrupt
        return real(name, package)

    monkeypatch.setattr(cli.importlib, "import_module", interrupted)
    assert cli.main(["list"]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "interrupted" in err and "Traceback" not in err


def test_version_prints_the_package_version(capsys):
    import safewing
    from safewing.cli import main

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"safewing {safewing.__version__}"
