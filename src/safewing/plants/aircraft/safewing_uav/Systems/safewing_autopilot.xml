<?xml version="1.0"?>
<!--
  safewing's autopilot as JSBSim flight controls (written for safewing, BSD-3-Clause).

  The loops of safewing.plants.autopilot (its module docstring has the equations), evaluated by
  JSBSim in C++ in every plant step, so that Python only writes the held command and the trim
  values once per filter step. Inputs, written by safewing.plants.jsbsim.Fleet:

    safewing/autopilot/engaged          1: the channels run (0 while JSBSim trims and during run_ic)
    safewing/command/airspeed-mps       the safe command [v, omega, zeta]: airspeed m/s,
    safewing/command/turn-rate-rad_sec  turn rate rad/s positive to the left,
    safewing/command/climb-rate-mps     climb rate m/s
    safewing/trim/alpha-rad, elevator-norm, throttle-norm   the trim table at the commanded airspeed
    safewing/limit/bank-rad             min(bank_max, acos(1 / n_max))
    safewing/gain/*                     AutopilotGains

  State: the integrators safewing/integral/turn, path and speed (forward Euler over simulation/dt,
  held while their loop saturates). An aircraft attaches it with <system file="safewing_autopilot"/>
  (the file in its Systems/ folder); it drives fcs/aileron-cmd-norm, fcs/elevator-cmd-norm,
  fcs/rudder-cmd-norm and fcs/throttle-cmd-norm[0] (one engine).
-->
<system name="safewing autopilot">
  <property value="0">safewing/autopilot/engaged</property>
  <property value="0">safewing/command/airspeed-mps</property>
  <property value="0">safewing/command/turn-rate-rad_sec</property>
  <property value="0">safewing/command/climb-rate-mps</property>
  <property value="0">safewing/trim/alpha-rad</property>
  <property value="0">safewing/trim/elevator-norm</property>
  <property value="0">safewing/trim/throttle-norm</property>
  <property value="0.5">safewing/limit/bank-rad</property>
  <property value="0">safewing/gain/bank</property>
  <property value="0">safewing/gain/roll-rate</property>
  <property value="0">safewing/gain/turn-integral</property>
  <property value="0">safewing/gain/sideslip</property>
  <property value="0">safewing/gain/yaw-rate</property>
  <property value="0">safewing/gain/pitch</property>
  <property value="0">safewing/gain/pitch-rate</property>
  <property value="0">safewing/gain/path-integral</property>
  <property value="0">safewing/gain/turn-pitch</property>
  <property value="0">safewing/gain/speed</property>
  <property value="0">safewing/gain/speed-integral</property>

  <channel name="safewing autopilot" execute="safewing/autopilot/engaged">
    <!-- V = max(vt, 1 m/s) -->
    <fcs_function name="safewing/autopilot/airspeed-mps">
      <function>
        <max>
          <product><property>velocities/vt-fps</property><value>0.3048</value></product>
          <value>1.0</value>
        </max>
      </function>
    </fcs_function>
    <!-- psi_dot = (q sin(phi) + r cos(phi)) / max(cos(theta), 0.1), clockwise -->
    <fcs_function name="safewing/autopilot/psi-dot-rad_sec">
      <function>
        <quotient>
          <sum>
            <product><property>velocities/q-rad_sec</property><sin><property>attitude/phi-rad</property></sin></product>
            <product><property>velocities/r-rad_sec</property><cos><property>attitude/phi-rad</property></cos></product>
          </sum>
          <max><cos><property>attitude/theta-rad</property></cos><value>0.1</value></max>
        </quotient>
      </function>
    </fcs_function>

    <!-- turn rate -> bank: phi_c = clip(-atan(V (omega + k_wi I_w) / g), -limit, limit) -->
    <fcs_function name="safewing/autopilot/bank-cmd-rad">
      <function>
        <min>
          <max>
            <product>
              <value>-1.0</value>
              <atan>
                <quotient>
                  <product>
                    <property>safewing/autopilot/airspeed-mps</property>
                    <sum>
                      <property>safewing/command/turn-rate-rad_sec</property>
                      <product><property>safewing/gain/turn-integral</property><property>safewing/integral/turn</property></product>
                    </sum>
                  </product>
                  <value>9.80665</value>
                </quotient>
              </atan>
            </product>
            <property>-safewing/limit/bank-rad</property>
          </max>
          <property>safewing/limit/bank-rad</property>
        </min>
      </function>
    </fcs_function>
    <!-- I_w += (omega + psi_dot) dt unless the bank is at its limit -->
    <fcs_function name="safewing/integral/turn">
      <function>
        <ifthen>
          <ge><abs><property>safewing/autopilot/bank-cmd-rad</property></abs><property>safewing/limit/bank-rad</property></ge>
          <property>safewing/integral/turn</property>
          <sum>
            <property>safewing/integral/turn</property>
            <product>
              <sum><property>safewing/command/turn-rate-rad_sec</property><property>safewing/autopilot/psi-dot-rad_sec</property></sum>
              <property>simulation/dt</property>
            </product>
          </sum>
        </ifthen>
      </function>
    </fcs_function>
    <!-- bank -> aileron: k_phi (phi_c - phi) - k_p p -->
    <fcs_function name="safewing/autopilot/aileron-norm">
      <function>
        <difference>
          <product>
            <property>safewing/gain/bank</property>
            <difference><property>safewing/autopilot/bank-cmd-rad</property><property>attitude/phi-rad</property></difference>
          </product>
          <product><property>safewing/gain/roll-rate</property><property>velocities/p-rad_sec</property></product>
        </difference>
      </function>
      <clipto><min>-1</min><max>1</max></clipto>
      <output>fcs/aileron-cmd-norm</output>
    </fcs_function>

    <!-- sideslip and yaw damping -> rudder: -k_beta beta + k_r (r - psi_dot cos(phi) cos(theta)) -->
    <fcs_function name="safewing/autopilot/rudder-norm">
      <function>
        <sum>
          <product><value>-1.0</value><property>safewing/gain/sideslip</property><property>aero/beta-rad</property></product>
          <product>
            <property>safewing/gain/yaw-rate</property>
            <difference>
              <property>velocities/r-rad_sec</property>
              <product>
                <property>safewing/autopilot/psi-dot-rad_sec</property>
                <cos><property>attitude/phi-rad</property></cos>
                <cos><property>attitude/theta-rad</property></cos>
              </product>
            </difference>
          </product>
        </sum>
      </function>
      <clipto><min>-1</min><max>1</max></clipto>
      <output>fcs/rudder-cmd-norm</output>
    </fcs_function>

    <!-- climb rate -> flight path: gamma_c = asin(clip(zeta / V, -0.35, 0.35)) -->
    <fcs_function name="safewing/autopilot/path-cmd-rad">
      <function>
        <asin>
          <min>
            <max>
              <quotient><property>safewing/command/climb-rate-mps</property><property>safewing/autopilot/airspeed-mps</property></quotient>
              <value>-0.35</value>
            </max>
            <value>0.35</value>
          </min>
        </asin>
      </function>
    </fcs_function>
    <!-- I_g += (gamma_c - asin(clip(h_dot / V, -1, 1))) dt -->
    <fcs_function name="safewing/integral/path">
      <function>
        <sum>
          <property>safewing/integral/path</property>
          <product>
            <difference>
              <property>safewing/autopilot/path-cmd-rad</property>
              <asin>
                <min>
                  <max>
                    <quotient>
                      <product><property>velocities/h-dot-fps</property><value>0.3048</value></product>
                      <property>safewing/autopilot/airspeed-mps</property>
                    </quotient>
                    <value>-1.0</value>
                  </max>
                  <value>1.0</value>
                </min>
              </asin>
            </difference>
            <property>simulation/dt</property>
          </product>
        </sum>
      </function>
    </fcs_function>
    <!-- pitch -> elevator: e_trim - k_theta (theta_c - theta) + k_q (q - psi_dot sin(phi) cos(theta)),
         theta_c = gamma_c + alpha_trim + k_gi I_g + k_n (1 / max(cos(phi), 0.2) - 1) -->
    <fcs_function name="safewing/autopilot/elevator-norm">
      <function>
        <sum>
          <difference>
            <property>safewing/trim/elevator-norm</property>
            <product>
              <property>safewing/gain/pitch</property>
              <difference>
                <sum>
                  <property>safewing/autopilot/path-cmd-rad</property>
                  <property>safewing/trim/alpha-rad</property>
                  <product><property>safewing/gain/path-integral</property><property>safewing/integral/path</property></product>
                  <product>
                    <property>safewing/gain/turn-pitch</property>
                    <difference>
                      <quotient><value>1.0</value><max><cos><property>attitude/phi-rad</property></cos><value>0.2</value></max></quotient>
                      <value>1.0</value>
                    </difference>
                  </product>
                </sum>
                <property>attitude/theta-rad</property>
              </difference>
            </product>
          </difference>
          <product>
            <property>safewing/gain/pitch-rate</property>
            <difference>
              <property>velocities/q-rad_sec</property>
              <product>
                <property>safewing/autopilot/psi-dot-rad_sec</property>
                <sin><property>attitude/phi-rad</property></sin>
                <cos><property>attitude/theta-rad</property></cos>
              </product>
            </difference>
          </product>
        </sum>
      </function>
      <clipto><min>-1</min><max>1</max></clipto>
      <output>fcs/elevator-cmd-norm</output>
    </fcs_function>

    <!-- airspeed -> throttle: t_trim + k_v (v - V) + k_vi I_v, within [0, 1] -->
    <fcs_function name="safewing/autopilot/throttle-raw">
      <function>
        <sum>
          <property>safewing/trim/throttle-norm</property>
          <product>
            <property>safewing/gain/speed</property>
            <difference><property>safewing/command/airspeed-mps</property><property>safewing/autopilot/airspeed-mps</property></difference>
          </product>
          <product><property>safewing/gain/speed-integral</property><property>safewing/integral/speed</property></product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="safewing/autopilot/throttle-norm">
      <function><property>safewing/autopilot/throttle-raw</property></function>
      <clipto><min>0</min><max>1</max></clipto>
      <output>fcs/throttle-cmd-norm[0]</output>
    </fcs_function>
    <!-- I_v += (v - V) dt unless the throttle is at a limit -->
    <fcs_function name="safewing/integral/speed">
      <function>
        <ifthen>
          <and>
            <ge><property>safewing/autopilot/throttle-raw</property><value>0.0</value></ge>
            <le><property>safewing/autopilot/throttle-raw</property><value>1.0</value></le>
          </and>
          <sum>
            <property>safewing/integral/speed</property>
            <product>
              <difference><property>safewing/command/airspeed-mps</property><property>safewing/autopilot/airspeed-mps</property></difference>
              <property>simulation/dt</property>
            </product>
          </sum>
          <property>safewing/integral/speed</property>
        </ifthen>
      </function>
    </fcs_function>
  </channel>
</system>
