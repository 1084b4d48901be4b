"""Plants that fly safewing's safe commands: a 6-DOF JSBSim aircraft behind an autopilot.

* :mod:`~safewing.plants.config`: :class:`JSBSimConfig` (the scenario's ``[vehicle.jsbsim]``);
* :mod:`~safewing.plants.frames`: :class:`LocalFrame`, the local metric frame on WGS84;
* :mod:`~safewing.plants.autopilot`: :class:`Autopilot`, its gains and the trim table;
* :mod:`~safewing.plants.jsbsim`: :class:`~safewing.plants.jsbsim.Fleet`, N ``FGFDMExec``
  (imports jsbsim, the extra ``safewing[jsbsim]``; nothing here imports it).

The stepper that puts a fleet in the loop is :class:`safewing.sim.jsbsim.JSBSimStepper`
(docs/real-aircraft.md).
"""

from .autopilot import Autopilot, AutopilotGains, TrimTable
from .config import DEFAULT_AIRCRAFT, JSBSimConfig
from .frames import LocalFrame

__all__ = ["DEFAULT_AIRCRAFT", "Autopilot", "AutopilotGains", "JSBSimConfig", "LocalFrame", "TrimTable"]
