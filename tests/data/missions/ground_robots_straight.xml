<?xml version="1.0"?>
<!-- Written for safewing's tests in the format of the authors' SCRIMMAGE missions
     (barrier-certs-fw): three slow ground robots with the straight-line barrier, v_min = 0,
     positions written with trailing commas, everything shared through entity_common. -->
<runscript name="safewing ground robots">
  <run start="0.0" end="30.0" dt="0.01" enable_gui="false" time_warp="0" />
  <end_condition>time</end_condition>
  <seed>7</seed>
  <log_dir>~/.scrimmage/logs</log_dir>
  <entity_interaction collision_range="-1" order="0" startup_collision_range="-1">SimpleCollision</entity_interaction>
  <metrics param_common="robots">BarrierCertMetrics</metrics>
  <param_common name="robots">
    <calc_type>straight</calc_type>
    <vel_min>0.0</vel_min>
    <vel_max>2.0</vel_max>
    <turn_rate_max>30</turn_rate_max>
    <velocity_z_max>1.0</velocity_z_max>
    <Ds>1.5</Ds>
    <pct_offset>0.5</pct_offset>
    <straight_pct_offset>0.1</straight_pct_offset>
    <sigma>1</sigma>
    <beta>0.5</beta>
    <delta>0.01</delta>
    <alpha_coef>0.2</alpha_coef>
    <sensing_range>40.0</sensing_range>
    <centralized>false</centralized>
    <is_3d>true</is_3d>
    <clamp_actuators>false</clamp_actuators>
    <enable_robustness>false</enable_robustness>
    <draw_h>false</draw_h>
  </param_common>
  <entity_common name="robot">
    <team_id>2</team_id>
    <count>1</count>
    <z>0.5</z>
    <controller param_common="robots" gain="0.2" l="0.5">UnicycleControllerPoint</controller>
    <controller param_common="robots">UnicycleControllerBarrier</controller>
    <motion_model param_common="robots">Unicycle</motion_model>
    <visual_model>Sphere</visual_model>
  </entity_common>
  <entity_common name="unused_sphere">
    <team_id>3</team_id>
  </entity_common>
  <entity entity_common="robot">
    <x>-10.5,</x>
    <y>0.0,</y>
    <heading>0</heading>
    <autonomy wpt="10.5,0.0,0.5," exit_on_reaching_wpt="false">Wpt</autonomy>
  </entity>
  <entity entity_common="robot">
    <x>10.5</x>
    <y>0.25,</y>
    <heading>180,</heading>
    <autonomy wpt="-10.5,0.25,0.5" exit_on_reaching_wpt="false">Wpt</autonomy>
  </entity>
  <entity entity_common="robot">
    <x>0.0</x>
    <y>-12.0</y>
    <z>-0.5</z>
    <heading>90.0</heading>
    <autonomy wpt="0.0,12.0,-0.5" exit_on_reaching_wpt="false">Wpt</autonomy>
  </entity>
</runscript>
