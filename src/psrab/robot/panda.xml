<!--
  psrab's Franka Emika Panda, written for this project from published figures (docs/robots/panda.md):
  - kinematics: the modified-DH table of the Franka FCI documentation; each link body sits at
    RotX(alpha) TransX(a) TransZ(d) of its parent and turns about its own z axis;
  - inertials: Gaz et al., RA-L 2019 (centre of mass in the link frame, inertia about it);
  - collision geometry: the franka_ros capsules (also drawn) and the rubber finger pads as boxes;
  - control: joint-velocity servos (force = kv (qd_des - qd)), no force limit on the arm, gravity compensated
    through the joints' actuators (actuatorgravcomp), so the joint torque sensors tau carry the gravity load;
    gains kv_i = M_ii / 8 ms (M_ii: joint i's inertia, armature included, at RLBench's start pose); the
    fingers are velocity servos limited to 20 N.
  Why these choices, and what was measured on the way: docs/robots/panda.md.
-->
<mujoco model="psrab_panda">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="panda">
      <joint armature="0.1" damping="0.1" actuatorgravcomp="true"/>
      <geom type="capsule" contype="2" conaffinity="1" material="panda_white" condim="3" friction="0.8"/>
      <default class="pad">
        <geom type="box" rgba="0.15 0.15 0.15 1" friction="1.5 0.01 0.001" condim="4"/>
      </default>
      <default class="finger_visual">
        <geom type="box" contype="0" conaffinity="0" rgba="0.85 0.85 0.88 1"/>
      </default>
    </default>
  </default>

  <!-- the table (its texture and material, then its body), before the Panda's own assets and bodies -->
  <include file="table.xml"/>

  <asset>
    <!-- Panda colours: white links, dark joint housings, flange and hand (psrab.robot.stage adds the rest) -->
    <material name="panda_white" rgba="0.93 0.93 0.95 1" specular="0.5" shininess="0.4"/>
    <material name="panda_dark" rgba="0.17 0.17 0.19 1" specular="0.3" shininess="0.3"/>
  </asset>

  <worldbody>
    <body name="link0" childclass="panda" gravcomp="1">
      <inertial pos="-0.041018 -0.00014 0.049974" mass="0.629769"
                fullinertia="0.00315 0.00388 0.004285 8.2904e-7 0.00015 8.2299e-6"/>
      <geom name="link0_c" fromto="-0.09 0 0.06 -0.06 0 0.06" size="0.06"/>
      <body name="link1" pos="0 0 0.333" gravcomp="1">
        <inertial pos="0.003875 0.002081 -0.04762" mass="4.970684"
                  fullinertia="0.70337 0.70661 0.009117 -0.000139 0.006772 0.019169"/>
        <joint name="joint1" range="-2.8973 2.8973"/>
        <geom name="link1_c" fromto="0 0 -0.333 0 0 -0.05" size="0.06"/>
        <body name="link2" quat="0.70710678118654757 -0.70710678118654757 0 0" gravcomp="1">
          <inertial pos="-0.003141 -0.02872 0.003495" mass="0.646926"
                    fullinertia="0.007962 0.02811 0.025995 -0.003925 0.010254 0.000704"/>
          <joint name="joint2" range="-1.7628 1.7628"/>
          <geom name="link2_c" material="panda_dark" fromto="0 0 -0.06 0 0 0.06" size="0.06"/>
          <body name="link3" pos="0 -0.316 0" quat="0.70710678118654757 0.70710678118654757 0 0" gravcomp="1">
            <inertial pos="0.027518 0.039252 -0.066502" mass="3.228604"
                      fullinertia="0.037242 0.036155 0.01083 -0.004761 -0.011396 -0.012805"/>
            <joint name="joint3" range="-2.8973 2.8973"/>
            <geom name="link3_c" fromto="0 0 -0.22 0 0 -0.07" size="0.06"/>
            <body name="link4" pos="0.0825 0 0" quat="0.70710678118654757 0.70710678118654757 0 0" gravcomp="1">
              <inertial pos="-0.05317 0.104419 0.027454" mass="3.587895"
                        fullinertia="0.025853 0.019552 0.028323 0.007796 -0.001332 0.008641"/>
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <geom name="link4_c" material="panda_dark" fromto="0 0 -0.06 0 0 0.06" size="0.06"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="0.70710678118654757 -0.70710678118654757 0 0"
                    gravcomp="1">
                <inertial pos="-0.011953 0.041065 -0.038437" mass="1.225946"
                          fullinertia="0.035549 0.029474 0.008627 -0.002117 -0.004037 0.000229"/>
                <joint name="joint5" range="-2.8973 2.8973"/>
                <geom name="link5_c" fromto="0 0 -0.31 0 0 -0.21" size="0.06"/>
                <geom name="link5b_c" fromto="0 0.08 -0.2 0 0.08 -0.06" size="0.025"/>
                <body name="link6" quat="0.70710678118654757 0.70710678118654757 0 0" gravcomp="1">
                  <inertial pos="0.060149 -0.014117 -0.010517" mass="1.666555"
                            fullinertia="0.001964 0.004354 0.005433 0.000109 -0.001158 0.000341"/>
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <geom name="link6_c" material="panda_dark" fromto="0 0 -0.07 0 0 0.01" size="0.05"/>
                  <body name="link7" pos="0.088 0 0" quat="0.70710678118654757 0.70710678118654757 0 0"
                        gravcomp="1">
                    <inertial pos="0.010517 -0.004252 0.061597" mass="0.735522"
                              fullinertia="0.012516 0.010027 0.004815 -0.000428 -0.001196 -0.000741"/>
                    <joint name="joint7" range="-2.8973 2.8973"/>
                    <geom name="link7_c" fromto="0 0 -0.06 0 0 0.08" size="0.04"/>
                    <geom name="link7b_c" material="panda_dark" fromto="0.038891 0.038891 0.082 0.045962 0.045962 0.082" size="0.03"/>
                    <body name="hand" pos="0 0 0.107" quat="0.92387953251128674 0 0 -0.38268343236508978"
                          gravcomp="1">
                      <inertial pos="-0.01 0 0.03" mass="0.73" diaginertia="0.001 0.0025 0.0017"/>
                      <geom name="hand_c" material="panda_dark" fromto="0 -0.05 0.04 0 0.05 0.04" size="0.04"/>
                      <site name="tip" pos="0 0 0.1034" size="0.006" rgba="1 0.3 0.1 1"/>
                      <body name="left_finger" pos="0 0 0.0584" gravcomp="1">
                        <inertial pos="0 0 0" mass="0.015" diaginertia="2.375e-6 2.375e-6 7.5e-7"/>
                        <joint name="finger_joint1" type="slide" axis="0 1 0" range="0 0.04" armature="1"/>
                        <geom class="finger_visual" pos="0 0.0185 0.025" size="0.01 0.0085 0.025"/>
                        <geom name="left_pad" class="pad" pos="0 0.00758 0.04525" size="0.00875 0.0076 0.00925"/>
                      </body>
                      <body name="right_finger" pos="0 0 0.0584" gravcomp="1">
                        <inertial pos="0 0 0" mass="0.015" diaginertia="2.375e-6 2.375e-6 7.5e-7"/>
                        <joint name="finger_joint2" type="slide" axis="0 -1 0" range="0 0.04" armature="1"/>
                        <geom class="finger_visual" pos="0 -0.0185 0.025" size="0.01 0.0085 0.025"/>
                        <geom name="right_pad" class="pad" pos="0 -0.00758 0.04525" size="0.00875 0.0076 0.00925"/>
                      </body>
                    </body>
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
    <exclude body1="link0" body2="table"/>
    <exclude body1="link1" body2="table"/>
  </contact>

  <actuator>
    <velocity name="joint1" joint="joint1" kv="160"/>
    <velocity name="joint2" joint="joint2" kv="425"/>
    <velocity name="joint3" joint="joint3" kv="100"/>
    <velocity name="joint4" joint="joint4" kv="125"/>
    <velocity name="joint5" joint="joint5" kv="19"/>
    <velocity name="joint6" joint="joint6" kv="19"/>
    <velocity name="joint7" joint="joint7" kv="13"/>
    <velocity name="finger1" joint="finger_joint1" kv="100" forcerange="-20 20"/>
    <velocity name="finger2" joint="finger_joint2" kv="100" forcerange="-20 20"/>
  </actuator>

  <sensor>
    <jointactuatorfrc name="tau1" joint="joint1"/>
    <jointactuatorfrc name="tau2" joint="joint2"/>
    <jointactuatorfrc name="tau3" joint="joint3"/>
    <jointactuatorfrc name="tau4" joint="joint4"/>
    <jointactuatorfrc name="tau5" joint="joint5"/>
    <jointactuatorfrc name="tau6" joint="joint6"/>
    <jointactuatorfrc name="tau7" joint="joint7"/>
    <contact name="table_contact" subtree1="link0" geom2="table" data="found" reduce="mindist"/>
    <contact name="table_contact_link2" body1="link2" geom2="table" data="found"/>
    <contact name="table_contact_link3" body1="link3" geom2="table" data="found"/>
    <contact name="table_contact_link4" body1="link4" geom2="table" data="found"/>
    <contact name="table_contact_link5" body1="link5" geom2="table" data="found"/>
    <contact name="table_contact_link6" body1="link6" geom2="table" data="found"/>
    <contact name="table_contact_link7" body1="link7" geom2="table" data="found"/>
    <contact name="table_contact_hand" body1="hand" geom2="table" data="found"/>
  </sensor>
</mujoco>
