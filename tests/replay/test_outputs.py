"""Replay and animate refuse damaged replay arrays and never leave a half-written file (issue #32).

* the replay recorder's arrays of a run folder are input: offsets negative, too short or 2^40,
  pair or loss indices beyond the fleet are one line (exit 2), not a traceback or a huge read;
* ``--stride`` beyond the recording keeps the first and last frames (it was an IndexError);
* an interrupt (Ctrl-C, SIGTERM) leaves the previous ``.gif``/``.mp4``/``.html`` byte-identical and
  no partial file (the output is staged into a hidden sibling and renamed at the end);
* ``animate --out x.mp4`` without imageio-ffmpeg is a one-line install hint, exit 2.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from safewing.cli import main
from safewing.errors import ParameterError
from safewing.replay import write_animation, write_replay
from safewing.runs import load_run


def _damaged(source: Path, target: Path, key: str, change) -> Path:
    shutil.copytree(source, target)
    with np.load(source / "trajectory.npz") as data:
        arrays = {name: data[name] for name in data.files}
    arrays[f"extra__replay.{key}"] = change(arrays[f"extra__replay.{key}"])
    np.savez(target / "trajectory.npz", **arrays)
    return target


E = "(trajectory.npz): expected"
CASES = [
    ("offsets-negative", "frame_offsets", lambda a: a - 5, f"replay.frame_offsets {E} offsets"),
    ("offsets-short", "frame_offsets", lambda a: a[:3], f"replay.frame_offsets {E} shape (61,)"),
    ("offsets-2^40", "frame_offsets", lambda a: a + 2**40, "expected offsets rising from 0"),
    ("offsets-floats", "frame_offsets", lambda a: a.astype(float), f"replay.frame_offsets {E} integers"),
    ("pairs-index", "pairs", lambda a: a.astype(np.int64) + 20, f"replay.pairs {E} aircraft indices in [0, 19]"),
    ("pairs-shape", "pairs", lambda a: a[:, :1], f"replay.pairs {E} shape (M, 2)"),
    ("h-strings", "h", lambda a: a.astype(str), f"replay.h {E} numbers"),
    ("losses-index", "losses", lambda a: np.array([[0, 1, 1, 0, 99, 1.0, 0, 0]]), f"replay.losses {E} aircraft"),
    ("losses-nan", "losses", lambda a: np.array([[0, 1, 1, 0, 1, np.nan, 0, 0]]), f"replay.losses {E} finite"),
    ("closest-shape", "closest", lambda a: a[:3], f"replay.closest {E} shape (7,)"),
]  # fmt: skip


@pytest.mark.parametrize(("label", "key", "change", "message"), CASES, ids=[case[0] for case in CASES])
def test_damaged_replay_arrays_are_one_line(circle_run, tmp_path, capsys, label, key, change, message):
    folder = _damaged(circle_run, tmp_path / label, key, change)
    with pytest.raises(ParameterError) as caught:
        write_replay(load_run(folder), tmp_path / "lib.html")
    assert message in str(caught.value)
    out = tmp_path / "page.html"
    assert main(["replay", str(folder), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not out.exists() and not [p for p in tmp_path.iterdir() if ".partial" in p.name]


@pytest.mark.parametrize("stride", [10**20, 61, 10**6])
def test_a_stride_beyond_the_recording_keeps_the_first_and_last_frames(circle_run, tmp_path, capsys, stride):
    assert main(["replay", str(circle_run), "--out", str(tmp_path / "p.html"), "--stride", str(stride)]) == 0
    out = tmp_path / "a.gif"
    assert main(["animate", str(circle_run), "--out", str(out), "--stride", str(stride), "--quiet"]) == 0
    from PIL import Image

    with Image.open(out) as image:
        assert image.n_frames == 2


@pytest.mark.parametrize("value", [0, -1, 1.5, True])
def test_a_bad_stride_is_named(circle_run, tmp_path, value):
    result = load_run(circle_run)
    with pytest.raises(ParameterError, match="stride: expected an integer >= 1"):
        write_replay(result, tmp_path / "p.html", stride=value)
    with pytest.raises(ParameterError, match="stride: expected an integer >= 1"):
        write_animation(result, tmp_path / "a.gif", stride=value)


def _interrupt_after(frames: int):
    def progress(done, total):
        if done == frames:
            raise KeyboardInterrupt

    return progress


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_an_interrupted_animation_leaves_the_previous_file_byte_identical(circle_run, tmp_path, suffix):
    if suffix == ".mp4":
        pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / f"film{suffix}"
    out.write_bytes(b"the previous film")
    with pytest.raises(KeyboardInterrupt):
        write_animation(load_run(circle_run), out, dpi=40, progress=_interrupt_after(5))
    assert out.read_bytes() == b"the previous film"
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]
    fresh = tmp_path / f"new{suffix}"
    with pytest.raises(KeyboardInterrupt):
        write_animation(load_run(circle_run), fresh, dpi=40, progress=_interrupt_after(5))
    assert not fresh.exists() and sorted(p.name for p in tmp_path.iterdir()) == [out.name]


def test_an_interrupted_replay_page_leaves_the_previous_file_byte_identical(circle_run, tmp_path, monkeypatch):
    out = tmp_path / "page.html"
    out.write_text("the previous page")

    def interrupted(source, target):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_replay(load_run(circle_run), out)
    assert out.read_text() == "the previous page"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["page.html"]


@pytest.mark.parametrize(
    ("signal_number", "code"), [(signal.SIGINT, 130), pytest.param(signal.SIGTERM, 143, marks=pytest.mark.slow)]
)
def test_animate_force_killed_by_a_signal_keeps_the_previous_gif(circle_run, tmp_path, signal_number, code):
    out = tmp_path / "film.gif"
    out.write_bytes(b"the previous film")
    argv = ["animate", str(circle_run), "--out", str(out), "--force", "--stride", "1", "--quiet"]
    program = f"import sys; from safewing.cli import main; sys.exit(main({argv!r}))"
    for _ in range(5):  # a loaded machine can deliver the signal after the film is written: retry
        # SIGINT at its default disposition, as at a terminal (a test run in the background of a
        # non-interactive shell inherits it ignored).
        process = subprocess.Popen([sys.executable, "-c", program], stderr=subprocess.PIPE, text=True,
                                   preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and process.poll() is None:
            if [p for p in tmp_path.iterdir() if ".partial" in p.name]:  # the writer has started
                process.send_signal(signal_number)
                break
            time.sleep(0.005)
        _, err = process.communicate(timeout=120)
        if process.returncode != 0:
            break
        # Missed: the whole new film replaced the previous one, and no staging file is left.
        assert sorted(p.name for p in tmp_path.iterdir()) == ["film.gif"] and out.read_bytes()[:3] == b"GIF", err
        out.write_bytes(b"the previous film")
    assert process.returncode == code, err
    assert err.count("\n") == 1 and "nothing was written over" in err
    assert out.read_bytes() == b"the previous film"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["film.gif"]


def test_mp4_without_imageio_ffmpeg_is_an_install_hint(circle_run, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import imageio_ffmpeg -> ImportError
    out = tmp_path / "film.mp4"
    assert main(["animate", str(circle_run), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'safewing[replay]'" in err
    assert list(tmp_path.iterdir()) == []
