<!--
  The paper's robot cell (HAN et al. 2013, shared PAPER.md): a ceiling-mounted Kinect v1 watches a
  table; a 7-joint PowerCube arm with a BarrettHand clears it into a trash bin.

  World frame = the arm's base frame: origin on the arm's mounting plate, z up, the table
  towards -x, the bin towards +y. The paper's coordinates hold in it:
    grasp point (-0.587, -0.260, 0.642) m: mid-height of a standing chips can (0.23 m tall)
      on the table top at z = 0.530;
    throw point (-0.700, 0.550, 0.250) m: 0.15 m above the bin's opening at z = 0.100.
  The arm stands on a 0.22 m pedestal, so the floor is at z = -0.22, the table top 0.75 m
  above the floor (a standard table) and the bin 0.32 m tall.

  Kinect v1 (shared HARDWARE.md §3): depth camera `kinect_depth` rendered at 320x240 with
  f = 575.8157 / 2 = 287.90785 px, i.e. fovy = 2 atan(120 / 287.90785) = 45.25275071931073 deg;
  RGB camera `kinect_rgb` at 640x480 with f = 525 px (fovy 49.13434264120263 deg), 0.025 m along
  the depth camera's +x (image right) [OpenNI-ROS tf]. Principal points at the image centres
  (MuJoCo's pinhole). Mounted at (-0.40, 0.55, 1.95), 2.17 m above the floor, looking down at
  the table and bin.

  Rendering cost: shadows, reflections and the skybox are off (shared MUJOCO-NOTES.md: shadows
  are the cost of a depth frame); boxes and the floor are drawn with as few triangles as their
  geometry needs (numquads, the floor's grid spacing), see src/sim/render.rs. Physics: elliptic cones with impratio 10 against slip; the
  timestep 0.002 s is justified by tests/it/physics.rs (stability and the 0.004 s pad solref,
  which needs dt <= 0.002 not to be clamped softer).
-->
<mujoco model="table_clearing">
  <compiler angle="radian" autolimits="true"/>
  <!-- sleep: an object at rest (parked on the floor, standing on the table, lying in the bin)
       is taken out of the step until something awake touches it, the person's weld takes it or
       its pose is set (MuJoCo's sleeping islands, documented to behave as if awake all along);
       the arm and the hand are actuated and never sleep. It skips the resting objects' contacts,
       about a quarter of a trial's physics time (README, "Speed"). -->
  <option timestep="0.002" cone="elliptic" impratio="10" integrator="implicitfast">
    <flag sleep="enable"/>
  </option>

  <visual>
    <global offwidth="640" offheight="480"/>
    <!-- numquads 1: boxes as one quad per face (the default 4x4 only helps per-vertex lighting,
         and the lights here light a flat face evenly); same geometry, 16x fewer box triangles.
         numstacks 4 (MuJoCo's default 16): a cylinder's side and end disks are planar facets
         whatever the stacks (the stacks only split them for per-vertex lighting), so the objects,
         the palm and the first link keep their shape; only the capsules' end caps (the arm's
         links) get coarser, inscribed in the true sphere, and the detector never reads the
         arm's pixels or its projector shadow (the robot mask, src/task/mask.rs, drawn from the
         true capsules). Triangles drawn per frame of a cylinder or capsule fall from 1736 to 392; see src/sim/render.rs.
         numslices stays at 28: it shapes every cylinder's outline. -->
    <quality shadowsize="0" offsamples="0" numquads="1" numstacks="4"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <map znear="0.01" zfar="50"/>
  </visual>

  <statistic extent="2.0" center="-0.5 0.1 0.5"/>

  <asset>
    <model name="lwa3" file="../models/powercube_lwa3.xml"/>
    <material name="table" rgba="0.72 0.60 0.45 1" reflectance="0"/>
    <material name="bin" rgba="0.20 0.35 0.25 1" reflectance="0"/>
  </asset>

  <default>
    <default class="static">
      <geom contype="1" conaffinity="1" condim="3" friction="0.8 0.005 0.0001" group="0"/>
    </default>
    <default class="object">
      <geom contype="1" conaffinity="1" condim="4" friction="0.8 0.02 0.001" group="2"/>
    </default>
  </default>

  <worldbody>
    <light name="ceiling" pos="-0.5 0.2 2.5" dir="0 0 -1" directional="true" castshadow="false"
           diffuse="0.6 0.6 0.6" specular="0 0 0"/>
    <!-- size[2] is only the rendering grid spacing: 4 draws the floor as 2x2 quads instead of
         42x42 (same plane; the lights are directional, so it looks the same) -->
    <geom name="floor" class="static" type="plane" size="4 4 4" pos="0 0 -0.22" rgba="0.42 0.44 0.47 1"/>

    <!-- pedestal of the arm: the base plate sits on its top at z = 0 -->
    <geom name="pedestal" class="static" type="cylinder" size="0.10 0.11" pos="0 0 -0.11" rgba="0.3 0.3 0.32 1"/>
    <attach model="lwa3" body="arm_base" prefix=""/>

    <!-- table: top at z = 0.530, x in [-0.95, -0.35], y in [-0.50, 0.30] -->
    <body name="table">
      <geom name="table_top" class="static" type="box" size="0.30 0.40 0.015" pos="-0.65 -0.10 0.515" material="table"/>
      <geom name="table_leg_1" class="static" type="box" size="0.025 0.025 0.3575" pos="-0.38 -0.47 0.1425" material="table"/>
      <geom name="table_leg_2" class="static" type="box" size="0.025 0.025 0.3575" pos="-0.92 -0.47 0.1425" material="table"/>
      <geom name="table_leg_3" class="static" type="box" size="0.025 0.025 0.3575" pos="-0.38 0.27 0.1425" material="table"/>
      <geom name="table_leg_4" class="static" type="box" size="0.025 0.025 0.3575" pos="-0.92 0.27 0.1425" material="table"/>
    </body>

    <!-- trash bin: open box, outer 0.34 x 0.34 m, opening at z = 0.100, centred at (-0.745, 0.585) -->
    <body name="bin" pos="-0.745 0.585 0">
      <geom name="bin_bottom" class="static" type="box" size="0.17 0.17 0.005" pos="0 0 -0.215" material="bin"/>
      <geom name="bin_wall_px" class="static" type="box" size="0.005 0.17 0.16" pos="0.165 0 -0.06" material="bin"/>
      <geom name="bin_wall_nx" class="static" type="box" size="0.005 0.17 0.16" pos="-0.165 0 -0.06" material="bin"/>
      <geom name="bin_wall_py" class="static" type="box" size="0.16 0.005 0.16" pos="0 0.165 -0.06" material="bin"/>
      <geom name="bin_wall_ny" class="static" type="box" size="0.16 0.005 0.16" pos="0 -0.165 -0.06" material="bin"/>
      <site name="bin_opening" pos="0 0 0.10" size="0.01" group="4"/>
    </body>

    <!-- Kinect v1 on the ceiling rig -->
    <body name="kinect" pos="-0.40 0.55 1.95" xyaxes="-0.890605 0.454777 0 -0.430509 -0.843080 0.322303">
      <camera name="kinect_depth" pos="0 0 0" fovy="45.25275071931073"/>
      <camera name="kinect_rgb" pos="0.025 0 0" fovy="49.13434264120263"/>
      <geom name="kinect_housing" type="box" size="0.14 0.02 0.03" pos="0.0 0 0.05" rgba="0.1 0.1 0.1 1"
            contype="0" conaffinity="0" group="3"/>
    </body>

    <!-- a fixed third-person camera for people (run.gif, `render`'s view.png): a camera has no
         body, geom or physics of its own, so the simulation and the Kinect's frames are the same
         with and without it -->
    <camera name="overview" pos="0.6 1.3 1.65" xyaxes="-0.7820 0.6233 0 -0.3485 -0.4372 0.8291" fovy="54"/>

    <!-- the person's hand that brings objects: a mocap body (no collisions; it carries an object
         through a weld that the scenario switches on and off) -->
    <body name="human_hand" mocap="true" pos="-0.65 -1.6 1.2">
      <geom name="human_palm" type="box" size="0.045 0.05 0.015" rgba="0.85 0.68 0.55 1" contype="0" conaffinity="0" group="2"/>
      <geom name="human_forearm" type="capsule" size="0.035" fromto="0 -0.05 0.02 0 -0.40 0.15" rgba="0.85 0.68 0.55 1"
            contype="0" conaffinity="0" group="2"/>
    </body>

    <!-- the paper's three objects (shared MUJOCO-NOTES.md sizes and masses), parked on the floor
         behind the robot, out of the camera's view, until a trial places them -->
    <body name="chips_can" pos="1.5 -0.6 -0.105">
      <freejoint name="chips_can"/>
      <geom name="chips_can" class="object" type="cylinder" size="0.0375 0.115" mass="0.20" rgba="0.85 0.15 0.12 1"/>
    </body>
    <body name="cookie_box" pos="1.5 0.0 -0.12">
      <freejoint name="cookie_box"/>
      <geom name="cookie_box" class="object" type="box" size="0.08 0.03 0.10" mass="0.25" rgba="0.90 0.75 0.20 1"/>
    </body>
    <body name="canned_jar" pos="1.5 0.6 -0.165">
      <freejoint name="canned_jar"/>
      <geom name="canned_jar" class="object" type="cylinder" size="0.0425 0.055" mass="0.40" rgba="0.25 0.45 0.80 1"/>
    </body>
  </worldbody>

  <equality>
    <weld name="carry_chips_can" body1="human_hand" body2="chips_can" active="false" solref="0.02 1"/>
    <weld name="carry_cookie_box" body1="human_hand" body2="cookie_box" active="false" solref="0.02 1"/>
    <weld name="carry_canned_jar" body1="human_hand" body2="canned_jar" active="false" solref="0.02 1"/>
  </equality>
</mujoco>
