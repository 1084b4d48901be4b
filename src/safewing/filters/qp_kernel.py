"""The compiled dual active-set kernel behind :func:`safewing.filters.qp.solve_batch`.

The method is described in :mod:`safewing.filters.qp`. This module holds only the numba code;
the entry point validates its arguments and allocates the outputs. Status codes are the plain
integers of :class:`safewing.filters.status.QPStatus` (numba freezes globals at compile time).
"""

from __future__ import annotations

import numba
import numpy as np

from .status import QPStatus
from .tolerances import ROW_NORM_TINY  # rows with |A_r| below it are constant constraints 0 >= b_r

UNCONSTRAINED = int(QPStatus.UNCONSTRAINED)
OPTIMAL = int(QPStatus.OPTIMAL)
INFEASIBLE = int(QPStatus.INFEASIBLE)
MAXITER = int(QPStatus.MAXITER)

_DEPENDENCE_TOL = 1e-12  # |z| at or below this: n_p lies in the span of the active normals
_RATIO_TOL = 1e-14  # dual-direction components at or below this do not block a step
_NO_ROW = -100  # "no violated row" (box codes are -1..-6, general rows >= 0)
_DEAD_END_FACTOR = 1e3  # unproven dead end: accept clip(x) if rows hold to this * tol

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
