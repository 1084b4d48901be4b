"""Sensing: who can see whom, and what each aircraft is told.

* :mod:`~safewing.sensing.ideal`: the paper's range sensor (every pair within ``R``, true states);
* :mod:`~safewing.sensing.models`: sensor models (noise, missed detections, falloff, latency,
  update rate) run over a run, :class:`Observations`;
* :mod:`~safewing.sensing.tracks`: tracks between the sensor and the filter (prediction,
  coasting, a buffer per pair bounded from the model), :class:`Tracker`;
* :mod:`~safewing.sensing.worlds`: independent worlds packed as blocks of one fleet
  (:class:`Worlds`: no aircraft senses another world).
"""

from .ideal import nearest_distance, positions, sensed_pairs
from .models import Observations, Sensor, SensorModel, counter_uniforms
from .tracks import Tracker, TrackModel, TrackStep
from .worlds import BRUTE_FORCE_PAIRS_PER_AIRCRAFT, Worlds

__all__ = [
    "BRUTE_FORCE_PAIRS_PER_AIRCRAFT",
    "Observations",
    "Sensor",
    "SensorModel",
    "TrackModel",
    "TrackStep",
    "Tracker",
    "Worlds",
    "counter_uniforms",
    "nearest_distance",
    "positions",
    "sensed_pairs",
]
