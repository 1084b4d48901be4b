"""``rgb_array`` frames of an environment (matplotlib's Agg canvas, object-oriented API only)."""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .core import Fleet

__all__ = ["FrameRenderer", "HumanWindow"]


class FrameRenderer:
    """Draws a fleet from above into an (H, W, 3) uint8 array.

    Parameters
    ----------
    size : int
        Frame side, pixels (the frame is square).
    """

    def __init__(self, size: int = 480):
        dpi = 80
        self.figure = Figure(figsize=(size / dpi, size / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        self.ax = self.figure.add_axes((0.13, 0.09, 0.83, 0.85))
        self.extent: tuple[float, float, float, float] | None = None

    def start(self, fleet: Fleet) -> None:
        """Fix the view for an episode: the box around the starts and the goals, plus a margin."""
        points = np.vstack([fleet.states[:, :2], fleet.goals[:, :2]])
        low, high = points.min(axis=0), points.max(axis=0)
        centre = 0.5 * (low + high)
        half = 0.5 * max(float(np.max(high - low)), 50.0) * 1.1
        self.extent = (centre[0] - half, centre[0] + half, centre[1] - half, centre[1] + half)

    def frame(self, fleet: Fleet, time: float, title: str = "") -> np.ndarray:
        """The current picture, shape (H, W, 3) uint8: flying aircraft with headings, goals, departed."""
        if self.extent is None:
            self.start(fleet)
        ax = self.ax
        ax.clear()
        flying = fleet.active
        x = fleet.states
        ax.scatter(fleet.goals[:, 0], fleet.goals[:, 1], marker="x", s=18, color="0.6", label="goals")
        if (~flying).any():
            ax.scatter(x[~flying, 0], x[~flying, 1], s=10, color="0.75", label="arrived")
        if flying.any():
            ax.quiver(
                x[flying, 0],
                x[flying, 1],
                np.cos(x[flying, 2]),
                np.sin(x[flying, 2]),
                color="tab:blue",
                angles="xy",
                pivot="middle",
                width=0.006,
                scale=30,
            )
        left, right, bottom, top = cast(tuple[float, float, float, float], self.extent)  # set by start() above
        ax.set_xlim(left, right)
        ax.set_ylim(bottom, top)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{title}  t = {time:.1f} s".strip(), fontsize=9, parse_math=False)
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


class HumanWindow:
    """``render_mode = "human"``: the frames shown in a matplotlib window as the episode runs.

    The window is pyplot's (imported only in this mode); with a non-interactive backend
    (``MPLBACKEND=Agg``, a machine without a display) the frames are drawn and nothing is shown.

    Parameters
    ----------
    fps : float
        Frames per second the window aims at (``metadata["render_fps"]``).
    """

    def __init__(self, fps: float):
        import matplotlib.pyplot as plt

        self.plt, self.pause = plt, 1.0 / fps
        self.figure = plt.figure("safewing")
        self.image: Any = None  # the AxesImage, once the first frame is shown

    def show(self, frame: np.ndarray) -> None:
        """Put a frame (H, W, 3) uint8 in the window."""
        if self.image is None:
            ax = self.figure.add_axes((0, 0, 1, 1))
            ax.set_axis_off()
            self.image = ax.imshow(frame)
        else:
            self.image.set_data(frame)
        self.figure.canvas.draw_idle()
        if self.figure.canvas.manager is not None and self.plt.isinteractive():
            self.plt.pause(self.pause)
        else:
            self.figure.canvas.flush_events()

    def close(self) -> None:
        """Close the window."""
        self.plt.close(self.figure)
