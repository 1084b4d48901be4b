"""Figures (``safewing.plots``)."""

import numpy as np

from safewing.plots import new_figure, plot_sweep
from safewing.scenarios.schema import GeofenceConfig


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


def _fleet_result(count):
    import safewing as sw

    scenario = sw.load_scenario("circle-20", [f"formation.count={count}", "sim.duration=0.5", "sim.dt=0.05"])
    return sw.simulate(scenario)


def test_a_small_fleet_names_every_aircraft_in_the_legend():
    from safewing.plots import plot_paths

    ax = new_figure().subplots()
    plot_paths(ax, _fleet_result(4))
    labels = [text.get_text() for text in ax.get_legend().get_texts()]
    assert labels[:4] == [f"aircraft {n}" for n in range(4)] and "goal" in labels and "start" in labels
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"


def test_a_large_fleet_takes_distinct_colours_from_a_colour_map():
    from matplotlib.colors import to_rgba

    from safewing.plots import plot_paths

    fig = new_figure()
    ax = fig.subplots()
    plot_paths(ax, _fleet_result(24))
    paths = [line for line in ax.lines if line.get_linestyle() == "-"]
    assert len(paths) == 24
    assert len({to_rgba(line.get_color()) for line in paths}) == 24  # no colour repeats after ten
    (bar_axes,) = [other for other in fig.axes if other is not ax]
    assert bar_axes.get_ylabel() == "aircraft index"
    assert sorted(int(text.get_text()) for text in ax.texts) == list(range(24))


def test_the_paths_figure_draws_the_geofences_and_names_them_as_plain_text():
    import dataclasses

    from matplotlib.patches import Circle, Polygon

    from safewing.plots import new_figure, plot_paths

    result = _fleet_result(4)
    zones = (
        GeofenceConfig("keep_in", polygon=((-5000.0, -5000.0), (5000.0, -5000.0), (5000.0, 5000.0), (-5000.0, 5000.0))),
        GeofenceConfig("keep_out", circle={"center": [3000.0, 3000.0], "radius": 200.0}, name="$\\frac{"),
    )
    fenced = dataclasses.replace(result, scenario=dataclasses.replace(result.scenario, geofences=zones))
    fig = new_figure()
    ax = fig.add_subplot()
    plot_paths(ax, fenced)
    fig.canvas.draw()  # a name that is broken mathtext draws as the text it is
    patches = ax.patches
    assert [type(p) for p in patches] == [Polygon, Circle]
    assert not patches[0].get_fill() and patches[1].get_fill()
    assert "$\\frac{" in [text.get_text() for text in ax.texts]
    x0, x1 = ax.get_xlim()
    assert x0 <= -5000.0 and x1 >= 5000.0  # the keep-in area is in view
    plain = new_figure().add_subplot()
    plot_paths(plain, result)
    assert len(plain.patches) == 0
