"""Animations: the number of frames and the size of the file."""

from __future__ import annotations

import pytest
from PIL import Image

from safewing.cli import main
from safewing.replay import write_animation
from safewing.replay.animate import animation_frames
from safewing.runs import load_run


def test_gif_has_one_frame_per_drawn_state(circle_run, tmp_path):
    result = load_run(circle_run)
    path = tmp_path / "run.gif"
    seen = []
    count = write_animation(result, path, stride=4, dpi=40, progress=lambda done, total: seen.append((done, total)))
    frames = animation_frames(result, stride=4)
    assert count == len(frames) == 16 and frames[-1] == len(result.times) - 1  # 0, 4, ..., 60
    assert seen[-1] == (16, 16) and len(seen) == 16
    with Image.open(path) as image:
        assert image.n_frames == 16 and image.size == (256, 256)
    assert 5_000 < path.stat().st_size < 2_000_000


def test_mp4_through_the_bundled_ffmpeg(circle_run, tmp_path, capsys):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    path = tmp_path / "run.mp4"
    expected = len(animation_frames(load_run(circle_run), max_frames=12))
    assert expected == 11  # 61 recorded states, every 6th: 0, 6, ..., 60
    assert main(["animate", str(circle_run), "--out", str(path), "--max-frames", "12", "--quiet"]) == 0
    assert "11 frames" in capsys.readouterr().out
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert frames == expected and 2_000 < path.stat().st_size < 2_000_000
    assert main(["animate", str(circle_run), "--out", str(path), "--max-frames", "12"]) == 2  # exists


def test_animate_refuses_an_unknown_format(circle_run, tmp_path, capsys):
    assert main(["animate", str(circle_run), "--out", str(tmp_path / "run.avi")]) == 2
    assert "expected a file ending in .gif or .mp4" in capsys.readouterr().err
