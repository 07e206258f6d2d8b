<!--
  BarrettHand BH8-280 for MuJoCo 3.17. Facts from shared HARDWARE.md §2 (source tags in brackets).

  Hand frame `base` (attached as `bh_base`: the arm file attaches this model with prefix "bh_") (the mounting face): z = palm normal = approach direction.
  F3 (fixed, no spread) sits at +y, F1 at (-0.025, -0.05), F2 at (+0.025, -0.05): F1/F2 close
  against F3 along y when the spread is 0 [Barrett DH: r = -1, 1, 0; j = 1, 1, -1; BH-wiki280].

  Finger frames (per finger): origin on the proximal joint axis, x = outward radial direction in
  the palm plane, z = palm normal. Proximal (J2) rotates about -y: 0 = finger flat in the palm
  plane pointing outward (fully open), pi/2 = perpendicular to the palm, 2.443 = 140 deg closed
  [BH-man Table 10; OpenRAVE barretthand.kinbody: proximal link along x at 0].
  Distal (J3) carries the fixed 42 deg bend in its body orientation [Barrett DH Phi3 = 42 deg],
  joint reference 0; coupled to the proximal at 1/3 by a joint equality [BH-man p.77].

  Dimensions: Aw 0.025, A1 0.050, A2 0.070, A3 0.050, Dw 0.076 m [BH-wiki280 via Aalto].
  Palm cylinder r 0.045 m [kucars; bhand palm_280], height 0.075 m so its face sits just below
  the proximal axes (Dw). Fingers 0.022 wide x 0.021 thick: within the 19-25 mm width of
  [kucars] (HARDWARE §2 "Distal link"), narrower than the 25 mm of HARDWARE §4 so that F3, which
  passes between F1 and F2 at spread 0 (their axes 0.025 m either side of it), clears them by
  1.5 mm: at 25 mm the fingertips met edge to edge and stalled on each other around a thin can.
  Masses: palm 0.634, knuckle 0.163 (x2), proximal 0.058 (x3), distal 0.034 (x3) kg [RE2].
  Joint ranges: spread 0..pi [BH-man Table 10], proximal 0..2.443 rad (140 deg),
  distal 0..0.91 rad (52 deg relative, after breakaway [RE2]).
  Armatures (reflected worm-drive inertia) are estimates, not sourced: they keep the stiff
  finger servos stable at the 2 ms timestep.

  Contact: finger and palm geoms are the pads: priority 1, friction 1.0, stiff solref/solimp
  (shared MUJOCO-NOTES.md "R4": stiff pads AND stiff palm, priority 1).
-->
<mujoco model="barrett_bh8_280">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="bh">
      <joint damping="0.02" armature="0.01"/>
      <geom type="box" rgba="0.22 0.22 0.24 1" condim="4" friction="1.0 0.02 0.001" priority="1"
            solref="0.004 1" solimp="0.95 0.99 0.001" group="1"/>
      <default class="bh_proximal">
        <joint axis="0 -1 0" range="0 2.443"/>
        <geom size="0.035 0.011 0.0105" pos="0.035 0 0"/>
      </default>
      <default class="bh_distal">
        <joint axis="0 -1 0" range="0 0.91"/>
        <geom size="0.025 0.011 0.0105" pos="0.025 0 0" rgba="0.3 0.3 0.32 1"/>
      </default>
      <default class="bh_spread">
        <joint range="0 3.14159" damping="0.05"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="bh" gravcomp="1">
      <inertial pos="0 0 0.0375" mass="0.634" diaginertia="0.00063 0.00063 0.00064"/>
      <geom name="palm" type="cylinder" size="0.045 0.0375" pos="0 0 0.0375" rgba="0.6 0.6 0.62 1"/>

      <!-- F1: spread axis at x = -0.025 (rotates about -z: mirror of F2) -->
      <body name="f1_knuckle" gravcomp="1" pos="-0.025 0 0.076">
        <inertial pos="0 -0.025 0" mass="0.163" diaginertia="4e-5 4e-5 4e-5"/>
        <joint name="f1_spread" class="bh_spread" axis="0 0 -1"/>
        <body name="f1_proximal" gravcomp="1" pos="0 -0.05 0" quat="0.70710678 0 0 -0.70710678">
          <inertial pos="0.035 0 0" mass="0.058" diaginertia="3e-6 2.6e-5 2.6e-5"/>
          <joint name="f1_proximal" class="bh_proximal"/>
          <geom name="f1_proximal" class="bh_proximal"/>
          <body name="f1_distal" gravcomp="1" pos="0.07 0 0" quat="0.93358043 0 -0.35836795 0">
            <inertial pos="0.025 0 0" mass="0.034" diaginertia="2e-6 8e-6 8e-6"/>
            <joint name="f1_distal" class="bh_distal"/>
            <geom name="f1_distal" class="bh_distal"/>
          </body>
        </body>
      </body>

      <!-- F2: spread axis at x = +0.025 (rotates about +z) -->
      <body name="f2_knuckle" gravcomp="1" pos="0.025 0 0.076">
        <inertial pos="0 -0.025 0" mass="0.163" diaginertia="4e-5 4e-5 4e-5"/>
        <joint name="f2_spread" class="bh_spread" axis="0 0 1"/>
        <body name="f2_proximal" gravcomp="1" pos="0 -0.05 0" quat="0.70710678 0 0 -0.70710678">
          <inertial pos="0.035 0 0" mass="0.058" diaginertia="3e-6 2.6e-5 2.6e-5"/>
          <joint name="f2_proximal" class="bh_proximal"/>
          <geom name="f2_proximal" class="bh_proximal"/>
          <body name="f2_distal" gravcomp="1" pos="0.07 0 0" quat="0.93358043 0 -0.35836795 0">
            <inertial pos="0.025 0 0" mass="0.034" diaginertia="2e-6 8e-6 8e-6"/>
            <joint name="f2_distal" class="bh_distal"/>
            <geom name="f2_distal" class="bh_distal"/>
          </body>
        </body>
      </body>

      <!-- F3: fixed finger at +y, no spread -->
      <body name="f3_proximal" gravcomp="1" pos="0 0.05 0.076" quat="0.70710678 0 0 0.70710678">
        <inertial pos="0.035 0 0" mass="0.058" diaginertia="3e-6 2.6e-5 2.6e-5"/>
        <joint name="f3_proximal" class="bh_proximal"/>
        <geom name="f3_proximal" class="bh_proximal"/>
        <body name="f3_distal" gravcomp="1" pos="0.07 0 0" quat="0.93358043 0 -0.35836795 0">
          <inertial pos="0.025 0 0" mass="0.034" diaginertia="2e-6 8e-6 8e-6"/>
          <joint name="f3_distal" class="bh_distal"/>
          <geom name="f3_distal" class="bh_distal"/>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="base" body2="f1_proximal"/>
    <exclude body1="base" body2="f2_proximal"/>
    <exclude body1="f1_knuckle" body2="f2_knuckle"/>
    <exclude body1="f1_proximal" body2="f2_proximal"/>
  </contact>

  <equality>
    <!-- F1 and F2 spread together, mirrored by their opposite axes [BH-wiki280]. -->
    <joint name="spread_coupling" joint1="f2_spread" joint2="f1_spread" polycoef="0 1 0 0 0"
           solref="0.004 1"/>
    <!-- Distal = proximal / 3 before breakaway [BH-man p.77; libbarrett J3_RATIO/J2_RATIO]. -->
    <joint name="f1_coupling" joint1="f1_distal" joint2="f1_proximal" polycoef="0 0.33333333 0 0 0"
           solref="0.004 1"/>
    <joint name="f2_coupling" joint1="f2_distal" joint2="f2_proximal" polycoef="0 0.33333333 0 0 0"
           solref="0.004 1"/>
    <joint name="f3_coupling" joint1="f3_distal" joint2="f3_proximal" polycoef="0 0.33333333 0 0 0"
           solref="0.004 1"/>
  </equality>

  <actuator>
    <!-- Position servos imitating the non-backdrivable worm drives: the controller ramps the
         target at 1 rad/s and freezes it when the torque reaches the grasp force
         (MUJOCO-NOTES.md "Finger drive"). Force range: 0.0367 Nm x 125 = 4.6 Nm [UW, derived]. -->
    <position name="spread" joint="f1_spread" kp="20" kv="0.5" ctrlrange="0 3.14159" forcerange="-4.6 4.6"/>
    <position name="f1" joint="f1_proximal" kp="50" kv="0.5" ctrlrange="0 2.443" forcerange="-4.6 4.6"/>
    <position name="f2" joint="f2_proximal" kp="50" kv="0.5" ctrlrange="0 2.443" forcerange="-4.6 4.6"/>
    <position name="f3" joint="f3_proximal" kp="50" kv="0.5" ctrlrange="0 2.443" forcerange="-4.6 4.6"/>
  </actuator>
</mujoco>
