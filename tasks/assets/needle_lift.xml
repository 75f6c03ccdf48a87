<!--
  Needle lift scene ([surgical2024handover], docs/papers.md; task module tasks/needle.py). Units: m, kg, rad, s.
  One PSM-like arm (needle_psm.xml, prefix psm1_), its RCM at (-0.11, 0, 0.15) m, the
  shaft tilted 38 deg from the vertical toward +x (the base's -z, the shaft at zero, points toward the table centre).
  Table: box 160 x 120 x 20 mm, its top at z = 0 (site `table_top`). Needle (body `needle`, free joint
  `needle_root` after the arms' joints): 6 capsules (radius 0.8 mm, 0.5 g each, 3 g in all) along a
  half circle of radius 12 mm in the body's xy plane (the body origin is the arc's centre, its z the
  plane's normal), from `needle_tail` (-12, 0, 0) mm through (0, 12, 0) to `needle_tip` (12, 0, 0) mm;
  grasp sites `needle_grasp` (at 135 deg, tail half, arm 1) and `needle_grasp_2` (45 deg, tip half,
  arm 2), each with x = the needle's z, y = the radial direction (the jaws' closing axis), z = the
  wire's tangent: the target frame of `psmK_ee`. At rest flat on the table (body at z = 0.8 mm).
  Solver: timestep 0.004 s (the task's sim_dt_s; 5 substeps per 0.02 s control step), Euler (implicit
  joint damping), pyramidal cone, Newton with 10 iterations (5 let the resting needle blow up in MJX's
  float32 within 0.3 s; 8 sufficed), 8 line-search iterations, sparse jacobian.
  Contacts: every geom has contype = conaffinity = 0; only these pairs collide: each jaw against each
  needle capsule (class grip: condim 4, friction 1, torsional 2 mm, solref 0.008 1 = 2 timesteps,
  solimp 0.99 0.999 0.2 mm: softer impedance let the gripped wire creep out of the jaws within 2-5 s)
  and each capsule against the table (class rest: condim 3, friction 0.5, solref 0.008 4 = 2
  timesteps overdamped, solimp 0.9 0.999 0.2 mm: the needle rests about 20 um deep. With the
  grip class's critically damped 0.99 impedance the resting needle fell into a limit cycle: the
  stiff contact pushed it out past its rest height in the discrete step, every contact turned
  inactive (distance > 0), it fell freely for a substep (39 mm/s) and sank 0.1-0.25 mm, every 6
  to 7 control steps; whether a dip crossed the rest test's 0.2 mm depended on float32 rounding,
  so on the instruction set (it failed on an AVX-512 CPU). Overdamped and softer at first touch,
  it settles without overshoot under --xla_cpu_max_isa AVX2, AVX and SSE4_2); and each capsule against
  the arm's shaft_collision and wrist_pitch_link (class bump: condim 1, frictionless, MuJoCo's default
  solref and solimp), so that the needle cannot pass through the instrument. 30 pairs; MJX contacts:
  2 per capsule-box pair, 1 per capsule-capsule pair, 48 in all. None touches with the arm at home
  over the resting needle.
-->
<mujoco model="needle_lift">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.004" integrator="Euler" jacobian="sparse" cone="pyramidal" solver="Newton" iterations="10" ls_iterations="8"/>
  <statistic center="0 0 0.03" extent="0.12"/>
  <visual><map znear="0.01"/></visual>

  <asset>
    <model name="psm" file="needle_psm.xml"/>
  </asset>

  <default>
    <default class="needle">
      <geom type="capsule" size="0.0008" mass="0.0005" contype="0" conaffinity="0" group="1" rgba="0.85 0.85 0.9 1"/>
      <site group="4" size="0.001" rgba="0.1 0.9 0.1 1"/>
    </default>
    <default class="grip">
      <pair condim="4" friction="1 1 0.002 0.0001 0.0001" solref="0.008 1" solimp="0.99 0.999 0.0002"/>
    </default>
    <default class="rest">
      <pair condim="3" friction="0.5 0.5 0.005 0.0001 0.0001" solref="0.008 4" solimp="0.9 0.999 0.0002"/>
    </default>
    <default class="bump">
      <pair condim="1"/>
    </default>
  </default>

  <worldbody>
    <light name="top" pos="0 0 0.6" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0.3 0.3 0.01" pos="0 0 -0.2" contype="0" conaffinity="0" rgba="0.25 0.27 0.3 1"/>
    <geom name="table" type="box" pos="0 0 -0.01" size="0.08 0.06 0.01" contype="0" conaffinity="0" rgba="0.55 0.45 0.35 1"/>
    <site name="table_top" pos="0 0 0" size="0.001" group="4"/>
    <body name="psm1_mount" pos="-0.11 0 0.15" quat="0.9455186 0 -0.3255682 0">
      <attach model="psm" body="rcm" prefix="psm1_"/>
    </body>
    <body name="needle" pos="0 -0.006 0.0008" childclass="needle">
      <freejoint name="needle_root"/>
      <geom name="needle_0" class="needle" fromto="-0.012000 0.000000 0 -0.010392 0.006000 0"/>
      <geom name="needle_1" class="needle" fromto="-0.010392 0.006000 0 -0.006000 0.010392 0"/>
      <geom name="needle_2" class="needle" fromto="-0.006000 0.010392 0 0.000000 0.012000 0"/>
      <geom name="needle_3" class="needle" fromto="0.000000 0.012000 0 0.006000 0.010392 0"/>
      <geom name="needle_4" class="needle" fromto="0.006000 0.010392 0 0.010392 0.006000 0"/>
      <geom name="needle_5" class="needle" fromto="0.010392 0.006000 0 0.012000 0.000000 0"/>
      <site name="needle_grasp" pos="-0.008485 0.008485 0" xyaxes="0 0 1 -0.707107 0.707107 0"/>
      <site name="needle_grasp_2" pos="0.008485 0.008485 0" xyaxes="0 0 1 0.707107 0.707107 0"/>
      <site name="needle_tail" pos="-0.012 0 0" rgba="0.9 0.9 0.1 1"/>
      <site name="needle_tip" pos="0.012 0 0" rgba="0.9 0.1 0.1 1"/>
    </body>
  </worldbody>

  <contact>
    <pair class="rest" geom1="needle_0" geom2="table"/>
    <pair class="rest" geom1="needle_1" geom2="table"/>
    <pair class="rest" geom1="needle_2" geom2="table"/>
    <pair class="rest" geom1="needle_3" geom2="table"/>
    <pair class="rest" geom1="needle_4" geom2="table"/>
    <pair class="rest" geom1="needle_5" geom2="table"/>
    <pair class="grip" geom1="psm1_jaw_left" geom2="needle_0"/>
    <pair class="grip" geom1="psm1_jaw_left" geom2="needle_1"/>
    <pair class="grip" geom1="psm1_jaw_left" geom2="needle_2"/>
    <pair class="grip" geom1="psm1_jaw_left" geom2="needle_3"/>
    <pair class="grip" geom1="psm1_jaw_left" geom2="needle_4"/>
    <pair class="grip" geom1="psm1_jaw_left" geom2="needle_5"/>
    <pair class="grip" geom1="psm1_jaw_right" geom2="needle_0"/>
    <pair class="grip" geom1="psm1_jaw_right" geom2="needle_1"/>
    <pair class="grip" geom1="psm1_jaw_right" geom2="needle_2"/>
    <pair class="grip" geom1="psm1_jaw_right" geom2="needle_3"/>
    <pair class="grip" geom1="psm1_jaw_right" geom2="needle_4"/>
    <pair class="grip" geom1="psm1_jaw_right" geom2="needle_5"/>
    <!-- the needle against the instruments' shafts and wrists -->
    <pair class="bump" geom1="psm1_shaft_collision" geom2="needle_0"/>
    <pair class="bump" geom1="psm1_shaft_collision" geom2="needle_1"/>
    <pair class="bump" geom1="psm1_shaft_collision" geom2="needle_2"/>
    <pair class="bump" geom1="psm1_shaft_collision" geom2="needle_3"/>
    <pair class="bump" geom1="psm1_shaft_collision" geom2="needle_4"/>
    <pair class="bump" geom1="psm1_shaft_collision" geom2="needle_5"/>
    <pair class="bump" geom1="psm1_wrist_pitch_link" geom2="needle_0"/>
    <pair class="bump" geom1="psm1_wrist_pitch_link" geom2="needle_1"/>
    <pair class="bump" geom1="psm1_wrist_pitch_link" geom2="needle_2"/>
    <pair class="bump" geom1="psm1_wrist_pitch_link" geom2="needle_3"/>
    <pair class="bump" geom1="psm1_wrist_pitch_link" geom2="needle_4"/>
    <pair class="bump" geom1="psm1_wrist_pitch_link" geom2="needle_5"/>
  </contact>
</mujoco>
