"""The stateful shell around the compiled step kernel (:mod:`safewing.engine.kernel`).

:class:`CompiledEngine` is built from a :class:`~safewing.filters.SafetyFilter` and computes,
in one compiled call, what ``filt(states, u_hat)`` followed by ``dynamics.step(states, u, dt)``
computes, for one fleet or for many independent worlds packed together. It keeps scratch
buffers between calls (they grow when a step needs more); every call is still a pure function
of its arguments.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import threading
from dataclasses import dataclass
from typing import cast

import numba
import numpy as np

from .. import _validate
from ..alpha import Cubic, Linear
from ..barriers.sensor_compatible import SensorCompatible
from ..barriers.turn import TurnBarrier
from ..errors import ParameterError
from ..filters.safety_filter import SafetyFilter
from . import fence_kernel, kernel

# The parallel build runs on numba's OpenMP layer when there is one. OpenMP's default lets idle
# threads spin; on a machine whose cores are busy with other work a spinning thread takes the core
# that the thread a parallel region waits for needs, and a step got 5-15x slower than the
# serial build (measured on this project's 2-core machine under load; a short spin,
# GOMP_SPINCOUNT=20000, still collapsed to 0.08x at N = 1000). Passive waiting is robust but
# costs a wake-up per parallel region, so the parallel build pays only for large fleets. A
# user's own OMP_WAIT_POLICY is kept. It must be set before numba's threading layer starts
# (OpenMP reads it once): :func:`_passive_waiting` sets it then, not at import.


def _passive_waiting() -> None:
    """Ask OpenMP for passive waiting before the first parallel step (a user's setting is kept)."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


#: Fleets from this size up use the parallel build when ``threads = "auto"``. Measured on this
#: project's 2-core machine with passive waiting, two threads against one (the engine alone on
#: fixed commands, and benchmarks/bench_engine.py's "auto" column): idle, 0.3-0.4x at N = 1000,
#: 0.9-1.5x at 1e4, 1.6-1.9x at 1e5; with both cores busy with other work, 0.75x, 0.8x, 1.66x.
PARALLEL_MIN = 50_000

#: Aircraft per chunk of a step: each chunk's lists, rows and QP scratch stay in the core's cache
#: (results do not depend on it). benchmarks/bench_engine.py's fleet, one thread, against one
#: chunk: 0.52 -> 0.47 us per aircraft-step at N = 1e4, 0.77 -> 0.69 at 1e5 (256-2048 within 3%).
CHUNK_SIZE = 512

SUPPORTED = (
    "the decentralized SafetyFilter with TurnBarrier or SensorCompatible(TurnBarrier), "
    "alpha sw.Linear or sw.Cubic, any weights, clip_nominal, fallback and geofences"
)


@dataclass(frozen=True)
class EngineStep:
    """What one :meth:`CompiledEngine.step` returns (W worlds, P sensed pairs).

    Attributes
    ----------
    next_states : ndarray (N, 4)
        States after ``dt``, ``[px, py, theta, pz]`` (m, m, rad, m).
    u : ndarray (N, 3)
        Safe commands ``[v, omega, zeta]`` that were applied.
    status : ndarray (N,) int8
        Codes of :data:`safewing.filters.qp.STATUS_NAMES`.
    neighbours : ndarray (N,) int64
        How many aircraft each one senses.
    pairs : ndarray (P, 2) int64
        Sensed pairs ``(i, j)``, ``i < j``, lexicographically sorted (as the reference filter).
    h : ndarray (P,)
        Barrier value of every sensed pair, m.
    min_barrier : ndarray (W,)
        Smallest barrier value of each world (inf when it senses no pair), m.
    min_separation : ndarray (W,)
        Smallest 3-D distance between two aircraft of each world at ``states`` (inf for a world
        of fewer than two aircraft), m.
    close_pairs : ndarray (C, 2) int64
        Pairs closer than the engine's ``close_distance`` at ``states``, lexicographically sorted.
    geofence_rows : ndarray (N,) int64 or None
        With geofences: the static rows each aircraft kept this step (those some command of the
        box breaks; ``geofence`` of :class:`safewing.filters.FilterResult`). None without geofences.
    geofence_active : ndarray (N,) bool or None
        With geofences: whether one of an aircraft's static rows is active at its solution
        (False for an aircraft that flew the fallback, as the reference's ``row_active``).
    """

    next_states: np.ndarray
    u: np.ndarray
    status: np.ndarray
    neighbours: np.ndarray
    pairs: np.ndarray
    h: np.ndarray
    min_barrier: np.ndarray
    min_separation: np.ndarray
    close_pairs: np.ndarray
    geofence_rows: np.ndarray | None = None
    geofence_active: np.ndarray | None = None


class CompiledEngine:
    """One compiled call per step for the decentralised filter with the turn barrier.

    Build it with :meth:`from_filter`. Supported: the decentralised :class:`SafetyFilter` with
    ``TurnBarrier`` (any finite or unlimited sensing range) or ``SensorCompatible(TurnBarrier)``,
    ``alpha`` :class:`~safewing.alpha.Linear` or :class:`~safewing.alpha.Cubic`, both
    ``weights`` and both ``clip_nominal``, and the filter's ``geofences`` (each aircraft's static
    rows in its QP, :mod:`safewing.engine.fence_kernel`). Anything else raises :class:`ParameterError`.

    Parameters
    ----------
    filt : SafetyFilter
    close_distance : float, optional
        Pairs strictly closer than this are listed in :attr:`EngineStep.close_pairs`, m.
        Default: the barrier's ``d_safe``, D_s without its robustness buffer (the pairs
        ``sensing.nearest_distance`` reports and the metrics count).
    threads : int or "auto"
        Threads for one step (the results are the same bits with any number). ``"auto"``:
        ``numba.get_num_threads()`` (all cores, or ``NUMBA_NUM_THREADS``) for fleets of at least
        :data:`PARALLEL_MIN` aircraft flown from the main thread of a main process, one thread
        otherwise: a worker of a process pool or of Dask stays on its core, the executor
        already spreads the work over the others. ``1``: always the serial build.

    Examples
    --------
    >>> import math, numpy as np, safewing as sw
    >>> from safewing.engine import CompiledEngine
    >>> limits = sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)
    >>> safe = sw.SensorCompatible(sw.TurnBarrier(limits), sensing_range=350.0)
    >>> filt = sw.SafetyFilter(safe, alpha=sw.Cubic(0.1), limits=limits)
    >>> engine = CompiledEngine.from_filter(filt)
    >>> states = np.array([[-25.0, 0.0, 0.0, 0.0], [25.0, 0.0, math.pi, 0.0]])
    >>> out = engine.step(states, np.array([[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]]), 0.005)
    >>> out.status.tolist(), out.pairs.tolist(), out.min_separation.tolist()
    ([1, 1], [[0, 1]], [50.0])
    """

    def __init__(self, filt: SafetyFilter, close_distance: float | None = None, threads: int | str = "auto"):
        _check_supported(filt)
        most = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
        if threads != "auto" and (
            isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= most
        ):
            raise ParameterError(
                f"threads: expected 'auto' or an integer in 1..{most} (NUMBA_NUM_THREADS), got {threads!r}"
            )
        self.threads = threads
        barrier = filt.barrier
        compatible = isinstance(barrier, SensorCompatible)
        turn = cast(TurnBarrier, barrier.unwrapped)  # _check_supported made sure of it
        wrapper = cast(SensorCompatible, barrier)
        self.filter = filt
        self.close_distance = (
            turn.d_safe if close_distance is None else _validate.positive("close_distance", close_distance)
        )
        limits = filt.limits
        self._lower = np.ascontiguousarray(limits.lower, dtype=np.float64)
        self._upper = np.ascontiguousarray(limits.upper, dtype=np.float64)
        self._settings = (
            float(filt.sensing_range),
            # nearest_distance lists pairs within close_distance * (1 - 1e-12).
            float(self.close_distance * (1.0 - 1e-12)),
            float(turn.radius),
            float(turn.sigma),
            float(turn.delta),
            float(turn.eps),
            float(turn.certified_distance),
            compatible,
            wrapper.level if compatible else 0.0,
            float(wrapper.beta) if compatible else 0.0,
            isinstance(filt.alpha, Cubic),
            float(cast(Cubic, filt.alpha).gain),
            float(turn.speed),
            float(turn.turn_rate),
        )
        self._flags = (filt.weights == "range", bool(filt.clip_nominal), filt.fallback == "recover")
        self._fence, self._fence_settings, most = fence_kernel.pack(filt.geofences)
        self._fence_most = max(most, 1)
        self._fence_dt = float(filt.dt) if filt.geofences else 0.0
        self._all_fenced = np.ones(0, dtype=np.bool_)
        self._neighbours = np.empty(0, dtype=np.int64)
        self._rows_a = np.empty((0, 3))
        self._rows_b = np.empty(0)
        self._qp_a = np.empty((0, 3))
        self._close = np.empty((16, 2), dtype=np.int64)
        # Aircraft per chunk (the parallel build cuts at least 2 chunks per thread; the results
        # do not depend on it).
        self._chunk_size = CHUNK_SIZE

    @classmethod
    def from_filter(
        cls, filt: SafetyFilter, close_distance: float | None = None, threads: int | str = "auto"
    ) -> CompiledEngine:
        """The engine that reproduces ``filt`` (see the class docstring for what is supported)."""
        return cls(filt, close_distance=close_distance, threads=threads)

    @property
    def kernel_settings(self) -> tuple[tuple, tuple]:
        """The filter's settings and flags as :func:`safewing.engine.kernel.advance` takes them
        (for compiled callers that run the kernel themselves, e.g. :mod:`safewing.envs.fused`):
        ``(settings, (scaled, clip_nominal, recover))``."""
        return self._settings, self._flags

    def __repr__(self) -> str:
        return f"CompiledEngine({self.filter!r}, close_distance={self.close_distance!r}, threads={self.threads!r})"

    def threads_for(self, count: int) -> int:
        """Threads a step of ``count`` aircraft runs on (see ``threads``)."""
        if self.threads != "auto":
            if self.threads != 1:
                _passive_waiting()
            return int(self.threads)
        if (
            count < PARALLEL_MIN
            or multiprocessing.parent_process() is not None
            or threading.current_thread() is not threading.main_thread()
        ):
            return 1
        _passive_waiting()
        return int(numba.get_num_threads())

    def _grow(self, rows: int) -> None:
        size = max(rows, 16)
        self._neighbours = np.empty(size, dtype=np.int64)
        self._rows_a = np.empty((size, 3))
        self._rows_b = np.empty(size)
        self._qp_a = np.empty((size, 3))

    def step(self, states, u_hat, dt: float, world=None, n_worlds: int | None = None, fenced=None) -> EngineStep:
        """Filter the nominal commands and integrate one step.

        Parameters
        ----------
        states : array_like (N, 4)
        u_hat : array_like (N, 3)
            Nominal commands (any values; the QP's box clips them).
        dt : float
            Step, s.
        world : array_like (N,) of int, optional
            World of each aircraft, in ``[0, n_worlds)``; aircraft of different worlds never
            sense each other. Default: one world.
        n_worlds : int, optional
            Default: ``max(world) + 1``.
        fenced : array_like (N,) of bool, optional
            With geofences: the aircraft that take geofence rows (the reference filter's
            ``active``: those in the airspace). Default: all.

        Raises
        ------
        ParameterError
            Bad shapes or values; or (as the reference filter) an aircraft whose evading
            manoeuvre differs between its pairs (``sigma != 1`` with an aircraft that is the
            lower id of one pair and the higher of another).
        """
        states = np.ascontiguousarray(_validate.state_array("states", states, 4))
        u_hat = np.ascontiguousarray(_validate.state_array("u_hat", u_hat, 3))
        if states.ndim != 2 or u_hat.shape != (states.shape[0], 3):
            raise ParameterError(
                f"states, u_hat: expected shapes (N, 4) and (N, 3), got {states.shape} and {u_hat.shape}"
            )
        dt = _validate.positive("dt", dt)
        world, n_worlds = _worlds(world, n_worlds, states.shape[0])
        if fenced is not None:
            fenced = np.asarray(fenced)
            if fenced.shape != (states.shape[0],) or fenced.dtype != np.bool_:
                raise ParameterError(f"fenced: expected a bool array of shape ({states.shape[0]},), got {fenced!r}")
            fenced = np.ascontiguousarray(fenced)
        return self.step_unchecked(states, u_hat, dt, world, n_worlds, fenced)

    def step_unchecked(
        self, states: np.ndarray, u_hat: np.ndarray, dt: float, world: np.ndarray, n_worlds: int, fenced=None
    ):
        """:meth:`step` without its checks, for a caller that hands over what they check: C-contiguous
        float64 ``states`` (N, 4) and ``u_hat`` (N, 3) of finite values, ``dt > 0``, ``world`` a
        C-contiguous int64 array (N,) of values in ``[0, n_worlds)`` (the simulator's loop, whose
        states come from the engine itself; ``fenced`` None or a C-contiguous bool array (N,)). The
        same arithmetic and result as :meth:`step`."""
        count = states.shape[0]
        if fenced is None:
            if self._all_fenced.shape[0] != count:
                self._all_fenced = np.ones(count, dtype=np.bool_)
            fenced = self._all_fenced
        threads = self.threads_for(count)
        chunks = max(1 if threads == 1 else 2 * threads, count // self._chunk_size)
        if self._neighbours.shape[0] < 8 * count:
            self._grow(8 * count)
        run = kernel.advance_fenced if threads == 1 else kernel.advance_fenced_parallel
        previous = numba.get_num_threads() if threads != 1 else 1
        if threads != 1 and threads != previous:
            numba.set_num_threads(threads)  # for this thread's parallel regions
        try:
            code, needed, rest = self._run(run, states, u_hat, dt, world, n_worlds, chunks, fenced)
        finally:
            if threads != 1 and threads != previous:
                numba.set_num_threads(previous)
        next_states, u, status, degree, pairs, h, min_barrier, min_separation, n_close, fence_rows, fence_on = rest
        if code == kernel.GAMMA_MISMATCH:
            raise ParameterError(
                f"barrier: the evading manoeuvre of aircraft {needed} differs between its pairs; the "
                f"fleet filters need one shared manoeuvre per aircraft (turn barrier: sigma = 1; "
                f"straight barrier: fleet_speeds)"
            )
        close = self._close[:n_close].copy()
        if n_close > 1:
            close = close[np.lexsort((close[:, 1], close[:, 0]))]
        if not self.filter.geofences:
            return EngineStep(next_states, u, status, degree, pairs, h, min_barrier, min_separation, close)
        return EngineStep(next_states, u, status, degree, pairs, h, min_barrier, min_separation, close, fence_rows,
                          fence_on)  # fmt: skip

    def _run(self, run, states, u_hat, dt, world, n_worlds, chunks, fenced):
        """Call the kernel, growing the scratch buffers until they are large enough."""
        while True:
            code, needed, *rest = run(
                states, u_hat, dt, world, n_worlds, *self._settings, self._lower, self._upper, *self._flags,
                chunks, self._neighbours, self._rows_a, self._rows_b, self._qp_a, self._close,
                self._fence, self._fence_settings, self._fence_dt, fenced, self._fence_most,
            )  # fmt: skip
            if code == kernel.NEIGHBOUR_OVERFLOW:
                self._grow(int(needed * 1.5) * chunks)
            elif code == kernel.CLOSE_OVERFLOW:
                self._close = np.empty((int(needed * 2 + 16) * chunks, 2), dtype=np.int64)
            else:
                return code, needed, rest

    def separation(self, states, world=None, n_worlds: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The metrics of :meth:`step` alone: smallest distance per world and the close pairs.

        For the final state of a run (the states no step starts from). It runs one step with
        zero nominal commands and keeps only its metrics, which do not depend on the commands.

        Returns
        -------
        (ndarray (W,), ndarray (C, 2) int64)
            As :attr:`EngineStep.min_separation` and :attr:`EngineStep.close_pairs`.
        """
        states = _validate.state_array("states", states, 4)
        if states.ndim != 2:
            raise ParameterError(f"states: expected shape (N, 4), got {states.shape}")
        out = self.step(states, np.zeros((states.shape[0], 3)), 1.0, world=world, n_worlds=n_worlds)
        return out.min_separation, out.close_pairs


def _check_supported(filt) -> None:
    if not isinstance(filt, SafetyFilter):
        raise ParameterError(f"filter: expected {SUPPORTED}; got {type(filt).__name__}")
    if filt.mode != "decentralized":
        raise ParameterError(f"filter.mode: expected 'decentralized' (supported: {SUPPORTED}), got {filt.mode!r}")
    if getattr(filt, "lags", None) is not None:
        raise ParameterError(
            f"barrier.lag: expected 'off' (the compiled engine has no lag-aware barrier), got {filt.lags!r}"
        )
    barrier = filt.barrier
    inner = barrier.barrier if type(barrier) is SensorCompatible else barrier
    if type(inner) is not TurnBarrier:
        raise ParameterError(
            f"filter.barrier: expected TurnBarrier or SensorCompatible(TurnBarrier) (supported: {SUPPORTED}), "
            f"got {barrier!r}"
        )
    if type(filt.alpha) not in (Linear, Cubic):
        raise ParameterError(
            f"filter.alpha: expected sw.Linear or sw.Cubic (supported: {SUPPORTED}), got {filt.alpha!r}"
        )


def _worlds(world, n_worlds, count: int) -> tuple[np.ndarray, int]:
    if world is None:
        if n_worlds is None or (type(n_worlds) is int and n_worlds >= 1):  # the common case, checked
            return _one_world(count), 1 if n_worlds is None else n_worlds
        world = _one_world(count)
    else:
        world = np.asarray(world)
        if world.shape != (count,) or not (np.issubdtype(world.dtype, np.integer) or world.size == 0):
            raise ParameterError(
                f"world: expected an integer array of shape ({count},), got {world.dtype} {world.shape}"
            )
        world = np.ascontiguousarray(world, dtype=np.int64)
        if n_worlds is None:
            n_worlds = int(world.max()) + 1 if count else 1
    if isinstance(n_worlds, bool) or not isinstance(n_worlds, (int, np.integer)) or n_worlds < 1:
        raise ParameterError(f"n_worlds: expected an integer >= 1, got {n_worlds!r}")
    n_worlds = int(n_worlds)
    if count and (world.min() < 0 or world.max() >= n_worlds):
        raise ParameterError(f"world: expected values in [0, {n_worlds}), got {int(world.min())}..{int(world.max())}")
    return world, n_worlds


@functools.lru_cache(maxsize=8)
def _one_world(count: int) -> np.ndarray:
    """World ids of ``count`` aircraft in one world, shared between calls (the kernel only reads
    it; not flagged read-only, which numba would compile as another type)."""
    return np.zeros(count, dtype=np.int64)
