"""Scenarios: TOML files and built-ins -> validated, frozen :class:`Scenario` objects.

:func:`load_scenario` reads a file or a built-in (:func:`builtin_names`) with optional
``"dotted.key=value"`` overrides; :func:`to_toml` writes a resolved scenario back (exact round
trip); :func:`load_mission` imports the authors' SCRIMMAGE mission XML; :func:`load_bluesky_scenario`
and :func:`to_scn` read and write BlueSky scenario files (:mod:`safewing.scenarios.bluesky_scn`). Before a run
(:mod:`safewing.scenarios.checks`), :func:`estimate_run_size` / :func:`check_run_size` bound its
memory and time and :func:`unsafe_start_pairs` lists aircraft that start closer than ``d_safe``
or with ``h < 0``. Generators for converging circles and random traffic are in
:mod:`safewing.scenarios.generators`.
"""

from .bluesky_scn import to_scn
from .checks import RunSize, UnsafePair, auto_record_every, check_run_size, estimate_run_size, unsafe_start_pairs
from .generators import circle_formation, expand_formation, random_traffic
from .io import (
    builtin_descriptions,
    builtin_names,
    load_bluesky_scenario,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    to_toml,
)
from .schema import (
    AircraftConfig,
    AlphaConfig,
    BarrierConfig,
    FilterConfig,
    FormationConfig,
    MissionConfig,
    NominalConfig,
    RobustnessConfig,
    Scenario,
    SensingConfig,
    SimConfig,
    WindConfig,
    check_sensing_range,
)
from .scrimmage import load_mission

__all__ = [
    "AircraftConfig",
    "AlphaConfig",
    "BarrierConfig",
    "FilterConfig",
    "FormationConfig",
    "MissionConfig",
    "NominalConfig",
    "RobustnessConfig",
    "RunSize",
    "Scenario",
    "SensingConfig",
    "SimConfig",
    "UnsafePair",
    "WindConfig",
    "auto_record_every",
    "builtin_descriptions",
    "builtin_names",
    "check_run_size",
    "check_sensing_range",
    "circle_formation",
    "estimate_run_size",
    "expand_formation",
    "load_bluesky_scenario",
    "load_mission",
    "load_scenario",
    "random_traffic",
    "scenario_from_dict",
    "scenario_to_dict",
    "to_scn",
    "to_toml",
    "unsafe_start_pairs",
]
