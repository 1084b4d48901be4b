"""Scenarios of the environment tests (a plain module: tests/conftest.py is the shared conftest)."""

from __future__ import annotations

from safewing.scenarios import scenario_from_dict


def converging_circle(count: int = 20, radius: float = 80.0, duration: float = 5.0, **sections):
    """``count`` aircraft on a small circle bound for their antipodes: they meet within seconds.

    Product defaults for the shield (``eps = "auto"``, ``weights = "range"``, ``clip_nominal``),
    R = 350 m (every pair is sensed from the start), h~ > 0 at t = 0 (5.4 m for 20 on 80 m).
    """
    data = {
        "name": f"circle-{count}-r{radius:g}",
        "sensing": {"range": 350.0},
        "sim": {"duration": duration},
        "formation": {"kind": "circle", "count": count, "radius": radius},
    }
    data.update(sections)
    return scenario_from_dict(data)


def small_circle():
    """Six aircraft on a 150 m circle, 4 s."""
    return converging_circle(count=6, radius=150.0, duration=4.0)
