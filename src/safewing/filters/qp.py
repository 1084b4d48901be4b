r"""The small-QP solver seam: one 3-variable QP per aircraft, solved exactly and in batch.

Every aircraft ``i`` of a fleet of ``N`` solves its own quadratic programme in the input
``u = [v, omega, zeta]`` (paper: the decentralised safety filter, one QP per vehicle)

.. math::

    \min_u \tfrac12 \lVert u - \hat u_i \rVert^2
    \quad\text{s.t.}\quad lo \le u \le hi, \qquad A_r u \ge b_r,\; r \in \mathcal R_i ,

where the box ``[lo, hi]`` (the actuator limits) is the same for every aircraft and
``\mathcal R_i`` are the ``k_i`` constraint rows aircraft ``i`` owns. The rows of the whole fleet
are packed like a CSR matrix: ``A`` has shape ``(R, 3)``, ``b`` shape ``(R,)``, and aircraft
``i`` owns rows ``row_start[i]:row_start[i + 1]``.

Two solvers sit behind the same result type, :class:`QPBatchSolution`:

* :func:`solve_batch`, the hot path: a dual active-set method (Goldfarb and Idnani, 1983)
  specialised to the identity Hessian and compiled with numba, looping over the aircraft inside
  the compiled kernel. It is exact up to round-off (no interior-point tolerance).
* :func:`safewing.filters.qp_reference.solve_reference`, the independent oracle: one clarabel interior-point solve per
  aircraft. Slow; for tests and benchmarks.

:func:`safewing.filters.qp_reference.check_kkt` measures how far a returned solution is from satisfying the
Karush-Kuhn-Tucker conditions; the tests use it as a third, solver-free oracle.

The dual active-set method
--------------------------
The box is treated as six extra rows, ``e_k . u >= lo_k`` and ``-e_k . u >= -hi_k``. General
rows are normalised, ``n_r = A_r / |A_r|`` and ``c_r = b_r / |A_r|``, so every slack
``s_r = n_r . u - c_r`` is a signed distance in input units. A row with ``|A_r| < 1e-12`` is
treated as the constant constraint ``0 >= b_r``: satisfied when ``b_r <= tol``, otherwise the
problem is infeasible.

With Hessian ``I`` the method reads (``W`` is the working set of active rows, at most 3
linearly independent normals in R^3, ``lambda`` their multipliers):

1. Start at the unconstrained minimiser ``x = u_hat`` with ``W`` empty.
2. Pick the most violated row ``p`` not in ``W`` (``s_p < -tol``). None: ``x`` is optimal.
3. With ``N`` the matrix of active normals (QR factorised, ``N = Q R``, by modified
   Gram-Schmidt with re-orthogonalisation), the primal direction is the part of ``n_p``
   orthogonal to the active normals, ``z = n_p - Q^T Q n_p``, and the dual direction is
   ``r = R^{-1} Q n_p`` (so ``n_p = N r + z``).
4. Full step ``t2 = -s_p / (z . n_p)`` (infinite when ``|z| <= 1e-12``: ``n_p`` depends on
   ``W``); partial step ``t1 = min_{r_j > 0} lambda_j / r_j``. ``t = min(t1, t2)``. Both
   infinite: no step is possible. Then ``n_p + sum_j w_j n_j = 0`` with ``w = -r >= 0`` is a
   Farkas certificate: if ``sum w_k c_k`` exceeds ``tol sum w_k`` (up to the round-off of the
   combination, bounded over the box), no point violates every row by at most ``tol`` and the
   problem is infeasible. When the margin is smaller, the violation of ``p`` is within
   round-off of an ill-conditioned working set (e.g. a row a tiny angle from a box face that
   meets the box only on an edge); the iterate, clipped into the box, is then accepted as
   optimal if it meets every row to ``1000 tol`` (``p`` joins the reported active set with its
   multiplier), otherwise the status is :data:`MAXITER` (numerical breakdown).
5. ``x += t z``, ``lambda_W -= t r``, ``lambda_p += t``. Full step: add ``p`` to ``W`` and go
   to 2. Partial step: drop the blocking row from ``W`` and go to 3 with the same ``p``.

Every iterate minimises the objective over the affine set of its working set with
non-negative multipliers, so its objective is a lower bound on the optimum (weak duality). An
iterate whose objective exceeds the largest value of ``1/2 |u - u_hat|^2`` over the box proves
the problem infeasible; this guard keeps near-dependent rows from producing huge steps. An
iteration cap of ``100 + 10 (k_i + 6)`` guards against cycling on degenerate problems; hitting it
is reported as :data:`MAXITER`, never as a silent answer.

Examples
--------
>>> import numpy as np
>>> from safewing.filters.qp import solve_batch, STATUS_NAMES
>>> u_hat = np.array([[20.0, 0.0, 0.0], [30.0, 0.0, 0.0]])
>>> lo, hi = np.array([15.0, -0.2, -3.9]), np.array([25.0, 0.2, 3.9])
>>> A = np.array([[0.0, 1.0, 0.0]])          # aircraft 1 must turn left: omega >= 0.1
>>> b = np.array([0.1])
>>> row_start = np.array([0, 0, 1])
>>> sol = solve_batch(u_hat, lo, hi, A, b, row_start)
>>> [STATUS_NAMES[s] for s in sol.status]
['unconstrained', 'optimal']
>>> sol.u[1].tolist(), sol.box_active[1].tolist(), sol.multipliers.tolist()
([25.0, 0.1, 0.0], [1, 0, 0], [0.1])
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ParameterError, SolverError
from .status import QPStatus
from .tolerances import ROW_NORM_TINY

__all__ = [
    "INFEASIBLE",
    "MAXITER",
    "OPTIMAL",
    "ROW_NORM_TINY",
    "STATUS_NAMES",
    "UNCONSTRAINED",
    "QPBatchSolution",
    "SolverError",
    "solve_batch",
]

UNCONSTRAINED = QPStatus.UNCONSTRAINED
"""``u_hat`` lies in the box and satisfies every row; ``u`` is ``u_hat`` bit for bit."""
OPTIMAL = QPStatus.OPTIMAL
"""The QP was solved; ``u`` is its minimiser (rows hold to ``tol``; see the module docstring)."""
INFEASIBLE = QPStatus.INFEASIBLE
"""Proven: no ``u`` in the box meets every row to ``tol``; ``u`` is the last iterate, clipped."""
MAXITER = QPStatus.MAXITER
"""Iteration cap hit (cycling) or numerical breakdown; ``u`` is the last iterate, clipped."""

STATUS_NAMES = QPStatus.names()
"""Names of the status codes, indexed by code."""


@dataclasses.dataclass(frozen=True)
class QPBatchSolution:
    """Solutions of a batch of per-aircraft QPs (see the module docstring).

    The arrays are read-only.

    Attributes
    ----------
    u : ndarray of float64, shape (N, 3)
        The inputs ``[v, omega, zeta]`` (m/s, rad/s, m/s). Meaningful when ``status`` is
        :data:`UNCONSTRAINED` or :data:`OPTIMAL`; otherwise the last iterate, which the caller
        replaces by a fallback.
    status : ndarray of int8, shape (N,)
        :data:`UNCONSTRAINED`, :data:`OPTIMAL`, :data:`INFEASIBLE` or :data:`MAXITER`; names in
        :data:`STATUS_NAMES`.
    active : ndarray of bool, shape (R,)
        General rows in the final active set (for :func:`~safewing.filters.qp_reference.solve_reference`: rows whose
        normalised slack is at most 1e-7).
    multipliers : ndarray of float64, shape (R,)
        KKT multipliers ``lambda_r >= 0`` of the general rows, in the units of the rows as
        given (not normalised): ``u - u_hat = sum_r lambda_r A_r + box terms``. Zero for
        inactive rows.
    box_active : ndarray of int8, shape (N, 3)
        -1 where ``u`` sits on an active lower bound, +1 on an active upper bound, 0 free.
    iterations : ndarray of int32, shape (N,)
        Active-set steps taken (0 when unconstrained; clarabel's iteration count for
        :func:`~safewing.filters.qp_reference.solve_reference`).
    """

    u: np.ndarray
    status: np.ndarray
    active: np.ndarray
    multipliers: np.ndarray
    box_active: np.ndarray
    iterations: np.ndarray

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            view = np.asarray(getattr(self, field.name)).view()
            view.setflags(write=False)  # a read-only view: the caller's array stays writable
            object.__setattr__(self, field.name, view)

    def status_counts(self) -> dict[str, int]:
        """Number of aircraft per status.

        Returns
        -------
        dict of str to int
            ``{name: count}`` for every name in :data:`STATUS_NAMES`.
        """
        counts = np.bincount(self.status.astype(np.int64), minlength=len(STATUS_NAMES))
        return {name: int(counts[code]) for code, name in enumerate(STATUS_NAMES)}


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def _float_array(name: str, value, shape_text: str) -> np.ndarray:
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name}: expected an array of shape {shape_text}, got {exc}") from None
    if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        raise ParameterError(f"{name}: expected a real numeric array of shape {shape_text}, got dtype {array.dtype}")
    return np.ascontiguousarray(array, dtype=np.float64)


def _check_finite(name: str, array: np.ndarray) -> None:
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        index = tuple(int(j) for j in bad)
        raise ParameterError(f"{name}: expected finite values, got {array[index]} at index {index}")


def _validate(u_hat, lo, hi, A, b, row_start):
    """Convert and check the batch; return contiguous float64/int64 arrays."""
    u_hat = _float_array("u_hat", u_hat, "(N, 3)")
    if u_hat.ndim != 2 or u_hat.shape[1] != 3:
        raise ParameterError(f"u_hat: expected shape (N, 3), got {u_hat.shape}")
    _check_finite("u_hat", u_hat)
    n_aircraft = u_hat.shape[0]

    lo = _float_array("lo", lo, "(3,)")
    hi = _float_array("hi", hi, "(3,)")
    for name, bound in (("lo", lo), ("hi", hi)):
        if bound.shape != (3,):
            raise ParameterError(f"{name}: expected shape (3,), got {bound.shape}")
        _check_finite(name, bound)
    if not np.all(lo < hi):
        raise ParameterError(f"lo, hi: expected lo < hi componentwise, got lo={lo.tolist()}, hi={hi.tolist()}")

    A = _float_array("A", A, "(R, 3)")
    if A.ndim != 2 or A.shape[1] != 3:
        raise ParameterError(f"A: expected shape (R, 3), got {A.shape}")
    _check_finite("A", A)
    n_rows = A.shape[0]
    b = _float_array("b", b, f"({n_rows},)")
    if b.shape != (n_rows,):
        raise ParameterError(f"b: expected shape ({n_rows},) to match A, got {b.shape}")
    _check_finite("b", b)

    try:
        row_start_in = np.asarray(row_start)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"row_start: expected an integer array of shape ({n_aircraft + 1},), got {exc}") from None
    if not np.issubdtype(row_start_in.dtype, np.integer):
        raise ParameterError(
            f"row_start: expected an integer array of shape ({n_aircraft + 1},), got dtype {row_start_in.dtype}"
        )
    if row_start_in.shape != (n_aircraft + 1,):
        raise ParameterError(
            f"row_start: expected shape ({n_aircraft + 1},) for N={n_aircraft} aircraft, got {row_start_in.shape}"
        )
    row_start = np.ascontiguousarray(row_start_in, dtype=np.int64)
    if row_start[0] != 0 or row_start[-1] != n_rows:
        raise ParameterError(
            f"row_start: expected row_start[0] == 0 and row_start[-1] == R == {n_rows}, "
            f"got {int(row_start[0])} and {int(row_start[-1])}"
        )
    steps = np.diff(row_start)
    if np.any(steps < 0):
        i = int(np.argmax(steps < 0))
        raise ParameterError(
            f"row_start: expected a nondecreasing array, got row_start[{i}]={int(row_start[i])}"
            f" > row_start[{i + 1}]={int(row_start[i + 1])}"
        )
    return u_hat, lo, hi, A, b, row_start


def _validate_tol(tol) -> float:
    try:
        value = float(tol)
    except (TypeError, ValueError):
        raise ParameterError(f"tol: expected a positive finite float, got {tol!r}") from None
    if not (np.isfinite(value) and value > 0.0):
        raise ParameterError(f"tol: expected a positive finite float, got {tol!r}")
    return value


# --------------------------------------------------------------------------------------------
# Public entry points
# --------------------------------------------------------------------------------------------


def solve_batch(u_hat, lo, hi, A, b, row_start, *, tol=1e-9, max_iterations=None) -> QPBatchSolution:
    """Solve the QPs of all aircraft exactly with the compiled dual active-set method.

    Solves, for every aircraft ``i``, ``min 1/2 |u - u_hat_i|^2`` subject to
    ``lo <= u <= hi`` and ``A_r u >= b_r`` for ``r`` in ``row_start[i]:row_start[i + 1]``
    (see the module docstring for the method). Aircraft are independent: solving one alone
    gives the same bits as solving it inside a batch.

    Parameters
    ----------
    u_hat : array_like of float, shape (N, 3)
        Nominal inputs ``[v, omega, zeta]`` (m/s, rad/s, m/s).
    lo, hi : array_like of float, shape (3,)
        Input box, ``lo < hi`` componentwise, shared by every aircraft.
    A : array_like of float, shape (R, 3)
        Constraint rows of the whole fleet (e.g. ``L_g h`` of each sensed pair).
    b : array_like of float, shape (R,)
        Right-hand sides: row ``r`` reads ``A[r] . u >= b[r]``.
    row_start : array_like of int, shape (N + 1,)
        Nondecreasing, ``row_start[0] == 0``, ``row_start[N] == R``; aircraft ``i`` owns rows
        ``row_start[i]:row_start[i + 1]``.
    tol : float, optional
        Feasibility tolerance: a row counts as violated when its normalised slack
        ``(A_r . u - b_r) / |A_r|`` is below ``-tol`` (input units). Rows with
        ``|A_r| < 1e-12`` are satisfied when ``b_r <= tol``.
    max_iterations : int, optional
        Active-set steps allowed per aircraft; default ``100 + 10 (k_i + 6)``.

    Returns
    -------
    QPBatchSolution
        ``u`` is always inside the box (it is clipped there; the clip moves an optimal ``u``
        by at most ``tol``). ``status`` is :data:`UNCONSTRAINED` when ``u_hat`` lies in the box
        and violates no row (then ``u`` is ``u_hat`` bit for bit), :data:`OPTIMAL`,
        :data:`INFEASIBLE` (``u`` is the last iterate) or :data:`MAXITER`. For the last two,
        ``active``, ``multipliers`` and ``box_active`` describe the last iterate.

    Raises
    ------
    ParameterError
        If an argument has a wrong shape or dtype, holds NaN or infinity, ``lo >= hi``
        somewhere, ``row_start`` is not a valid partition of the rows, or ``tol`` is not a
        positive finite number.
    """
    u_hat, lo, hi, A, b, row_start = _validate(u_hat, lo, hi, A, b, row_start)
    tol = _validate_tol(tol)
    if max_iterations is None:
        max_iterations_override = -1
    elif isinstance(max_iterations, (int, np.integer)) and not isinstance(max_iterations, bool) and max_iterations >= 0:
        max_iterations_override = int(max_iterations)
    else:
        raise ParameterError(f"max_iterations: expected None or a non-negative int, got {max_iterations!r}")

    n_aircraft = u_hat.shape[0]
    n_rows = A.shape[0]
    u = np.empty((n_aircraft, 3))
    status = np.empty(n_aircraft, dtype=np.int8)
    active = np.zeros(n_rows, dtype=np.bool_)
    multipliers = np.zeros(n_rows)
    box_active = np.zeros((n_aircraft, 3), dtype=np.int8)
    iterations = np.zeros(n_aircraft, dtype=np.int32)
    from .qp_kernel import _solve_batch_kernel  # numba: imported at the first solve, not with safewing

    _solve_batch_kernel(
        u_hat, lo, hi, A, b, row_start, tol, max_iterations_override,
        u, status, active, multipliers, box_active, iterations,
    )  # fmt: skip
    return QPBatchSolution(u, status, active, multipliers, box_active, iterations)
