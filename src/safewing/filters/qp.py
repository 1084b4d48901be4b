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
* :func:`solve_reference`, the independent oracle: one clarabel interior-point solve per
  aircraft. Slow; for tests and benchmarks.

:func:`check_kkt` measures how far a returned solution is from satisfying the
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

import numba
import numpy as np

from safewing.errors import ParameterError, SafewingError

__all__ = [
    "INFEASIBLE",
    "MAXITER",
    "OPTIMAL",
    "STATUS_NAMES",
    "UNCONSTRAINED",
    "QPBatchSolution",
    "SolverError",
    "check_kkt",
    "solve_batch",
    "solve_reference",
]

UNCONSTRAINED = 0
"""``u_hat`` lies in the box and satisfies every row; ``u`` is ``u_hat`` bit for bit."""
OPTIMAL = 1
"""The QP was solved; ``u`` is its minimiser (rows hold to ``tol``; see the module docstring)."""
INFEASIBLE = 2
"""Proven: no ``u`` in the box meets every row to ``tol``; ``u`` is the last iterate, clipped."""
MAXITER = 3
"""Iteration cap hit (cycling) or numerical breakdown; ``u`` is the last iterate, clipped."""

STATUS_NAMES = ("unconstrained", "optimal", "infeasible", "maxiter")
"""Names of the status codes, indexed by code."""

ROW_NORM_TINY = 1e-12
"""Rows with ``|A_r|`` below this are constant constraints ``0 >= b_r``."""

_DEPENDENCE_TOL = 1e-12  # |z| at or below this: n_p lies in the span of the active normals
_RATIO_TOL = 1e-14  # dual-direction components at or below this do not block a step
_NO_ROW = -100  # "no violated row" (box codes are -1..-6, general rows >= 0)
_DEAD_END_FACTOR = 1e3  # unproven dead end: accept clip(x) if rows hold to this * tol


class SolverError(SafewingError, RuntimeError):
    """A QP backend is missing or failed (re-raised as safewing's own error)."""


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
        General rows in the final active set (for :func:`solve_reference`: rows whose
        normalised slack is at most 1e-7).
    multipliers : ndarray of float64, shape (R,)
        KKT multipliers ``lambda_r >= 0`` of the general rows, in the units of the rows as
        given (not normalised): ``u - u_hat = sum_r lambda_r A_r + box terms``. Zero for
        inactive rows.
    box_active : ndarray of int8, shape (N, 3)
        -1 where ``u`` sits on an active lower bound, +1 on an active upper bound, 0 free.
    iterations : ndarray of int32, shape (N,)
        Active-set steps taken (0 when unconstrained; clarabel's iteration count for
        :func:`solve_reference`).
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
# The compiled dual active-set kernel
# --------------------------------------------------------------------------------------------


@numba.njit(cache=True)
def _row_normal(code, normals, offsets, lo, hi, out):
    """Write the unit normal of constraint ``code`` into ``out`` and return its offset.

    Codes: ``r >= 0`` general row r; ``-1 - k`` lower bound of input k; ``-4 - k`` upper.
    """
    if code >= 0:
        out[0] = normals[code, 0]
        out[1] = normals[code, 1]
        out[2] = normals[code, 2]
        return offsets[code]
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    if code >= -3:
        k = -1 - code
        out[k] = 1.0
        return lo[k]
    k = -4 - code
    out[k] = -1.0
    return -hi[k]


@numba.njit(cache=True)
def _qr_active(active_normals, q, basis, upper):
    """QR of the ``q`` active normals (rows of ``active_normals``) by Gram-Schmidt.

    ``active_normals[j] = sum_{i <= j} upper[i, j] basis[i]`` with orthonormal ``basis`` rows.
    Returns the smallest diagonal entry of ``upper`` (1.0 when ``q == 0``).
    """
    smallest = 1.0
    for j in range(q):
        v0 = active_normals[j, 0]
        v1 = active_normals[j, 1]
        v2 = active_normals[j, 2]
        for i in range(j):
            upper[i, j] = 0.0
        for _sweep in range(2):  # re-orthogonalise once: orthogonality to round-off
            for i in range(j):
                c = basis[i, 0] * v0 + basis[i, 1] * v1 + basis[i, 2] * v2
                upper[i, j] += c
                v0 -= c * basis[i, 0]
                v1 -= c * basis[i, 1]
                v2 -= c * basis[i, 2]
        norm = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        upper[j, j] = norm
        if norm < smallest:
            smallest = norm
        if norm > 0.0:
            basis[j, 0] = v0 / norm
            basis[j, 1] = v1 / norm
            basis[j, 2] = v2 / norm
        for i in range(j + 1, 3):
            upper[i, j] = 0.0
    return smallest


@numba.njit(cache=True)
def _clip_meets_rows(x, lo, hi, normals, offsets, is_zero_row, r_begin, r_end, slack_tol):
    """Whether the box clip of ``x`` moves it by at most ``slack_tol`` and meets every row."""
    y = np.empty(3)
    for c in range(3):
        y[c] = min(max(x[c], lo[c]), hi[c])
        if abs(y[c] - x[c]) > slack_tol:
            return False
    for r in range(r_begin, r_end):
        if is_zero_row[r]:
            continue
        s = normals[r, 0] * y[0] + normals[r, 1] * y[1] + normals[r, 2] * y[2] - offsets[r]
        if s < -slack_tol:
            return False
    return True


@numba.njit(cache=True)
def _certificate_margin(n_p, b_p, ratio, active_normals, active_offsets, q, lo, hi):
    """Margin and total weight of the Farkas certificate at a dead end.

    With weights ``w_p = 1`` and ``w_j = max(-ratio_j, 0)``, every point ``y`` of the box has
    ``sum_k w_k s_k(y) = g . y - sum_k w_k c_k <= max_box(g . y) - sum_k w_k c_k`` where
    ``g = n_p + sum_j w_j n_j``. The returned margin is ``sum_k w_k c_k - max_box(g . y)``;
    when it exceeds ``tol * sum_k w_k`` some row is violated by more than ``tol`` everywhere.
    """
    g0 = n_p[0]
    g1 = n_p[1]
    g2 = n_p[2]
    offset_sum = b_p
    weight = 1.0
    for j in range(q):
        w = -ratio[j]
        if w > 0.0:
            g0 += w * active_normals[j, 0]
            g1 += w * active_normals[j, 1]
            g2 += w * active_normals[j, 2]
            offset_sum += w * active_offsets[j]
            weight += w
    bound = max(g0 * lo[0], g0 * hi[0]) + max(g1 * lo[1], g1 * hi[1]) + max(g2 * lo[2], g2 * hi[2])
    return offset_sum - bound, weight


@numba.njit(cache=True)
def _snap_to_active_bounds(x, active_codes, q, lo, hi):
    for j in range(q):
        code = active_codes[j]
        if -3 <= code < 0:
            x[-1 - code] = lo[-1 - code]
        elif code < -3:
            x[-4 - code] = hi[-4 - code]


@numba.njit(cache=True)
def _solve_batch_kernel(
    u_hat, lo, hi, A, b, row_start, tol, max_iterations_override,
    u_out, status_out, active_out, multipliers_out, box_active_out, iterations_out,
):  # fmt: skip
    """Dual active-set solve of every aircraft's QP; writes the ``*_out`` arrays in place.

    Inputs are validated, C-contiguous float64 (int64 for ``row_start``): ``u_hat`` (N, 3),
    ``lo``/``hi`` (3,), ``A`` (R, 3), ``b`` (R,), ``row_start`` (N + 1,); ``tol`` a float and
    ``max_iterations_override`` an int (-1: the default cap). Outputs: ``u_out`` (N, 3),
    ``status_out`` (N,) int8, ``active_out`` (R,) bool and ``multipliers_out`` (R,) float64
    (both zero-initialised), ``box_active_out`` (N, 3) int8, ``iterations_out`` (N,) int32.
    """
    n_aircraft = u_hat.shape[0]
    n_rows = A.shape[0]

    row_norm = np.empty(n_rows)
    normals = np.zeros((n_rows, 3))
    offsets = np.zeros(n_rows)
    is_zero_row = np.zeros(n_rows, dtype=np.bool_)
    for r in range(n_rows):
        norm = np.sqrt(A[r, 0] * A[r, 0] + A[r, 1] * A[r, 1] + A[r, 2] * A[r, 2])
        row_norm[r] = norm
        if norm < ROW_NORM_TINY:
            is_zero_row[r] = True
        else:
            normals[r, 0] = A[r, 0] / norm
            normals[r, 1] = A[r, 1] / norm
            normals[r, 2] = A[r, 2] / norm
            offsets[r] = b[r] / norm

    x = np.empty(3)
    n_p = np.empty(3)
    z = np.empty(3)
    w = np.empty(3)
    ratio = np.empty(3)
    active_codes = np.empty(3, dtype=np.int64)
    active_normals = np.zeros((3, 3))
    active_offsets = np.zeros(3)
    lam = np.zeros(3)
    basis = np.zeros((3, 3))
    upper = np.zeros((3, 3))

    for i in range(n_aircraft):
        r_begin = row_start[i]
        r_end = row_start[i + 1]
        if max_iterations_override >= 0:
            max_iterations = max_iterations_override
        else:
            max_iterations = 100 + 10 * (r_end - r_begin + 6)

        # Largest objective over the box: any dual-feasible iterate above it proves infeasibility.
        f_box = 0.0
        scale = 1.0
        for c in range(3):
            x[c] = u_hat[i, c]
            d = max(abs(u_hat[i, c] - lo[c]), abs(hi[c] - u_hat[i, c]))
            f_box += 0.5 * d * d
            scale += u_hat[i, c] * u_hat[i, c] + lo[c] * lo[c] + hi[c] * hi[c]
        f_bound = f_box * (1.0 + 1e-7) + 1e-12 * scale

        zero_row_violated = False
        for r in range(r_begin, r_end):
            if is_zero_row[r] and b[r] > tol:
                zero_row_violated = True

        q = 0
        iterations = 0
        status = OPTIMAL
        added_any = False
        extra_code = _NO_ROW  # a row accepted at a dead end, reported with its multiplier
        extra_lam = 0.0
        done = False
        while not done:
            # Most violated constraint outside the working set.
            p = _NO_ROW
            s_min = -tol
            for c in range(3):
                lower_code = -1 - c
                upper_code = -4 - c
                lower_in = False
                upper_in = False
                for j in range(q):
                    if active_codes[j] == lower_code:
                        lower_in = True
                    elif active_codes[j] == upper_code:
                        upper_in = True
                if not lower_in:
                    s = x[c] - lo[c]
                    if s < s_min:
                        s_min = s
                        p = lower_code
                if not upper_in:
                    s = hi[c] - x[c]
                    if s < s_min:
                        s_min = s
                        p = upper_code
            for r in range(r_begin, r_end):
                if is_zero_row[r]:
                    continue
                in_set = False
                for j in range(q):
                    if active_codes[j] == r:
                        in_set = True
                if in_set:
                    continue
                s = normals[r, 0] * x[0] + normals[r, 1] * x[1] + normals[r, 2] * x[2] - offsets[r]
                if s < s_min:
                    s_min = s
                    p = r
            if p == _NO_ROW:
                break
            added_any = True
            b_p = _row_normal(p, normals, offsets, lo, hi, n_p)
            lam_p = 0.0

            while True:
                if iterations >= max_iterations:
                    status = MAXITER
                    done = True
                    break
                iterations += 1

                smallest = _qr_active(active_normals, q, basis, upper)
                if q > 0 and not smallest > 0.0:  # cannot happen in exact arithmetic
                    status = MAXITER
                    done = True
                    break
                # w = Q n_p, z = n_p - Q^T w (twice, for orthogonality to round-off).
                z[0] = n_p[0]
                z[1] = n_p[1]
                z[2] = n_p[2]
                for j in range(q):
                    w[j] = 0.0
                for _sweep in range(2):
                    for j in range(q):
                        c = basis[j, 0] * z[0] + basis[j, 1] * z[1] + basis[j, 2] * z[2]
                        w[j] += c
                        z[0] -= c * basis[j, 0]
                        z[1] -= c * basis[j, 1]
                        z[2] -= c * basis[j, 2]
                # ratio = R^{-1} w (back substitution): n_p = sum_j ratio_j N_j + z.
                for j in range(q - 1, -1, -1):
                    acc = w[j]
                    for k in range(j + 1, q):
                        acc -= upper[j, k] * ratio[k]
                    ratio[j] = acc / upper[j, j]
                if q == 3:
                    z_norm = 0.0
                else:
                    z_norm = np.sqrt(z[0] * z[0] + z[1] * z[1] + z[2] * z[2])
                independent = z_norm > _DEPENDENCE_TOL

                # Partial (dual) step length: the first active multiplier to reach zero.
                t1 = np.inf
                blocking = -1
                for j in range(q):
                    if ratio[j] > _RATIO_TOL:
                        t = lam[j] / ratio[j]
                        if t < t1:
                            t1 = t
                            blocking = j
                # Full (primal) step length: makes row p active.
                t2 = np.inf
                if independent:
                    s_p = n_p[0] * x[0] + n_p[1] * x[1] + n_p[2] * x[2] - b_p
                    t2 = -s_p / (z[0] * n_p[0] + z[1] * n_p[1] + z[2] * n_p[2])
                    if t2 < 0.0:
                        t2 = 0.0
                if t1 == np.inf and t2 == np.inf:
                    # Dead end: n_p + sum_j w_j N_j ~ 0 with w_j = -r_j >= 0, a Farkas
                    # certificate. It proves that no point violates every row by <= tol when
                    # its margin exceeds tol * (1 + sum w). Otherwise the violation of p is
                    # within round-off of an ill-conditioned working set: accept x (clipped)
                    # if it meets every row to _DEAD_END_FACTOR * tol.
                    done = True
                    margin, weight = _certificate_margin(n_p, b_p, ratio, active_normals, active_offsets, q, lo, hi)
                    if margin > tol * weight:
                        status = INFEASIBLE
                    elif _clip_meets_rows(
                        x, lo, hi, normals, offsets, is_zero_row, r_begin, r_end,
                        _DEAD_END_FACTOR * tol,
                    ):  # fmt: skip
                        extra_code = p
                        extra_lam = lam_p
                    else:  # neither proven infeasible nor a usable point: numerical breakdown
                        status = MAXITER
                    break

                full = t2 <= t1
                t = t2 if full else t1
                if independent:
                    x[0] += t * z[0]
                    x[1] += t * z[1]
                    x[2] += t * z[2]
                for j in range(q):
                    lam[j] -= t * ratio[j]
                    if lam[j] < 0.0:
                        lam[j] = 0.0
                lam_p += t
                if full:
                    active_codes[q] = p
                    active_normals[q, 0] = n_p[0]
                    active_normals[q, 1] = n_p[1]
                    active_normals[q, 2] = n_p[2]
                    active_offsets[q] = b_p
                    lam[q] = lam_p
                    q += 1
                else:
                    for j in range(blocking, q - 1):
                        active_codes[j] = active_codes[j + 1]
                        active_normals[j, 0] = active_normals[j + 1, 0]
                        active_normals[j, 1] = active_normals[j + 1, 1]
                        active_normals[j, 2] = active_normals[j + 1, 2]
                        active_offsets[j] = active_offsets[j + 1]
                        lam[j] = lam[j + 1]
                    q -= 1
                _snap_to_active_bounds(x, active_codes, q, lo, hi)

                if independent:
                    f = 0.0
                    for c in range(3):
                        d = x[c] - u_hat[i, c]
                        f += 0.5 * d * d
                    if f > f_bound:  # weak duality: no feasible point is this good
                        status = INFEASIBLE
                        done = True
                        break
                if full:
                    break

        if status == OPTIMAL and not added_any:
            inside = True
            for c in range(3):
                if not (lo[c] <= u_hat[i, c] <= hi[c]):
                    inside = False
            if inside:
                status = UNCONSTRAINED
        if zero_row_violated:
            status = INFEASIBLE

        for c in range(3):
            value = x[c]
            if value < lo[c]:
                value = lo[c]
            elif value > hi[c]:
                value = hi[c]
            u_out[i, c] = value
            box_active_out[i, c] = 0
        if extra_code != _NO_ROW and extra_lam > 0.0:
            active_codes[q] = extra_code
            lam[q] = extra_lam
            q += 1
        for j in range(q):
            code = active_codes[j]
            if code >= 0:
                active_out[code] = True
                multipliers_out[code] = lam[j] / row_norm[code]
            elif code >= -3:
                box_active_out[i, -1 - code] = -1
            else:
                box_active_out[i, -4 - code] = 1
        status_out[i] = status
        iterations_out[i] = iterations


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
    _solve_batch_kernel(
        u_hat, lo, hi, A, b, row_start, tol, max_iterations_override,
        u, status, active, multipliers, box_active, iterations,
    )  # fmt: skip
    return QPBatchSolution(u, status, active, multipliers, box_active, iterations)


def _clarabel_settings(clarabel):
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = 1e-10
    settings.tol_gap_rel = 1e-10
    settings.tol_feas = 1e-10
    settings.tol_infeas_abs = 1e-10
    settings.tol_infeas_rel = 1e-10
    settings.tol_ktratio = 1e-8
    settings.max_iter = 200
    return settings


def solve_reference(u_hat, lo, hi, A, b, row_start, *, tol=1e-9) -> QPBatchSolution:
    """Solve each aircraft's QP with clarabel, one call per aircraft (the test oracle).

    Same problem (including the rule for rows with ``|A_r| < 1e-12``) and result type as
    :func:`solve_batch`, computed by an independent interior-point solver (rows scaled to unit
    norm before they reach clarabel). ``u`` is clarabel's solution as returned (not clipped,
    and not replaced by ``u_hat`` when the status is :data:`UNCONSTRAINED`; clarabel's error
    reaches a few 1e-5 near box faces and on feasible sets without interior, where it may also
    end with ``NumericalError``, raised as :class:`SolverError`); it is NaN when clarabel
    reports infeasibility. ``active`` marks rows whose normalised slack is at most 1e-7,
    ``multipliers`` are clarabel's duals of the rows (original units), ``box_active`` marks
    bounds within 1e-7 of ``u`` (relative to the bound's magnitude), ``iterations`` are
    clarabel's.

    Parameters
    ----------
    u_hat, lo, hi, A, b, row_start
        As for :func:`solve_batch`.
    tol : float, optional
        Used only to tell :data:`UNCONSTRAINED` from :data:`OPTIMAL`: ``u_hat`` in the box with
        every normalised slack at least ``-tol``.

    Returns
    -------
    QPBatchSolution
        Status from clarabel: ``Solved``/``AlmostSolved`` give :data:`OPTIMAL` (or
        :data:`UNCONSTRAINED`), ``PrimalInfeasible``/``AlmostPrimalInfeasible`` give
        :data:`INFEASIBLE`, ``MaxIterations``/``MaxTime`` give :data:`MAXITER`.

    Raises
    ------
    ParameterError
        On invalid arguments, as :func:`solve_batch`.
    SolverError
        If clarabel is not installed, raises, or ends with any other status.
    """
    u_hat, lo, hi, A, b, row_start = _validate(u_hat, lo, hi, A, b, row_start)
    tol = _validate_tol(tol)
    try:
        import clarabel
    except ImportError as exc:
        raise SolverError(
            "solve_reference: needs the optional dependency clarabel (pip install 'safewing[test]')"
        ) from exc
    from scipy import sparse

    n_aircraft = u_hat.shape[0]
    n_rows = A.shape[0]
    u = np.full((n_aircraft, 3), np.nan)
    status = np.empty(n_aircraft, dtype=np.int8)
    active = np.zeros(n_rows, dtype=np.bool_)
    multipliers = np.zeros(n_rows)
    box_active = np.zeros((n_aircraft, 3), dtype=np.int8)
    iterations = np.zeros(n_aircraft, dtype=np.int32)

    settings = _clarabel_settings(clarabel)
    hessian = sparse.identity(3, format="csc")
    eye = np.eye(3)
    norms = np.linalg.norm(A, axis=1)
    solved = {clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved}
    infeasible = {
        clarabel.SolverStatus.PrimalInfeasible,
        clarabel.SolverStatus.AlmostPrimalInfeasible,
    }
    capped = {clarabel.SolverStatus.MaxIterations, clarabel.SolverStatus.MaxTime}

    for i in range(n_aircraft):
        all_rows = np.arange(row_start[i], row_start[i + 1])
        zero = norms[all_rows] < ROW_NORM_TINY
        if np.any(b[all_rows[zero]] > tol):  # the constant constraint 0 >= b_r fails
            status[i] = INFEASIBLE
            continue
        rows = all_rows[~zero]  # the other tiny rows hold (0 >= b_r), as in solve_batch
        A_i, b_i, norms_i = A[rows], b[rows], norms[rows]
        k = len(rows)
        # clarabel's form G u + s = h, s >= 0, with rows -A_i (A_i u >= b_i), -I (u >= lo), I.
        # The rows are scaled to unit norm: clarabel's own equilibration can stall on rows of
        # very different magnitudes (seen: MaxIterations on a well-posed problem).
        G = sparse.csc_matrix(np.vstack([-A_i / norms_i[:, None], -eye, eye]))
        h = np.concatenate([-b_i / norms_i, -lo, hi])
        try:
            solver = clarabel.DefaultSolver(hessian, -u_hat[i], G, h, [clarabel.NonnegativeConeT(k + 6)], settings)
            result = solver.solve()
        except Exception as exc:  # backend failure, re-raised as safewing's own error
            raise SolverError(f"solve_reference: clarabel failed on aircraft {i}: {exc}") from exc
        iterations[i] = result.iterations
        if result.status in solved:
            x = np.asarray(result.x, dtype=np.float64)
            duals = np.asarray(result.z, dtype=np.float64)
            u[i] = x
            active[rows] = (A_i @ x - b_i) / norms_i <= 1e-7
            multipliers[rows] = duals[:k] / norms_i
            at_lo = np.abs(x - lo) <= 1e-7 * (1.0 + np.abs(lo))
            at_hi = np.abs(x - hi) <= 1e-7 * (1.0 + np.abs(hi))
            box_active[i] = np.where(at_lo, -1, np.where(at_hi, 1, 0))
            in_box = bool(np.all(lo <= u_hat[i]) and np.all(u_hat[i] <= hi))
            rows_hold = bool(np.all((A_i @ u_hat[i] - b_i) / norms_i >= -tol))
            status[i] = UNCONSTRAINED if in_box and rows_hold else OPTIMAL
        elif result.status in infeasible:
            status[i] = INFEASIBLE
        elif result.status in capped:
            status[i] = MAXITER
            u[i] = np.asarray(result.x, dtype=np.float64)
        else:
            raise SolverError(f"solve_reference: clarabel ended with status {result.status} on aircraft {i}")
    return QPBatchSolution(u, status, active, multipliers, box_active, iterations)


def check_kkt(u_hat, lo, hi, A, b, row_start, sol: QPBatchSolution, tol=1e-9) -> np.ndarray:
    """Largest violation of the KKT conditions of each aircraft's QP at a returned solution.

    With normalised rows ``n_r = A_r / |A_r|``, slacks ``s_r = (A_r . u - b_r) / |A_r|`` and
    normalised multipliers ``m_r = lambda_r |A_r|`` (``lambda_r`` from ``sol.multipliers``), the
    residual of aircraft ``i`` is the largest of

    * primal feasibility: ``max(0, -s_r)`` and the distance of ``u`` outside the box;
    * dual feasibility: ``max(0, -m_r)``;
    * complementarity: ``min(|m_r|, |s_r|)``;
    * stationarity with the box: with ``g = u - u_hat - sum_r lambda_r A_r`` (which must equal
      the box multipliers), component ``k`` contributes the smallest of ``|g_k|`` (free),
      ``max(0, -g_k) + |u_k - lo_k|`` (on the lower bound) and ``max(0, g_k) + |u_k - hi_k|``
      (on the upper bound).

    All terms are in input units. The box multipliers are implied, so the check does not rely on
    ``sol.box_active``. For an infeasible problem the residual is that of the returned iterate
    and is expected to be large.

    Parameters
    ----------
    u_hat, lo, hi, A, b, row_start
        The batch, as for :func:`solve_batch`.
    sol : QPBatchSolution
        The solution to check; uses ``sol.u`` and ``sol.multipliers``.
    tol : float, optional
        A row with ``|A_r| < 1e-12`` counts as satisfied when ``b_r <= tol``, as in
        :func:`solve_batch`; otherwise it contributes ``b_r``.

    Returns
    -------
    ndarray of float64, shape (N,)
        The largest residual of each aircraft (NaN where ``sol.u`` is NaN).
    """
    u_hat, lo, hi, A, b, row_start = _validate(u_hat, lo, hi, A, b, row_start)
    tol = _validate_tol(tol)
    if not isinstance(sol, QPBatchSolution):
        raise ParameterError(f"sol: expected a QPBatchSolution, got {type(sol).__name__}")
    n_aircraft = u_hat.shape[0]
    n_rows = A.shape[0]
    u = np.asarray(sol.u, dtype=np.float64)
    lam = np.asarray(sol.multipliers, dtype=np.float64)
    if u.shape != (n_aircraft, 3):
        raise ParameterError(f"sol.u: expected shape ({n_aircraft}, 3), got {u.shape}")
    if lam.shape != (n_rows,):
        raise ParameterError(f"sol.multipliers: expected shape ({n_rows},), got {lam.shape}")

    owner = np.repeat(np.arange(n_aircraft), np.diff(row_start))
    norms = np.linalg.norm(A, axis=1)
    zero = norms < ROW_NORM_TINY
    safe = np.where(zero, 1.0, norms)
    raw_slack = np.einsum("rk,rk->r", A, u[owner]) - b
    slack = raw_slack / safe
    scaled_lam = lam * safe
    row_residual = np.maximum.reduce(
        [
            np.maximum(-slack, 0.0),
            np.maximum(-scaled_lam, 0.0),
            np.minimum(np.abs(scaled_lam), np.abs(slack)),
        ]
    )
    row_residual = np.where(zero, np.where(b <= tol, 0.0, b), row_residual)

    pull = np.zeros((n_aircraft, 3))
    np.add.at(pull, owner, lam[:, None] * np.where(zero, 0.0, 1.0)[:, None] * A)
    g = u - u_hat - pull
    stationarity = np.minimum.reduce(
        [
            np.abs(g),
            np.maximum(-g, 0.0) + np.abs(u - lo),
            np.maximum(g, 0.0) + np.abs(u - hi),
        ]
    )
    outside_box = np.maximum(np.maximum(lo - u, u - hi), 0.0)
    residual = np.max(np.maximum(stationarity, outside_box), axis=1)
    if n_rows:
        per_aircraft = np.zeros(n_aircraft)
        np.maximum.at(per_aircraft, owner, row_residual)
        residual = np.maximum(residual, per_aircraft)
    residual = np.where(np.any(np.isnan(u), axis=1), np.nan, residual)
    return residual
