"""Outputs replaced whole or not at all (issue #32): ``plot``, ``sweep --force`` and
``compare --force`` interrupted leave the previous output byte for byte and no partial file;
``--force`` never replaces a folder the command did not make."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from safewing import _atomic
from safewing.cli import main
from safewing.errors import RunFolderError

TWO_AIRCRAFT = """\
name = "pair"
[sim]
duration = 1.0
[[aircraft]]
position = [0, 0, 0]
heading_deg = 0
goal = [500, 0, 0]
[[aircraft]]
position = [400, 0, 0]
heading_deg = 180
goal = [-100, 0, 0]
"""


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (names relative to it) with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def leftovers(folder: Path) -> list[str]:
    """Temporary names left in ``folder`` or beside it."""
    places = [folder, folder.parent]
    return sorted(
        p.name for place in places for p in place.iterdir() if ".partial" in p.name or p.name.endswith(".old")
    )


def interrupt_after_half(write_name: str):
    """A replacement for a writer of ``write_name`` (a path argument first) that writes half a
    file, then raises KeyboardInterrupt: the interrupt arrives mid-write."""

    def interrupted(*args, **kwargs):
        path = next(a for a in (*args, *kwargs.values()) if isinstance(a, (str, Path)))
        Path(path).write_bytes(b"\x89PNG half a file")
        raise KeyboardInterrupt

    interrupted.__name__ = write_name
    return interrupted


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("scenario") / "pair.toml"
    path.write_text(TWO_AIRCRAFT)
    return path


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory, scenario_file) -> Path:
    out = tmp_path_factory.mktemp("run") / "pair"
    assert main(["run", str(scenario_file), "--out", str(out), "--quiet"]) == 0
    return out


def test_plot_interrupted_mid_figure_keeps_every_previous_figure(run_folder, tmp_path, monkeypatch, capsys):
    folder = tmp_path / "pair"
    shutil.copytree(run_folder, folder)
    before = snapshot(folder)
    monkeypatch.setattr("safewing.plots.save_figure", interrupt_after_half("save_figure"))
    assert main(["plot", str(folder)]) == 130
    assert snapshot(folder) == before
    assert leftovers(folder) == []
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("safewing: interrupted")


def test_plot_redraws_the_same_figures(run_folder, tmp_path):
    folder = tmp_path / "pair"
    shutil.copytree(run_folder, folder)
    before = snapshot(folder)
    assert main(["plot", str(folder)]) == 0
    assert snapshot(folder) == before and leftovers(folder) == []


@pytest.fixture(scope="module")
def sweep_folder(tmp_path_factory, scenario_file) -> Path:
    out = tmp_path_factory.mktemp("sweep") / "sweep"
    argv = ["sweep", str(scenario_file), "--set", "sensing.range=400:500:2", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    return out


def sweep_argv(scenario_file: Path, out: Path) -> list[str]:
    return ["sweep", str(scenario_file), "--set", "sensing.range=600:700:2", "--out", str(out), "--force", "--quiet"]


@pytest.mark.parametrize("writer", ["safewing.cli.runs.save_figure", "safewing.cli.runs.write_csv"])
def test_sweep_force_interrupted_keeps_the_previous_sweep(sweep_folder, scenario_file, tmp_path, monkeypatch, writer):
    folder = tmp_path / "sweep"
    shutil.copytree(sweep_folder, folder)
    before = snapshot(folder)
    monkeypatch.setattr(writer, interrupt_after_half(writer))
    assert main(sweep_argv(scenario_file, folder)) == 130
    assert snapshot(folder) == before
    assert leftovers(folder) == []


def test_sweep_force_replaces_its_own_folder_whole(sweep_folder, scenario_file, tmp_path):
    folder = tmp_path / "sweep"
    shutil.copytree(sweep_folder, folder)
    assert main(sweep_argv(scenario_file, folder)) == 0
    assert sorted(snapshot(folder)) == ["sweep.csv", "sweep.png"]
    assert "600" in (folder / "sweep.csv").read_text() and leftovers(folder) == []


@pytest.mark.parametrize(
    "foreign",
    [
        {"campaign.sqlite": b"SQLite format 3\x00", "spec.toml": b'name = "mine"\n'},
        {"sweep.csv": b"a\n", "notes.txt": b"my own notes\n"},
    ],
)
def test_sweep_force_refuses_a_folder_it_did_not_make(scenario_file, tmp_path, capsys, foreign):
    folder = tmp_path / "mine"
    folder.mkdir()
    for name, data in foreign.items():
        (folder / name).write_bytes(data)
    before = snapshot(folder)
    assert main(sweep_argv(scenario_file, folder)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not replaced, even with --force" in err[0], err
    assert snapshot(folder) == before and leftovers(folder) == []


def compare_argv(scenario_file: Path, out: Path, *extra: str) -> list[str]:
    return ["compare", str(scenario_file), "--methods", "safewing", "--out", str(out), "--quiet", *extra]


@pytest.fixture(scope="module")
def comparison_folder(tmp_path_factory, scenario_file) -> Path:
    out = tmp_path_factory.mktemp("compare") / "cmp"
    assert main(compare_argv(scenario_file, out)) == 0
    return out


@pytest.mark.parametrize("writer", ["safewing.compare.harness.write_csv", "matplotlib.figure.Figure.savefig"])
def test_compare_force_interrupted_keeps_the_previous_comparison(
    comparison_folder, scenario_file, tmp_path, monkeypatch, writer
):
    folder = tmp_path / "cmp"
    shutil.copytree(comparison_folder, folder)
    before = snapshot(folder)
    monkeypatch.setattr(writer, interrupt_after_half(writer))
    assert main(compare_argv(scenario_file, folder, "--force")) == 130
    assert snapshot(folder) == before
    assert leftovers(folder) == []


def test_compare_force_refuses_a_folder_holding_user_files(scenario_file, tmp_path, capsys):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "comparison.md").write_text("my draft\n")
    (folder / "thesis.tex").write_text("\\documentclass{article}\n")
    before = snapshot(folder)
    assert main(compare_argv(scenario_file, folder, "--force")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "thesis.tex" in err[0] and "not replaced" in err[0], err
    assert snapshot(folder) == before


def test_compare_prints_rounded_numbers(comparison_folder, scenario_file, tmp_path, capsys):
    assert main(compare_argv(scenario_file, tmp_path / "cmp")[:-1]) == 0
    line = next(line for line in capsys.readouterr().err.splitlines() if line.startswith("pair safewing:"))
    # "min separation 123.456 m, 0 pairs below D_s, arrived 1.000, mean delay 0.00 s, 4567 aircraft-steps/s"
    import re

    numbers = re.findall(r"\d+\.\d+", line)
    assert numbers and all(len(n.split(".")[1]) <= 3 for n in numbers), line
    table = (tmp_path / "cmp" / "comparison.md").read_text()
    assert not re.search(r"\d\.\d{5,}", table), table


def test_staged_folder_error_leaves_the_folder(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "a.csv").write_text("old\n")
    with pytest.raises(RuntimeError), _atomic.staged_folder(folder, ("*.csv",), "test") as staging:
        (staging / "a.csv").write_text("new\n")
        raise RuntimeError("boom")
    assert (folder / "a.csv").read_text() == "old\n" and leftovers(folder) == []


def test_check_replaceable_names_the_foreign_files(tmp_path):
    (tmp_path / "ledger.sqlite").write_text("")
    with pytest.raises(RunFolderError, match=r"ledger\.sqlite"):
        _atomic.check_replaceable(tmp_path, ("sweep.csv",), "safewing sweep")


SIGTERM_DRIVER = """\
import sys, time
from pathlib import Path
import safewing.plots
from safewing.cli import main

def slow_save(fig, path, dpi=110):
    Path(path).write_bytes(b"\\x89PNG half a file")
    print("HALF", flush=True)
    time.sleep(60)

safewing.plots.save_figure = slow_save
sys.exit(main(["plot", sys.argv[1]]))
"""


def test_plot_sent_sigterm_mid_figure_keeps_every_previous_figure(run_folder, tmp_path):
    folder = tmp_path / "pair"
    shutil.copytree(run_folder, folder)
    before = snapshot(folder)
    driver = tmp_path / "driver.py"
    driver.write_text(textwrap.dedent(SIGTERM_DRIVER))
    src = Path(__file__).resolve().parents[1] / "src"
    process = subprocess.Popen(
        [sys.executable, str(driver), str(folder)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**__import__("os").environ, "PYTHONPATH": str(src)},
    )
    try:
        assert process.stdout is not None and process.stdout.readline().strip() == "HALF"
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 143, err
    assert err.strip().splitlines() == [err.strip()] and err.startswith("safewing: terminated")
    assert snapshot(folder) == before
    assert leftovers(folder) == []


def test_diagnose_force_interrupted_keeps_the_previous_diagnosis(scenario_file, tmp_path, monkeypatch, capsys):
    from safewing import experiments

    out = tmp_path / "diag"
    assert main(["diagnose", str(scenario_file), "--out", str(out)]) in (0, 1)
    before = snapshot(out)
    real = experiments.diagnose_run

    def interrupted(source, overrides, folder, *rest):
        real(source, overrides, folder, *rest)  # every file written into the staging folder ...
        raise KeyboardInterrupt  # ... then Ctrl-C before the swap

    monkeypatch.setattr(experiments, "diagnose_run", interrupted)
    capsys.readouterr()
    assert main(["diagnose", str(scenario_file), "--out", str(out), "--force"]) == 130
    assert snapshot(out) == before and leftovers(tmp_path) == []


def test_stress_and_reproduce_refuse_a_folder_they_did_not_make(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    for command in (["stress", "--quick"], ["reproduce", "examples"]):
        assert main([*command, "--out", str(out), "--force"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "notes.txt" in err
    assert (out / "notes.txt").read_text() == "mine"
