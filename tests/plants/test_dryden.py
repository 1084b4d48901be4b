"""Wind physics: the meteorological convention and the Dryden gusts' statistics (MIL-F-8785C)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from safewing.errors import ParameterError
from safewing.plants.wind import DrydenGusts, dryden_intensity, gust_bound, wind_velocity


@pytest.mark.parametrize(
    ("from_deg", "expected"),
    [(0.0, [0.0, -8.0]), (90.0, [-8.0, 0.0]), (180.0, [0.0, 8.0]), (270.0, [8.0, 0.0])],
)
def test_a_wind_blows_from_its_direction(from_deg, expected):
    # A north wind (from 0) blows towards the south; a west wind (from 270) towards the east.
    np.testing.assert_allclose(wind_velocity(8.0, math.radians(from_deg))[:2], expected, atol=1e-12)


def test_the_low_altitude_intensities_and_scale_lengths():
    sigma, scale = dryden_intensity("moderate", 100.0)
    h_ft = 100.0 / 0.3048
    w20 = 30.0 * 1852.0 / 3600.0
    assert sigma[2] == pytest.approx(0.1 * w20)
    assert sigma[0] == sigma[1] == pytest.approx(0.1 * w20 / (0.177 + 0.000823 * h_ft) ** 0.4)
    assert scale[2] == pytest.approx(100.0)
    assert scale[0] == pytest.approx(h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * 0.3048)
    light, _ = dryden_intensity("light", 100.0)
    severe, _ = dryden_intensity("severe", 100.0)
    np.testing.assert_allclose(light * 2.0, sigma)
    np.testing.assert_allclose(severe, sigma * 1.5)
    assert gust_bound("moderate", 100.0, 3.0) == pytest.approx(3.0 * math.sqrt(float(np.sum(sigma**2))))
    with pytest.raises(ParameterError, match="height_m"):
        dryden_intensity("moderate", 1000.0)


def test_the_gusts_have_the_spectra_variance_and_autocorrelation():
    # 400 aircraft for 200 s (about 15 correlation times each): the sample variance of each
    # component within 6 % of the spectrum's, and the autocorrelation one time constant T = L/V
    # later within 0.05 of e^-1 (u, first order) and e^-1 / 2 (v, w: R(T) = sigma^2 e^-1 (1 - 1/2)).
    dt, speed, count, steps = 0.05, 20.0, 400, 4000
    gusts = DrydenGusts("moderate", 100.0, np.full(count, speed), dt, [7], [count])
    sigma, scale = dryden_intensity("moderate", 100.0)
    samples = np.empty((steps, count, 3))
    for k in range(steps):
        samples[k] = gusts.components()
        gusts.advance()
    np.testing.assert_allclose(samples.var(axis=(0, 1)), sigma**2, rtol=0.06)
    np.testing.assert_allclose(samples.mean(axis=(0, 1)), 0.0, atol=0.05 * sigma.max())
    for axis, expected in ((0, math.exp(-1.0)), (1, 0.5 * math.exp(-1.0)), (2, 0.5 * math.exp(-1.0))):
        lag = round(scale[axis] / speed / dt)
        correlation = np.mean(samples[:-lag, :, axis] * samples[lag:, :, axis]) / sigma[axis] ** 2
        assert correlation == pytest.approx(expected, abs=0.05), axis


def test_the_gusts_are_the_seeds_and_a_world_draws_alone():
    def draw(seeds, counts, steps=50):
        gusts = DrydenGusts("light", 50.0, np.full(sum(counts), 18.0), 0.01, seeds, counts)
        out = []
        for _ in range(steps):
            out.append(gusts.velocity(np.zeros(sum(counts))))
            gusts.advance()
        return np.array(out)

    np.testing.assert_array_equal(draw([3], [2]), draw([3], [2]))
    assert not np.array_equal(draw([3], [2]), draw([4], [2]))
    packed = draw([3, 9], [2, 3])
    np.testing.assert_array_equal(packed[:, :2], draw([3], [2]))
    np.testing.assert_array_equal(packed[:, 2:], draw([9], [3]))


def test_the_gusts_turn_with_the_air_heading():
    gusts = DrydenGusts("severe", 100.0, np.full(3, 20.0), 0.01, [1], [3])
    g = gusts.components()
    east = gusts.velocity(np.zeros(3))
    north = gusts.velocity(np.full(3, 0.5 * math.pi))
    np.testing.assert_allclose(east, g)
    np.testing.assert_allclose(north[:, :2], np.column_stack([-g[:, 1], g[:, 0]]), atol=1e-12)
