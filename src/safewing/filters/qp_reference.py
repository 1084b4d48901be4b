"""Oracles for the small-QP solver: clarabel one aircraft at a time, and a KKT check.

Both are independent of :func:`safewing.filters.qp.solve_batch` (the hot path) and serve the
tests and benchmarks; clarabel is an optional dependency (the ``test`` extra).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError, SolverError
from .qp import (
    INFEASIBLE,
    MAXITER,
    OPTIMAL,
    ROW_NORM_TINY,
    UNCONSTRAINED,
    QPBatchSolution,
    _validate,
    _validate_tol,
)

__all__ = ["check_kkt", "solve_reference"]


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
    :func:`~safewing.filters.qp.solve_batch`, computed by an independent interior-point solver (rows scaled to unit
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
        As for :func:`~safewing.filters.qp.solve_batch`.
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
        On invalid arguments, as :func:`~safewing.filters.qp.solve_batch`.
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
        The batch, as for :func:`~safewing.filters.qp.solve_batch`.
    sol : QPBatchSolution
        The solution to check; uses ``sol.u`` and ``sol.multipliers``.
    tol : float, optional
        A row with ``|A_r| < 1e-12`` counts as satisfied when ``b_r <= tol``, as in
        :func:`~safewing.filters.qp.solve_batch`; otherwise it contributes ``b_r``.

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
        with np.errstate(invalid="ignore"):  # the rows of a NaN iterate are NaN: its residual is NaN below
            np.maximum.at(per_aircraft, owner, row_residual)
        residual = np.maximum(residual, per_aircraft)
    residual = np.where(np.any(np.isnan(u), axis=1), np.nan, residual)
    return residual
