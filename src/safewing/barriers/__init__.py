"""Pair barriers: closed forms, the sensor-compatible wrapper and the numerical oracle."""

from .base import PairBarrier, evading_speed, lie_derivative
from .reference import ManeuverBarrier, rho_distance, rho_turn, straight_reference, turn_reference
from .sensor_compatible import SensorCompatible
from .straight import StraightBarrier
from .turn import TurnBarrier

__all__ = [
    "ManeuverBarrier",
    "PairBarrier",
    "SensorCompatible",
    "StraightBarrier",
    "TurnBarrier",
    "evading_speed",
    "lie_derivative",
    "rho_distance",
    "rho_turn",
    "straight_reference",
    "turn_reference",
]
