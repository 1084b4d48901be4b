<?xml version="1.0"?>
<!-- The direct thruster of the safewing UAV's thrust model (see safewing_uav_motor.xml). -->
<direct name="safewing_uav_thrust">
</direct>
