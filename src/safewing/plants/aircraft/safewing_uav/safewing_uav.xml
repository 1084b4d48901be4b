<?xml version="1.0"?>
<!--
  safewing_uav: a small electric fixed-wing UAV for safewing's JSBSim plant.

  Written for safewing and distributed under its licence (BSD-3-Clause, see LICENSE); no file of
  JSBSim's aircraft was copied or adapted. Geometry and mass follow the published figures of the
  Rascal 110 class (2.8 m span, about 1 m^2 of wing, 6.6 kg); the aerodynamics are textbook
  small-UAV coefficients (docs/real-aircraft.md lists them): CL0 0.25, CL_alpha 5.0 /rad,
  CD0 0.030 with induced drag CL^2 / (pi 0.8 8), Cm_alpha -0.85, Cm_q -12, Cl_p -0.45,
  Cn_beta 0.07, Cn_r -0.12, control powers Cl_da 0.20, Cm_de -1.1, Cn_dr -0.06 per rad.
  It flies 15-25 m/s (stall near 9 m/s) and holds 13 deg/s within 45 deg of bank.
-->
<fdm_config name="safewing_uav" version="2.0" release="BETA"
    xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author>safewing</author>
    <filecreationdate>2026-01-01</filecreationdate>
    <version>1.0</version>
    <description>Small electric fixed-wing UAV (2.8 m span, 6.6 kg) for safewing</description>
    <license licenseName="BSD-3-Clause" licenseURL="https://opensource.org/licenses/BSD-3-Clause"/>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 0.98 </wingarea>
    <wingspan unit="M"> 2.80 </wingspan>
    <chord unit="M"> 0.35 </chord>
    <htailarea unit="M2"> 0.17 </htailarea>
    <htailarm unit="M"> 0.95 </htailarm>
    <vtailarea unit="M2"> 0.09 </vtailarea>
    <vtailarm unit="M"> 0.95 </vtailarm>
    <location name="AERORP" unit="M"><x> 0.40 </x><y> 0.0 </y><z> 0.0 </z></location>
    <location name="EYEPOINT" unit="M"><x> 0.10 </x><y> 0.0 </y><z> 0.05 </z></location>
    <location name="VRP" unit="M"><x> 0.0 </x><y> 0.0 </y><z> 0.0 </z></location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2"> 0.80 </ixx>
    <iyy unit="KG*M2"> 0.70 </iyy>
    <izz unit="KG*M2"> 1.40 </izz>
    <ixz unit="KG*M2"> 0.0 </ixz>
    <emptywt unit="KG"> 6.6 </emptywt>
    <location name="CG" unit="M"><x> 0.40 </x><y> 0.0 </y><z> 0.0 </z></location>
  </mass_balance>

  <ground_reactions>
    <contact type="BOGEY" name="NOSE">
      <location unit="M"><x>0.1</x><y>0.0</y><z>-0.2</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">800.0</spring_coeff>
      <damping_coeff unit="N/M/SEC">80.0</damping_coeff>
      <max_steer unit="DEG">0.0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="LEFT_MAIN">
      <location unit="M"><x>0.5</x><y>-0.25</y><z>-0.2</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">800.0</spring_coeff>
      <damping_coeff unit="N/M/SEC">80.0</damping_coeff>
      <max_steer unit="DEG">0.0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="RIGHT_MAIN">
      <location unit="M"><x>0.5</x><y>0.25</y><z>-0.2</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">800.0</spring_coeff>
      <damping_coeff unit="N/M/SEC">80.0</damping_coeff>
      <max_steer unit="DEG">0.0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
  </ground_reactions>

  <propulsion>
    <engine file="safewing_uav_motor">
      <thruster file="safewing_uav_thrust">
        <location unit="M"><x> -0.05 </x><y> 0.0 </y><z> 0.0 </z></location>
        <orient unit="DEG"><pitch> 0.0 </pitch><roll> 0.0 </roll><yaw> 0.0 </yaw></orient>
      </thruster>
    </engine>
  </propulsion>

  <!-- safewing's autopilot (Systems/safewing_autopilot.xml): it runs before the flight controls
       below in every frame and drives their commands while safewing/autopilot/engaged = 1. -->
  <system file="safewing_autopilot"/>

  <flight_control name="safewing_uav FCS">
    <channel name="Pitch">
      <summer name="fcs/pitch-sum">
        <input>fcs/elevator-cmd-norm</input>
        <input>fcs/pitch-trim-cmd-norm</input>
        <clipto><min>-1</min><max>1</max></clipto>
      </summer>
      <aerosurface_scale name="fcs/pitch-control">
        <input>fcs/pitch-sum</input>
        <range><min>-0.44</min><max>0.44</max></range>
        <output>fcs/elevator-pos-rad</output>
      </aerosurface_scale>
    </channel>
    <channel name="Roll">
      <summer name="fcs/roll-sum">
        <input>fcs/aileron-cmd-norm</input>
        <input>fcs/roll-trim-cmd-norm</input>
        <clipto><min>-1</min><max>1</max></clipto>
      </summer>
      <aerosurface_scale name="fcs/roll-control">
        <input>fcs/roll-sum</input>
        <range><min>-0.35</min><max>0.35</max></range>
        <output>fcs/left-aileron-pos-rad</output>
      </aerosurface_scale>
      <pure_gain name="fcs/roll-copy-0">
        <input>fcs/left-aileron-pos-rad</input>
        <gain>-1.0</gain>
        <output>fcs/right-aileron-pos-rad</output>
      </pure_gain>
    </channel>
    <channel name="Yaw">
      <summer name="fcs/yaw-sum">
        <input>fcs/rudder-cmd-norm</input>
        <input>fcs/yaw-trim-cmd-norm</input>
        <clipto><min>-1</min><max>1</max></clipto>
      </summer>
      <aerosurface_scale name="fcs/yaw-control">
        <input>fcs/yaw-sum</input>
        <range><min>-0.44</min><max>0.44</max></range>
        <output>fcs/rudder-pos-rad</output>
      </aerosurface_scale>
    </channel>
    <channel name="Throttle">
      <fcs_function name="fcs/thrust-fraction">
        <description>Propeller thrust falling linearly to zero at the pitch speed, 45 m/s = 147.64 ft/s</description>
        <function>
          <product>
            <property>fcs/throttle-cmd-norm</property>
            <difference>
              <value>1.0</value>
              <quotient>
                <property>velocities/vt-fps</property>
                <value>147.638</value>
              </quotient>
            </difference>
          </product>
        </function>
        <clipto><min>0</min><max>1</max></clipto>
        <output>fcs/throttle-pos-norm</output>
      </fcs_function>
    </channel>
  </flight_control>

  <aerodynamics>
    <axis name="DRAG">
      <function name="aero/force/drag_alpha">
        <description>Drag against alpha: CD0 = 0.030 plus induced CL^2 / (pi e AR), e = 0.8, AR = 8, beyond the stall separated flow</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
               -1.57   1.2000
               -0.60   0.5000
               -0.30   0.0620
               -0.18   0.0511
               -0.10   0.0331
                0.00   0.0331
                0.05   0.0425
                0.10   0.0581
                0.15   0.0800
                0.20   0.1081
                0.24   0.1371
                0.30   0.2000
                0.45   0.4000
                0.80   0.8500
                1.57   1.2000
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/drag_beta">
        <description>Drag due to sideslip, 0.16 beta^2</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property>
          <property>aero/beta-rad</property>
          <value>0.16</value>
        </product>
      </function>
    </axis>
    <axis name="SIDE">
      <function name="aero/force/side_beta">
        <description>Side force due to sideslip, CY_beta = -0.35 /rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property>
          <value>-0.35</value>
        </product>
      </function>
      <function name="aero/force/side_rudder">
        <description>Side force due to rudder, CY_dr = 0.12 /rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>0.12</value>
        </product>
      </function>
    </axis>
    <axis name="LIFT">
      <function name="aero/force/lift_alpha">
        <description>Lift against alpha: CL0 = 0.25, CL_alpha = 5.0 /rad, stall near 14 deg at CL 1.32</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
               -1.57   0.0000
               -0.60  -0.5500
               -0.30  -0.8000
               -0.18  -0.6500
                0.00   0.2500
                0.20   1.2500
                0.24   1.3200
                0.30   1.1000
                0.45   0.9500
                0.80   0.9000
                1.57   0.0000
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/lift_pitch_rate">
        <description>Lift due to pitch rate, CL_q = 7.0</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value>7.0</value>
        </product>
      </function>
      <function name="aero/force/lift_elevator">
        <description>Lift due to elevator, CL_de = 0.30 /rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-pos-rad</property>
          <value>0.3</value>
        </product>
      </function>
    </axis>
    <axis name="ROLL">
      <function name="aero/moment/roll_beta">
        <description>Dihedral effect, Cl_beta = -0.06 /rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value>-0.06</value>
        </product>
      </function>
      <function name="aero/moment/roll_damping">
        <description>Roll damping, Cl_p = -0.45</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value>-0.45</value>
        </product>
      </function>
      <function name="aero/moment/roll_yaw_rate">
        <description>Roll due to yaw rate, Cl_r = 0.10</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value>0.1</value>
        </product>
      </function>
      <function name="aero/moment/roll_aileron">
        <description>Roll due to aileron, Cl_da = 0.20 /rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property>
          <value>0.2</value>
        </product>
      </function>
      <function name="aero/moment/roll_rudder">
        <description>Roll due to rudder, Cl_dr = 0.005 /rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>0.005</value>
        </product>
      </function>
    </axis>
    <axis name="PITCH">
      <function name="aero/moment/pitch_zero">
        <description>Pitch moment at zero alpha, Cm0 = 0.02</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <value>0.02</value>
        </product>
      </function>
      <function name="aero/moment/pitch_alpha">
        <description>Static stability, Cm_alpha = -0.85 /rad (static margin about 0.17 c)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/alpha-rad</property>
          <value>-0.85</value>
        </product>
      </function>
      <function name="aero/moment/pitch_damping">
        <description>Pitch damping, Cm_q = -12</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value>-12.0</value>
        </product>
      </function>
      <function name="aero/moment/pitch_alpha_rate">
        <description>Pitch due to alpha rate, Cm_alphadot = -4</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>aero/alphadot-rad_sec</property>
          <value>-4.0</value>
        </product>
      </function>
      <function name="aero/moment/pitch_elevator">
        <description>Elevator power, Cm_de = -1.1 /rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-pos-rad</property>
          <value>-1.1</value>
        </product>
      </function>
    </axis>
    <axis name="YAW">
      <function name="aero/moment/yaw_beta">
        <description>Weathercock stability, Cn_beta = 0.07 /rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value>0.07</value>
        </product>
      </function>
      <function name="aero/moment/yaw_damping">
        <description>Yaw damping, Cn_r = -0.12</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value>-0.12</value>
        </product>
      </function>
      <function name="aero/moment/yaw_roll_rate">
        <description>Yaw due to roll rate, Cn_p = -0.04</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value>-0.04</value>
        </product>
      </function>
      <function name="aero/moment/yaw_aileron">
        <description>Adverse yaw, Cn_da = -0.012 /rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property>
          <value>-0.012</value>
        </product>
      </function>
      <function name="aero/moment/yaw_rudder">
        <description>Yaw due to rudder, Cn_dr = -0.06 /rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>-0.06</value>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
