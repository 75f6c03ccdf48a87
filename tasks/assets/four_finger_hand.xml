<!--
  Four-finger, 16-joint hand (LEAP-Hand-like), palm facing DOWN, written for MJX
  (impl="jax") from primitive geoms. Facts (joint order, ranges, link lengths, mass,
  gains, torque limit) from docs/ROBOTS.md, section "Four-finger hands (16 joints)".

  Include this file inside <mujoco> BEFORE the scene's own <worldbody>, so the 16 hand
  joints come first in qpos (and the 16 actuators are the scene's only ones). The scene
  must set <compiler angle="radian"/>.

  Units: metres, kilograms, radians, newton-metres.

  Frames. The `palm` body is fixed in the world at (0, 0, 0.102) with the world's
  orientation; its origin is the centre of the palm's underside (site `palm_center`,
  whose z axis points down, towards the object). The inner palm faces -z (down).
  Index (if), middle (mf) and ring (rf) fingers point along +x in the zero pose, their
  knuckles 50 mm in front of the palm centre and 45.4 mm apart (if at +y, rf at -y:
  a right hand seen from above). The thumb sits on the opposite (wrist) edge of the
  palm, 50 mm behind the palm centre, pointing along -x: a simplification of the LEAP
  thumb (which sits on the side of the palm) that makes a palm-down grasp of an object
  under the palm centre a 3 + 1 opposed fingertip grasp.
  Inside every finger body x runs along the link, z is the inner palm normal at the zero
  pose (-z is the palmar side), and every flexion axis is the body's +y.

  Kinematics (LEAP order: flexion first, then the "universal" abduction after it):
    finger: palm -mcp(flex)-> knuckle link 42.6 mm -rot(abduct)-> proximal link 24.5 mm
            -pip(flex)-> middle link 36.1 mm -dip(flex)-> distal link, tip at 50 mm.
    thumb:  palm -cmc(flex)-> base link 19.4 mm -axl(roll about the link)-> proximal
            link 22.3 mm -mcp(flex)-> middle link 46.6 mm -ipl(flex)-> distal link,
            tip at 61 mm.
  Signs: mcp, pip, dip, th_cmc, th_mcp, th_ipl > 0 curl the finger towards the palm
  side (down); rot > 0 swings a finger towards +y (the index side) in the zero pose;
  th_axl > 0 rolls the thumb about its own axis (right-handed about the link direction).

  Joint ranges (rad): the LEAP column of ROBOTS.md. Finger mcp -0.314..2.23, rot
  -1.047..1.047, pip -0.506..1.885, dip -0.366..2.042; thumb cmc -0.349..2.094, axl
  -0.349..2.094, mcp -0.47..2.443, ipl -1.34..1.88.

  Masses: palm 0.35 kg (fixed, matters little); finger links 45 / 20 / 20 / 15 g
  (knuckle / proximal / middle / distal incl. its 5 g pad), so 55 g beyond each finger's
  F/T sensor; thumb 30 / 15 / 25 / 23 g (63 g beyond its sensor). Total 0.743 kg (LEAP
  about 0.75 kg).

  Gains. Position servos kp = 2.0 N m/rad, forcerange +-0.95 N m (LEAP's torque limit),
  joint damping 0.1 N m s/rad (ahn2025kinesthetic's Kd), armature 0.001 kg m^2. kp = 2 lies between
  ahn2025kinesthetic's hardware Kp 1.0 and LEAP sim's 3.0; measured on the kinesthetic_rotate
  "grasp" (2 N pad forces) with kp 1 / 2 / 3:
    the squeeze needs targets up to 0.13 / 0.066 / 0.044 rad beyond the joint angles;
    free-air sag under the links' weight 0.030 / 0.015 / 0.010 rad;
    Gaussian target noise of 0.02 rad at 30 Hz dropped the object (> 8 mm) in 0 / 1 / 6
    of 6 three-second runs;
    each holds 0.05 and 0.15 kg for 2 s (< 3.1 mm, < 0.05 rad).
  kp 1 tracks slowly (damping / kp = 0.1 s against the 33 ms control step) and sags; kp 3
  turns small target errors into large force changes. Explicit-spring stability at
  dt = 1/120 s: dt * sqrt(kp / I) = 0.37 for the lightest (distal) joint, well below 2.

  Sensors and collisions are the scene's business: this file only provides the sites
    palm_center, if_tip/mf_tip/rf_tip/th_tip (centre of each fingertip pad sphere),
    if_ft/mf_ft/rf_ft (in <f>_proximal, at the rot axis, the body after mcp + rot),
    th_ft (in th_proximal, at the axl axis, the body after cmc + axl);
  every *_ft site has its z axis along its link (joint -> fingertip), its y axis along
  the body's +y (for the fingers the pip flexion axis, for the thumb the th_mcp axis
  at th_axl = 0), so Ty is the flexion-plane bending moment, and its x axis towards the
  palmar side (body -z: straight down in the zero pose).
  Every geom has contype = conaffinity = 0: contacts come only from the scene's <pair>s.
  Collision geoms (names used by the scene): <f>_middle and <f>_distal capsules,
  <f>_pad spheres (fingertip pads, r 10 mm; thumb 11 mm) and the palm pad `palm_pad`
  (a sphere, r 6 mm, under palm_center). Knuckle and proximal links are drawn and carry
  mass but collide with nothing.
-->
<mujocoinclude>
  <default>
    <default class="ffh">
      <geom contype="0" conaffinity="0" condim="3" rgba="0.80 0.80 0.82 1"/>
      <joint type="hinge" limited="true" damping="0.1" armature="0.001"/>
      <position ctrllimited="true" forcelimited="true" kp="2.0" forcerange="-0.95 0.95"/>
      <site type="sphere" size="0.004" rgba="1 0.3 0.3 1" group="4"/>
      <default class="ffh_link">
        <geom type="capsule" size="0.009" group="1" rgba="0.20 0.20 0.22 1"/>
      </default>
      <default class="ffh_collision">
        <geom type="capsule" size="0.0085" group="0" rgba="0.85 0.85 0.15 1"/>
      </default>
      <default class="ffh_pad">
        <geom type="sphere" size="0.010" group="0" rgba="0.95 0.95 0.95 1"/>
      </default>
      <!-- F/T sites: small boxes so that their frame is visible -->
      <default class="ffh_ft">
        <site type="box" size="0.003 0.003 0.006" rgba="0.2 0.9 0.2 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="palm" childclass="ffh" pos="0 0 0.102">
      <!-- palm plate 105 x 130 x 30 mm above the underside (z = 0), 0.25 kg, visual only -->
      <geom name="palm_visual" type="box" pos="-0.0075 0 0.016" size="0.0525 0.065 0.016"
            mass="0.35" group="1" rgba="0.15 0.15 0.17 1"/>
      <!-- palm pad: sphere at the underside centre, its lowest point 6 mm below the palm -->
      <geom name="palm_pad" type="sphere" size="0.006" mass="0" group="0" rgba="0.95 0.95 0.95 1"/>
      <site name="palm_center" pos="0 0 0" zaxis="0 0 -1"/>

      <!-- index finger: knuckle (mcp axis) at (50, 45.4, 4) mm -->
      <body name="if_knuckle" pos="0.05 0.0454 0.004">
        <joint name="if_mcp" axis="0 1 0" range="-0.314 2.23"/>
        <geom name="if_knuckle" class="ffh_link" fromto="0 0 0 0.0426 0 0" mass="0.045"/>
        <body name="if_proximal" pos="0.0426 0 0">
          <joint name="if_rot" axis="0 0 1" range="-1.047 1.047"/>
          <site name="if_ft" class="ffh_ft" zaxis="1 0 0"/>
          <geom name="if_proximal" class="ffh_link" fromto="0 0 0 0.0245 0 0" mass="0.020"/>
          <body name="if_middle" pos="0.0245 0 0">
            <joint name="if_pip" axis="0 1 0" range="-0.506 1.885"/>
            <geom name="if_middle" class="ffh_collision" fromto="0 0 0 0.0361 0 0" mass="0.020"/>
            <body name="if_distal" pos="0.0361 0 0">
              <joint name="if_dip" axis="0 1 0" range="-0.366 2.042"/>
              <geom name="if_distal" class="ffh_collision" size="0.008" fromto="0 0 0 0.028 0 0" mass="0.010"/>
              <geom name="if_pad" class="ffh_pad" pos="0.040 0 0" mass="0.005"/>
              <site name="if_tip" pos="0.040 0 0"/>
            </body>
          </body>
        </body>
      </body>

      <!-- middle finger: knuckle at (50, 0, 4) mm -->
      <body name="mf_knuckle" pos="0.05 0 0.004">
        <joint name="mf_mcp" axis="0 1 0" range="-0.314 2.23"/>
        <geom name="mf_knuckle" class="ffh_link" fromto="0 0 0 0.0426 0 0" mass="0.045"/>
        <body name="mf_proximal" pos="0.0426 0 0">
          <joint name="mf_rot" axis="0 0 1" range="-1.047 1.047"/>
          <site name="mf_ft" class="ffh_ft" zaxis="1 0 0"/>
          <geom name="mf_proximal" class="ffh_link" fromto="0 0 0 0.0245 0 0" mass="0.020"/>
          <body name="mf_middle" pos="0.0245 0 0">
            <joint name="mf_pip" axis="0 1 0" range="-0.506 1.885"/>
            <geom name="mf_middle" class="ffh_collision" fromto="0 0 0 0.0361 0 0" mass="0.020"/>
            <body name="mf_distal" pos="0.0361 0 0">
              <joint name="mf_dip" axis="0 1 0" range="-0.366 2.042"/>
              <geom name="mf_distal" class="ffh_collision" size="0.008" fromto="0 0 0 0.028 0 0" mass="0.010"/>
              <geom name="mf_pad" class="ffh_pad" pos="0.040 0 0" mass="0.005"/>
              <site name="mf_tip" pos="0.040 0 0"/>
            </body>
          </body>
        </body>
      </body>

      <!-- ring finger: knuckle at (50, -45.4, 4) mm -->
      <body name="rf_knuckle" pos="0.05 -0.0454 0.004">
        <joint name="rf_mcp" axis="0 1 0" range="-0.314 2.23"/>
        <geom name="rf_knuckle" class="ffh_link" fromto="0 0 0 0.0426 0 0" mass="0.045"/>
        <body name="rf_proximal" pos="0.0426 0 0">
          <joint name="rf_rot" axis="0 0 1" range="-1.047 1.047"/>
          <site name="rf_ft" class="ffh_ft" zaxis="1 0 0"/>
          <geom name="rf_proximal" class="ffh_link" fromto="0 0 0 0.0245 0 0" mass="0.020"/>
          <body name="rf_middle" pos="0.0245 0 0">
            <joint name="rf_pip" axis="0 1 0" range="-0.506 1.885"/>
            <geom name="rf_middle" class="ffh_collision" fromto="0 0 0 0.0361 0 0" mass="0.020"/>
            <body name="rf_distal" pos="0.0361 0 0">
              <joint name="rf_dip" axis="0 1 0" range="-0.366 2.042"/>
              <geom name="rf_distal" class="ffh_collision" size="0.008" fromto="0 0 0 0.028 0 0" mass="0.010"/>
              <geom name="rf_pad" class="ffh_pad" pos="0.040 0 0" mass="0.005"/>
              <site name="rf_tip" pos="0.040 0 0"/>
            </body>
          </body>
        </body>
      </body>

      <!-- thumb: base (cmc axis) at (-50, 0, 4) mm, turned 180 deg about z so that its
           local x points along world -x (its local y, the flexion axis, is world -y) -->
      <body name="th_base" pos="-0.05 0 0.004" quat="0 0 0 1">
        <joint name="th_cmc" axis="0 1 0" range="-0.349 2.094"/>
        <geom name="th_base" class="ffh_link" fromto="0 0 0 0.0194 0 0" size="0.010" mass="0.030"/>
        <body name="th_proximal" pos="0.0194 0 0">
          <joint name="th_axl" axis="1 0 0" range="-0.349 2.094"/>
          <site name="th_ft" class="ffh_ft" zaxis="1 0 0"/>
          <geom name="th_proximal" class="ffh_link" fromto="0 0 0 0.0223 0 0" size="0.010" mass="0.015"/>
          <body name="th_middle" pos="0.0223 0 0">
            <joint name="th_mcp" axis="0 1 0" range="-0.47 2.443"/>
            <geom name="th_middle" class="ffh_collision" size="0.009" fromto="0 0 0 0.0466 0 0" mass="0.025"/>
            <body name="th_distal" pos="0.0466 0 0">
              <joint name="th_ipl" axis="0 1 0" range="-1.34 1.88"/>
              <geom name="th_distal" class="ffh_collision" fromto="0 0 0 0.038 0 0" mass="0.015"/>
              <geom name="th_pad" class="ffh_pad" size="0.011" pos="0.050 0 0" mass="0.008"/>
              <site name="th_tip" pos="0.050 0 0"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- 16 position servos, in joint order; ctrlrange = joint range (rad) -->
  <actuator>
    <position name="a_if_mcp" class="ffh" joint="if_mcp" ctrlrange="-0.314 2.23"/>
    <position name="a_if_rot" class="ffh" joint="if_rot" ctrlrange="-1.047 1.047"/>
    <position name="a_if_pip" class="ffh" joint="if_pip" ctrlrange="-0.506 1.885"/>
    <position name="a_if_dip" class="ffh" joint="if_dip" ctrlrange="-0.366 2.042"/>
    <position name="a_mf_mcp" class="ffh" joint="mf_mcp" ctrlrange="-0.314 2.23"/>
    <position name="a_mf_rot" class="ffh" joint="mf_rot" ctrlrange="-1.047 1.047"/>
    <position name="a_mf_pip" class="ffh" joint="mf_pip" ctrlrange="-0.506 1.885"/>
    <position name="a_mf_dip" class="ffh" joint="mf_dip" ctrlrange="-0.366 2.042"/>
    <position name="a_rf_mcp" class="ffh" joint="rf_mcp" ctrlrange="-0.314 2.23"/>
    <position name="a_rf_rot" class="ffh" joint="rf_rot" ctrlrange="-1.047 1.047"/>
    <position name="a_rf_pip" class="ffh" joint="rf_pip" ctrlrange="-0.506 1.885"/>
    <position name="a_rf_dip" class="ffh" joint="rf_dip" ctrlrange="-0.366 2.042"/>
    <position name="a_th_cmc" class="ffh" joint="th_cmc" ctrlrange="-0.349 2.094"/>
    <position name="a_th_axl" class="ffh" joint="th_axl" ctrlrange="-0.349 2.094"/>
    <position name="a_th_mcp" class="ffh" joint="th_mcp" ctrlrange="-0.47 2.443"/>
    <position name="a_th_ipl" class="ffh" joint="th_ipl" ctrlrange="-1.34 1.88"/>
  </actuator>
</mujocoinclude>
