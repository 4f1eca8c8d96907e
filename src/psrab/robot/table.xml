<!--
  psrab's table, the one source for every robot: a 1.6 x 1.6 m box whose top is the plane z = 0 that the robot's
  base stands on, reaching 1.2 m in front of the base (+x), checkered. panda.xml includes it before its own assets
  and bodies; psrab.robot.scene copies it into an arm whose MJCF has no table (iiwa14.xml, a user's arm).
  The stage around it (sky, floor, table legs, lights, cameras) is psrab.robot.stage.
-->
<mujoco model="psrab_table">
  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1="0.55 0.42 0.3"
             rgb2="0.5 0.38 0.27"/>
    <material name="table" texture="grid" texrepeat="8 8"/>
  </asset>

  <worldbody>
    <body name="table">
      <geom name="table" type="box" pos="0.4 0 -0.025" size="0.8 0.8 0.025" material="table" contype="1"
            conaffinity="3"/>
    </body>
  </worldbody>
</mujoco>
