<?xml version="1.0"?>
<!-- Written for safewing's tests in the format of the authors' SCRIMMAGE missions
     (barrier-certs-fw): two fixed-wing aircraft crossing at right angles, turn barrier,
     centralised QP (BarrierCertCentralized with the same parameters), unlimited sensing,
     delta written as 0 as in barrier_certs_example.xml. -->
<runscript name="safewing crossing">
  <run start="0.0" end="12.0" dt="0.005" enable_gui="false" />
  <end_condition>time</end_condition>
  <seed>3</seed>
  <entity_interaction param_common="planes">BarrierCertCentralized</entity_interaction>
  <param_common name="planes">
    <calc_type>turn</calc_type>
    <vel_min>15</vel_min>
    <vel_max>25</vel_max>
    <turn_rate_max>13</turn_rate_max>
    <velocity_z_max>3.9</velocity_z_max>
    <Ds>5.0</Ds>
    <pct_offset>0.1</pct_offset>
    <sigma>1.0</sigma>
    <straight_pct_offset>0.01</straight_pct_offset>
    <beta>0.5</beta>
    <delta>0.00</delta>
    <alpha_coef>0.1</alpha_coef>
    <sensing_range>-1</sensing_range>
    <centralized>True</centralized>
    <is_3d>True</is_3d>
  </param_common>
  <entity_common name="plane">
    <count>1</count>
    <motion_model param_common="planes">Unicycle</motion_model>
    <controller param_common="planes">UnicycleControllerPoint</controller>
    <controller param_common="planes">UnicycleControllerBarrier</controller>
  </entity_common>
  <entity entity_common="plane">
    <x>-150.0</x>
    <y>0.0</y>
    <z>0.0</z>
    <heading>0.0</heading>
    <autonomy wpt="150.0,0.0,0.0">Wpt</autonomy>
  </entity>
  <entity entity_common="plane">
    <x>0.0</x>
    <y>-150.0</y>
    <z>0.0</z>
    <heading>90.0</heading>
    <autonomy wpt="0.0,150.0,0.0">Wpt</autonomy>
  </entity>
</runscript>
