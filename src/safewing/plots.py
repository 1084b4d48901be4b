"""Figures of a run and of a sweep. Every function draws on the ``ax`` it is given and never calls ``show()``.

:func:`write_run_figures` renders the standard set of a run folder with matplotlib's
object-oriented API (no pyplot state, no backend switch at import). Figures are written to
temporary files beside their target and renamed into place (``safewing._atomic``): an
interrupt leaves the previous figures whole and no half-written file.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._atomic import replace_files
from .results import SimResult


def new_figure(**kwargs):
    """A matplotlib ``Figure`` (object-oriented API, no pyplot state).

    matplotlib is imported here, on the first figure, not when safewing is imported: it costs
    about 0.7 s, which a run that draws nothing (a campaign worker, ``--no-plots``) never pays.
    """
    from matplotlib.figure import Figure

    return Figure(**kwargs)


#: Up to this many aircraft a paths figure names each one in its legend (matplotlib's ten
#: distinct colours); beyond it every aircraft takes its colour from ``FLEET_COLORMAP``
#: by index, shown on a colour bar, and the starts carry the index up to ``LABELLED_STARTS``.
LEGEND_AIRCRAFT = 10
FLEET_COLORMAP = "turbo"
LABELLED_STARTS = 40


def plot_paths(ax, result: SimResult) -> None:
    """Paths of every aircraft in the plane, start marked with a dot, goal with a cross, and the
    geofences of the scenario (:func:`plot_regions`).

    Ten aircraft or fewer: one colour and legend entry each. More: colours from a colour map
    by aircraft index with a colour bar (so no two aircraft share a colour by accident), and the
    index written at each start for fleets of up to 40.
    """
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    if result.scenario.geofences:  # drawn under the paths (a run without geofences as before)
        plot_regions(ax, [item.region for item in result.scenario.geofences])
    states = result.states
    count = states.shape[1]
    many = count > LEGEND_AIRCRAFT
    scale = Normalize(vmin=0, vmax=max(1, count - 1))
    cmap = colormaps[FLEET_COLORMAP]
    for n in range(count):
        colour = cmap(scale(n)) if many else f"C{n}"
        label = None if many else f"aircraft {n}"
        ax.plot(states[:, n, 0], states[:, n, 1], lw=0.8 if count <= 50 else 0.5, color=colour, label=label)
        ax.plot(states[0, n, 0], states[0, n, 1], "o", ms=3, color=colour)
        if many and count <= LABELLED_STARTS:
            ax.annotate(str(n), states[0, n, :2], fontsize=5, xytext=(2, 2), textcoords="offset points")
    goals = result.scenario.goals()
    ax.plot(goals[:, 0], goals[:, 1], "x", color="0.4", ms=4, label="goal")
    ax.plot([], [], "o", ms=3, color="0.4", label="start")
    if many:
        bar = ax.figure.colorbar(ScalarMappable(norm=scale, cmap=cmap), ax=ax, fraction=0.046, pad=0.02)
        bar.set_label("aircraft index")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"paths of {count} aircraft")
    ax.legend(loc="best", fontsize=6 if not many else 7, ncol=2 if 5 < count <= LEGEND_AIRCRAFT else 1)


def plot_regions(ax, regions: Sequence[Any]) -> None:
    """Geofences in the plane: the keep-in area outlined (dashed green), keep-out zones filled
    (red), each named at its top.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    regions : sequence of safewing.barriers.geofence.Region
        A region with altitude bounds only has no outline and is left out.

    A name is untrusted text: it is drawn as it is written (``parse_math=False``: a ``$`` is
    a dollar sign, never mathtext).
    """
    from matplotlib.patches import Circle, Polygon

    seen: set[str] = set()
    for region in regions:
        if region.shape is None:
            continue
        keep_in = region.kind == "keep_in"
        legend = "keep-in area" if keep_in else "keep-out zone"
        style: dict[str, Any] = (
            {"fill": False, "edgecolor": "tab:green", "linestyle": "--", "lw": 1.0}
            if keep_in
            else {"facecolor": (0.9, 0.2, 0.2, 0.25), "edgecolor": "tab:red", "lw": 0.8}
        )
        style["label"] = None if legend in seen else legend
        seen.add(legend)
        if region.shape == "circle":
            (x, y), radius = region.center, region.radius
            patch: Circle | Polygon = Circle((x, y), radius, **style)
            top = (x, y + radius)
        else:
            patch = Polygon(region.vertices, closed=True, **style)
            top = tuple(region.vertices[int(np.argmax(region.vertices[:, 1]))])
        ax.add_patch(patch)
        ax.update_datalim(region_extent(region))
        ax.annotate(
            region.label,
            top,
            fontsize=6,
            xytext=(2, 2),
            textcoords="offset points",
            color="tab:green" if keep_in else "tab:red",
            parse_math=False,
        )
    ax.autoscale_view()


def region_extent(region) -> np.ndarray:
    if region.shape == "circle":
        (x, y), r = region.center, region.radius
        return np.array([[x - r, y - r], [x + r, y + r]])
    return np.asarray(region.vertices)


def closest_approach(result: SimResult) -> tuple[int, int, int] | None:
    """``(recorded index, i, j)`` of the closest pair at the recorded state nearest to the run's
    minimum separation; None for a single aircraft."""
    if result.states.shape[1] < 2:
        return None
    k = int(np.argmin(result.min_separation))
    n = min(int(round(k / result.record_every)), len(result.states) - 1)
    p = result.states[n][:, [0, 1, 3]]
    distance = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1) if len(p) <= 2000 else None
    if distance is None:
        from scipy.spatial import cKDTree

        d, index = cKDTree(p).query(p, k=2)
        first = int(np.argmin(d[:, 1]))
        second = int(index[first, 1])
    else:
        np.fill_diagonal(distance, np.inf)
        flat = int(np.argmin(distance))
        first, second = divmod(flat, len(p))
    return n, min(first, second), max(first, second)


def plot_closest_approach(ax, result: SimResult, window_s: float = 5.0) -> None:
    """The two aircraft of the closest approach, zoomed in: their paths within ``window_s`` of it,
    their positions at it and the D_s circle around one of them (an avoidance of a few metres
    cannot be seen at fleet scale)."""
    found = closest_approach(result)
    if found is None:
        ax.set_title("closest approach: one aircraft")
        ax.axis("off")
        return
    n, i, j = found
    times = result.times
    near = np.abs(times - times[n]) <= window_s
    d_safe = result.scenario.barrier.d_safe
    for index, colour in ((i, "tab:blue"), (j, "tab:orange")):
        path = result.states[near, index]
        ax.plot(path[:, 0], path[:, 1], lw=1.0, color=colour, label=f"aircraft {index}")
        ax.plot(*result.states[n, index, :2], "o", ms=4, color=colour)
    centre = result.states[n, i, :2]
    angle = np.linspace(0.0, 2.0 * np.pi, 181)
    ax.plot(centre[0] + d_safe * np.cos(angle), centre[1] + d_safe * np.sin(angle), "r--", lw=0.8, label="D_s")
    separation = float(np.min(result.min_separation))
    ax.set_title(f"closest approach {separation:.2f} m at t = {times[n]:.1f} s (+-{window_s:g} s)", fontsize=9)
    middle = 0.5 * (result.states[n, i, :2] + result.states[n, j, :2])
    half = max(8.0 * d_safe, 3.0 * float(np.linalg.norm(result.states[n, i, :2] - result.states[n, j, :2])))
    ax.set_xlim(middle[0] - half, middle[0] + half)
    ax.set_ylim(middle[1] - half, middle[1] + half)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best", fontsize=7)


def _paths_figure(axes, result: SimResult) -> None:
    plot_paths(axes[0], result)
    plot_closest_approach(axes[1], result)


def plot_separation(ax, result: SimResult, label: str | None = None) -> None:
    """Smallest distance in the fleet over time, with the safe distance D_s."""
    dt = result.scenario.sim.dt
    t = np.arange(len(result.min_separation)) * dt
    ax.plot(t, result.min_separation, lw=1.0, label=label or "minimum separation")
    ax.axhline(result.scenario.barrier.d_safe, color="red", ls="--", lw=0.8, label="D_s")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("minimum separation [m]")
    ax.legend(loc="best", fontsize=7)


def plot_barrier(ax, result: SimResult) -> None:
    """Smallest barrier value over the sensed pairs over time (gaps: nobody sensed)."""
    dt = result.scenario.sim.dt
    values = np.where(np.isfinite(result.min_barrier), result.min_barrier, np.nan)
    ax.plot(np.arange(len(values)) * dt, values, lw=1.0, label="min h over sensed pairs")
    ax.axhline(0.0, color="red", ls="--", lw=0.8, label="h = 0")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("min barrier over sensed pairs [m]")
    ax.legend(loc="best", fontsize=7)


def plot_commands(axes, result: SimResult, aircraft: int = 0) -> None:
    """Nominal and safe commands of one aircraft against their bounds (three axes)."""
    limits = result.scenario.vehicle
    t = result.times[:-1]
    names = ("v [m/s]", "omega [rad/s]", "zeta [m/s]")
    for k, ax in enumerate(axes):
        ax.plot(t, result.u_nominal[:, aircraft, k], lw=0.7, color="0.6", label="nominal")
        ax.plot(t, result.u_safe[:, aircraft, k], lw=1.0, label="safe")
        for side, bound in enumerate((limits.lower[k], limits.upper[k])):
            ax.axhline(bound, color="red", ls="--", lw=0.7, label="bounds" if side == 0 else None)
        span = limits.upper[k] - limits.lower[k]
        ax.set_ylim(limits.lower[k] - 0.2 * span, limits.upper[k] + 0.2 * span)
        ax.set_ylabel(names[k])
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(loc="upper right", fontsize=7)
    axes[0].set_title(f"commands of aircraft {aircraft}")


def plot_sweep(
    ax,
    keys: Sequence[str],
    points: Sequence[Sequence[Any]],
    min_separation: Sequence[float | None],
    d_safe: float,
) -> None:
    """Minimum separation over a sweep's grid against its first key, with the safe distance D_s.

    One key: one line. More keys: one line per value of the other keys (for two keys, one line
    per value of the second), each over the values of the first in grid order.

    Parameters
    ----------
    ax : Axes
        matplotlib's axes to draw on.
    keys : sequence of str
        The grid's keys (``sensing.range``, ...), the first one on the x axis.
    points : sequence of tuple
        The grid points, one value per key, in the order of ``min_separation``.
    min_separation : sequence of float or None
        The minimum separation of each point's run, m (None: a single aircraft, not drawn).
    d_safe : float
        D_s, m.
    """
    if len(keys) < 2:
        ax.plot([point[0] for point in points], list(min_separation), "o-", ms=3, label="safewing")
    else:
        lines: dict[tuple[Any, ...], tuple[list[Any], list[float | None]]] = {}
        for point, separation in zip(points, min_separation, strict=True):
            x, y = lines.setdefault(tuple(point[1:]), ([], []))
            x.append(point[0])
            y.append(separation)
        for others, (x, y) in lines.items():
            label = ", ".join(f"{key} = {value:g}" for key, value in zip(keys[1:], others, strict=True))
            ax.plot(x, y, "o-", ms=3, label=label)
    ax.axhline(d_safe, color="red", ls="--", lw=0.8, label="D_s")
    ax.set_xlabel(keys[0])
    ax.set_ylabel("minimum separation [m]")
    ax.legend()


def write_run_figures(result: SimResult, directory: str | Path) -> list[Path]:
    """Write paths.png (with the closest approach zoomed), separation.png, barrier.png and
    commands.png; return their paths.

    All four are drawn before any replaces its predecessor: an interrupt or an error while
    drawing leaves the folder's previous figures as they were.
    """
    directory = Path(directory)
    outputs = []
    for name, draw, rows, columns, size in (
        ("paths", _paths_figure, 1, 2, (11.0, 5.0)),
        ("separation", plot_separation, 1, 1, (6.0, 4.5)),
        ("barrier", plot_barrier, 1, 1, (6.0, 4.5)),
        ("commands", plot_commands, 3, 1, (6.0, 7.0)),
    ):
        outputs.append((directory / f"{name}.png", _figure_writer(draw, rows, columns, size, result)))
    # All four are drawn to temporaries first, then renamed: an interrupt leaves the old ones.
    replace_files(outputs)
    return [path for path, _ in outputs]


def _figure_writer(draw, rows: int, columns: int, size: tuple[float, float], result: SimResult):
    def write(path: Path) -> None:
        fig = new_figure(figsize=size, layout="constrained")
        axes = fig.subplots(rows, columns, sharex=rows > 1) if rows * columns > 1 else fig.subplots()
        draw(axes, result)
        save_figure(fig, path)

    return write


def save_figure(fig, path: str | Path, dpi: int = 110) -> None:
    """``fig.savefig(path)`` as a PNG; the format is given, never read off the (temporary) name."""
    fig.savefig(path, dpi=dpi, format="png")
