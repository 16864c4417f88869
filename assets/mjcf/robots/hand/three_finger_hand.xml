<!--
  A Robotiq-3-finger-like hand (see README.md next to this file). Frame: origin on the mounting
  face, z out of the palm (the approach direction); mount it on the iiwa "flange" site.

  Finger "a" sits alone on the -y side, fingers "b" and "c" on the +y side, all three 0.05 m from
  the hand axis and aimed at it. Each finger has a proximal and a distal phalanx (hinges). One
  actuator ("close", ctrl 0 = open, 1 = closed) pulls a fixed tendon over the three proximal joints;
  equality constraints make the proximal joints equal and each distal joint a fixed multiple of its
  proximal joint, so the whole hand has one degree of freedom. The joint ranges stop the closure
  where the fingertips are 6 mm from the hand axis: a 1 cm rope or a cloth corner held at the
  "grasp" site is touched, not crushed.

  Contact bits: hand geoms are contype 2 / conaffinity 0. They never touch default (1/1) geoms, so
  the grasped object (attached to the "grasp" site by an equality constraint in the task) passes
  through the fingers, and they never touch each other. They do touch the arm's links (conaffinity
  3); contact with the task's obstacles is added as explicit <pair>s by dirigid_suite.arms.
-->
<mujoco model="three_finger_hand">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="hand">
      <joint type="hinge" axis="1 0 0" damping="0.05" armature="0.001" limited="true"/>
      <geom contype="2" conaffinity="0" condim="3" friction="1.0" group="3" rgba="0.2 0.2 0.2 1"/>
      <site group="4" size="0.003"/>
      <default class="proximal">
        <!-- Range 0 (open, splayed 0.4 rad outward by the body frame) to 0.6 rad (closed). -->
        <joint range="0 0.6"/>
      </default>
      <default class="distal">
        <!-- Closed distal angle 1.0416 rad = 1.7359 x proximal (see the equality couplings). -->
        <joint range="0 1.0416"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="hand_grey" rgba="0.25 0.25 0.27 1"/>
    <material name="hand_pad" rgba="0.08 0.08 0.08 1"/>
  </asset>

  <worldbody>
    <body name="palm" childclass="hand" gravcomp="1">
      <!-- Robotiq 3-finger gripper: 2.3 kg in total; the palm carries the drive, ~1.7 kg. -->
      <inertial pos="0 0 0.035" mass="1.7" diaginertia="0.0034 0.0034 0.0041"/>
      <geom name="mount" type="cylinder" size="0.04 0.005" pos="0 0 0.005" material="hand_grey"/>
      <geom name="palm" type="box" size="0.06 0.06 0.03" pos="0 0 0.04" material="hand_grey"/>
      <!-- The point between the closed fingertips: attach the grasped object here. -->
      <site name="grasp" pos="0 0 0.13064" rgba="1 0 0 1" size="0.004"/>

      <body name="a_proximal" pos="0 -0.05 0.07" quat="0 0 -0.1986693 0.9800666" gravcomp="1">
        <inertial pos="0 0 0.025" mass="0.1" diaginertia="6e-5 6e-5 1e-5"/>
        <joint name="a_proximal" class="proximal"/>
        <geom name="a_proximal" type="capsule" size="0.009" fromto="0 0 0 0 0 0.05" material="hand_grey"/>
        <body name="a_distal" pos="0 0 0.05" gravcomp="1">
          <inertial pos="0 0 0.015" mass="0.1" diaginertia="3e-5 3e-5 1e-5"/>
          <joint name="a_distal" class="distal"/>
          <geom name="a_distal" type="capsule" size="0.008" fromto="0 0 0 0 0 0.028" material="hand_pad"/>
          <site name="a_tip" pos="0 0 0.036"/>
        </body>
      </body>

      <body name="b_proximal" pos="0.032139 0.038302 0.07" quat="0.9209613 -0.1866881 0.0679489 -0.3352025"
            gravcomp="1">
        <inertial pos="0 0 0.025" mass="0.1" diaginertia="6e-5 6e-5 1e-5"/>
        <joint name="b_proximal" class="proximal"/>
        <geom name="b_proximal" type="capsule" size="0.009" fromto="0 0 0 0 0 0.05" material="hand_grey"/>
        <body name="b_distal" pos="0 0 0.05" gravcomp="1">
          <inertial pos="0 0 0.015" mass="0.1" diaginertia="3e-5 3e-5 1e-5"/>
          <joint name="b_distal" class="distal"/>
          <geom name="b_distal" type="capsule" size="0.008" fromto="0 0 0 0 0 0.028" material="hand_pad"/>
          <site name="b_tip" pos="0 0 0.036"/>
        </body>
      </body>

      <body name="c_proximal" pos="-0.032139 0.038302 0.07" quat="0.9209613 -0.1866881 -0.0679489 0.3352025"
            gravcomp="1">
        <inertial pos="0 0 0.025" mass="0.1" diaginertia="6e-5 6e-5 1e-5"/>
        <joint name="c_proximal" class="proximal"/>
        <geom name="c_proximal" type="capsule" size="0.009" fromto="0 0 0 0 0 0.05" material="hand_grey"/>
        <body name="c_distal" pos="0 0 0.05" gravcomp="1">
          <inertial pos="0 0 0.015" mass="0.1" diaginertia="3e-5 3e-5 1e-5"/>
          <joint name="c_distal" class="distal"/>
          <geom name="c_distal" type="capsule" size="0.008" fromto="0 0 0 0 0 0.028" material="hand_pad"/>
          <site name="c_tip" pos="0 0 0.036"/>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- Mean proximal angle over its range: 0 open, 1 closed (coef = 1 / (3 x 0.6)). -->
    <fixed name="close">
      <joint joint="a_proximal" coef="0.5555556"/>
      <joint joint="b_proximal" coef="0.5555556"/>
      <joint joint="c_proximal" coef="0.5555556"/>
    </fixed>
  </tendon>

  <equality>
    <!-- One degree of freedom: b and c follow a; every distal joint follows its proximal joint. -->
    <joint name="b_follows_a" joint1="b_proximal" joint2="a_proximal" polycoef="0 1 0 0 0"/>
    <joint name="c_follows_a" joint1="c_proximal" joint2="a_proximal" polycoef="0 1 0 0 0"/>
    <joint name="a_distal_coupling" joint1="a_distal" joint2="a_proximal" polycoef="0 1.7359491 0 0 0"/>
    <joint name="b_distal_coupling" joint1="b_distal" joint2="b_proximal" polycoef="0 1.7359491 0 0 0"/>
    <joint name="c_distal_coupling" joint1="c_distal" joint2="c_proximal" polycoef="0 1.7359491 0 0 0"/>
  </equality>

  <actuator>
    <!-- Closes in about 0.25 s; the small forcerange keeps the fingers gentle against obstacles. -->
    <position name="close" tendon="close" kp="5" kv="0.2" ctrlrange="0 1" forcerange="-5 5"/>
  </actuator>
</mujoco>
