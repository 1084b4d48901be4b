r"""Rates with confidence: the Wilson score interval and the risk ratio (Katz log method).

Wilson (1927) score interval of a binomial proportion ``x / n`` at normal quantile ``z``:

.. math::

    \frac{\hat p + z^2 / 2n \pm z \sqrt{\hat p (1 - \hat p) / n + z^2 / 4 n^2}}{1 + z^2 / n}

It stays inside [0, 1] and is informative at ``x = 0`` (the upper end is then
``z^2 / (n + z^2)``), unlike the Wald interval.

Risk ratio of ``a / n1`` (the filtered runs with a loss of separation) against ``c / n2`` (the
unfiltered twins), with the log-normal interval of Katz et al. (1978):
``exp(ln RR +- z sqrt(1/a - 1/n1 + 1/c - 1/n2))``. Zero counts: when ``a`` or ``c`` is 0, 0.5
is added to each of the four cells (``a``, ``n1 - a``, ``c``, ``n2 - c``; the Haldane-Anscombe
correction), so ``n1`` and ``n2`` grow by 1; with no event in either group the ratio is
undefined (None). The interval treats the two groups as independent; a campaign's twins are
paired (same draws), for which it is conservative when the outcomes of twins are positively
correlated.

Both are scipy's (``scipy.stats.binomtest``'s ``proportion_ci(method="wilson")`` and
``scipy.stats.contingency.relative_risk``); this module adds the campaign's conventions
around them: the vacuous interval of an empty group, the zero-count correction (scipy's interval
is then 0 or infinite) and one-line errors for bad counts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ParameterError

__all__ = ["Z95", "RiskRatio", "risk_ratio", "wilson_interval"]

#: Two-sided 95% normal quantile.
Z95 = 1.959963984540054


def _counts(name: str, events, total) -> tuple[int, int]:
    for key, value in ((f"{name} events", events), (f"{name} total", total)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ParameterError(f"{key}: expected an integer >= 0, got {value!r}")
    if events > total:
        raise ParameterError(f"{name} events: expected at most the total {total}, got {events}")
    return events, total


def wilson_interval(events: int, total: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of the proportion ``events / total``.

    Parameters
    ----------
    events, total : int
        ``0 <= events <= total``; ``total = 0`` gives the vacuous interval (0, 1).
    z : float
        Normal quantile (1.96 for 95%).

    Returns
    -------
    (low, high) : tuple of float, inside [0, 1]

    Examples
    --------
    >>> [round(v, 4) for v in wilson_interval(81, 263)]   # Newcombe (1998), Table I
    [0.2553, 0.3662]
    """
    from scipy.stats import binomtest

    events, total = _counts("wilson", events, total)
    if total == 0:
        return 0.0, 1.0
    interval = binomtest(events, total).proportion_ci(confidence_level=_confidence(z), method="wilson")
    low = 0.0 if events == 0 else max(0.0, float(interval.low))
    high = 1.0 if events == total else min(1.0, float(interval.high))
    return low, high


def _confidence(z: float) -> float:
    """The two-sided confidence level of the normal quantile ``z`` (0.95 for :data:`Z95`)."""
    if not (isinstance(z, (int, float)) and math.isfinite(z) and z > 0):
        raise ParameterError(f"z: expected a normal quantile > 0, got {z!r}")
    return math.erf(z / math.sqrt(2.0))


@dataclass(frozen=True)
class RiskRatio:
    """A risk ratio with its interval; ``corrected`` when the zero-count correction was used."""

    ratio: float | None
    low: float | None
    high: float | None
    corrected: bool


def risk_ratio(a: int, n1: int, c: int, n2: int, z: float = Z95) -> RiskRatio:
    """Risk ratio ``(a / n1) / (c / n2)`` with the Katz log interval (see the module docstring).

    Examples
    --------
    >>> r = risk_ratio(10, 100, 20, 100)
    >>> round(r.ratio, 3), round(r.low, 3), round(r.high, 3)
    (0.5, 0.247, 1.014)
    """
    a, n1 = _counts("risk ratio group 1", a, n1)
    c, n2 = _counts("risk ratio group 2", c, n2)
    if n1 == 0 or n2 == 0 or (a == 0 and c == 0):
        return RiskRatio(None, None, None, False)
    if a and c:
        from scipy.stats.contingency import relative_risk

        result = relative_risk(a, n1, c, n2)
        interval = result.confidence_interval(confidence_level=_confidence(z))
        return RiskRatio(float(result.relative_risk), float(interval.low), float(interval.high), False)
    # A zero count: scipy's interval is 0 or infinite; Katz's formula on the corrected cells.
    fa, fn1, fc, fn2 = a + 0.5, n1 + 1.0, c + 0.5, n2 + 1.0
    ratio = (fa / fn1) / (fc / fn2)
    spread = z * math.sqrt(1.0 / fa - 1.0 / fn1 + 1.0 / fc - 1.0 / fn2)
    log_ratio = math.log(ratio)
    return RiskRatio(ratio, math.exp(log_ratio - spread), math.exp(log_ratio + spread), True)
