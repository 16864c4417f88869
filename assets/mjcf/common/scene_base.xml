<!-- The shared base of every dirigid scene: simulation options, look, and the default classes of
     obstacles. The scene builder (dirigid_suite/mjcf_builder.py) adds obstacles, grippers, the flex
     object and the grasp constraints from a SceneSpec; the timestep is set from the object's material. -->
<mujoco model="dirigid_scene">
  <compiler angle="radian" autolimits="true"/>
  <!-- Flex elasticity needs the discrete integrator; Newton converges in few iterations on the stiff
       edge and grasp equalities. -->
  <option timestep="0.002" integrator="discrete" solver="Newton" iterations="50" tolerance="1e-10"
          gravity="0 0 -9.81"/>
  <size memory="64M"/>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="0"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.8" rgb2="0.72 0.72 0.7"
             width="256" height="256" mark="edge" markrgb="0.6 0.6 0.6"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0"/>
    <material name="table" rgba="0.62 0.5 0.38 1"/>
    <material name="obstacle" rgba="0.45 0.55 0.7 1"/>
    <material name="pole" rgba="0.7 0.45 0.35 1"/>
    <material name="gripper" rgba="0.25 0.25 0.28 1"/>
    <material name="rope" rgba="0.85 0.45 0.15 1"/>
    <material name="cloth" rgba="0.2 0.5 0.8 1"/>
  </asset>
  <default>
    <!-- Obstacles are static geoms. MuJoCo's default impedance (solimp 0.9 0.95): with a harder
         one (0.95 0.99) a rope pulled taut around a cylinder sank 8 mm into it and rang, its edge
         strain jumping by up to 7% per step with the grippers still; with this one it rests on
         the surface and holds its strain. -->
    <default class="obstacle">
      <geom material="obstacle" condim="3" friction="0.5 0.005 0.0001" solref="0.004 1"
            solimp="0.9 0.95 0.001" group="0"/>
      <default class="table">
        <geom material="table"/>
      </default>
      <default class="floor">
        <geom material="floor"/>
      </default>
      <!-- Thin obstacles: stiffer and with priority, or a taut cloth tunnels through them. -->
      <default class="pole">
        <geom material="pole" solref="0.004 1" priority="1"/>
      </default>
    </default>
    <!-- Gripper geometry is real for distance queries and drawing, but makes no contacts: the grasp
         is the equality constraint, and the controllers keep the grippers off obstacles. -->
    <default class="gripper">
      <geom material="gripper" contype="0" conaffinity="0" group="2" density="0"/>
    </default>
  </default>
  <worldbody>
    <light name="key" pos="0.5 -1.0 2.5" dir="-0.2 0.4 -1" directional="true" diffuse="0.5 0.5 0.5"/>
  </worldbody>
</mujoco>
