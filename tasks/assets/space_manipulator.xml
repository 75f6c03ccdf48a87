<!--
  7-DoF space manipulator with a two-finger parallel gripper (Panda-like), written for
  MJX (impl="jax") from primitive geoms. Units: metres, kilograms, radians, newtons,
  seconds. Include this file inside <mujoco> BEFORE the scene's own <worldbody>, so the
  arm comes first in qpos: joint1..joint7 (qpos[0:7]), finger_left, finger_right
  (qpos[7:9]). The scene must set <compiler angle="radian"/> and gravity 0.

  Kinematics: Franka Panda's (docs/ROBOTS.md, section "7-DoF arm"): d1 0.333, d3
  0.316, a3 0.0825, a4 -0.0825, d5 0.384, a6 0.088, flange 0.107 m, every joint a hinge
  about its body's z axis, the Panda's joint ranges (rad): +-2.8973, +-1.7628, +-2.8973,
  -3.0718..-0.0698, +-2.8973, -0.0175..3.7525, +-2.8973. The base (link0) is fixed at
  the world origin; at q = 0 the arm stands straight up with the flange at
  (0.088, 0, 0.926) pointing down. The body frames follow the Panda's usual MJCF
  layout (each child turned +-90 deg about x), so Panda joint values mean the same here.
  The hand is turned -45 deg about the flange axis, as the Panda's. At the Panda's
  "ready" posture q = (0, -0.785, 0, -2.356, 0, 1.571, 0.785) (the task's home) the
  grasp site is at (0.307, 0, 0.487) with its x along world x, y along -y, z down.

  Gripper (Panda hand, ROBOTS.md): two slide fingers along the hand's +-y axis,
  0..0.04 m each (opening 0..0.08 m between the pads' inner faces: a finger's qpos is
  the distance of its pad face from the hand's centre plane), tied by a joint equality
  (finger_right = finger_left), one position servo on finger_left, ctrlrange 0..0.04 m
  (0.04 open, 0 closed), kp 1000 N/m, forcerange +-100 N (the Panda's 100 N): a finger
  that stops on a 30 mm handle, 15 mm short of its closed target, squeezes with 15 N.
  Pads: 22 x 12 x 50 mm boxes spanning 68..118 mm from the hand origin along its z.
  Site `grasp_site` (the end effector): on the hand's z axis between the pads, 0.1034 m
  from the hand origin (the Panda's TCP), its z axis the approach direction (out of the
  palm, between the fingers), y the fingers' closing axis, x = y cross z. A handle held
  across the pads with its axis along the site's x sits centred on the site.

  Masses (kg, the Panda's link masses): link1 4.97, link2 0.65, link3 3.23, link4
  3.59, link5 1.23, link6 1.67, link7 0.74, hand 0.73, fingers 0.05 each.
  Geoms are capsules along each link (radius 45-60 mm) and the hand's palm is a
  capsule along its y (r 30 mm, its underside 60 mm from the hand origin).

  Servos (position actuators, ctrlrange = joint range): joint i has armature A_i (the
  reflected rotor inertia of a geared joint) and kp_i = I_i w^2, damping_i = 2 I_i w
  (critical) with I_i = A_i + M_ii at the home posture and w = 30 rad/s: a target step
  settles (2 %) in about 0.2 s, and w dt = 0.3 at dt = 10 ms. Forceranges are the
  Panda's torque limits, 87 N m (joints 1-4) and 12 N m (joints 5-7).
    joint      1     2     3     4     5     6     7
    A_i        0.3   0.3   0.3   0.3   0.1   0.1   0.1     kg m^2
    I_i        0.736 1.763 1.136 1.103 0.127 0.141 0.104   kg m^2
    kp_i       660   1590  1020  990   115   125   95      N m / rad
    damping_i  44    106   68    66    7.6   8.5   6.2     N m s / rad
  Fingers: armature 0.2 kg each, joint damping 60 N s/m each: against kp 1000 N/m and
  the 0.5 kg the servo moves through the equality, overdamped (time constant about
  0.12 s), so that the pads meet a floating handle gently; critically damped (22 N s/m)
  they closed within one control step and set the grasped tool spinning at 1.4 rad/s.

  Collisions: every geom has contype = conaffinity = 0; contacts come only from the
  scene's <pair>s. Collision geoms (names used by the scene): pad_left, pad_right
  (boxes), palm (capsule), link1 .. link7 (capsules). All geoms are group 1.
-->
<mujocoinclude>
  <default>
    <default class="arm">
      <geom type="capsule" contype="0" conaffinity="0" condim="1" group="1" rgba="0.92 0.92 0.95 1"/>
      <joint type="hinge" axis="0 0 1" limited="true"/>
      <position ctrllimited="true" forcelimited="true"/>
      <site group="4" rgba="1 0.3 0.3 1" size="0.006"/>
      <default class="finger">
        <geom type="box" rgba="0.25 0.25 0.28 1"/>
        <joint type="slide" axis="0 1 0" range="0 0.04" armature="0.2" damping="60"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="link0" childclass="arm">
      <geom name="link0" fromto="0 0 0.02 0 0 0.14" size="0.07"/>
      <body name="link1" pos="0 0 0.333">
        <joint name="joint1" range="-2.8973 2.8973" armature="0.3" damping="44"/>
        <geom name="link1" fromto="0 0 -0.19 0 0 0" size="0.06" mass="4.97"/>
        <body name="link2" quat="1 -1 0 0">
          <joint name="joint2" range="-1.7628 1.7628" armature="0.3" damping="106"/>
          <geom name="link2" fromto="0 0 0 0 -0.2 0" size="0.06" mass="0.65"/>
          <body name="link3" pos="0 -0.316 0" quat="1 1 0 0">
            <joint name="joint3" range="-2.8973 2.8973" armature="0.3" damping="68"/>
            <geom name="link3" fromto="0 0 -0.12 0.0825 0 0" size="0.055" mass="3.23"/>
            <body name="link4" pos="0.0825 0 0" quat="1 1 0 0">
              <joint name="joint4" range="-3.0718 -0.0698" armature="0.3" damping="66"/>
              <geom name="link4" fromto="0 0 0 -0.0825 0.12 0" size="0.055" mass="3.59"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0">
                <joint name="joint5" range="-2.8973 2.8973" armature="0.1" damping="7.6"/>
                <geom name="link5" fromto="0 0 -0.26 0 0 -0.03" size="0.05" mass="1.23"/>
                <body name="link6" quat="1 1 0 0">
                  <joint name="joint6" range="-0.0175 3.7525" armature="0.1" damping="8.5"/>
                  <geom name="link6" fromto="0 0 0 0.088 0 0" size="0.05" mass="1.67"/>
                  <body name="link7" pos="0.088 0 0" quat="1 1 0 0">
                    <joint name="joint7" range="-2.8973 2.8973" armature="0.1" damping="6.2"/>
                    <geom name="link7" fromto="0 0 0.01 0 0 0.08" size="0.045" mass="0.74"/>
                    <body name="hand" pos="0 0 0.107" quat="0.9238795 0 0 -0.3826834">
                      <geom name="palm" fromto="0 -0.085 0.03 0 0.085 0.03" size="0.03" mass="0.73"/>
                      <site name="grasp_site" pos="0 0 0.1034"/>
                      <body name="finger_left" pos="0 0 0.0584">
                        <joint name="finger_left" class="finger"/>
                        <geom name="pad_left" class="finger" pos="0 0.006 0.035" size="0.011 0.006 0.025" mass="0.05"/>
                      </body>
                      <body name="finger_right" pos="0 0 0.0584" quat="0 0 0 1">
                        <joint name="finger_right" class="finger"/>
                        <geom name="pad_right" class="finger" pos="0 0.006 0.035" size="0.011 0.006 0.025" mass="0.05"/>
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

  <equality>
    <joint name="fingers" joint1="finger_right" joint2="finger_left" polycoef="0 1 0 0 0"/>
  </equality>

  <actuator>
    <position name="joint1" class="arm" joint="joint1" ctrlrange="-2.8973 2.8973" kp="660" forcerange="-87 87"/>
    <position name="joint2" class="arm" joint="joint2" ctrlrange="-1.7628 1.7628" kp="1590" forcerange="-87 87"/>
    <position name="joint3" class="arm" joint="joint3" ctrlrange="-2.8973 2.8973" kp="1020" forcerange="-87 87"/>
    <position name="joint4" class="arm" joint="joint4" ctrlrange="-3.0718 -0.0698" kp="990" forcerange="-87 87"/>
    <position name="joint5" class="arm" joint="joint5" ctrlrange="-2.8973 2.8973" kp="115" forcerange="-12 12"/>
    <position name="joint6" class="arm" joint="joint6" ctrlrange="-0.0175 3.7525" kp="125" forcerange="-12 12"/>
    <position name="joint7" class="arm" joint="joint7" ctrlrange="-2.8973 2.8973" kp="95" forcerange="-12 12"/>
    <position name="gripper" class="arm" joint="finger_left" ctrlrange="0 0.04" kp="1000" forcerange="-100 100"/>
  </actuator>
</mujocoinclude>
