<!--
The NABi-2 scene: the robot (nabi2.xml) on a floor, as mujoco_menagerie's scene.xml includes its
robot.xml. MuJoCo loads this file (nabi_model.model.scene_path, load_mujoco, the simulator);
pinocchio loads nabi2.xml alone, so the world stays out of its model.

The included robot comes first, so the bodies, geoms and every MuJoCo index are what one file
holding the robot and then the floor compiles to.
-->
<mujoco model="nabi2">
  <include file="nabi2.xml"/>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.25 0.3 0.35" rgb2="0.35 0.4 0.45"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 3" dir="0 0 -1" directional="true"/>

    <!-- The ground is a mocap body so the simulator can tilt it during a run (Fig 3.7a): MuJoCo
         moves mocap bodies kinematically, and static world geoms are never re-posed.
         Robot-vs-floor contacts only (nabi2.xml's "Contacts"): the floor contype 0 conaffinity 1,
         the robot's geoms contype 1 conaffinity 0. -->
    <body name="ground" mocap="true">
      <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="0" conaffinity="1"
            condim="3" friction="1 0.005 0.0001"/>
    </body>
  </worldbody>
</mujoco>
