<!--
  A dVRK-PSM-like surgical instrument arm (ROBOTS.md, "Surgical instrument arm"), written
  for MJX from primitive geoms; attached twice by the needle scenes
  (`<attach model="psm" body="rcm" prefix="psm1_"/>`), so every name below gets the
  arm's prefix. Units: metres, kilograms, radians, newtons, seconds.

  Remote centre of motion by construction: the body `rcm` is fixed (its pose is the
  mount's) at the RCM point; outer_yaw (hinge about the rcm frame's y) and outer_pitch
  (hinge about x) both pass through its origin, and the insertion slide moves the shaft
  along -z of the pitch link, i.e. along the line through the RCM. Every point of the
  shaft axis therefore stays on a line through the RCM for all joint values (the task's
  tests check it numerically). At zero the shaft points along -z of `rcm`.
  Chain (qpos order): outer_yaw, outer_pitch, insertion (0 .. 0.24 m: the distance from
  the RCM to the wrist pitch axis), instrument_roll (about the shaft), wrist_pitch
  (about x at the shaft's end), wrist_yaw (about y, 9.1 mm further along the
  instrument), then the two jaws (hinges about the wrist yaw axis, jaw_left about +y,
  jaw_right about -y: a positive value opens each; tied by a joint equality
  jaw_right = jaw_left). The jaws close along the yaw link's x; their geoms (boxes 1 x
  2.5 x 8.2 mm, from 2 to 10.2 mm past the yaw axis: the large needle driver's 10.2 mm)
  meet at x = 0 at angle 0. Joint ranges: ROBOTS.md's (roll limited to +-4.538, jaws
  -0.1 .. 0.524: 0-30 deg in use, -0.1 so that a closed command squeezes).

  End effector: site `ee`, between the jaws 8 mm past the yaw axis (near the tips, so
  that a needle lying on the table is gripped with the jaws barely below its
  surface). Its x axis points from the jaws back along the instrument, y is the jaws'
  closing axis, z = x cross y: in the grasp pose x is the needle's z (the normal of
  its plane), so the alignment cosine of [surgical2024handover] Section III-3.2 is 1
  there.

  Servos (position actuators): critically damped at about 40 rad/s on each arm joint
  (kp = I w^2, damping = 2 I w with I the armature plus the link's inertia about the
  joint), force limits ROBOTS.md's max efforts; gravity compensation on every arm body
  (gravcomp 1: the servos hold no weight, so the Cartesian controller has no sag).
    joint          armature   kp          damping      forcerange
    outer_yaw      0.012      20 N m/rad  1.0 N m s    3.3 N m
    outer_pitch    0.012      20          1.0          3.3
    insertion      0.25 kg    480 N/m     24 N s/m     9.9 N
    roll           1e-4       0.16        0.008        0.33
    wrist_pitch    5e-5       0.08        0.004        0.25
    wrist_yaw      5e-5       0.08        0.004        0.20
    jaw_left       1e-5       0.05        0.0014       0.16   (the grip servo)
  The grip servo's ctrlrange is -0.1 .. 0.524 rad: closed (-0.1) on a 1.6 mm wire held
  8 mm from the pivot (each jaw stops at about 0.1 rad) it squeezes with about
  0.05 x 0.2 / 0.008 = 1.2 N.

  Collisions: every geom has contype = conaffinity = 0; only the scene's <pair>s collide:
  jaw_left, jaw_right against the needle; shaft_collision (a massless capsule of the
  shaft's radius over the shaft and the roll link at its end) and wrist_pitch_link against
  the needle; in the handover shaft_collision, wrist_pitch_link and jaws_collision (a
  massless capsule around both jaws while nearly closed, to their tips) against the other
  arm's. Visual geoms are group 2, collision-only ones group 3.
-->
<mujoco model="psm">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="psm">
      <geom contype="0" conaffinity="0" group="2" rgba="0.75 0.75 0.8 1"/>
      <joint type="hinge" limited="true"/>
      <position ctrllimited="true" forcelimited="true"/>
      <site group="4" size="0.001" rgba="1 0.2 0.2 1"/>
      <default class="jaw">
        <geom type="box" group="1" rgba="0.3 0.3 0.32 1" mass="0.001"/>
        <joint axis="0 1 0" range="-0.1 0.5236" armature="1e-5" damping="0.0014"/>
      </default>
      <!-- collision-only capsules: massless, hidden (group 3) -->
      <default class="instrument_collision">
        <geom type="capsule" mass="0" group="3" rgba="0.2 0.6 0.9 0.5"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="rcm" childclass="psm" gravcomp="1">
      <site name="rcm" size="0.002" rgba="0.2 0.2 1 1"/>
      <geom name="cannula" type="cylinder" fromto="0 0 0.005 0 0 0.04" size="0.007" rgba="0.3 0.35 0.6 1" mass="0.05"/>
      <body name="yaw_link" gravcomp="1">
        <joint name="outer_yaw" axis="0 1 0" range="-1.588 1.588" armature="0.012" damping="1.0"/>
        <geom name="yaw_link" type="capsule" fromto="0 -0.012 0.05 0 0.012 0.05" size="0.006" mass="0.05"/>
        <body name="pitch_link" gravcomp="1">
          <joint name="outer_pitch" axis="1 0 0" range="-0.925 0.925" armature="0.012" damping="1.0"/>
          <geom name="pitch_link" type="capsule" fromto="0 0 0.05 0 0 0.12" size="0.008" rgba="0.35 0.4 0.7 1" mass="0.05"/>
          <body name="shaft" gravcomp="1">
            <joint name="insertion" type="slide" axis="0 0 -1" range="0 0.24" armature="0.25" damping="24"/>
            <geom name="shaft" type="cylinder" fromto="0 0 0.002 0 0 0.3" size="0.004" mass="0.05"/>
            <!-- the shaft and the roll link at its end (MJX collides capsules with capsules cheaply) -->
            <geom name="shaft_collision" class="instrument_collision" fromto="0 0 0.002 0 0 0.296" size="0.004"/>
            <body name="roll_link" gravcomp="1">
              <joint name="instrument_roll" axis="0 0 1" range="-4.538 4.538" armature="1e-4" damping="0.008"/>
              <geom name="roll_link" type="cylinder" fromto="0 0 -0.002 0 0 0.002" size="0.0042" rgba="0.3 0.3 0.32 1" mass="0.002"/>
              <body name="wrist_pitch_link" gravcomp="1">
                <joint name="wrist_pitch" axis="1 0 0" range="-1.396 1.396" armature="5e-5" damping="0.004"/>
                <geom name="wrist_pitch_link" type="capsule" fromto="0 0 0 0 0 -0.0091" size="0.0025" mass="0.002"/>
                <body name="wrist_yaw_link" pos="0 0 -0.0091" gravcomp="1">
                  <joint name="wrist_yaw" axis="0 1 0" range="-1.396 1.396" armature="5e-5" damping="0.004"/>
                  <geom name="wrist_yaw_link" type="sphere" size="0.002" mass="0.001"/>
                  <!-- both jaws while nearly closed, from the yaw axis to their tips (10.2 mm) -->
                  <geom name="jaws_collision" class="instrument_collision" fromto="0 0 0 0 0 -0.0081" size="0.0021"/>
                  <site name="ee" pos="0 0 -0.007" xyaxes="0 0 1 1 0 0"/>
                  <body name="jaw_left" gravcomp="1">
                    <joint name="jaw_left" class="jaw"/>
                    <geom name="jaw_left" class="jaw" pos="-0.0012 0 -0.0061" size="0.0005 0.00125 0.0041"/>
                  </body>
                  <body name="jaw_right" gravcomp="1">
                    <joint name="jaw_right" class="jaw" axis="0 -1 0"/>
                    <geom name="jaw_right" class="jaw" pos="0.0012 0 -0.0061" size="0.0005 0.00125 0.0041"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <joint name="jaws" joint1="jaw_right" joint2="jaw_left" polycoef="0 1 0 0 0"/>
  </equality>

  <actuator>
    <position name="outer_yaw" class="psm" joint="outer_yaw" ctrlrange="-1.588 1.588" kp="20" forcerange="-3.3 3.3"/>
    <position name="outer_pitch" class="psm" joint="outer_pitch" ctrlrange="-0.925 0.925" kp="20" forcerange="-3.3 3.3"/>
    <position name="insertion" class="psm" joint="insertion" ctrlrange="0 0.24" kp="480" forcerange="-9.9 9.9"/>
    <position name="instrument_roll" class="psm" joint="instrument_roll" ctrlrange="-4.538 4.538" kp="0.16" forcerange="-0.33 0.33"/>
    <position name="wrist_pitch" class="psm" joint="wrist_pitch" ctrlrange="-1.396 1.396" kp="0.08" forcerange="-0.25 0.25"/>
    <position name="wrist_yaw" class="psm" joint="wrist_yaw" ctrlrange="-1.396 1.396" kp="0.08" forcerange="-0.2 0.2"/>
    <position name="jaw" class="psm" joint="jaw_left" ctrlrange="-0.1 0.5236" kp="0.05" forcerange="-0.16 0.16"/>
  </actuator>
</mujoco>
