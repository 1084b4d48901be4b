"""The result of a run, :class:`SimResult`, and its ``.npz`` file.

Arrays are time-major (axis 0 is the step). A result is a plain container: it is produced by
:func:`safewing.sim.simulate` and read by metrics, plots, run folders and replays; it never
runs anything. Files hold arrays only (``numpy.load(..., allow_pickle=False)``): a run folder
from someone else cannot carry code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .scenarios import Scenario

__all__ = ["SimResult", "neighbour_dtype"]


def neighbour_dtype(count: int) -> type[np.integer]:
    """The integer type of ``SimResult.neighbours`` for a fleet.

    Parameters
    ----------
    count : int
        Number of aircraft N.

    Returns
    -------
    type
        ``numpy.int16`` up to 32768 aircraft (no aircraft can sense more than 32767 others),
        ``numpy.int32`` above.
    """
    return np.int16 if count <= 2**15 else np.int32


_EXTRA = "extra__"


@dataclass
class SimResult:
    """The arrays of one run (time-major: axis 0 is the step).

    Attributes
    ----------
    scenario : Scenario
        The resolved scenario that was flown (numbers, no ``"auto"``).
    seed : int
    record_every : int
        States and commands were recorded every this many steps.
    times : ndarray (K,)
        Times of the recorded states, s.
    states : ndarray (K, N, 4)
        Recorded states (every ``record_every`` steps, and the final state).
    u_nominal, u_safe : ndarray (K - 1, N, 3)
        Commands applied from each recorded state.
    status : ndarray (K - 1, N) int8
        Filter status of every aircraft at the recorded steps
        (:class:`safewing.filters.FilterStatus`; the summary's counts cover every step).
    min_separation : ndarray (T + 1,)
        Smallest 3-D distance between any two aircraft at every state, m.
    min_barrier : ndarray (T,)
        Smallest barrier value over the sensed pairs at every step (inf when none), m.
    neighbours : ndarray (K - 1, N) int16
        How many aircraft each one senses at the recorded steps (int32 above 32768 aircraft,
        :func:`neighbour_dtype`).
    sensed_pairs : ndarray (M, 3) int32
        ``(step, i, j)`` of every sensed pair at the recorded steps.
    stats : dict
        Every-step statistics of the recorders (command steps, flips, close pairs), see
        :func:`safewing.metrics.summarize`.
    extras : dict of str to ndarray
        Arrays of additional recorders, keyed ``"recorder.key"``.
    wall_time_s : float
    """

    scenario: Scenario
    seed: int
    record_every: int
    times: np.ndarray
    states: np.ndarray
    u_nominal: np.ndarray
    u_safe: np.ndarray
    status: np.ndarray
    min_separation: np.ndarray
    min_barrier: np.ndarray
    neighbours: np.ndarray
    sensed_pairs: np.ndarray
    stats: dict[str, Any] = field(default_factory=dict)
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    wall_time_s: float = 0.0

    ARRAYS = (
        "times",
        "states",
        "u_nominal",
        "u_safe",
        "status",
        "min_separation",
        "min_barrier",
        "neighbours",
        "sensed_pairs",
    )

    @property
    def steps(self) -> int:
        """Number of simulation steps T."""
        return int(self.min_barrier.shape[0])

    @property
    def step_times(self) -> np.ndarray:
        """Time of every step's state, ``k dt`` for k = 0..T (aligned with ``min_separation``), s."""
        return np.arange(self.steps + 1) * self.scenario.sim.dt

    def save(self, path: str | Path) -> None:
        """Write the arrays, every-step statistics and extras to an ``.npz`` file."""
        stats = {f"stat_{key}": np.asarray(value) for key, value in self.stats.items()}
        extras = {f"{_EXTRA}{key}": np.asarray(value) for key, value in self.extras.items()}
        payload: dict[str, Any] = {
            "seed": self.seed,
            "record_every": self.record_every,
            "wall_time_s": self.wall_time_s,
            **{name: getattr(self, name) for name in self.ARRAYS},
            **stats,
            **extras,
        }
        np.savez_compressed(path, **payload)

    @classmethod
    def load(cls, path: str | Path, scenario: Scenario) -> SimResult:
        """Read a result written by :meth:`save` (the scenario comes from ``scenario.toml``).

        Object arrays are refused (``allow_pickle=False``); checking the arrays against the
        scenario is the run folder's job (:func:`safewing.runs.load_run`).
        """
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in cls.ARRAYS}
            stats = {key[5:]: data[key] for key in data.files if key.startswith("stat_")}
            stats = {key: (value.item() if value.ndim == 0 else value) for key, value in stats.items()}
            extras = {key[len(_EXTRA) :]: data[key] for key in data.files if key.startswith(_EXTRA)}
            return cls(
                scenario=scenario,
                seed=int(data["seed"]),
                record_every=int(data["record_every"]),
                stats=stats,
                extras=extras,
                wall_time_s=float(data["wall_time_s"]),
                **arrays,
            )
