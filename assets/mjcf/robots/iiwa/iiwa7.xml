<!--
  KUKA LBR iiwa 7 R800-like arm, written from the published kinematic and data-sheet values
  (see README.md next to this file). Zero configuration: the arm stands straight up along +z of its
  base frame. Every name is unprefixed: compose several arms with mujoco.MjSpec.attach(..., prefix=...).

  Contact bits: arm geoms are contype 1 / conaffinity 3, so they touch default (1/1) obstacles and
  objects, each other's arm, and geoms of bit 2 (the hand). Neighbouring links are excluded below.
-->
<mujoco model="iiwa7">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="iiwa">
      <!-- Light viscous damping and armature (reflected rotor inertia) keep stiff servos stable. -->
      <joint type="hinge" damping="0.5" armature="0.05" limited="true"/>
      <position kp="1000" kv="20"/>
      <default class="iiwa_collision">
        <geom type="capsule" contype="1" conaffinity="3" group="3" condim="3" friction="0.5"
              rgba="0.6 0.6 0.6 0.3"/>
      </default>
      <default class="iiwa_visual">
        <geom contype="0" conaffinity="0" group="2" mass="0" density="0"/>
      </default>
      <site group="4" size="0.005"/>
    </default>
  </default>

  <!-- Published maximum joint speeds of the iiwa 7 R800, rad/s (98, 98, 100, 130, 140, 180, 180 deg/s).
       Read by the differential-IK tracker; MuJoCo itself does not enforce them. -->
  <custom>
    <numeric name="max_joint_speed" data="1.7104227 1.7104227 1.7453293 2.2689280 2.4434610 3.1415927 3.1415927"/>
  </custom>

  <asset>
    <material name="kuka_orange" rgba="1.0 0.42 0.0 1"/>
    <material name="kuka_grey" rgba="0.45 0.45 0.45 1"/>
    <material name="kuka_dark" rgba="0.15 0.15 0.15 1"/>
  </asset>

  <worldbody>
    <!-- Base (link 0): fixed, mounts on the table. Joint 1 sits 0.15 m above the mounting face. -->
    <body name="base" childclass="iiwa" gravcomp="1">
      <inertial pos="0 0 0.075" mass="5.0" diaginertia="0.01738 0.01738 0.016"/>
      <geom name="base_col" class="iiwa_collision" type="cylinder" size="0.08 0.07" pos="0 0 0.07"/>
      <geom name="base_vis" class="iiwa_visual" type="cylinder" size="0.08 0.07" pos="0 0 0.07"
            material="kuka_grey"/>
      <site name="base_site" pos="0 0 0"/>

      <!-- A1: vertical shoulder rotation, axis z. -->
      <body name="link1" pos="0 0 0.15" gravcomp="1">
        <inertial pos="0 0 0.1" mass="3.45" diaginertia="0.01461 0.01461 0.008453"/>
        <joint name="joint1" axis="0 0 1" range="-2.9670597 2.9670597"/>
        <geom name="link1_col" class="iiwa_collision" size="0.07" fromto="0 0 0.03 0 0 0.19"/>
        <geom name="link1_vis" class="iiwa_visual" type="capsule" size="0.07" fromto="0 0 0.03 0 0 0.19"
              material="kuka_orange"/>

        <!-- A2: shoulder pitch, axis y, 0.34 m above the base. -->
        <body name="link2" pos="0 0 0.19" gravcomp="1">
          <inertial pos="0 0 0.1" mass="3.48" diaginertia="0.01705 0.01705 0.008526"/>
          <joint name="joint2" axis="0 1 0" range="-2.0943951 2.0943951"/>
          <geom name="link2_col" class="iiwa_collision" size="0.07" fromto="0 0 0 0 0 0.19"/>
          <geom name="link2_vis" class="iiwa_visual" type="capsule" size="0.07" fromto="0 0 0 0 0 0.19"
                material="kuka_orange"/>

          <!-- A3: upper-arm rotation, axis z. -->
          <body name="link3" pos="0 0 0.21" gravcomp="1">
            <inertial pos="0 0 0.1" mass="3.5" diaginertia="0.01423 0.01423 0.007394"/>
            <joint name="joint3" axis="0 0 1" range="-2.9670597 2.9670597"/>
            <geom name="link3_col" class="iiwa_collision" size="0.065" fromto="0 0 0.03 0 0 0.19"/>
            <geom name="link3_vis" class="iiwa_visual" type="capsule" size="0.065"
                  fromto="0 0 0.03 0 0 0.19" material="kuka_grey"/>

            <!-- A4: elbow, axis y, 0.40 m above A2. -->
            <body name="link4" pos="0 0 0.19" gravcomp="1">
              <inertial pos="0 0 0.1" mass="3.0" diaginertia="0.01419 0.01419 0.006338"/>
              <joint name="joint4" axis="0 1 0" range="-2.0943951 2.0943951"/>
              <geom name="link4_col" class="iiwa_collision" size="0.065" fromto="0 0 0 0 0 0.19"/>
              <geom name="link4_vis" class="iiwa_visual" type="capsule" size="0.065"
                    fromto="0 0 0 0 0 0.19" material="kuka_orange"/>

              <!-- A5: forearm rotation, axis z. -->
              <body name="link5" pos="0 0 0.21" gravcomp="1">
                <inertial pos="0 0 0.1" mass="2.16" diaginertia="0.008442 0.008442 0.003888"/>
                <joint name="joint5" axis="0 0 1" range="-2.9670597 2.9670597"/>
                <geom name="link5_col" class="iiwa_collision" size="0.06" fromto="0 0 0.03 0 0 0.19"/>
                <geom name="link5_vis" class="iiwa_visual" type="capsule" size="0.06"
                      fromto="0 0 0.03 0 0 0.19" material="kuka_grey"/>

                <!-- A6: wrist pitch, axis y, 0.40 m above A4. -->
                <body name="link6" pos="0 0 0.19" gravcomp="1">
                  <inertial pos="0 0 0.04" mass="2.35" diaginertia="0.0034 0.0034 0.00423"/>
                  <joint name="joint6" axis="0 1 0" range="-2.0943951 2.0943951"/>
                  <geom name="link6_col" class="iiwa_collision" type="cylinder" size="0.06 0.04"
                        pos="0 0 0.03"/>
                  <geom name="link6_vis" class="iiwa_visual" type="cylinder" size="0.06 0.04"
                        pos="0 0 0.03" material="kuka_orange"/>

                  <!-- A7: flange rotation, axis z; the flange face is 0.126 m above A6. -->
                  <body name="link7" pos="0 0 0.081" gravcomp="1">
                    <inertial pos="0 0 0.02" mass="0.96" diaginertia="0.000648 0.000648 0.000972"/>
                    <joint name="joint7" axis="0 0 1" range="-3.0543262 3.0543262"/>
                    <geom name="link7_col" class="iiwa_collision" type="cylinder" size="0.045 0.02"
                          pos="0 0 0.025"/>
                    <geom name="link7_vis" class="iiwa_visual" type="cylinder" size="0.045 0.02"
                          pos="0 0 0.025" material="kuka_dark"/>
                    <!-- Tool mounting point: z out of the flange face. Attach a hand here. -->
                    <site name="flange" pos="0 0 0.045"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="base" body2="link1"/>
    <exclude body1="link1" body2="link2"/>
    <exclude body1="link2" body2="link3"/>
    <exclude body1="link3" body2="link4"/>
    <exclude body1="link4" body2="link5"/>
    <exclude body1="link5" body2="link6"/>
    <exclude body1="link6" body2="link7"/>
    <!-- The wrist links are shorter than their neighbours' capsule caps: skip one more link. -->
    <exclude body1="link5" body2="link7"/>
  </contact>

  <!--
    Position servos, one per joint. forcerange: published maximum torques (N m). Gains give every
    joint about 180 rad/s bandwidth at critical damping for the joint inertia at the nominal posture
    with the hand (kp = I w^2, kv = 2 I w); dirigid_suite.arms.add_arms re-derives them for the
    scene's timestep. ctrlrange is the joint range plus 0.2 rad, room for the velocity lead that the
    differential-IK tracker adds to its targets (see README.md).
  -->
  <actuator>
    <position name="act1" class="iiwa" joint="joint1" kp="82620" kv="918" forcerange="-176 176"
              ctrlrange="-3.1671 3.1671"/>
    <position name="act2" class="iiwa" joint="joint2" kp="104652" kv="1163" forcerange="-176 176"
              ctrlrange="-2.2944 2.2944"/>
    <position name="act3" class="iiwa" joint="joint3" kp="49572" kv="551" forcerange="-110 110"
              ctrlrange="-3.1671 3.1671"/>
    <position name="act4" class="iiwa" joint="joint4" kp="51840" kv="576" forcerange="-110 110"
              ctrlrange="-2.2944 2.2944"/>
    <position name="act5" class="iiwa" joint="joint5" kp="5832" kv="65" forcerange="-110 110"
              ctrlrange="-3.1671 3.1671"/>
    <position name="act6" class="iiwa" joint="joint6" kp="6480" kv="72" forcerange="-40 40"
              ctrlrange="-2.2944 2.2944"/>
    <position name="act7" class="iiwa" joint="joint7" kp="3434" kv="38" forcerange="-40 40"
              ctrlrange="-3.2543 3.2543"/>
  </actuator>
</mujoco>
