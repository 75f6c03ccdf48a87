<!--
  Kinesthetic in-hand rotation (ahn2025kinesthetic): the 16-joint four-finger hand of
  four_finger_hand.xml, fixed palm-down above a table, holding an upright cylinder
  (r 25 mm, half-height 40 mm, 0.100 kg by default) under the palm; three-axis F/T
  sensors at the finger bases. Units: metres, kilograms, radians, seconds.

  Solver settings:
    timestep 1/120 s: the task's 30 Hz control step is 4 substeps.
    Euler with implicit joint damping (MuJoCo's default eulerdamp), cone pyramidal,
    Newton, iterations 5, ls_iterations 8, as in hand_block.xml.
    jacobian sparse: MJX then factors M without LAPACK, so each step makes a single
    LAPACK Cholesky call (Newton's). With jaxlib 0.10.2 on CPU, two batched Cholesky
    calls in flight at once (implicitfast, or Euler with the dense jacobian, at >= ~23
    envs) deadlock XLA's thread pool. On jax >= 0.11 GPUs a task may set
    opt.jacobian = dense.
    impratio 10 (MJX applies it to pyramidal cones too: it divides the regulariser of
    every pyramid edge). MuJoCo's soft friction lets a pinched object creep down at a
    speed proportional to its weight, whatever the squeeze: with impratio 1 the
    "grasp" cylinder slid 6 mm in its first second and sat on the table after 3 s;
    with 10 it creeps 0.3 mm/s (0.05 kg) to 1.4 mm/s (0.15 kg). Stiffer settings
    (impratio 20, or solimp 0.99 on the pairs) creep less but blew up under random
    full-range 30 Hz targets (1 run in 10); impratio 10 never did (MuJoCo C: 20 runs
    of 4 s from "grasp", random full-range targets or the grasp targets + 0.1 rad
    noise, random mass and CoM, max |qvel| 94 rad/s; MJX: 8 s of random full-range
    targets, finite, max |qvel| 30 rad/s).
  Contacts: every geom has contype = conaffinity = 0; only the explicit <pair>s below
  collide. MJX allocates a fixed number of contacts per pair (capsule-cylinder 2,
  sphere-cylinder 1, plane-cylinder 3, plane-sphere 1): 4 x (middle 2 + distal 2 +
  pad 1) + palm pad 1 + cylinder-table 3 + 4 pads-table = 28 contacts.
  (MJX has no box-cylinder function, hence the plane table and the sphere palm pad.)

  Object: body `cylinder`, free joint `cylinder_root` (qpos[16:23], after the 16 hand
  joints). Its <inertial> is explicit: centre of mass at the geometric centre, uniform
  solid cylinder of 0.1 kg, Ixx = Iyy = m (3 r^2 + h^2) / 12 = 6.896e-5 and
  Izz = m r^2 / 2 = 3.125e-5 kg m^2, because the task changes body_mass, body_ipos and
  body_inertia per episode (the geom's own mass is not used). The inertial frame is
  turned 180 deg about z (quat="0 0 0 1"): that leaves any diagonal inertia unchanged
  (body_inertia stays the moments about the body's x, y, z axes), but stops the compiler
  from marking the body "sameframe"/"simple". MuJoCo C skips body_ipos of a sameframe
  body (a run-time CoM offset would be ignored); MJX never looks at these flags.
  The site `cylinder_center` stays at the geometric centre whatever the centre of mass.
  Friction: object pairs 1.0 (sliding), table pairs 0.8; condim 3.

  Sensors (sensordata in the order below, 59 numbers):
    <f>_force, <f>_torque (f = if, mf, rf, th; 3 each): force / torque between the body
      of site <f>_ft and its parent (knuckle link; for the thumb the base link), in the
      site frame (z along the link towards the tip, y along the flexion axis, x towards
      the palmar side); the torque is about the site, which lies on the rot (thumb: axl)
      axis. The task reads (Fz, Tx, Ty) as the three-axis F/T. In static free air they
      read the weight of the links beyond the sensor (55 g per finger, 63 g thumb:
      |F| = 0.54 / 0.62 N); in "grasp" |F| is 1.7-2.9 N.
    <f>_tip_pos (3), <f>_tip_quat (4): world pose of the fingertip pad centres.
    cylinder_pos (3), cylinder_quat (4): world pose of cylinder_center.

  Keyframes: qpos = 16 hand joints, then cylinder position (m) and quaternion; ctrl =
  the 16 position targets (rad).
    grasp: the cylinder upright (tilt 0.023 rad), its bottom 10.0 mm above the table,
      centred under palm_center (within 0.1 mm), its top 12 mm below the palm; held by
      the four fingertip pads at 61 mm height (if/rf at +-75 deg around the axis from
      +x, mf at 0, thumb at 180 deg) with normal forces 2.4 / 1.6 / 2.4 / 2.7 N.
      qpos is the settled state (0.5 s closing with the cylinder pinned and gravity off,
      then 1 s under gravity); ctrl = targets that press each pad 2 N (mf 1.5 N, thumb
      2.5 N, so that the x forces balance) into the object with 0.25 N of lift each and
      the links' weight compensated: 0.01-0.07 rad beyond qpos, pads 2-5 mm inside the
      surface. From it, with ctrl held, 0.05 / 0.10 / 0.15 kg move 0.6 / 1.6 / 2.7 mm in
      2 s (creep), tilt < 0.04 rad, and never touch the table (MJX, float32: 1.1 / 2.1 /
      3.2 mm, tilt < 0.05 rad).
    rest: the cylinder standing on the table under the palm (z = 0.04), the fingers
      opened around it (pads 16-48 mm from it, every hand geom >= 10 mm above the table);
      qpos settled for 2 s with ctrl = the open targets (sag <= 0.015 rad).
-->
<mujoco model="kinesthetic_rotate">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.008333333333333333" integrator="Euler" jacobian="sparse" cone="pyramidal"
          solver="Newton" iterations="5" ls_iterations="8" impratio="10"/>
  <statistic center="0 0 0.06" extent="0.3"/>

  <include file="four_finger_hand.xml"/>

  <default>
    <geom contype="0" conaffinity="0"/>
    <!-- object: sliding friction 1, torsional 0.005, rolling 1e-4 (condim 3 uses sliding only) -->
    <default class="object_contact">
      <pair condim="3" friction="1 1 0.005 0.0001 0.0001"/>
    </default>
    <default class="table_contact">
      <pair condim="3" friction="0.8 0.8 0.005 0.0001 0.0001"/>
    </default>
  </default>

  <worldbody>
    <light name="top" pos="0 0 1" dir="0 0 -1" directional="true"/>
    <geom name="table" type="plane" size="0.3 0.3 0.01" rgba="0.55 0.45 0.35 1"/>
    <!-- body pos = the "rest" pose (standing on the table under the palm), so that qpos0
         is a resting state too -->
    <body name="cylinder" pos="0 0 0.04">
      <freejoint name="cylinder_root"/>
      <!-- quat: see the header (keeps run-time body_ipos changes effective in MuJoCo C) -->
      <inertial pos="0 0 0" quat="0 0 0 1" mass="0.1" diaginertia="6.896e-5 6.896e-5 3.125e-5"/>
      <geom name="cylinder" type="cylinder" size="0.025 0.04" rgba="0.85 0.45 0.15 1"/>
      <site name="cylinder_center" type="sphere" size="0.004" rgba="1 1 1 1" group="4"/>
    </body>
  </worldbody>

  <contact>
    <pair class="object_contact" geom1="cylinder" geom2="if_pad"/>
    <pair class="object_contact" geom1="cylinder" geom2="mf_pad"/>
    <pair class="object_contact" geom1="cylinder" geom2="rf_pad"/>
    <pair class="object_contact" geom1="cylinder" geom2="th_pad"/>
    <pair class="object_contact" geom1="cylinder" geom2="if_distal"/>
    <pair class="object_contact" geom1="cylinder" geom2="mf_distal"/>
    <pair class="object_contact" geom1="cylinder" geom2="rf_distal"/>
    <pair class="object_contact" geom1="cylinder" geom2="th_distal"/>
    <pair class="object_contact" geom1="cylinder" geom2="if_middle"/>
    <pair class="object_contact" geom1="cylinder" geom2="mf_middle"/>
    <pair class="object_contact" geom1="cylinder" geom2="rf_middle"/>
    <pair class="object_contact" geom1="cylinder" geom2="th_middle"/>
    <pair class="object_contact" geom1="cylinder" geom2="palm_pad"/>
    <pair class="table_contact" geom1="table" geom2="cylinder"/>
    <pair class="table_contact" geom1="table" geom2="if_pad"/>
    <pair class="table_contact" geom1="table" geom2="mf_pad"/>
    <pair class="table_contact" geom1="table" geom2="rf_pad"/>
    <pair class="table_contact" geom1="table" geom2="th_pad"/>
  </contact>

  <sensor>
    <force name="if_force" site="if_ft"/>
    <torque name="if_torque" site="if_ft"/>
    <force name="mf_force" site="mf_ft"/>
    <torque name="mf_torque" site="mf_ft"/>
    <force name="rf_force" site="rf_ft"/>
    <torque name="rf_torque" site="rf_ft"/>
    <force name="th_force" site="th_ft"/>
    <torque name="th_torque" site="th_ft"/>
    <framepos name="if_tip_pos" objtype="site" objname="if_tip"/>
    <framequat name="if_tip_quat" objtype="site" objname="if_tip"/>
    <framepos name="mf_tip_pos" objtype="site" objname="mf_tip"/>
    <framequat name="mf_tip_quat" objtype="site" objname="mf_tip"/>
    <framepos name="rf_tip_pos" objtype="site" objname="rf_tip"/>
    <framequat name="rf_tip_quat" objtype="site" objname="rf_tip"/>
    <framepos name="th_tip_pos" objtype="site" objname="th_tip"/>
    <framequat name="th_tip_quat" objtype="site" objname="th_tip"/>
    <framepos name="cylinder_pos" objtype="site" objname="cylinder_center"/>
    <framequat name="cylinder_quat" objtype="site" objname="cylinder_center"/>
  </sensor>

  <keyframe>
    <key name="grasp"
         qpos="1.2976 0.84171 1.6692 1.0588  0.98029 0 1.536 1.5719  1.2976 -0.84171 1.6692 1.0588  0.05021 0 1.6442 1.512  0.00009 0 0.05005  0.99993 0 -0.01159 0"
         ctrl="1.3151 0.8528 1.7166 1.0683  1.0111 0 1.5368 1.5496  1.3151 -0.8528 1.7166 1.0683  0.1048 0 1.7155 1.5196"/>
    <key name="rest"
         qpos="0.97433 0.83356 1.3868 0.5478  0.67283 0 1.2229 1.0934  0.97433 -0.83356 1.3868 0.5478  -0.20406 0 1.3127 1.0581  0 0 0.03999  1 0 0 0"
         ctrl="0.968 0.837 1.39 0.549  0.659 0 1.226 1.095  0.968 -0.837 1.39 0.549  -0.219 0 1.311 1.06"/>
  </keyframe>
</mujoco>
