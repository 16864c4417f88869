<!-- A free-floating parallel-jaw gripper. The scene builder gives it slide and ball joints whose
     position and velocity the gripper driver prescribes each substep. Its origin (site "grasp") is the
     point where the grasped vertices are held; the jaws straddle it. Geoms use the "gripper" class of
     common/scene_base.xml: no contacts, but real shapes for gripper-obstacle distances.
     Loadable on its own for viewing; the scene builder copies the body named "gripper". -->
<mujoco model="floating_gripper">
  <default>
    <default class="gripper">
      <geom rgba="0.25 0.25 0.28 1" contype="0" conaffinity="0" group="2" density="0"/>
    </default>
  </default>
  <worldbody>
    <body name="gripper">
      <site name="grasp" size="0.004" rgba="1 0.2 0.2 1"/>
      <!-- Palm above the grasp point, two jaws either side of it (1.2 cm opening). -->
      <geom name="palm" class="gripper" type="box" size="0.012 0.02 0.006" pos="0 0 0.032"/>
      <geom name="jaw_left" class="gripper" type="box" size="0.01 0.004 0.014" pos="0 0.01 0.012"/>
      <geom name="jaw_right" class="gripper" type="box" size="0.01 0.004 0.014" pos="0 -0.01 0.012"/>
    </body>
  </worldbody>
</mujoco>
