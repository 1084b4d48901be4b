"""Status codes of the QP solver and of the safety filter (stored as int8 in results and files).

The two enumerations differ on purpose: the solver reports what happened to one QP
(:class:`QPStatus`), the filter what an aircraft flies (:class:`FilterStatus`): a solver's
``INFEASIBLE`` or ``MAXITER`` becomes the filter's ``FALLBACK`` (the evading manoeuvre meets every
row), ``INFEASIBLE`` (even the manoeuvre violates a row: a pair already has ``h < 0``) or, with
``fallback = "recover"``, ``RECOVERY`` (the recovery command of :mod:`safewing.filters.recovery`).
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ["FilterStatus", "QPStatus"]


class _Named(IntEnum):
    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Lower-case names indexed by code (``names()[code]``)."""
        return tuple(member.name.lower() for member in sorted(cls))


class QPStatus(_Named):
    """Outcome of one aircraft's QP (:func:`safewing.filters.qp.solve_batch`)."""

    UNCONSTRAINED = 0
    OPTIMAL = 1
    INFEASIBLE = 2
    MAXITER = 3


class FilterStatus(_Named):
    """What an aircraft flies after the safety filter (:class:`safewing.filters.FilterResult`).

    ``UNCONSTRAINED``: no barrier row is active (the command is ``u_hat``, clipped to the box);
    ``OPTIMAL``: at least one row is active at the QP's solution; ``FALLBACK``: the QP failed and
    the aircraft flies its evading manoeuvre, which meets every row; ``INFEASIBLE``: the QP failed
    and even the manoeuvre violates a row; ``RECOVERY``: the QP failed and the aircraft flies the
    recovery command (``fallback = "recover"``: the rows relaxed to the largest feasible fraction of
    what they demand beyond the manoeuvre, :mod:`safewing.filters.recovery`), which raises ``h``.
    """

    UNCONSTRAINED = 0
    OPTIMAL = 1
    FALLBACK = 2
    INFEASIBLE = 3
    RECOVERY = 4
