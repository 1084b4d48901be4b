"""Wilson intervals and risk ratios against textbook values, scipy, and properties."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from safewing.campaign.stats import risk_ratio, wilson_interval
from safewing.errors import ParameterError


@pytest.mark.parametrize(
    ("events", "total", "low", "high"),
    # Newcombe (1998), Statistics in Medicine 17:857, Table I, method 3 (Wilson score).
    [(81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611), (1, 29, 0.0061, 0.1718)],
)
def test_wilson_matches_newcombe(events, total, low, high):
    result = wilson_interval(events, total)
    assert result == pytest.approx((low, high), abs=5e-5)


def test_wilson_zero_events_closed_form():
    # x = 0: the upper end is z^2 / (n + z^2).
    z = 1.959963984540054
    for n in (1, 7, 100, 10_000):
        assert wilson_interval(0, n)[1] == pytest.approx(z * z / (n + z * z), rel=1e-12)
        assert wilson_interval(n, n)[0] == pytest.approx(n / (n + z * z), rel=1e-12)


@pytest.mark.parametrize(("a", "n1", "c", "n2"), [(10, 100, 20, 100), (3, 50, 17, 60), (40, 41, 5, 300)])
def test_risk_ratio_matches_scipy(a, n1, c, n2):
    contingency = pytest.importorskip("scipy.stats.contingency")
    reference = contingency.relative_risk(a, n1, c, n2)
    interval = reference.confidence_interval(confidence_level=0.95)
    ours = risk_ratio(a, n1, c, n2)
    assert not ours.corrected
    assert ours.ratio == pytest.approx(reference.relative_risk, rel=1e-12)
    assert (ours.low, ours.high) == pytest.approx((interval.low, interval.high), rel=1e-9)


def test_risk_ratio_textbook():
    # Katz log interval by hand: RR = 0.5, SE = sqrt(1/10 - 1/100 + 1/20 - 1/100) = sqrt(0.13).
    r = risk_ratio(10, 100, 20, 100)
    spread = 1.959963984540054 * math.sqrt(0.13)
    assert (r.ratio, r.low, r.high) == pytest.approx((0.5, 0.5 * math.exp(-spread), 0.5 * math.exp(spread)))


def test_risk_ratio_zero_counts_convention():
    r = risk_ratio(0, 100, 12, 100)
    assert r.corrected
    assert r.ratio == pytest.approx((0.5 / 101) / (12.5 / 101))
    spread = 1.959963984540054 * math.sqrt(1 / 0.5 - 1 / 101 + 1 / 12.5 - 1 / 101)
    assert r.high == pytest.approx(r.ratio * math.exp(spread))
    assert risk_ratio(0, 10, 0, 10).ratio is None
    assert risk_ratio(0, 0, 1, 5).ratio is None


@pytest.mark.parametrize("bad", [(-1, 5), (6, 5), (1.0, 5), (True, 5)])
def test_wilson_refuses_bad_counts(bad):
    with pytest.raises(ParameterError):
        wilson_interval(*bad)


@given(st.integers(1, 5000).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_properties(counts):
    events, total = counts
    low, high = wilson_interval(events, total)
    assert 0.0 <= low <= events / total <= high <= 1.0
    # Symmetry: the interval of the complement is the mirror image.
    mirror = wilson_interval(total - events, total)
    assert mirror == pytest.approx((1.0 - high, 1.0 - low), abs=1e-12)
    # More data with the same proportion: a narrower interval.
    wider = wilson_interval(2 * events, 2 * total)
    assert wider[1] - wider[0] <= high - low + 1e-12


@given(st.integers(1, 400), st.integers(1, 400), st.data())
def test_risk_ratio_properties(n1, n2, data):
    a = data.draw(st.integers(0, n1))
    c = data.draw(st.integers(0, n2))
    r = risk_ratio(a, n1, c, n2)
    if a == 0 and c == 0:
        assert r.ratio is None
        return
    assert 0.0 < r.low <= r.ratio <= r.high
    swapped = risk_ratio(c, n2, a, n1)
    assert swapped.ratio == pytest.approx(1.0 / r.ratio, rel=1e-9)
    assert (swapped.low, swapped.high) == pytest.approx((1.0 / r.high, 1.0 / r.low), rel=1e-9)


def test_docstring_examples():
    import doctest

    from safewing.campaign import stats

    result = doctest.testmod(stats, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


def _wilson_by_hand(events, total, z=1.959963984540054):
    p = events / total
    denominator = 1.0 + z * z / total
    centre = (p + z * z / (2.0 * total)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / total + z * z / (4.0 * total * total)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


@given(st.integers(1, 10**6).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_through_scipy_equals_the_closed_form(counts):
    events, total = counts
    assert wilson_interval(events, total) == pytest.approx(_wilson_by_hand(events, total), rel=1e-9, abs=1e-12)


def test_a_bad_quantile_is_refused():
    with pytest.raises(ParameterError, match="z: expected a normal quantile > 0, got -1"):
        wilson_interval(1, 2, z=-1)
