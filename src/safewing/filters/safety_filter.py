r"""Safety filters: the decentralised split QP (default) and the centralised baseline.

Decentralised (the composition method): every aircraft ``i`` solves, knowing only the pairs it
senses,

.. math::

    \min_u \tfrac12 |u - \hat u_i|^2 \quad\text{s.t.}\quad u \in U,\quad
    a_{ij}\cdot u \ge a_{ij}\cdot\gamma_i - \tfrac12(a_{ij}\cdot\gamma_i + a_{ji}\cdot\gamma_j
    + \alpha(h_{ij}))\ \ \forall j \text{ sensed},

batched over the fleet through the exact small-QP solver of :mod:`safewing.filters.qp`.
Centralised: one QP in all commands with one unsplit row ``a_ij.u_i + a_ji.u_j + alpha(h_ij) >= 0``
per sensed pair (solved with quadprog, a dense dual active-set solver).

Every call returns a :class:`FilterResult`. Status per aircraft:

* ``unconstrained``: no barrier row is active; the command is ``u_hat`` clipped to the box.
* ``optimal``: the QP was solved with at least one barrier row active.
* ``fallback``: the QP was numerically infeasible; the aircraft flies its evading manoeuvre
  ``gamma`` clipped into the actuator box, which meets every one of its rows (the theory says
  it is admissible).
* ``infeasible``: the QP was infeasible and even that command violates a row (a pair already
  has ``h < 0``, outside the theory, or ``gamma`` lies outside the box and its clip does not
  hold the rows); the aircraft still flies it. Counted, never hidden.
* ``recovery`` (``fallback="recover"``, decentralised mode): the QP was infeasible; instead of
  ``gamma`` (along which ``h`` stays constant, so a pair below its barrier stays there) the
  aircraft flies the recovery command of :mod:`safewing.filters.recovery`, which raises ``h``
  back towards the safe set and hands back to the QP once it is feasible again.

The command is inside the actuator box on every status. ``gamma`` of a turn barrier with
``sigma = 1`` and of a straight barrier whose speeds the constructor checked lies in the box;
a turn barrier with ``sigma < 1`` gives vehicle 1 the speed ``sigma v``, which may fall below
``v_min``: that manoeuvre is clipped, and judged by the clipped command's rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .. import _validate
from ..alpha import ClassK
from ..barriers.base import PairBarrier, lie_derivative
from ..barriers.geofence import GeofenceBarrier
from ..barriers.lag import ChannelLags, LagTurnBarrier
from ..barriers.sensor_compatible import SensorCompatible
from ..barriers.straight import StraightBarrier
from ..barriers.turn import TurnBarrier
from ..dynamics import FixedWingLimits
from ..errors import ParameterError
from ..sensing import Observations, sensed_pairs
from . import qp
from .geofence_rows import GeofenceRows, geofence_rows, merge_rows
from .rows import PairTerms, SplitRows, buffered_value_and_grad, lag_pair_terms, pair_terms, split_rows
from .status import FilterStatus

UNCONSTRAINED, OPTIMAL, FALLBACK, INFEASIBLE, RECOVERY = FilterStatus
STATUS_NAMES = FilterStatus.names()
MODES = ("decentralized", "centralized")
WEIGHTS = ("identity", "range")
FALLBACKS = ("hold", "recover")

# Rows are checked at gamma with this tolerance (in units of a_ij . u, m/s).
_ROW_TOL = 1e-7

#: Largest coordinate a filter call takes, m (positions) and rad (headings): far beyond any
#: airspace, and small enough that squared distances cannot overflow.
MAX_COORDINATE = 1e12


@dataclass(frozen=True)
class FilterResult:
    """What one call of a :class:`SafetyFilter` returns.

    Attributes
    ----------
    u : ndarray (N, 3)
        Safe commands ``[v, omega, zeta]``, inside the actuator box.
    status : ndarray (N,) int8
        Codes of :class:`~safewing.filters.status.FilterStatus` (names in ``STATUS_NAMES``).
    gamma : ndarray (N, 3)
        Each aircraft's evading manoeuvre (NaN for an aircraft that senses nobody).
    terms : PairTerms
        Sensed pairs with their barrier values ``h``, Lie derivatives and ``alpha(h)``.
    rows : SplitRows or None
        The decentralised rows (None in centralised mode).
    row_active : ndarray (R,) bool
        Which rows are active at the solution (per split row, or per pair row when centralised).
    observer : ndarray (P,) int or None
        With observations: which aircraft each entry of ``terms`` was computed by (the same
        pair can appear twice, once per observer, each with what that aircraft was told).
    geofence : GeofenceRows or None
        The static rows kept this step (None: the filter has no geofences). In ``rows`` they
        have ``neighbour = -1 - region``.
    """

    u: np.ndarray
    status: np.ndarray
    gamma: np.ndarray
    terms: PairTerms
    rows: SplitRows | None
    row_active: np.ndarray
    observer: np.ndarray | None = None
    geofence: GeofenceRows | None = None

    @property
    def pairs(self) -> np.ndarray:
        """Sensed pairs (P, 2)."""
        return self.terms.pairs

    @property
    def h(self) -> np.ndarray:
        """Barrier value of every sensed pair (P,), m."""
        return self.terms.h

    @property
    def min_barrier(self) -> float:
        """Smallest barrier value over the sensed pairs (inf when none is sensed), m."""
        return float(self.terms.h.min()) if self.terms.h.size else math.inf

    def neighbour_counts(self, count: int) -> np.ndarray:
        """How many aircraft each aircraft senses (or is told about), shape (N,)."""
        if self.observer is not None:
            return np.bincount(self.observer, minlength=count)
        return np.bincount(self.terms.pairs.ravel(), minlength=count)

    def counts(self) -> dict[str, int]:
        """Number of aircraft per status."""
        return {name: int(np.count_nonzero(self.status == code)) for code, name in enumerate(STATUS_NAMES)}

    def geofence_counts(self) -> dict[str, int]:
        """Aircraft with a geofence row: ``geofence_constrained`` (one of them active at the
        solution) and ``geofence_infeasible`` (the QP of an aircraft with geofence rows was
        infeasible: it flew the fallback). Zeros without geofences."""
        if self.geofence is None or self.rows is None or not len(self.geofence.owner):
            return {"geofence_constrained": 0, "geofence_infeasible": 0}
        static = self.rows.neighbour < 0
        constrained = np.unique(self.rows.owner[static & self.row_active])
        owners = np.unique(self.geofence.owner)
        failed = np.isin(self.status[owners], (FALLBACK, INFEASIBLE, RECOVERY))
        return {"geofence_constrained": int(constrained.size), "geofence_infeasible": int(np.count_nonzero(failed))}

    @classmethod
    def unconstrained(cls, u: np.ndarray) -> FilterResult:
        """The result of a step that evaluated no barrier: commands ``u`` (N, 3), every status
        unconstrained, no sensed pair, no row (what :class:`Unfiltered` and methods with their own
        avoidance report)."""
        u = np.asarray(u, dtype=float)
        count = len(u)
        return cls(
            u,
            np.zeros(count, dtype=np.int8),
            np.full((count, 3), np.nan),
            PairTerms.empty(),
            None,
            np.zeros(0, dtype=bool),
        )


class SafetyFilter:
    """Minimally invasive safety filter for a fleet.

    Parameters
    ----------
    barrier : PairBarrier
        Pair barrier, e.g. ``SensorCompatible(TurnBarrier(...), sensing_range=350)``.
    alpha : ClassK
        Class-K function of the barrier condition.
    limits : FixedWingLimits, optional
        The actuator box. Default: the limits the barrier was built for (a turn barrier's
        ``limits``, also through :class:`SensorCompatible`); required for a barrier that has
        none (``StraightBarrier``). Limits different from the barrier's are refused, and a
        straight barrier's manoeuvre (its speeds and climb rates) must lie in the box.
    mode : {"decentralized", "centralized"}
    sensing_range : float, optional
        Metres (``math.inf`` for unlimited). Default: the range of a sensor-compatible barrier,
        unlimited otherwise. A plain barrier with a finite range is allowed (it is how the
        paper's failures are reproduced); a range below a sensor-compatible barrier's own range
        is refused (its guarantee needs every pair with ``h < xi`` to be sensed).
    weights : {"identity", "range"}
        The QP's metric. ``"identity"`` (the paper's): ``1/2 |u - u_hat|^2`` in SI units, so a
        change of 1 rad/s in turn rate costs as much as 1 m/s in speed. ``"range"``: each input is
        measured in units of its actuator range, ``1/2 sum_k ((u_k - u_hat_k) / (hi_k - lo_k))^2``.
        Only which safe command is chosen changes; every row, hence the guarantee, is the same.
    clip_nominal : bool
        Clip ``u_hat`` into the box before the QP (default False, the authors' behaviour: an
        unclipped point-controller command, e.g. v_hat = 40 m/s, is handed to the QP).
    intruder_inputs : (ndarray (3,), ndarray (3,)), optional
        The box of inputs a non-cooperative aircraft is assumed to fly (``lo``, ``hi``); its
        row uses the worst case over it. Default: straight flight at any speed in
        ``[v_min, v_max]`` (``omega = zeta = 0``).
    fallback : {"hold", "recover"}
        What an aircraft whose QP is infeasible flies: ``"hold"`` (the paper's, the default here)
        its evading manoeuvre ``gamma``, which holds ``h`` constant; ``"recover"`` (scenario
        files' default) the recovery command, which raises ``h`` (status ``recovery``;
        :mod:`safewing.filters.recovery`). Decentralised mode only. Steps whose QP is feasible
        are the same bits with either.
    geofences : sequence of GeofenceBarrier
        Static regions (:mod:`safewing.barriers.geofence`): every cooperative aircraft in the
        airspace takes each region's rows whole (:mod:`safewing.filters.geofence_rows`), in the
        same QP as its pair rows, with the same ``alpha`` and fallback. They must share the pair
        barrier's evading turn (a turn barrier with ``sigma = 1``). Decentralised mode only.
    dt : float
        The held step, s, for the geofence rows' zero-order-hold term (0, the default: the
        continuous-time rows). Scenario files pass ``sim.dt``.

    Notes
    -----
    In discrete time (dt = 0.005 s) the paper's settings make the turn command flip between its
    bounds in dense traffic; ``weights="range"``, ``clip_nominal=True`` and a smoothed turn
    barrier (``TurnBarrier(eps=recommended_eps(...))``) remove it in the stress suite. These are
    the defaults of scenario files (docs/discrete-time.md).

    Examples
    --------
    >>> import math, numpy as np, safewing as sw
    >>> limits = sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)
    >>> safe = sw.SensorCompatible(sw.TurnBarrier(limits), sensing_range=350.0)
    >>> filt = sw.SafetyFilter(safe, alpha=sw.Cubic(0.1), limits=limits)
    >>> states = np.array([[-25.0, 0.0, 0.0, 0.0], [25.0, 0.0, math.pi, 0.0]])
    >>> out = filt(states, np.array([[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]]))
    >>> [sw.filters.STATUS_NAMES[s] for s in out.status]
    ['optimal', 'optimal']
    >>> bool(np.all(limits.contains(out.u)))
    True
    """

    def __init__(
        self,
        barrier: PairBarrier,
        alpha: ClassK,
        limits: FixedWingLimits | None = None,
        mode: str = "decentralized",
        sensing_range: float | None = None,
        weights: str = "identity",
        clip_nominal: bool = False,
        intruder_inputs: tuple[np.ndarray, np.ndarray] | None = None,
        fallback: str = "hold",
        geofences: tuple[GeofenceBarrier, ...] | list[GeofenceBarrier] = (),
        dt: float = 0.0,
        lags: ChannelLags | None = None,
    ):
        if not isinstance(barrier, PairBarrier):
            raise ParameterError(f"barrier: expected a PairBarrier, got {type(barrier).__name__}")
        if not isinstance(alpha, ClassK):
            raise ParameterError(
                f"alpha: expected a class-K function with a derivative, such as sw.Cubic(0.1), got {alpha!r}"
            )
        limits = _check_limits(barrier, limits)
        if mode not in MODES:
            raise ParameterError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
        own_range = barrier.sensing_range if isinstance(barrier, SensorCompatible) else math.inf
        if sensing_range is None:
            sensing_range = own_range
        sensing_range = _validate.positive_or_inf("sensing_range", sensing_range)
        if isinstance(barrier, SensorCompatible) and sensing_range < own_range:
            raise ParameterError(
                f"sensing_range: expected at least the sensor-compatible barrier's range "
                f"{own_range!r} m, got {sensing_range!r}"
            )
        if weights not in WEIGHTS:
            raise ParameterError(f"weights: expected one of {', '.join(WEIGHTS)}, got {weights!r}")
        if fallback not in FALLBACKS:
            raise ParameterError(f"fallback: expected one of {', '.join(FALLBACKS)}, got {fallback!r}")
        if fallback == "recover" and mode != "decentralized":
            raise ParameterError(
                f"fallback: expected 'hold' in mode {mode!r} (the recovery is the decentralised QP's), got 'recover'"
            )
        self.fallback = fallback
        self.geofences = _check_geofences(barrier, limits, mode, geofences)
        self.dt = _validate.nonnegative("dt", dt)
        self.lags = lags
        self.lag_barrier: LagTurnBarrier | None = None
        self._lag_drop: float | None = None
        if lags is not None:
            if not isinstance(lags, ChannelLags):
                raise ParameterError(f"lags: expected ChannelLags or None, got {type(lags).__name__}")
            if mode != "decentralized":
                raise ParameterError(f"lags: expected mode 'decentralized', got {mode!r}")
            inner = barrier.barrier if isinstance(barrier, SensorCompatible) else barrier
            if not isinstance(inner, TurnBarrier):
                raise ParameterError(f"lags: expected a turn barrier to take the lags, got {type(inner).__name__}")
            self.lag_barrier = LagTurnBarrier(inner, lags)
            if isinstance(barrier, SensorCompatible):
                from .rows import lag_level_drop

                drop = self._lag_drop = lag_level_drop(self.lag_barrier, inner.limits)
                if barrier.level - drop <= 0.0:
                    raise ParameterError(
                        f"sensing_range: expected a range whose xi = {barrier.level:.4g} m exceeds the lagged "
                        f"transient's 4 B_max = {drop:.4g} m (barrier.lag = 'states'), got {barrier.sensing_range!r}"
                    )
        if lags is not None and self.geofences:
            raise ParameterError(
                "geofences: expected no geofences with lags (the region barriers assume the command acts "
                "at once; the lagged evading turn is not derived for them yet), got "
                f"{len(self.geofences)} regions"
            )
        if not isinstance(clip_nominal, bool):
            raise ParameterError(f"clip_nominal: expected True or False, got {clip_nominal!r}")
        self.weights = weights
        self.clip_nominal = clip_nominal
        self._scale = (limits.upper - limits.lower) if weights == "range" else np.ones(3)
        if intruder_inputs is None:  # straight flight at any speed of the box
            intruder_inputs = (np.array([limits.v_min, 0.0, 0.0]), np.array([limits.v_max, 0.0, 0.0]))
        lo, hi = (np.asarray(bound, dtype=float) for bound in intruder_inputs)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(lo) & np.isfinite(hi) & (lo <= hi)):
            raise ParameterError(
                f"intruder_inputs: expected (lo, hi), two finite 3-vectors with lo <= hi, got {intruder_inputs!r}"
            )
        self.intruder_inputs = (lo, hi)
        self.barrier = barrier
        self.alpha = alpha
        self.limits = limits
        self.mode = mode
        self.sensing_range = sensing_range
        self._lower = limits.lower
        self._upper = limits.upper

    def __repr__(self) -> str:
        return (
            f"SafetyFilter(barrier={self.barrier!r}, alpha={self.alpha!r}, mode={self.mode!r}, "
            f"sensing_range={self.sensing_range!r}, weights={self.weights!r}, clip_nominal={self.clip_nominal!r}"
            + (f", fallback={self.fallback!r}" if self.fallback != "hold" else "")
            + (f", lags={self.lags!r}" if self.lags is not None else "")
            + (f", geofences={len(self.geofences)} regions, dt={self.dt!r})" if self.geofences else ")")
        )

    def __call__(
        self, states, u_hat, observations=None, cooperative=None, active=None, *, pairs=None, inputs=None
    ) -> FilterResult:
        """Filter the nominal commands of a fleet.

        Parameters
        ----------
        states : array_like (N, 4)
            True states; each aircraft knows its own exactly.
        u_hat : array_like (N, 3)
            Nominal commands; any values (the box clips them).
        observations : Observations, optional
            What each aircraft is told of its neighbours (:class:`safewing.sensing.models.Sensor`);
            default: the exact range sensor (every pair within range, true states). Tracks
            (:class:`safewing.sensing.tracks.Tracker`) add a buffer per report: that pair's
            barrier certifies ``D_s + buffer`` and its slack loses ``buffer_rate``.
        cooperative : array_like (N,) bool, optional
            False for aircraft that ignore the others (they fly ``u_hat`` clipped to the box). A
            cooperative aircraft that senses one takes the whole pair condition, with the
            intruder's input taken at its worst over :attr:`intruder_inputs` (see
            docs/robustness.md for when that keeps the guarantee). Default: all cooperative.
        active : array_like (N,) bool, optional
            Aircraft that are in the airspace (spawned, not yet removed); the others are not
            sensed and build no rows (their command is ``u_hat`` clipped). Default: all.
        pairs : array_like (P, 2) int, optional
            The sensing seam: the pairs ``(i, j)``, ``i < j``, sorted lexicographically, that can
            see each other (e.g. those of one world among packed worlds,
            :meth:`safewing.sensing.Worlds.pairs`, or a user's own sensor). Default: every pair
            within :attr:`sensing_range` (:func:`safewing.sensing.sensed_pairs`). Pairs beyond
            the range are the caller's choice (a sensor-compatible barrier makes them constant
            rows). With ``cooperative`` and no ``observations``, each aircraft observes the true
            state of its partners in these pairs.
        inputs : array_like (N, 3), optional
            The actual ``[v, omega, zeta]`` each aircraft flies (the lag's states); required with
            :attr:`lags`, refused without.

        Notes
        -----
        With neither ``observations`` nor ``cooperative`` the filter takes the paper's path (one
        barrier evaluation per pair, split rows); otherwise each aircraft builds its rows from
        what it observes (decentralised mode only).
        """
        states = _validate.state_array("states", states, 4)
        u_hat = _validate.state_array("u_hat", u_hat, 3)
        if states.ndim != 2 or u_hat.shape != (states.shape[0], 3):
            raise ParameterError(
                f"states, u_hat: expected shapes (N, 4) and (N, 3), got {states.shape} and {u_hat.shape}"
            )
        if states.size and not float(np.abs(states).max()) <= MAX_COORDINATE:
            raise ParameterError(
                f"states: expected positions and headings within +-{MAX_COORDINATE:g} (m, rad), "
                f"got {float(np.abs(states).max()):g}"
            )
        if observations is not None and not isinstance(observations, Observations):
            raise ParameterError(
                f"observations: expected safewing.sensing.Observations (a Sensor's reports) or None, "
                f"got {type(observations).__name__}"
            )
        if self.clip_nominal:
            u_hat = np.clip(u_hat, self._lower, self._upper)
        if active is not None:
            active = np.asarray(active)
            if active.shape != (states.shape[0],) or active.dtype != bool:
                raise ParameterError(f"active: expected a bool array of shape ({states.shape[0]},), got {active!r}")
        if pairs is not None:
            pairs = _check_pairs(pairs, states.shape[0])
            if observations is not None:
                raise ParameterError("pairs, observations: expected one of them (observations name their pairs)")
        if (inputs is None) != (self.lags is None):
            raise ParameterError(
                "inputs: expected the actual inputs (N, 3) with a filter that has lags, and none without, "
                f"got {'none' if inputs is None else 'inputs'} with lags={self.lags!r}"
            )
        if inputs is not None:
            inputs = _validate.state_array("inputs", inputs, 3)
            if inputs.shape != u_hat.shape:
                raise ParameterError(f"inputs: expected shape {u_hat.shape}, got {inputs.shape}")
            if observations is not None or cooperative is not None:
                raise ParameterError("lags: expected the paper's path (no observations, cooperative)")
        if observations is not None or cooperative is not None:
            if self.mode != "decentralized":
                raise ParameterError("observations, cooperative: expected mode 'decentralized' (each aircraft alone)")
            return self._observed(states, u_hat, observations, cooperative, active, pairs)
        if pairs is None:
            pairs = sensed_pairs(states, self.sensing_range)
        if active is not None:
            pairs = pairs[active[pairs[:, 0]] & active[pairs[:, 1]]]
        if self.lag_barrier is not None:
            terms = lag_pair_terms(self.barrier, self.lag_barrier, self.alpha, states, inputs, pairs, self._lag_drop)
        else:
            terms = pair_terms(self.barrier, self.alpha, states, pairs)
        gamma = _fleet_gamma(terms, states.shape[0])
        if self.mode == "decentralized":
            static = None
            if self.geofences:
                owners = np.arange(len(states)) if active is None else np.flatnonzero(active)
                static = self._static_rows(states, owners)
            return self._decentralized(u_hat, terms, gamma, static)
        return self._centralized(u_hat, terms, gamma)

    def _static_rows(self, states, owners) -> GeofenceRows:
        return geofence_rows(self.geofences, self.alpha, states, owners, self._lower, self._upper, self.dt)

    def _decentralized(self, u_hat, terms, gamma, static=None) -> FilterResult:
        rows = split_rows(terms, u_hat.shape[0])
        return self._solve_rows(u_hat, terms, rows, gamma, None, static)

    def _solve_rows(self, u_hat, terms, rows, gamma, observer=None, static=None) -> FilterResult:
        if static is not None:
            rows = merge_rows(rows, static, len(u_hat))
            lacking = np.isnan(gamma[static.owner, 0])
            if lacking.any():  # an aircraft with geofence rows and no sensed pair: the same manoeuvre
                gamma = gamma.copy()
                gamma[static.owner[lacking]] = static.gamma[lacking]
        if self.weights == "identity":
            sol = qp.solve_batch(u_hat, self._lower, self._upper, rows.A, rows.b, rows.row_start)
            u = sol.u.copy()
        else:
            # Solve in scaled inputs u' = u / scale: the rows become (A * scale) u' >= b.
            scale = self._scale
            sol = qp.solve_batch(
                u_hat / scale, self._lower / scale, self._upper / scale, rows.A * scale, rows.b, rows.row_start
            )
            u = np.clip(sol.u * scale, self._lower, self._upper)
            untouched = sol.status == qp.UNCONSTRAINED
            u[untouched] = u_hat[untouched]
        has_active = np.zeros(len(u), dtype=bool)
        np.logical_or.at(has_active, rows.owner, sol.active)
        status = np.where(has_active, OPTIMAL, UNCONSTRAINED).astype(np.int8)
        failed = np.flatnonzero((sol.status == qp.INFEASIBLE) | (sol.status == qp.MAXITER))
        row_active = sol.active.copy()
        if failed.size:
            u[failed] = np.clip(gamma[failed], self._lower, self._upper)
            lam = np.full(len(u), -1.0)
            if self.fallback == "recover":
                from .recovery import recover_batch  # numba, as the QP

                flown_gamma = np.clip(gamma, self._lower, self._upper)
                recover_batch(
                    u_hat, self._lower, self._upper, self._scale, self.weights == "range", rows.A, rows.b,
                    rows.row_start, flown_gamma, failed, u, lam,
                )  # fmt: skip
            margin = np.einsum("rk,rk->r", rows.A, u[rows.owner]) - rows.b
            violated = np.zeros(len(u), dtype=bool)
            np.logical_or.at(violated, rows.owner, margin < -_ROW_TOL)
            held = np.where(violated[failed], INFEASIBLE, FALLBACK)
            status[failed] = np.where(lam[failed] >= 0.0, RECOVERY, held)
            row_active[np.isin(rows.owner, failed)] = False
        return FilterResult(u, status, gamma, terms, rows, row_active, observer, static)

    def _observed(self, states, u_hat, observations, cooperative, active=None, pairs=None) -> FilterResult:
        """Rows built by each aircraft from what it observes (one row per observation)."""
        count = len(states)
        if cooperative is None:
            coop = np.ones(count, dtype=bool)
        else:
            coop = np.asarray(cooperative)
            if coop.shape != (count,) or coop.dtype != bool:
                raise ParameterError(f"cooperative: expected a bool array of shape ({count},), got {coop!r}")
        if observations is None:
            if pairs is None:
                pairs = sensed_pairs(states, self.sensing_range)
            observer = np.concatenate([pairs[:, 0], pairs[:, 1]])
            target = np.concatenate([pairs[:, 1], pairs[:, 0]])
            order = np.lexsort((target, observer))
            observer, target = observer[order], target[order]
            reported = np.take(states, target, axis=0)
        else:
            observer, target, reported = observations.observer, observations.target, observations.states
        buffer = None if observations is None else observations.buffer
        keep = coop[observer]  # an aircraft that ignores the others builds no rows
        if active is not None:
            keep &= active[observer] & active[target]
        observer, target, reported = observer[keep], target[keep], np.compress(keep, reported, axis=0)
        if buffer is not None:  # tracks: each pair's own buffer b and its rate b' (docs/robustness.md)
            buffer = np.asarray(buffer, dtype=float)[keep]
            rate = np.asarray(observations.buffer_rate, dtype=float)[keep]
        first_is_observer = observer < target
        pairs = np.column_stack([np.minimum(observer, target), np.maximum(observer, target)]).astype(np.int64)
        # Each side of a row is the observer's own state or the report, whichever has the lower
        # id, taken by index from the states and the reports stacked (np.take copies the rows
        # np.where would select, several times faster).
        rows_index = count + np.arange(len(observer))
        own_side = np.where(first_is_observer, observer, rows_index)
        report_side = np.where(first_is_observer, rows_index, observer)
        both = np.concatenate([states, reported])
        x1, x2 = np.take(both, own_side, axis=0), np.take(both, report_side, axis=0)
        pair_barrier = self.barrier.for_pairs(pairs[:, 0], pairs[:, 1])
        if buffer is None:
            h, grad = pair_barrier.value_and_grad_unchecked(x1, x2)
        else:
            h, grad = buffered_value_and_grad(pair_barrier, x1, x2, buffer)
        a1, a2 = lie_derivative(grad, x1, x2)
        g1, g2 = pair_barrier.evading_inputs(x1, x2)
        g1, g2 = np.broadcast_to(g1, a1.shape), np.broadcast_to(g2, a2.shape)
        alpha = self.alpha(h)
        terms = PairTerms(pairs, h, a1, a2, np.asarray(g1), np.asarray(g2), alpha)
        own_a, other_a = _pick(first_is_observer, a1, a2)
        own_g, other_g = _pick(first_is_observer, np.asarray(g1), np.asarray(g2))
        own_term = np.einsum("pk,pk->p", own_a, own_g)
        other_term = np.einsum("pk,pk->p", other_a, other_g)
        intruder = ~coop[target]
        if intruder.any():
            lo, hi = self.intruder_inputs
            other_term[intruder] = np.where(other_a[intruder] > 0, other_a[intruder] * lo, other_a[intruder] * hi).sum(
                1
            )
        share = np.where(intruder, 1.0, 0.5)
        slack = own_term + other_term + alpha
        if buffer is not None:
            # The growing buffer's rate joins the slack near the boundary: d/dt h_b >= -alpha(h_b)
            # - b' clip(h_b / D_s, 0, 1) (a time-varying class-K term; docs/robustness.md).
            slack = slack - rate * np.clip(1.0 - h / self.barrier.d_safe, 0.0, 1.0)
        row_start = np.zeros(count + 1, dtype=np.int64)
        np.cumsum(np.bincount(observer, minlength=count), out=row_start[1:])
        index = np.arange(len(observer))
        rows = SplitRows(own_a, own_term - share * slack, row_start, observer, target, index)
        gamma = np.full((count, 3), np.nan)
        gamma[observer] = own_g
        ignored = ~coop
        u_hat = u_hat.copy()
        u_hat[ignored] = np.clip(u_hat[ignored], self._lower, self._upper)
        static = None
        if self.geofences:  # each cooperative aircraft in the airspace takes its own static rows
            takes = coop if active is None else coop & active
            static = self._static_rows(states, np.flatnonzero(takes))
        return self._solve_rows(u_hat, terms, rows, gamma, observer, static)

    def _centralized(self, u_hat, terms, gamma) -> FilterResult:
        import quadprog

        count = len(u_hat)
        u = np.clip(u_hat, self._lower, self._upper)
        status = np.full(count, UNCONSTRAINED, dtype=np.int8)
        pairs = terms.pairs
        row_active = np.zeros(len(pairs), dtype=bool)
        if not len(pairs):
            return FilterResult(u, status, gamma, terms, None, row_active)
        involved = np.unique(pairs)
        slot = np.full(count, -1)
        slot[involved] = np.arange(len(involved))
        size = 3 * len(involved)
        # quadprog: min 1/2 x'Gx - a'x  s.t.  C'x >= b.
        rows = np.zeros((len(pairs), size))
        for side, a in ((0, terms.a_first), (1, terms.a_second)):
            columns = 3 * slot[pairs[:, side]][:, None] + np.arange(3)
            np.put_along_axis(rows, columns, a, axis=1)
        bound = -terms.alpha
        scale = np.maximum(np.linalg.norm(rows, axis=1), 1e-12)
        box = np.eye(size)
        lower = np.tile(self._lower, len(involved))
        upper = np.tile(self._upper, len(involved))
        C = np.vstack([rows / scale[:, None], box, -box]).T
        b = np.concatenate([bound / scale, lower, -upper])
        try:
            weight = np.tile(1.0 / self._scale**2, len(involved))
            x, _, _, _, multipliers, _ = quadprog.solve_qp(np.diag(weight), weight * u_hat[involved].ravel(), C, b, 0)
        except ValueError:
            # Numerically infeasible: every involved aircraft flies its evading manoeuvre (in the box).
            u[involved] = np.clip(gamma[involved], self._lower, self._upper)
            slack = terms.slack
            if not np.array_equal(u[involved], gamma[involved]):  # judged by the command flown
                flown = np.einsum("pk,pk->p", terms.a_first, u[pairs[:, 0]])
                slack = flown + np.einsum("pk,pk->p", terms.a_second, u[pairs[:, 1]]) + terms.alpha
            ok = slack >= -_ROW_TOL
            bad = np.zeros(count, dtype=bool)
            bad[pairs[~ok].ravel()] = True
            status[involved] = np.where(bad[involved], INFEASIBLE, FALLBACK)
            return FilterResult(u, status, gamma, terms, None, row_active)
        u[involved] = np.clip(x.reshape(-1, 3), self._lower, self._upper)
        row_active = multipliers[: len(pairs)] > 0.0
        status[np.unique(pairs[row_active])] = OPTIMAL
        return FilterResult(u, status, gamma, terms, None, row_active)


def _pick(first: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(np.where(first, a, b), np.where(first, b, a))`` row by row for (P, 3) arrays and a (P,)
    mask, by index into the two stacked (the same rows, copied)."""
    rows = np.arange(len(first))
    both = np.concatenate([a, b])
    return (
        np.take(both, np.where(first, rows, rows + len(first)), axis=0),
        np.take(both, np.where(first, rows + len(first), rows), axis=0),
    )


@runtime_checkable
class SafetyFilterLike(Protocol):
    """What the simulator needs of a filter: :class:`SafetyFilter` and :class:`Unfiltered` meet it.

    Attributes
    ----------
    limits : FixedWingLimits
        The actuator box every returned command lies in.
    sensing_range : float
        Metres (``math.inf`` for unlimited; 0 for a filter that senses nobody).
    """

    limits: FixedWingLimits
    sensing_range: float

    def __call__(
        self, states: np.ndarray, u_hat: np.ndarray, observations=None, cooperative=None, active=None
    ) -> FilterResult:
        """Safe commands for states (N, 4) and nominal commands (N, 3)."""
        ...


class Unfiltered:
    """The baseline without collision avoidance: nominal commands clipped to the actuator box.

    Same call and result type as :class:`SafetyFilter` (no pairs are ever evaluated), so a
    simulation can show what happens without a filter (the paper's Example 1).

    Parameters
    ----------
    limits : FixedWingLimits
        The actuator box the nominal commands are clipped to.
    """

    def __init__(self, limits: FixedWingLimits):
        if not isinstance(limits, FixedWingLimits):
            raise ParameterError(f"limits: expected FixedWingLimits, got {type(limits).__name__}")
        self.limits = limits
        self.sensing_range = 0.0

    def __call__(self, states, u_hat, observations=None, cooperative=None, active=None, *, pairs=None) -> FilterResult:
        states = _validate.state_array("states", states, 4)
        u_hat = _validate.state_array("u_hat", u_hat, 3)
        return FilterResult.unconstrained(self.limits.clip(u_hat))


def _check_limits(barrier: PairBarrier, limits: FixedWingLimits | None) -> FixedWingLimits:
    """The filter's box: the barrier's own limits, or ``limits`` when they agree with it."""
    base = barrier
    while isinstance(base, SensorCompatible):
        base = base.barrier
    own = getattr(base, "limits", None)
    if limits is None:
        if not isinstance(own, FixedWingLimits):
            raise ParameterError(
                f"limits: expected FixedWingLimits ({type(base).__name__} does not carry its limits), got None"
            )
        return own
    if not isinstance(limits, FixedWingLimits):
        raise ParameterError(f"limits: expected FixedWingLimits, got {type(limits).__name__}")
    if isinstance(own, FixedWingLimits) and own != limits:
        raise ParameterError(f"limits: expected the limits the barrier was built for, {own!r}, got {limits!r}")
    if isinstance(base, StraightBarrier):
        speeds = [base.fleet_speeds] if base.fleet_speeds is not None else [base.v1, base.v2]
        for speed in speeds:
            speed = np.asarray(speed, dtype=float)
            if np.any(speed < limits.v_min) or np.any(speed > limits.v_max):
                raise ParameterError(
                    f"barrier: expected straight-manoeuvre speeds in [v_min, v_max] = "
                    f"[{limits.v_min!r}, {limits.v_max!r}] m/s, got {speed.tolist()!r}"
                )
        for climb in (base.zeta1, base.zeta2):
            if abs(climb) > limits.zeta_max:
                raise ParameterError(
                    f"barrier: expected straight-manoeuvre climb rates within +-zeta_max = "
                    f"{limits.zeta_max!r} m/s, got {climb!r}"
                )
    return limits


def _check_geofences(barrier: PairBarrier, limits: FixedWingLimits, mode: str, geofences) -> tuple:
    """The geofence barriers, checked to share the pair barrier's evading manoeuvre and box."""
    if isinstance(geofences, GeofenceBarrier) or not isinstance(geofences, (tuple, list)):
        raise ParameterError(f"geofences: expected a list of GeofenceBarrier, got {geofences!r}")
    geofences = tuple(geofences)
    if not geofences:
        return geofences
    for index, fence in enumerate(geofences):
        if not isinstance(fence, GeofenceBarrier):
            raise ParameterError(f"geofences[{index}]: expected a GeofenceBarrier, got {type(fence).__name__}")
        if fence.limits != limits:
            raise ParameterError(f"geofences[{index}]: expected the filter's limits {limits!r}, got {fence.limits!r}")
    if mode != "decentralized":
        raise ParameterError(f"geofences: expected mode 'decentralized' (static rows are local), got {mode!r}")
    base = barrier.unwrapped
    shared = getattr(base, "speed", None), getattr(base, "turn_rate", None), getattr(base, "sigma", 1.0)
    for index, fence in enumerate(geofences):
        if shared != (fence.speed, fence.turn_rate, 1.0):
            raise ParameterError(
                f"geofences[{index}]: expected the pair barrier's evading turn (a TurnBarrier with sigma = 1 and "
                f"the same margin and direction: one manoeuvre for every row), got speed {fence.speed!r} m/s, "
                f"turn rate {fence.turn_rate!r} rad/s against {type(base).__name__} {shared!r}"
            )
    return geofences


def _check_pairs(pairs, count: int) -> np.ndarray:
    """``pairs`` as a (P, 2) int64 array of ids ``0 <= i < j < count``."""
    array = np.asarray(pairs)
    if array.size == 0:
        return np.empty((0, 2), dtype=np.int64)
    if array.ndim != 2 or array.shape[1] != 2 or array.dtype.kind not in "iu":
        raise ParameterError(f"pairs: expected an integer array of shape (P, 2), got {array.dtype} {array.shape}")
    array = array.astype(np.int64, copy=False)
    if np.any(array[:, 0] < 0) or np.any(array[:, 1] >= count) or np.any(array[:, 0] >= array[:, 1]):
        raise ParameterError(f"pairs: expected ids 0 <= i < j < {count} in every pair, got {array[:3].tolist()}...")
    return array


def _fleet_gamma(terms: PairTerms, count: int) -> np.ndarray:
    """Each aircraft's evading manoeuvre, checked to be the same in all of its pairs."""
    gamma = np.full((count, 3), np.nan)
    pairs = terms.pairs
    if not len(pairs):
        return gamma
    gamma[pairs[:, 1]] = terms.gamma_second
    gamma[pairs[:, 0]] = terms.gamma_first
    mismatch_first = np.abs(gamma[pairs[:, 0]] - terms.gamma_first).max(axis=1) > 1e-12
    mismatch_second = np.abs(gamma[pairs[:, 1]] - terms.gamma_second).max(axis=1) > 1e-12
    if mismatch_first.any() or mismatch_second.any():
        side = 0 if np.any(mismatch_first) else 1
        aircraft = int(pairs[np.argmax(mismatch_first if side == 0 else mismatch_second), side])
        raise ParameterError(
            f"barrier: the evading manoeuvre of aircraft {aircraft} differs between its pairs; the "
            f"fleet filters need one shared manoeuvre per aircraft (turn barrier: sigma = 1; "
            f"straight barrier: fleet_speeds)"
        )
    return gamma
