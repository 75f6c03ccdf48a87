<!--
  Five-finger hand with a 50 mm cube (71 g): in-hand reorientation scene.
  Units: metres, kilograms, radians, seconds.

  Solver settings (chosen by measurement; numbers in the hand model report):
    timestep 0.01 s = control dt 0.04 s / 4 substeps. At 0.01 s a closed grasp behaved
    as with a 0.002 s reference (same rest pose, jitter and penetration), random
    25 Hz targets never produced NaN; 0.005 s gained nothing for twice the cost.
    cone pyramidal, Newton, iterations 5, ls_iterations 8: with so few iterations the
    elliptic cone did not converge (with impratio 10 it lost the object).
    Euler with implicit joint damping (MuJoCo's default eulerdamp; here the same as
    implicitfast, as the position actuators have no kv): explicit damping would sit
    at h * max eig(M^-1 D) = 1.25, close to the limit of 2.
    jacobian sparse: MJX then factors M without LAPACK, so each step makes a single
    LAPACK Cholesky call (Newton's). With jaxlib 0.10.2 on CPU, two batched Cholesky
    calls in flight at once (implicitfast or dense eulerdamp, >= ~23 envs) deadlock
    XLA's thread pool. On jax >= 0.11 GPUs a task may set opt.jacobian = dense.
  Contacts: only explicit <pair>s; every geom has contype = conaffinity = 0. Here the
  object against the 15 phalanges, the 5 palm capsules and the 4 knuckle capsules (24
  pairs, condim 3), in five_finger_hand.xml 15 finger-finger pairs (condim 1): 39 pairs,
  MJX contacts 24 x 2 + 15 = 63. None touches in the "cup" keyframe or at qpos0. There is no floor.
-->
<mujoco model="hand_block">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" integrator="Euler" jacobian="sparse" cone="pyramidal"
          solver="Newton" iterations="5" ls_iterations="8"/>
  <statistic center="0 0.03 0.13" extent="0.3"/>

  <include file="five_finger_hand.xml"/>

  <default>
    <geom contype="0" conaffinity="0"/>
    <!-- friction: sliding 1, torsional 0.005, rolling 1e-4 (condim 3 uses sliding only) -->
    <default class="object_contact">
      <pair condim="3" friction="1 1 0.005 0.0001 0.0001"/>
    </default>
  </default>

  <worldbody>
    <light name="top" pos="0 0 1" dir="0 0 -1" directional="true"/>
    <!-- 50 mm cube, 71 g. Free joint after the 24 hand joints (qpos[24:31]).
         Body pos = the "cup" keyframe rest pose raised 12 mm, so that it also clears the
         straight hand of qpos0; from there it drops into the cup (within 1 mm of the
         keyframe pose after 2 s with ctrl = cup). -->
    <body name="object" pos="-0.0062 0.02757 0.13375" quat="0.99354 -0.100048 0.051566 0.0145">
      <freejoint name="object_root"/>
      <geom name="object" type="box" size="0.025 0.025 0.025" mass="0.071" rgba="0.85 0.45 0.15 1"/>
      <site name="object_center" type="sphere" size="0.004" rgba="1 1 1 1" group="4"/>
    </body>
    <!-- goal orientation/position, drawn only: mocap, no joint, no contact -->
    <body name="target" mocap="true" pos="-0.12 0.03 0.15">
      <geom name="target" type="box" size="0.025 0.025 0.025" rgba="0.85 0.45 0.15 0.3" group="2"/>
    </body>
  </worldbody>

  <contact>
    <pair class="object_contact" geom1="object" geom2="ffdistal"/>
    <pair class="object_contact" geom1="object" geom2="mfdistal"/>
    <pair class="object_contact" geom1="object" geom2="rfdistal"/>
    <pair class="object_contact" geom1="object" geom2="lfdistal"/>
    <pair class="object_contact" geom1="object" geom2="thdistal"/>
    <pair class="object_contact" geom1="object" geom2="ffmiddle"/>
    <pair class="object_contact" geom1="object" geom2="mfmiddle"/>
    <pair class="object_contact" geom1="object" geom2="rfmiddle"/>
    <pair class="object_contact" geom1="object" geom2="lfmiddle"/>
    <pair class="object_contact" geom1="object" geom2="thmiddle"/>
    <pair class="object_contact" geom1="object" geom2="ffproximal"/>
    <pair class="object_contact" geom1="object" geom2="mfproximal"/>
    <pair class="object_contact" geom1="object" geom2="rfproximal"/>
    <pair class="object_contact" geom1="object" geom2="lfproximal"/>
    <pair class="object_contact" geom1="object" geom2="thproximal"/>
    <pair class="object_contact" geom1="object" geom2="palm_collision_radial"/>
    <pair class="object_contact" geom1="object" geom2="palm_collision_central"/>
    <pair class="object_contact" geom1="object" geom2="palm_collision_ulnar"/>
    <pair class="object_contact" geom1="object" geom2="palm_collision_lfmetacarpal"/>
    <pair class="object_contact" geom1="object" geom2="palm_collision_thumb_base"/>
    <pair class="object_contact" geom1="object" geom2="ffknuckle_collision"/>
    <pair class="object_contact" geom1="object" geom2="mfknuckle_collision"/>
    <pair class="object_contact" geom1="object" geom2="rfknuckle_collision"/>
    <pair class="object_contact" geom1="object" geom2="lfknuckle_collision"/>
  </contact>

  <!-- "cup": neutral grasp posture with the object at rest in the hand (settled 4 s);
       the task's initial state. qpos: 24 hand joints, then object pos (m) and quat.
       ctrl: the 20 position targets (rad). -->
  <keyframe>
    <key name="cup"
         qpos="-0.00048 -0.08488 0 0.48396 0.29556 0.33662 0 0.48396 0.29556 0.33662 0 0.48396 0.29556 0.33662 0.1065 0.00126 0.48376 0.29582 0.33691 0.6114 1.09079 -0.00314 0.19592 -0.40084 -0.0062 0.02757 0.12175  0.99354 -0.100048 0.051566 0.0145"
         ctrl="0 0 0 0.5 0.3 0 0.5 0.3 0 0.5 0.3 0.15 0 0.5 0.3 0.6 1.1 0 0.2 -0.4"/>
  </keyframe>
</mujoco>
