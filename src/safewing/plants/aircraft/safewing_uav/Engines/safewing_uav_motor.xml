<?xml version="1.0"?>
<!--
  The electric motor and propeller of the safewing UAV as a thrust model (written for safewing,
  BSD-3-Clause; not derived from any JSBSim file).

  JSBSim's electric engine hands its power to a direct thruster, which makes it a thrust in lbf
  numerically equal to the power in ft lbf / s: 15.24 W are 11.24 lbf = 50 N at full throttle
  position. The flight controls (safewing_uav.xml) set the throttle position to
  throttle command x (1 - V / 45 m/s), the thrust of a fixed-pitch propeller falling linearly
  with airspeed to zero at its pitch speed: 50 N static, 27.8 N at 20 m/s, 22.2 N at 25 m/s.
  No propeller inertia or torque: the speed response is the airframe's, thrust against drag.
-->
<electric_engine name="safewing_uav_motor">
  <power unit="WATTS"> 15.2404 </power>
</electric_engine>
