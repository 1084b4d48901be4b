"""The result of a run, :class:`SimResult`, and its ``.npz`` file.

Arrays are time-major (axis 0 is the step). A result is a plain container: it is produced by
:func:`safewing.sim.simulate` and read by metrics, plots, run folders and replays; it never
runs anything. Files hold arrays only (``numpy.load(..., allow_pickle=False)``): a run folder
from someone else cannot carry code.
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.lib import format as npy_format

from .errors import RunFolderError
from .filters import FilterStatus
from .scenarios import Scenario

__all__ = ["MAX_READ_BYTES", "SimResult", "neighbour_dtype"]

#: Largest total of array bytes :meth:`SimResult.load` reads from one file (8 GiB: twice the
#: default ceiling of a run's arrays, :func:`safewing.scenarios.check_run_size`).
MAX_READ_BYTES = 8 * 2**30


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

        Before anything is read, every array's ``.npy`` header is checked: a known version, no
        object dtype, and the bytes it claims held by the file and at most :data:`MAX_READ_BYTES`
        in all (a header cannot make the reader allocate what the file does not hold). Then each
        array is checked for its kind: numbers where numbers are expected (no strings, bools or
        complex values), integers for statuses, counts and indices, finite states, times and
        commands, integer scalars ``seed`` (>= 0) and ``record_every`` (>= 1). Object arrays are
        never unpickled (``allow_pickle=False``). Checking the shapes against the scenario is the
        run folder's job (:func:`safewing.runs.load_run`).

        Raises
        ------
        RunFolderError
            One line naming the file, the array, the value and what was expected.
        """
        path = Path(path)
        _check_headers(path)
        with np.load(path, allow_pickle=False) as data:
            missing = [name for name in (*cls.ARRAYS, *_SCALARS) if name not in data.files]
            if missing:
                raise RunFolderError(f"{path}: expected an array {missing[0]!r}, the file has none")
            arrays = {name: _checked(path, name, data[name]) for name in cls.ARRAYS}
            seed = int(_scalar(path, "seed", data["seed"]))
            record_every = int(_scalar(path, "record_every", data["record_every"]))
            wall_time_s = float(_scalar(path, "wall_time_s", data["wall_time_s"]))
            stats = {key[5:]: _other(path, key, data[key]) for key in data.files if key.startswith("stat_")}
            stats = {key: (value.item() if value.ndim == 0 else value) for key, value in stats.items()}
            extras = {key[len(_EXTRA) :]: _other(path, key, data[key]) for key in data.files if key.startswith(_EXTRA)}
            return cls(
                scenario=scenario,
                seed=seed,
                record_every=record_every,
                stats=stats,
                extras=extras,
                wall_time_s=wall_time_s,
                **arrays,
            )


#: The scalars of a result file and what each must be.
_SCALARS = ("seed", "record_every", "wall_time_s")
#: Arrays whose values must be finite numbers (the others may hold inf: no pair sensed, one aircraft).
_FINITE = ("times", "states", "u_nominal", "u_safe")
#: Arrays of integers (statuses, counts, indices), with their smallest value.
_INTEGER = {"status": 0, "neighbours": 0, "sensed_pairs": 0}
_STATUS_CODES = len(FilterStatus)


def _check_headers(path: Path) -> None:
    """Refuse a file whose ``.npy`` headers claim more than it holds or than may be read."""
    try:
        archive = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile, ValueError) as exc:
        raise RunFolderError(f"{path}: damaged or not a safewing trajectory (expected a .npz archive: {exc})") from None
    total = 0
    with archive:
        for info in archive.infolist():
            name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            try:
                with archive.open(info) as member:
                    version = npy_format.read_magic(member)
                    if version == (1, 0):
                        shape, _, dtype = npy_format.read_array_header_1_0(member)
                    elif version == (2, 0):
                        shape, _, dtype = npy_format.read_array_header_2_0(member)
                    else:
                        raise ValueError(f"npy format version {version}")
                    header = member.tell()
            except (OSError, ValueError, EOFError, zipfile.BadZipFile, SyntaxError) as exc:
                raise RunFolderError(f"{path}: damaged: array {name!r} has an unreadable .npy header ({exc})") from None
            if dtype.hasobject:
                raise RunFolderError(
                    f"{path}: damaged or not a safewing trajectory: array {name!r} holds objects "
                    f"(dtype {dtype}), expected numbers (nothing is unpickled)"
                )
            claimed = math.prod(int(n) for n in shape) * dtype.itemsize
            held = info.file_size - header
            if claimed > held:
                raise RunFolderError(
                    f"{path}: damaged: array {name!r} claims shape {tuple(shape)} ({claimed} bytes), "
                    f"expected at most the {held} bytes the file holds"
                )
            total += claimed
    if total > MAX_READ_BYTES:
        raise RunFolderError(
            f"{path}: expected at most {MAX_READ_BYTES / 2**30:g} GiB of arrays, got {total / 2**30:.3g} GiB"
        )


def _kind(path: Path, name: str, array: np.ndarray, kinds: str, expected: str) -> None:
    if array.dtype.kind not in kinds:
        raise RunFolderError(f"{path}: array {name!r}: expected {expected}, got dtype {array.dtype}")


def _checked(path: Path, name: str, array: np.ndarray) -> np.ndarray:
    """A core array, refused unless its values are of the kind the result holds."""
    if name in _INTEGER:
        _kind(path, name, array, "iu", "integers")
        if array.size and int(array.min()) < _INTEGER[name]:
            raise RunFolderError(f"{path}: array {name!r}: expected values >= 0, got {int(array.min())}")
        if name == "status" and array.size and int(array.max()) >= _STATUS_CODES:
            raise RunFolderError(
                f"{path}: array 'status': expected filter status codes 0..{_STATUS_CODES - 1}, got {int(array.max())}"
            )
        return array
    _kind(path, name, array, "iuf", "real numbers")
    if name in _FINITE:
        bad = ~np.isfinite(array)
    else:  # separations and barrier values: inf (nothing measured) is a value, NaN is not
        bad = np.isnan(array)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        what = "finite numbers" if name in _FINITE else "numbers (inf allowed), not NaN"
        raise RunFolderError(f"{path}: array {name!r}: expected {what}, got {array[index]!r} at index {index}")
    return array


def _scalar(path: Path, name: str, array: np.ndarray) -> Any:
    """``seed`` and ``record_every`` as ints, ``wall_time_s`` as a float, or refused."""
    if array.shape != ():
        raise RunFolderError(f"{path}: {name!r}: expected one number, got an array of shape {array.shape}")
    if name == "wall_time_s":
        _kind(path, name, array, "iuf", "a real number")
        value = float(array)
        if not (math.isfinite(value) and value >= 0.0):
            raise RunFolderError(f"{path}: 'wall_time_s': expected a finite number >= 0, got {value!r}")
        return value
    _kind(path, name, array, "iu", "an integer")
    value = int(array)
    low = 1 if name == "record_every" else 0
    if value < low:
        raise RunFolderError(f"{path}: {name!r}: expected an integer >= {low}, got {value}")
    return value


def _other(path: Path, name: str, array: np.ndarray) -> np.ndarray:
    """A statistic or extra: numbers, bools or text, never complex values or raw bytes."""
    _kind(path, name, array, "biufU", "numbers, bools or text")
    return array
