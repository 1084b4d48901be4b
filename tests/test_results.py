"""Run folders read back (:meth:`SimResult.load`, :func:`safewing.runs.load_run`) refuse damaged arrays.

Issue #32: every case below used to be a traceback (exit 3), a 72.8 TiB allocation, or a run
folder silently accepted (NaN states plotted, a vector seed read as its first entry). Each is
now a :class:`RunFolderError` naming the file and the array, at the library and through
``safewing plot`` / ``replay`` / ``animate`` (exit 2, one line on stderr).
"""

from __future__ import annotations

import io
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

import safewing as sw
from safewing.cli import main
from safewing.errors import RunFolderError
from safewing.runs import load_run, write_run


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    scenario = sw.load_scenario("head-on", ["sim.duration=0.5"])
    folder = tmp_path_factory.mktemp("results") / "run"
    write_run(sw.simulate(scenario, record_every=5), folder, figures=False)
    return folder


def _arrays(folder: Path) -> dict[str, np.ndarray]:
    with np.load(folder / "trajectory.npz") as data:
        return {key: data[key] for key in data.files}


def _copy(source: Path, target: Path, change=None) -> Path:
    shutil.copytree(source, target)
    if change is not None:
        arrays = _arrays(source)
        change(arrays)
        np.savez(target / "trajectory.npz", **arrays)
    return target


def _with_header(folder: Path, key: str, shape: tuple[int, ...]) -> None:
    """Rewrite ``key`` with a header claiming ``shape`` over the real (small) data."""
    arrays = _arrays(folder)
    with zipfile.ZipFile(folder / "trajectory.npz", "w") as archive:
        for name, array in arrays.items():
            body = io.BytesIO()
            if name == key:
                header = {"descr": "<f8", "fortran_order": False, "shape": shape}
                np.lib.format.write_array_header_1_0(body, header)
                body.write(array.astype("<f8").tobytes())
            else:
                np.lib.format.write_array(body, array, allow_pickle=False)
            archive.writestr(f"{name}.npy", body.getvalue())


def _put(key, value):
    def change(arrays):
        arrays[key] = value(arrays[key]) if callable(value) else value

    return change


def _poke(value):
    def change(array):
        array = array.astype(float).copy()
        array.flat[3] = value
        return array

    return change


#: (label, change of the arrays, what the one-line message must say)
CASES = [
    ("states-nan", _put("states", _poke(np.nan)), "'states': expected finite numbers, got np.float64(nan)"),
    ("states-inf", _put("states", _poke(np.inf)), "'states': expected finite numbers"),
    ("states-strings", _put("states", lambda a: a.astype(str)), "'states': expected real numbers, got dtype <U"),
    ("states-bools", _put("states", lambda a: a.astype(bool)), "'states': expected real numbers, got dtype bool"),
    ("states-complex", _put("states", lambda a: a.astype(complex)), "expected real numbers, got dtype complex128"),
    ("times-nan", _put("times", _poke(np.nan)), "'times': expected finite numbers"),
    ("u-safe-strings", _put("u_safe", lambda a: a.astype(str)), "'u_safe': expected real numbers"),
    ("u-nominal-inf", _put("u_nominal", _poke(np.inf)), "'u_nominal': expected finite numbers"),
    ("status-floats", _put("status", lambda a: a + 0.5), "'status': expected integers, got dtype float64"),
    ("status-code", _put("status", lambda a: a + 9), "'status': expected filter status codes 0..4, got 9"),
    ("neighbours-complex", _put("neighbours", lambda a: a.astype(complex)), "'neighbours': expected integers"),
    ("min-separation-nan", _put("min_separation", _poke(np.nan)), "'min_separation': expected numbers (inf"),
    ("min-barrier-bools", _put("min_barrier", lambda a: a > 0), "'min_barrier': expected real numbers"),
    ("seed-vector", _put("seed", np.array([1, 2])), "'seed': expected one number, got an array of shape (2,)"),
    ("seed-float", _put("seed", np.array(1.5)), "'seed': expected an integer, got dtype float64"),
    ("seed-negative", _put("seed", np.array(-4)), "'seed': expected an integer >= 0, got -4"),
    ("record-every-vector", _put("record_every", np.array([5, 5])), "'record_every': expected one number"),
    ("record-every-zero", _put("record_every", np.array(0)), "'record_every': expected an integer >= 1, got 0"),
    ("record-every-string", _put("record_every", np.array("5")), "'record_every': expected an integer, got dtype"),
    ("wall-time-string", _put("wall_time_s", np.array("x")), "'wall_time_s': expected a real number"),
    ("pairs-floats", _put("sensed_pairs", lambda a: a.astype(float)), "'sensed_pairs': expected integers"),
    ("pairs-index", _put("sensed_pairs", np.array([[0, 0, 9]], dtype=np.int32)), "expected aircraft indices below 2"),
    ("pairs-shape", _put("sensed_pairs", lambda a: a[:, :2]), "sensed_pairs has shape"),
    ("stat-complex", _put("stat_fallback_steps", np.array(1 + 2j)), "'stat_fallback_steps': expected numbers, bools"),
    ("missing-times", lambda arrays: arrays.pop("times"), "expected an array 'times', the file has none"),
]


@pytest.mark.parametrize(("label", "change", "message"), CASES, ids=[case[0] for case in CASES])
def test_a_damaged_array_is_refused_naming_it(tmp_path, run_folder, label, change, message):
    folder = _copy(run_folder, tmp_path / label, change)
    with pytest.raises(RunFolderError) as caught:
        load_run(folder)
    assert message in str(caught.value)
    assert str(folder / "trajectory.npz") in str(caught.value)


@pytest.mark.parametrize("command", ["plot", "replay", "animate"])
@pytest.mark.parametrize(
    ("label", "change", "message"), CASES[:3] + CASES[13:15], ids=[c[0] for c in CASES[:3] + CASES[13:15]]
)
def test_the_commands_that_read_a_run_folder_exit_2_with_one_line(
    tmp_path, run_folder, capsys, command, label, change, message
):
    folder = _copy(run_folder, tmp_path / label, change)
    argv = {
        "plot": ["plot", str(folder)],
        "replay": ["replay", str(folder), "--out", str(tmp_path / "page.html")],
        "animate": ["animate", str(folder), "--out", str(tmp_path / "film.gif"), "--quiet"],
    }[command]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("safewing: error: ") and message in err
    assert not (tmp_path / "page.html").exists() and not (tmp_path / "film.gif").exists()


@pytest.mark.parametrize(("key", "shape"), [("states", (10**13,)), ("min_separation", (2**40, 3))])
def test_a_header_claiming_more_than_the_file_holds_is_refused_before_allocating(
    tmp_path, run_folder, capsys, key, shape
):
    # 1e13 float64 values would be a 72.8 TiB allocation; the header is read and refused first.
    folder = _copy(run_folder, tmp_path / "lie")
    _with_header(folder, key, shape)
    with pytest.raises(RunFolderError, match=rf"damaged: array '{key}' claims shape .* expected at most the \d+ bytes"):
        load_run(folder)
    assert main(["replay", str(folder), "--out", str(tmp_path / "page.html")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_more_than_the_read_ceiling_is_refused(tmp_path, run_folder, monkeypatch):
    import safewing.results

    monkeypatch.setattr(safewing.results, "MAX_READ_BYTES", 1000)
    with pytest.raises(RunFolderError, match="expected at most .* GiB of arrays"):
        load_run(run_folder)
    assert safewing.results.MAX_READ_BYTES == 1000  # the ceiling is a module constant (8 GiB by default)


def test_the_intact_folder_still_loads_bit_for_bit(run_folder):
    result = load_run(run_folder)
    arrays = _arrays(run_folder)
    for name in sw.SimResult.ARRAYS:
        np.testing.assert_array_equal(getattr(result, name), arrays[name])
    assert result.seed == int(arrays["seed"]) and result.record_every == 5
    assert result.stats["engine"] in ("compiled", "reference")
