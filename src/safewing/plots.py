"""Figures of a run. Every function draws on the ``ax`` it is given and never calls ``show()``.

:func:`write_run_figures` renders the standard set of a run folder with matplotlib's
object-oriented API (no pyplot state, no backend switch at import).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .results import SimResult


def plot_paths(ax, result: SimResult) -> None:
    """Paths of every aircraft in the plane, start marked with a dot, goal with a cross."""
    states = result.states
    for n in range(states.shape[1]):
        (line,) = ax.plot(states[:, n, 0], states[:, n, 1], lw=0.8)
        ax.plot(states[0, n, 0], states[0, n, 1], "o", ms=3, color=line.get_color())
    goals = result.scenario.goals()
    ax.plot(goals[:, 0], goals[:, 1], "x", color="0.4", ms=4)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("paths")


def plot_separation(ax, result: SimResult, label: str | None = None) -> None:
    """Smallest distance in the fleet over time, with the safe distance D_s."""
    dt = result.scenario.sim.dt
    t = np.arange(len(result.min_separation)) * dt
    ax.plot(t, result.min_separation, lw=1.0, label=label)
    ax.axhline(result.scenario.barrier.d_safe, color="red", ls="--", lw=0.8, label="D_s")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("minimum separation [m]")


def plot_barrier(ax, result: SimResult) -> None:
    """Smallest barrier value over the sensed pairs over time (gaps: nobody sensed)."""
    dt = result.scenario.sim.dt
    values = np.where(np.isfinite(result.min_barrier), result.min_barrier, np.nan)
    ax.plot(np.arange(len(values)) * dt, values, lw=1.0)
    ax.axhline(0.0, color="red", ls="--", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("min barrier over sensed pairs [m]")


def plot_commands(axes, result: SimResult, aircraft: int = 0) -> None:
    """Nominal and safe commands of one aircraft against their bounds (three axes)."""
    limits = result.scenario.vehicle
    t = result.times[:-1]
    names = ("v [m/s]", "omega [rad/s]", "zeta [m/s]")
    for k, ax in enumerate(axes):
        ax.plot(t, result.u_nominal[:, aircraft, k], lw=0.7, color="0.6", label="nominal")
        ax.plot(t, result.u_safe[:, aircraft, k], lw=1.0, label="safe")
        for bound in (limits.lower[k], limits.upper[k]):
            ax.axhline(bound, color="red", ls="--", lw=0.7)
        span = limits.upper[k] - limits.lower[k]
        ax.set_ylim(limits.lower[k] - 0.2 * span, limits.upper[k] + 0.2 * span)
        ax.set_ylabel(names[k])
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(loc="upper right", fontsize=7)
    axes[0].set_title(f"commands of aircraft {aircraft}")


def write_run_figures(result: SimResult, directory: str | Path) -> list[Path]:
    """Write paths.png, separation.png, barrier.png and commands.png; return their paths."""
    directory = Path(directory)
    written = []
    for name, draw, rows in (
        ("paths", plot_paths, 1),
        ("separation", plot_separation, 1),
        ("barrier", plot_barrier, 1),
        ("commands", plot_commands, 3),
    ):
        fig = Figure(figsize=(6.0, 4.5 if rows == 1 else 7.0), layout="constrained")
        axes = fig.subplots(rows, 1, sharex=True) if rows > 1 else fig.subplots()
        draw(axes, result)
        path = directory / f"{name}.png"
        fig.savefig(path, dpi=110)
        written.append(path)
    return written
