<!--
  Tilted hexarotor (fully actuated), after the 2018 thesis of M. Abdelbadie (equations: docs/equations.md).
  Frames, rotor numbering, spin and tilt signs, and the provenance of every number: models/README.md.
  Rotor i sits at arm angle psi_i = (i-1)*60 deg; its site z axis is the thrust axis, the arm axis
  rotated by -sigma_i*alpha (sigma = +1 on odd rotors, -1 on even ones; alpha = 47 deg).
-->
<mujoco model="hexarotor">
  <compiler angle="degree" autolimits="true"/>
  <!-- RK4 at 1 kHz: the Lyapunov checks of the adaptive law need accurate integration. No fluid drag. -->
  <option timestep="0.001" integrator="RK4" density="0" viscosity="0"/>

  <default>
    <default class="hexarotor">
      <!-- Free flight: no collisions; visual geoms carry no mass (the inertial below is explicit). -->
      <geom contype="0" conaffinity="0" group="2" density="0"/>
      <site group="5"/>
      <!-- Thrust actuator: first-order motor lag (exact discretisation), thrust in newtons, 0 to 10 N (the command
           by ctrlrange; the delivered thrust, a stuck or biased rotor's included, by forcerange). -->
      <general dyntype="filterexact" dynprm="0.02" actearly="true" gaintype="fixed" gainprm="1"
               biastype="affine" biasprm="0 0 0" ctrlrange="0 10" forcerange="0 10"/>
      <default class="hub">
        <geom type="cylinder" size="0.08 0.025" rgba="0.25 0.25 0.28 1"/>
      </default>
      <default class="arm">
        <geom type="capsule" size="0.012" rgba="0.15 0.15 0.15 1"/>
      </default>
      <default class="propeller_ccw">
        <geom type="cylinder" size="0.115 0.004" rgba="0.2 0.55 0.9 0.6"/>
      </default>
      <default class="propeller_cw">
        <geom type="cylinder" size="0.115 0.004" rgba="0.9 0.5 0.2 0.6"/>
      </default>
      <default class="rotor">
        <site type="sphere" size="0.01" rgba="1 1 0 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="hexarotor" pos="0 0 0" childclass="hexarotor">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="2.0" diaginertia="0.0217 0.0217 0.040"/>
      <geom name="hub" class="hub"/>
      <geom name="arm_1" class="arm" fromto="0 0 0  0.25 0 0"/>
      <geom name="arm_2" class="arm" fromto="0 0 0  0.125 0.21650635094610965 0"/>
      <geom name="arm_3" class="arm" fromto="0 0 0  -0.125 0.21650635094610965 0"/>
      <geom name="arm_4" class="arm" fromto="0 0 0  -0.25 0 0"/>
      <geom name="arm_5" class="arm" fromto="0 0 0  -0.125 -0.21650635094610965 0"/>
      <geom name="arm_6" class="arm" fromto="0 0 0  0.125 -0.21650635094610965 0"/>
      <!-- axisangle: the arm axis (cos psi, sin psi, 0) and the tilt -sigma*alpha. -->
      <site name="rotor_1" class="rotor" pos="0.25 0 0" axisangle="1 0 0 -47"/>
      <site name="rotor_2" class="rotor" pos="0.125 0.21650635094610965 0" axisangle="0.5 0.8660254037844386 0 47"/>
      <site name="rotor_3" class="rotor" pos="-0.125 0.21650635094610965 0" axisangle="-0.5 0.8660254037844386 0 -47"/>
      <site name="rotor_4" class="rotor" pos="-0.25 0 0" axisangle="-1 0 0 47"/>
      <site name="rotor_5" class="rotor" pos="-0.125 -0.21650635094610965 0" axisangle="-0.5 -0.8660254037844386 0 -47"/>
      <site name="rotor_6" class="rotor" pos="0.125 -0.21650635094610965 0" axisangle="0.5 -0.8660254037844386 0 47"/>
      <geom name="propeller_1" class="propeller_ccw" pos="0.25 0 0" axisangle="1 0 0 -47"/>
      <geom name="propeller_2" class="propeller_cw" pos="0.125 0.21650635094610965 0" axisangle="0.5 0.8660254037844386 0 47"/>
      <geom name="propeller_3" class="propeller_ccw" pos="-0.125 0.21650635094610965 0" axisangle="-0.5 0.8660254037844386 0 -47"/>
      <geom name="propeller_4" class="propeller_cw" pos="-0.25 0 0" axisangle="-1 0 0 47"/>
      <geom name="propeller_5" class="propeller_ccw" pos="-0.125 -0.21650635094610965 0" axisangle="-0.5 -0.8660254037844386 0 -47"/>
      <geom name="propeller_6" class="propeller_cw" pos="0.125 -0.21650635094610965 0" axisangle="0.5 -0.8660254037844386 0 47"/>
      <site name="imu" pos="0 0 0"/>
    </body>
  </worldbody>

  <!-- gear = force along site z + torque about site z: the drag torque -sigma*gamma per newton (gamma = 0.016 m). -->
  <actuator>
    <general name="thrust_1" class="hexarotor" site="rotor_1" gear="0 0 1 0 0 -0.016"/>
    <general name="thrust_2" class="hexarotor" site="rotor_2" gear="0 0 1 0 0 0.016"/>
    <general name="thrust_3" class="hexarotor" site="rotor_3" gear="0 0 1 0 0 -0.016"/>
    <general name="thrust_4" class="hexarotor" site="rotor_4" gear="0 0 1 0 0 0.016"/>
    <general name="thrust_5" class="hexarotor" site="rotor_5" gear="0 0 1 0 0 -0.016"/>
    <general name="thrust_6" class="hexarotor" site="rotor_6" gear="0 0 1 0 0 0.016"/>
  </actuator>

  <sensor>
    <gyro name="body_gyro" site="imu"/>
    <accelerometer name="body_linacc" site="imu"/>
    <framequat name="body_quat" objtype="site" objname="imu"/>
  </sensor>

  <!-- Hover at 1 m: every rotor at m g / (6 cos 47 deg) = 4.7947 N (motor states settled). -->
  <keyframe>
    <key name="hover" qpos="0 0 1 1 0 0 0"
         ctrl="4.79473 4.79473 4.79473 4.79473 4.79473 4.79473"
         act="4.79473 4.79473 4.79473 4.79473 4.79473 4.79473"/>
  </keyframe>
</mujoco>
