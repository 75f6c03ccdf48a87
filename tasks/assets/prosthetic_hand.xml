<!--
  Underactuated five-finger prosthetic hand (bebionic-v3-like) on a positioning wrist,
  written for MJX (impl="jax") from primitive geoms. Facts from docs/ROBOTS.md,
  section "Prosthetic hands": bebionic v3, 5 actuators, 5 fingers, thumb rotation
  manual (here fixed in the opposed position), 550-598 g, full close 0.5-1 s.

  Include this file inside <mujoco> BEFORE the scene's own <worldbody>, so the wrist and
  hand joints come first in qpos: wrist_x, wrist_y, wrist_z, wrist_yaw (qpos[0:4]), then
  th, if, mf, rf, lf each (mcp, pip) (qpos[4:14]). The scene must set
  <compiler angle="radian"/>. Units: metres, kilograms, radians, newtons, seconds.

  Wrist (stands for the user's arm / a positioning stage): three slide joints along
  world x, y, z and a hinge about the vertical (yaw), each driven by a position servo.
  qpos of the slides is the position of the palm centre (the palm body origin) in the
  world; the table top is z = 0. Ranges: x, y in [-0.25, 0.25] m, z in [0.025, 0.40] m
  (at z = 0.025 the palm capsules' undersides are 1 mm above the table), yaw in
  [-1.6, 1.6] rad. Servos: slides kp 2000 N/m, forcerange +-40 N, joint damping 90 N s/m
  (slightly over critical, 82 N s/m, for the 0.84 kg the x slide moves: natural period
  2 pi / 49 rad/s = 0.13 s, a target step is reached in about 3 control steps at 25 Hz);
  yaw kp 20 N m/rad, forcerange +-5 N m, damping 1 N m s/rad, armature
  0.01 kg m^2. Every body of the wrist chain has gravcomp="1": the arm carries the hand,
  and the worm-geared prosthetic fingers do not sag, so the wrist servos only feel the
  object.

  Hand frame (body `palm`): palm facing DOWN, x towards the fingers, y towards the
  index finger, z up (at yaw 0 the hand frame is the world frame). The palm is a 100 x 70 x 24 mm box (0.35 kg) centred on the palm
  origin; its underside is z = -0.012 (site `palm_center`, z axis pointing down, out of
  the palm: the depth camera's frame). The four fingers (if, mf, rf, lf) have their
  knuckles on the front edge (x = +0.05, y = +27, +9, -9, -27 mm, z = -6 mm) and point
  along +x when open; the thumb (th), fixed in opposition (bebionic's manual thumb
  rotation), sits on the back edge (x = -0.05, y = 0) and points along -x. Closing
  curls every digit down (towards -z) and inwards, so an object under the palm is
  pinched between the four fingers and the thumb.

  Digits (two links each, capsules): proximal / distal lengths (mm) and radius:
    th 45 / 40, r 9;  if 45 / 40, mf 50 / 42, rf 45 / 40, r 8;  lf 38 / 34, r 7.
  Fully open the fingertips are 0.27 m apart; with the digits pointing straight down
  the opening between finger and thumb surfaces is 83 mm.
  Joints: mcp (palm -> proximal) and pip (proximal -> distal), hinges about the digit's
  +y axis, 0 = straight, > 0 flexes; ranges mcp [0, 1.6], pip [0, 1.8] rad.
  Coupling (bebionic's fixed linkage): a joint equality pip = 1.1 mcp in every digit, so
  each digit has one degree of freedom: 10 finger joints, 5 actuators (underactuated).
  Actuators: one position servo per digit on its mcp joint, ctrlrange [0, 1.6] rad
  (0 open, 1.6 a closed fist); fingers kp 4 N m/rad, forcerange +-0.35 N m; thumb kp 14,
  +-1.2 N m. The thumb opposes all four fingers (4 x 0.35 = 1.4 N m), and the servos
  are stiff enough to follow the closing command, so that a grasp meets the object from
  both sides at about the same time (with fingers kp 2, thumb kp 6 and a 40 / 35 mm
  thumb, the digits reached a 50 mm box at different times, shoved it 15-20 mm, and the
  box hung on the thumb at its joint limit: the scripted lift failed). A blocked digit
  stalls at its force limit: in MuJoCo C's scripted grasps the fingers pressed 3-5 N
  each and the thumb 12-17 N, below the real 140 N power grip, which these light objects
  (at most 0.25 kg, friction 1) do not need. The task's grasp command drives all five servos together (a closure
  synergy). Servo stability: dt sqrt(kp / I) <= 0.84 at the scene's dt = 10 ms (0.42 at 5 ms), below
  the explicit limit of 2.
  Masses: palm 0.35 kg, fingers 20 / 15 g, thumb 30 / 20 g: 0.54 kg in all (bebionic
  550-598 g); each wrist carriage 0.1 kg (the x slide moves 0.84 kg).

  Collisions: every geom has contype = conaffinity = 0; contacts come only from the
  scene's <pair>s. Collision geoms (all capsules, names used by the scene):
  <d>_proximal and <d>_distal (d = th, if, mf, rf, lf) and the palm's underside,
  palm_front and palm_back (r 12 mm capsules along y at x = +-25 mm whose bottoms are the
  palm's underside plane z = -0.024). Every hand geom is in group 1, so a ray cast with
  the scene's depth geomgroup (groups 0 and 2) never sees the hand itself.
  Sites: palm_center (camera), grasp_center (45 mm below the palm origin, where a
  grasped object's centre sits), <d>_tip (fingertip centres).
-->
<mujocoinclude>
  <default>
    <default class="prosthesis">
      <geom contype="0" conaffinity="0" condim="3" group="1" rgba="0.25 0.25 0.28 1"/>
      <joint type="hinge" limited="true" damping="0.05" armature="0.002"/>
      <position ctrllimited="true" forcelimited="true" ctrlrange="0 1.6" kp="4" forcerange="-0.35 0.35"/>
      <site type="sphere" size="0.004" rgba="1 0.3 0.3 1" group="4"/>
      <default class="slide">
        <joint type="slide" damping="90" armature="0"/>
        <position kp="2000" forcerange="-40 40"/>
      </default>
      <default class="yaw">
        <joint type="hinge" axis="0 0 1" damping="1" armature="0.01" range="-1.6 1.6"/>
        <position kp="20" forcerange="-5 5" ctrlrange="-1.6 1.6"/>
      </default>
      <default class="mcp">
        <joint axis="0 1 0" range="0 1.6"/>
      </default>
      <default class="pip">
        <joint axis="0 1 0" range="0 1.8"/>
      </default>
      <default class="digit">
        <geom type="capsule" rgba="0.80 0.78 0.72 1"/>
      </default>
      <default class="thumb_servo">
        <position kp="14" forcerange="-1.2 1.2"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="wrist_x" childclass="prosthesis" gravcomp="1">
      <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
      <joint name="wrist_x" class="slide" axis="1 0 0" range="-0.25 0.25"/>
      <body name="wrist_y" gravcomp="1">
        <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
        <joint name="wrist_y" class="slide" axis="0 1 0" range="-0.25 0.25"/>
        <body name="wrist_z" gravcomp="1">
          <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
          <joint name="wrist_z" class="slide" axis="0 0 1" range="0.025 0.4"/>
          <body name="palm" gravcomp="1">
            <joint name="wrist_yaw" class="yaw"/>
            <geom name="forearm_visual" type="cylinder" pos="-0.09 0 0.03" euler="0 1.2 0" size="0.03 0.05" mass="0"/>
            <geom name="palm_visual" type="box" size="0.05 0.035 0.012" mass="0.35"/>
            <geom name="palm_front" type="capsule" fromto="0.025 -0.03 -0.012 0.025 0.03 -0.012" size="0.012" mass="0"/>
            <geom name="palm_back" type="capsule" fromto="-0.025 -0.03 -0.012 -0.025 0.03 -0.012" size="0.012" mass="0"/>
            <site name="palm_center" pos="0 0 -0.012" quat="0 1 0 0"/>
            <site name="grasp_center" pos="0 0 -0.045"/>
            <camera name="wrist_depth" pos="0 0 -0.012" quat="0 1 0 0" fovy="60"/>

            <!-- thumb: opposed, on the back edge, pointing along -x (body turned 180 deg about z) -->
            <body name="th_proximal" pos="-0.05 0 -0.006" quat="0 0 0 1" gravcomp="1">
              <joint name="th_mcp" class="mcp"/>
              <geom name="th_proximal" class="digit" fromto="0 0 0 0.045 0 0" size="0.009" mass="0.03"/>
              <body name="th_distal" pos="0.045 0 0" gravcomp="1">
                <joint name="th_pip" class="pip"/>
                <geom name="th_distal" class="digit" fromto="0 0 0 0.04 0 0" size="0.009" mass="0.02"/>
                <site name="th_tip" pos="0.04 0 0"/>
              </body>
            </body>
            <body name="if_proximal" pos="0.05 0.027 -0.006" gravcomp="1">
              <joint name="if_mcp" class="mcp"/>
              <geom name="if_proximal" class="digit" fromto="0 0 0 0.045 0 0" size="0.008" mass="0.02"/>
              <body name="if_distal" pos="0.045 0 0" gravcomp="1">
                <joint name="if_pip" class="pip"/>
                <geom name="if_distal" class="digit" fromto="0 0 0 0.04 0 0" size="0.008" mass="0.015"/>
                <site name="if_tip" pos="0.04 0 0"/>
              </body>
            </body>
            <body name="mf_proximal" pos="0.05 0.009 -0.006" gravcomp="1">
              <joint name="mf_mcp" class="mcp"/>
              <geom name="mf_proximal" class="digit" fromto="0 0 0 0.05 0 0" size="0.008" mass="0.02"/>
              <body name="mf_distal" pos="0.05 0 0" gravcomp="1">
                <joint name="mf_pip" class="pip"/>
                <geom name="mf_distal" class="digit" fromto="0 0 0 0.042 0 0" size="0.008" mass="0.015"/>
                <site name="mf_tip" pos="0.042 0 0"/>
              </body>
            </body>
            <body name="rf_proximal" pos="0.05 -0.009 -0.006" gravcomp="1">
              <joint name="rf_mcp" class="mcp"/>
              <geom name="rf_proximal" class="digit" fromto="0 0 0 0.045 0 0" size="0.008" mass="0.02"/>
              <body name="rf_distal" pos="0.045 0 0" gravcomp="1">
                <joint name="rf_pip" class="pip"/>
                <geom name="rf_distal" class="digit" fromto="0 0 0 0.04 0 0" size="0.008" mass="0.015"/>
                <site name="rf_tip" pos="0.04 0 0"/>
              </body>
            </body>
            <body name="lf_proximal" pos="0.05 -0.027 -0.006" gravcomp="1">
              <joint name="lf_mcp" class="mcp"/>
              <geom name="lf_proximal" class="digit" fromto="0 0 0 0.038 0 0" size="0.007" mass="0.02"/>
              <body name="lf_distal" pos="0.038 0 0" gravcomp="1">
                <joint name="lf_pip" class="pip"/>
                <geom name="lf_distal" class="digit" fromto="0 0 0 0.034 0 0" size="0.007" mass="0.015"/>
                <site name="lf_tip" pos="0.034 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <joint name="th_coupling" joint1="th_pip" joint2="th_mcp" polycoef="0 1.1 0 0 0"/>
    <joint name="if_coupling" joint1="if_pip" joint2="if_mcp" polycoef="0 1.1 0 0 0"/>
    <joint name="mf_coupling" joint1="mf_pip" joint2="mf_mcp" polycoef="0 1.1 0 0 0"/>
    <joint name="rf_coupling" joint1="rf_pip" joint2="rf_mcp" polycoef="0 1.1 0 0 0"/>
    <joint name="lf_coupling" joint1="lf_pip" joint2="lf_mcp" polycoef="0 1.1 0 0 0"/>
  </equality>

  <actuator>
    <position name="wrist_x" class="slide" joint="wrist_x" ctrlrange="-0.25 0.25"/>
    <position name="wrist_y" class="slide" joint="wrist_y" ctrlrange="-0.25 0.25"/>
    <position name="wrist_z" class="slide" joint="wrist_z" ctrlrange="0.025 0.4"/>
    <position name="wrist_yaw" class="yaw" joint="wrist_yaw"/>
    <position name="th" class="thumb_servo" joint="th_mcp"/>
    <position name="if" class="prosthesis" joint="if_mcp"/>
    <position name="mf" class="prosthesis" joint="mf_mcp"/>
    <position name="rf" class="prosthesis" joint="rf_mcp"/>
    <position name="lf" class="prosthesis" joint="lf_mcp"/>
  </actuator>
</mujocoinclude>
