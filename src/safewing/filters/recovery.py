r"""The way out of ``h < 0``: the recovery command of an aircraft whose QP is infeasible.

When an aircraft's rows cannot all be met in the actuator box (a pair is already below its
barrier, ``h < 0``, e.g. after an autopilot lag carried it across), the paper's fallback flies
the evading manoeuvre ``gamma``, along which ``h`` stays constant (``a_ij . gamma_i + a_ji .
gamma_j = 0`` for the turn barrier): the pair never gets back into the safe set and the
aircraft circle for ever (``filter.fallback = "hold"``).

The recovery (``filter.fallback = "recover"``) asks instead for the largest fraction of what
the rows demand beyond ``gamma`` that the box allows. Row ``r`` of the aircraft reads
``a_r . u >= b_r``; with ``g_r = a_r . gamma`` and ``d_r = b_r - g_r`` (``d_r > 0``: the row
demands more than the manoeuvre gives, ``d_r = -alpha(h) / 2`` for a pair of the turn barrier),
the relaxed row is

.. math::

    a_r \cdot u \ge g_r + \lambda\, d_r \quad (d_r > 0), \qquad a_r \cdot u \ge b_r \quad (d_r \le 0),

and the aircraft flies the nominal-tracking QP's solution at the largest ``lambda in [0, 1]``
for which it is feasible (found by bisection, :data:`BISECTIONS` halvings; ``lambda = 0`` is
feasible whenever ``gamma`` is in the box). For a pair of the turn barrier whose two aircraft
recover with ``lambda_i``, ``lambda_j`` (an aircraft whose QP is feasible counts as 1), the two
relaxed rows add up to

.. math::

    \dot h = a_{ij} \cdot u_i + a_{ji} \cdot u_j \ge -\tfrac12 (\lambda_i + \lambda_j)\, \alpha(h) ,

so in the kinematic model ``h`` never decreases below 0 and rises whenever one of the two
finds ``lambda > 0``, and the rows of pairs that are not demanding (``d_r <= 0``) are kept as
they are. As soon as the QP is feasible again, the aircraft is back on it. Both the reference
filter and the compiled engine call :func:`recover_one` (the same bits).
"""

from __future__ import annotations

import numba
import numpy as np

from .qp_kernel import INFEASIBLE, MAXITER, _solve_batch_kernel

__all__ = ["BISECTIONS", "recover_batch", "recover_one"]

#: Halvings of ``[0, 1]`` in the search for the largest feasible ``lambda`` (a resolution of 2^-30).
BISECTIONS = 30

_QP_TOL = 1e-9  # solve_batch's default


@numba.njit(cache=True)
def _relaxed_solve(nominal_q, lo_q, hi_q, a_q, g, d, b, lam, u_out):
    """Solve the QP with the rows relaxed to ``lambda``; whether it is feasible (``u_out`` set)."""
    count = b.shape[0]
    relaxed = np.empty(count)
    for r in range(count):
        relaxed[r] = g[r] + lam * d[r] if d[r] > 0.0 else b[r]
    row_start = np.zeros(2, dtype=np.int64)
    row_start[1] = count
    status = np.zeros(1, dtype=np.int8)
    _solve_batch_kernel(
        nominal_q, lo_q, hi_q, a_q, relaxed, row_start, _QP_TOL, -1, u_out, status,
        np.zeros(count, dtype=np.bool_), np.zeros(count), np.zeros((1, 3), dtype=np.int8), np.zeros(1, dtype=np.int32),
    )  # fmt: skip
    return not (status[0] == INFEASIBLE or status[0] == MAXITER)


@numba.njit(cache=True)
def recover_one(nominal, lo, hi, scale, scaled, a, b, gamma, u_out):
    """The recovery command of one aircraft (see the module docstring); returns ``lambda``.

    Parameters
    ----------
    nominal : ndarray (3,)
        The nominal command the QP tracks (clipped first when ``clip_nominal``), SI units.
    lo, hi : ndarray (3,)
        The actuator box.
    scale : ndarray (3,)
        The QP's input units (``hi - lo`` for ``weights = "range"``; ignored otherwise).
    scaled : bool
        ``weights = "range"``.
    a : ndarray (k, 3); b : ndarray (k,)
        The aircraft's rows ``a . u >= b`` (SI units).
    gamma : ndarray (3,)
        Its evading manoeuvre, in the box.
    u_out : ndarray (3,)
        The command, written when ``lambda >= 0``.

    Returns
    -------
    float
        The largest feasible ``lambda`` found, or -1 when not even ``lambda = 0`` is feasible
        (``gamma`` outside the box): then ``u_out`` is not written and the caller keeps the
        manoeuvre.
    """
    count = b.shape[0]
    g = np.empty(count)
    d = np.empty(count)
    a_q = np.empty((count, 3))
    for r in range(count):
        g[r] = a[r, 0] * gamma[0] + a[r, 1] * gamma[1] + a[r, 2] * gamma[2]
        d[r] = b[r] - g[r]
        for c in range(3):
            a_q[r, c] = a[r, c] * scale[c] if scaled else a[r, c]
    nominal_q = np.empty((1, 3))
    lo_q = np.empty(3)
    hi_q = np.empty(3)
    for c in range(3):
        nominal_q[0, c] = nominal[c] / scale[c] if scaled else nominal[c]
        lo_q[c] = lo[c] / scale[c] if scaled else lo[c]
        hi_q[c] = hi[c] / scale[c] if scaled else hi[c]
    best = np.empty((1, 3))
    trial = np.empty((1, 3))
    if not _relaxed_solve(nominal_q, lo_q, hi_q, a_q, g, d, b, 0.0, best):
        return -1.0
    low = 0.0
    high = 1.0
    for _ in range(BISECTIONS):
        middle = 0.5 * (low + high)
        if _relaxed_solve(nominal_q, lo_q, hi_q, a_q, g, d, b, middle, trial):
            low = middle
            for c in range(3):
                best[0, c] = trial[0, c]
        else:
            high = middle
    for c in range(3):
        value = best[0, c] * scale[c] if scaled else best[0, c]
        u_out[c] = min(max(value, lo[c]), hi[c])
    return low


@numba.njit(cache=True)
def recover_batch(nominal, lo, hi, scale, scaled, a, b, row_start, gamma, failed, u_out, lam_out):
    """:func:`recover_one` for the aircraft ``failed`` (rows packed as in ``solve_batch``);
    writes ``u_out[i]`` (kept where ``lambda < 0``) and ``lam_out[i]``."""
    row = np.empty(3)
    for n in range(failed.shape[0]):
        i = failed[n]
        begin = row_start[i]
        end = row_start[i + 1]
        lam = recover_one(nominal[i], lo, hi, scale, scaled, a[begin:end], b[begin:end], gamma[i], row)
        lam_out[i] = lam
        if lam >= 0.0:
            for c in range(3):
                u_out[i, c] = row[c]
