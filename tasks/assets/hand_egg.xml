<!--
  Five-finger hand with an egg (ellipsoid, semi-axes 30 x 30 x 40 mm, 151 g):
  in-hand reorientation scene. The egg's long axis is its body z axis.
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
  MJX contacts 24 + 15 = 39. None touches in the "cup" keyframe or at qpos0. There is no floor.
-->
<mujoco model="hand_egg">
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
    <!-- egg: ellipsoid 30 x 30 x 40 mm semi-axes, 151 g; starts lying along +y. Free joint after the 24 hand joints (qpos[24:31]).
         Body pos = the "cup" keyframe rest pose raised 12 mm, so that it also clears the
         straight hand of qpos0; from there it drops into the cup (within 1 mm of the
         keyframe pose after 2 s with ctrl = cup). -->
    <body name="object" pos="-0.00059 0.05067 0.13078" quat="0.594892 -0.752751 0.281779 0.008373">
      <freejoint name="object_root"/>
      <geom name="object" type="ellipsoid" size="0.03 0.03 0.04" mass="0.151" rgba="0.9 0.8 0.6 1"/>
      <site name="object_center" type="sphere" size="0.004" rgba="1 1 1 1" group="4"/>
    </body>
    <!-- goal orientation/position, drawn only: mocap, no joint, no contact -->
    <body name="target" mocap="true" pos="-0.12 0.03 0.15">
      <geom name="target" type="ellipsoid" size="0.03 0.03 0.04" rgba="0.9 0.8 0.6 0.3" group="2"/>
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
         qpos="-0.00055 -0.10232 0 0.48385 0.2955 0.33654 -0.00114 0.47943 0.29548 0.33652 -0.00211 0.47627 0.29547 0.33651 0.11841 0.00138 0.48439 0.29578 0.33687 0.61056 1.09053 -0.00316 0.1961 -0.40084 -0.00059 0.05067 0.11878  0.594892 -0.752751 0.281779 0.008373"
         ctrl="0 0 0 0.5 0.3 0 0.5 0.3 0 0.5 0.3 0.15 0 0.5 0.3 0.6 1.1 0 0.2 -0.4"/>
  </keyframe>
</mujoco>
