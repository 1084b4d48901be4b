"""Animations of a run (GIF through Pillow, MP4 through the ffmpeg bundled with ``imageio-ffmpeg``).

The same scene as the HTML replay, drawn with matplotlib's object-oriented API: aircraft as
heading arrows coloured by filter status, fading trails, goals, losses of separation as red
rings, a clock. Nothing global is changed: the ffmpeg path is set in an ``rc_context``.
"""

from __future__ import annotations

import itertools
import math
import os
import secrets
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from ..errors import ParameterError
from ..plots import plot_regions, region_extent
from ..results import SimResult
from .html import STATUS_LABELS

__all__ = ["animation_frames", "write_animation"]

STATUS_COLOURS = ("#1f77b4", "#ff7f0e", "#9467bd", "#d62728", "#2ca02c")
_FORMATS = (".gif", ".mp4")
#: Each aircraft's trail is drawn as this many polylines of decreasing opacity.
TRAIL_PIECES = 6


def animation_frames(result: SimResult, stride: int | None = None, max_frames: int = 300) -> np.ndarray:
    """Indices of the recorded states drawn: every ``stride``-th (default: at most ``max_frames``) and the last.

    Returns
    -------
    ndarray (K,) int
    """
    recorded = len(result.times)
    if stride is None:
        if not isinstance(max_frames, int) or isinstance(max_frames, bool) or max_frames < 2:
            raise ParameterError(f"max_frames: expected an integer >= 2, got {max_frames!r}")
        stride = max(1, math.ceil((recorded - 1) / (max_frames - 1)))
    if not isinstance(stride, (int, np.integer)) or isinstance(stride, bool) or stride < 1:
        raise ParameterError(f"stride: expected an integer >= 1, got {stride!r}")
    # A stride beyond the recording keeps the first and the last state (and stays an integer).
    frames = np.arange(0, recorded, min(int(stride), max(recorded, 1)))
    return frames if frames[-1] == recorded - 1 else np.append(frames, recorded - 1)


#: What ``--out FILE.mp4`` needs and how to get it.
FFMPEG_HINT = "MP4 needs the ffmpeg of imageio-ffmpeg: pip install 'safewing[replay]' (or write a .gif)"


def _writer(path: Path, fps: int):
    from matplotlib import animation

    if path.suffix.lower() == ".gif":
        return animation.PillowWriter(fps=fps), {}
    try:
        import imageio_ffmpeg

        executable = imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError, OSError) as exc:
        raise ParameterError(f"--out {path.name}: {FFMPEG_HINT} ({type(exc).__name__}: {exc})") from None
    rc = {"animation.ffmpeg_path": executable}
    return animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"]), rc


def staging_path(path: Path) -> Path:
    """A fresh hidden sibling of ``path`` with the same suffix (the writers choose the format by it)."""
    token = f"{os.getpid()}.{secrets.token_hex(4)}"
    return path.with_name(f".{path.stem}.{token}.partial{path.suffix}")


def write_animation(
    result: SimResult,
    path: str | Path,
    *,
    fps: int = 20,
    stride: int | None = None,
    max_frames: int = 300,
    dpi: int = 100,
    trail_s: float = 15.0,
    progress: Callable[[int, int], None] | None = None,
) -> int:
    """Render a run to ``.gif`` or ``.mp4``; return the number of frames written.

    Parameters
    ----------
    result : SimResult
    path : path
        ``.gif`` (Pillow) or ``.mp4`` (H.264 through ``imageio_ffmpeg.get_ffmpeg_exe()``). The
        frames are written into a hidden sibling that replaces ``path`` only when complete: an
        error or an interrupt leaves a previous file byte-identical and no partial file.
    fps : int
        Frames per second of the file.
    stride, max_frames : int
        Which recorded states are drawn (:func:`animation_frames`).
    dpi : int
        Of the 6.4 x 6.4 inch figure.
    trail_s : float
        Length of the fading trails, s.
    progress : callable (done, total), optional
        Called after every frame.
    """
    path = Path(path)
    if path.suffix.lower() not in _FORMATS:
        raise ParameterError(f"--out: expected a file ending in {' or '.join(_FORMATS)}, got {str(path)!r}")
    if not isinstance(fps, int) or isinstance(fps, bool) or fps < 1:
        raise ParameterError(f"fps: expected an integer >= 1, got {fps!r}")
    frames = animation_frames(result, stride, max_frames)
    writer, rc = _writer(path, fps)  # before any drawing: a missing ffmpeg is said at once
    states, times = result.states, result.times
    count = states.shape[1]
    every = result.record_every
    status = result.status[np.minimum(frames, len(result.status) - 1)]  # kept at recorded steps
    d_safe = result.scenario.barrier.d_safe
    goals = result.scenario.goals()

    fig = Figure(figsize=(6.4, 6.4), dpi=dpi, layout="constrained")
    ax = fig.subplots()
    everything = np.concatenate([states[frames][:, :, :2].reshape(-1, 2), goals[:, :2]])
    regions = [item.region for item in result.scenario.geofences]
    if regions:  # the view takes in the geofences (a run without them as before)
        everything = np.concatenate([everything, *(region_extent(region) for region in regions if region.shape)])
    low, high = everything.min(axis=0), everything.max(axis=0)
    centre, span = 0.5 * (low + high), max(float((high - low).max()), 4 * d_safe) * 1.08
    ax.set_xlim(centre[0] - span / 2, centre[0] + span / 2)
    ax.set_ylim(centre[1] - span / 2, centre[1] + span / 2)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(result.scenario.name, parse_math=False)  # a name is untrusted text
    if regions:
        plot_regions(ax, regions)
    ax.plot(goals[:, 0], goals[:, 1], "x", color="0.6", ms=4)
    trails = LineCollection([], linewidths=0.8)
    ax.add_collection(trails)
    arrows = ax.quiver(
        states[0, :, 0], states[0, :, 1], np.cos(states[0, :, 2]), np.sin(states[0, :, 2]),
        color=[STATUS_COLOURS[s] for s in status[0]], angles="xy", pivot="middle", scale=40, width=0.006,
    )  # fmt: skip
    for code, label in enumerate(STATUS_LABELS):
        ax.plot([], [], "s", color=STATUS_COLOURS[code], label=label)
    ax.legend(loc="upper right", fontsize=7)
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9)
    loss_mask = result.min_separation < d_safe
    rings = ax.scatter([], [], s=160, facecolors="none", edgecolors="#d62728", linewidths=1.5)
    trail_frames = max(1, int(round(trail_s / max(times[1] - times[0], 1e-9)))) if len(times) > 1 else 1
    # Newest piece first: TRAIL_PIECES polylines per aircraft, each fainter than the last.
    fade = 0.6 * (1 - np.arange(TRAIL_PIECES) / TRAIL_PIECES)
    trail_colours = [(0.3, 0.45, 0.7, float(a)) for a in np.repeat(fade, count)]
    # Lay the figure out once; every frame then draws it once (no layout pass per frame).
    fig.canvas.draw()
    fig.set_layout_engine("none")

    from matplotlib import rc_context

    staging = staging_path(path)
    stopped: BaseException | None = None  # what stopped the frames (an interrupt), if anything
    try:
        with rc_context(rc), writer.saving(fig, str(staging), dpi):
            try:
                for done, frame in enumerate(frames):
                    trails.set_segments(_trail_pieces(states, frame, trail_frames))
                    trails.set_color(trail_colours)
                    now = states[frame]
                    arrows.set_offsets(now[:, :2])
                    arrows.set_UVC(np.cos(now[:, 2]), np.sin(now[:, 2]))
                    arrows.set_color([STATUS_COLOURS[s] for s in status[done]])
                    step = min(frame * every, len(loss_mask) - 1)
                    window = loss_mask[max(0, step - every) : step + every + 1]
                    rings.set_offsets(_closest_midpoint(now) if window.any() else np.empty((0, 2)))
                    clock.set_text(f"t = {times[frame]:.2f} s   min separation {result.min_separation[step]:.2f} m")
                    writer.grab_frame()
                    if progress is not None:
                        progress(done + 1, len(frames))
            except BaseException as exc:
                stopped = exc
                raise
        os.replace(staging, path)
    except BaseException as exc:
        staging.unlink(missing_ok=True)
        if stopped is not None and exc is not stopped:
            # The writer's complaint on the way out (ffmpeg stopped by the same Ctrl-C) is not the cause.
            raise stopped from None
        raise
    return len(frames)


def _trail_pieces(states: np.ndarray, frame: int, trail_frames: int) -> list[np.ndarray]:
    """The last ``trail_frames`` recorded positions before ``frame``, cut into :data:`TRAIL_PIECES` polylines.

    Returns ``TRAIL_PIECES * N`` arrays (newest piece of every aircraft first), each (k, 2); pieces
    share their end points so the trail is continuous.
    """
    first = max(0, frame - trail_frames)
    edges = np.linspace(frame, first, TRAIL_PIECES + 1).round().astype(int)
    pieces: list[np.ndarray] = []
    for newer, older in itertools.pairwise(edges):
        path = states[older : newer + 1, :, :2]
        pieces.extend(path[:, n] for n in range(states.shape[1]))
    return pieces


def _closest_midpoint(states: np.ndarray) -> np.ndarray:
    """Midpoint (1, 2) of the closest pair of one state (3-D distance)."""
    from scipy.spatial import cKDTree

    p = states[:, [0, 1, 3]]
    distance, index = cKDTree(p).query(p, k=2)
    i = int(np.argmin(distance[:, 1]))
    return (0.5 * (p[i] + p[int(index[i, 1])]))[None, :2]
