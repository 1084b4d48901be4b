"""Figures (``safewing.plots``)."""

import numpy as np

from safewing.plots import new_figure, plot_sweep


def data_lines(ax):
    return [line for line in ax.lines if line.get_label() != "D_s"]


def test_a_one_key_sweep_is_one_line_against_its_key():
    ax = new_figure().subplots()
    plot_sweep(ax, ["sensing.range"], [(320.0,), (325.0,), (330.0,)], [5.5, 6.0, 6.5], 5.0)
    (line,) = data_lines(ax)
    assert np.array_equal(line.get_xdata(), [320.0, 325.0, 330.0])
    assert np.array_equal(line.get_ydata(), [5.5, 6.0, 6.5])
    assert ax.get_xlabel() == "sensing.range"


def test_a_two_key_sweep_is_one_line_per_value_of_the_second_key():
    ax = new_figure().subplots()
    keys = ["sensing.range", "barrier.delta"]
    points = [(320.0, 1), (320.0, 2), (330.0, 1), (330.0, 2)]  # the grid's order: the last key fastest
    plot_sweep(ax, keys, points, [5.1, 5.2, 6.1, 6.2], 3.0)
    lines = data_lines(ax)
    assert [len(line.get_xdata()) for line in lines] == [2, 2]
    assert [line.get_label() for line in lines] == ["barrier.delta = 1", "barrier.delta = 2"]
    for line, separations in zip(lines, ([5.1, 6.1], [5.2, 6.2]), strict=True):
        assert np.array_equal(line.get_xdata(), [320.0, 330.0])
        assert np.array_equal(line.get_ydata(), separations)
    (d_safe,) = [line for line in ax.lines if line.get_label() == "D_s"]
    assert np.array_equal(d_safe.get_ydata(), [3.0, 3.0])
