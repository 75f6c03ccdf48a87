<!--
  Prosthetic-hand grasping (odeyemi2024prosthetic, docs/papers.md): the underactuated
  five-finger hand of prosthetic_hand.xml on its x-y-z-yaw wrist above a table, and
  five objects. Units: metres, kilograms, radians, seconds.

  One object is active per episode; the task parks the other four 1 m above the floor
  at x = 1.0 .. 2.2 m, y = 1.0 m (the bodies' positions below, the model's qpos0), out of
  reach and out of the wrist camera's view, and turns gravity off for them
  (body_gravcomp = 1, set per episode by the task; every object has gravcomp="1" here,
  so qpos0 is a resting state). A parked object touches nothing, so its contact pairs
  stay inactive and the contact limit below only ever serves the active object.

  Objects (free joints after the 14 hand joints: object i has qpos[14 + 7 i : 21 + 7 i]):
    box        50 mm cube, 0.10 kg;
    cylinder   r 30 mm, 100 mm tall (upright), 0.15 kg;
    sphere     r 32 mm, 0.10 kg;
    thin_box   a thin plate, 80 mm long, 16 mm thick, 80 mm tall, standing on its long
               edge, 0.06 kg (the thin object; it tips over at 11 deg. Lying flat, a
               16 mm object is out of this hand's reach: its fingers meet the table
               before their tips close on the object, as for a real power-grasp
               prosthesis; a 100 x 40 x 16 mm flat box failed in every scripted grasp);
    large_box  130 x 80 x 80 mm, 0.25 kg (the larger object: only its 80 mm sides fit
               the hand's 84 mm opening, so the wrist must turn to it).
  Each object has a site <name>_center at its geometric centre (= centre of mass).
  The cylinder carries massless proxies, in no pair but their own:
    `cylinder_depth` (ray only): MJX's ray has no cylinder function, so the depth camera
    sees a box of the cylinder's height and cross-section area (side r sqrt(pi)), group 2.
    `cylinder_foot_a`, `cylinder_foot_b`, `cylinder_side` (table contact only, group 3):
    MJX 3.17's plane_cylinder is wrong for a cylinder standing upright in float32: the
    axis-to-normal residual it normalises is rounding noise (its cut-off is 1e-12), and
    at some yaws (e.g. 0.52 or 1.57 rad) it reported 15 mm of penetration at the centre
    of the base, so a resting cylinder jumped 10 mm at the first step. The table
    therefore touches an octagonal foot (two 1 mm boxes, turned 45 deg, inscribed in the
    bottom disc; their bottoms are the base) and, for a cylinder on its side, a capsule
    of the cylinder's radius along its axis. Measured in MJX over 1 s: upright at 25 yaws
    it settles 0.5 mm; tilted 20 deg onto its rim it rights itself, 35 deg it falls
    over (a real cylinder of these proportions tips at 31 deg, the octagon at 29 deg);
    lying, it rests 1.2 mm into the table. The hand still grips the cylinder geom itself. Object geoms, the proxy and the
  table are in groups 0 and 2, which the task's depth camera sees; the hand (group 1)
  it does not.

  Solver settings (as hand_block.xml and kinesthetic_rotate.xml; chosen by measurement
  with MuJoCo C, a scripted top-down grasp and lift of every object and 10 runs per object
  of 6 s of random wrist/closure increments biased downwards, into the object and table):
    timestep 0.01 s: the 25 Hz control step is 4 substeps (the task's sim_dt_s, which
    overrides this value; 0.005 s and 8 substeps until issue 21, for throughput: the
    substeps were the largest cost after the parked objects, docs/performance.md). In
    MuJoCo C at 0.01 s the sphere had slipped out of a scripted grasp; in MJX (issue 21)
    the task's scripted grasp (expert_action) lifts and holds every object at 0.01 s as
    at 0.005 s, objects under the open hovering hand rest within 0.5 mm, and under 150
    steps of random actions pushing the hand down into the object and the table (60
    environments, 12 per object) no state turned non-finite, the hand's peak joint
    speed stayed 6-8 rad/s and the objects' 99th-percentile speed went from 0.20-0.46 to
    0.20-0.52 m/s; their peak spin rose from 5-23 to 8-56 rad/s (the 60 g plate squeezed
    against the table). The task's sim_dt_s = 0.005 still gives the finer model.
    Euler with implicit joint damping (the wrist slides' 90 N s/m would be unstable
    explicitly), cone pyramidal, Newton, iterations 5, ls_iterations 8, jacobian sparse
    (a single LAPACK Cholesky per step: jaxlib 0.10.2 on CPU deadlocks with two in
    flight, see hand_block.xml). Under the same random actions at 0.01 s, iterations 3
    flung the plate 3.8 m (3,100 rad/s), and neither it nor ls_iterations 4 made the
    step measurably faster on CPU; the elliptic cone was 20% slower.
    impratio 1 (MuJoCo's default): kinesthetic_rotate.xml's impratio 10 made a light
    object squeezed between the fingers and the table blow up (60 g plate: peak speeds of
    hundreds of m/s or rad/s, NaN in 4 of 10 runs); with 1 every run stays below 20 (MuJoCo
    C, 0.005 s) and the scripted grasps still hold every object.
  Contacts: every geom has contype = conaffinity = 0; only the 74 <pair>s below collide:
  each object against the 12 hand collision capsules (60), each object against the
  table (7: the cylinder through its three proxies), the five distal links and the two
  palm capsules against the table (7). MJX allocates contacts per pair (capsule-box 2,
  capsule-cylinder 2, capsule-sphere 1, plane-box 4, plane-sphere 1, plane-capsule 2):
  145 in all. Two MJX
  numerics cut that down (MuJoCo C ignores them):
    max_geom_pairs = 12 runs each non-plane collision function on its 12 nearest pairs
    only (the 36 capsule-box pairs -> 12: those of the active box, as parked objects are
    more than 1 m from the hand);
    max_contact_points = 32 keeps the 32 deepest contacts (128 constraint rows). MuJoCo C
    counted at most 9 contacts in the scripted grasps and 17 under the random actions.
  Removing either one left the scripted lifts' heights unchanged to 1 mm; together they
  make a batched step about 2x faster on CPU (32 environments: 89-99 ms against
  172-201 ms per control step on a shared 2-core machine). Lower limits change the
  physics: with max_contact_points 20 random actions flung the plate 9 cm up; 6 geom
  pairs (1.3x faster) would drop contacts of a five-digit grasp, which touches up to 12
  capsules. The parked objects' pairs and free joints cost most (issue 21, CPU: without
  the 48 pairs of the four parked objects a step is 1.6x faster, without their bodies,
  nv 44 -> 20, 2.9x), a structural change left for later (docs/performance.md).
  Friction: hand-object 1.0 (rubber-covered digits), object-table and hand-table 0.8;
  condim 3.
  The proximal links need no table pairs: a proximal link's lowest point is its PIP end
  (its knuckle end is 19 mm above the table at the lowest wrist), where the distal link's
  capsule, of the same radius, begins, so the distal-table pairs hold both (MuJoCo C, the
  closed digits pressed into the table and random motions: a proximal link was never
  deeper than its distal link; tests/test_contacts.py).
-->
<mujoco model="prosthetic_grasp">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" integrator="Euler" jacobian="sparse" cone="pyramidal"
          solver="Newton" iterations="5" ls_iterations="8" impratio="1"/>
  <statistic center="0 0 0.1" extent="0.6"/>
  <custom>
    <numeric name="max_geom_pairs" data="12"/>
    <numeric name="max_contact_points" data="32"/>
  </custom>

  <include file="prosthetic_hand.xml"/>

  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="object">
      <geom group="0" condim="3"/>
    </default>
    <default class="grip">
      <pair condim="3" friction="1 1 0.005 0.0001 0.0001"/>
    </default>
    <default class="table">
      <pair condim="3" friction="0.8 0.8 0.005 0.0001 0.0001"/>
    </default>
  </default>

  <!-- mujoco.mjx.ray indexes mat_rgba, so the model needs at least one material -->
  <asset>
    <material name="table" rgba="0.55 0.45 0.35 1"/>
  </asset>

  <worldbody>
    <light name="top" pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <!-- table top: a plane (MJX has no box-cylinder collision), drawn and seen by rays
         within 0.4 m of the centre; it collides everywhere -->
    <geom name="table" type="plane" size="0.4 0.4 0.01" material="table" group="0"/>

    <body name="box" pos="1.0 1.0 1.0" gravcomp="1">
      <freejoint name="box_root"/>
      <geom name="box" class="object" type="box" size="0.025 0.025 0.025" mass="0.10" rgba="0.85 0.45 0.15 1"/>
      <site name="box_center"/>
    </body>
    <body name="cylinder" pos="1.3 1.0 1.0" gravcomp="1">
      <freejoint name="cylinder_root"/>
      <geom name="cylinder" class="object" type="cylinder" size="0.03 0.05" mass="0.15" rgba="0.2 0.5 0.85 1"/>
      <geom name="cylinder_depth" type="box" size="0.02659 0.02659 0.05" mass="0" group="2" rgba="0.2 0.5 0.85 0.2"/>
      <!-- table-contact proxies (header): an octagonal foot inscribed in the bottom disc,
           two 1 mm boxes whose bottoms are the cylinder's bottom face, and a capsule of the
           cylinder's radius along its axis for when it lies on its side -->
      <geom name="cylinder_foot_a" type="box" pos="0 0 -0.049" size="0.02121 0.02121 0.001" mass="0" group="3" rgba="0.2 0.5 0.85 0.5"/>
      <geom name="cylinder_foot_b" type="box" pos="0 0 -0.049" euler="0 0 0.785398" size="0.02121 0.02121 0.001" mass="0" group="3" rgba="0.2 0.5 0.85 0.5"/>
      <geom name="cylinder_side" type="capsule" fromto="0 0 -0.02 0 0 0.02" size="0.03" mass="0" group="3" rgba="0.2 0.5 0.85 0.5"/>
      <site name="cylinder_center"/>
    </body>
    <body name="sphere" pos="1.6 1.0 1.0" gravcomp="1">
      <freejoint name="sphere_root"/>
      <geom name="sphere" class="object" type="sphere" size="0.032" mass="0.10" rgba="0.3 0.75 0.3 1"/>
      <site name="sphere_center"/>
    </body>
    <body name="thin_box" pos="1.9 1.0 1.0" gravcomp="1">
      <freejoint name="thin_box_root"/>
      <geom name="thin_box" class="object" type="box" size="0.04 0.008 0.04" mass="0.06" rgba="0.8 0.75 0.2 1"/>
      <site name="thin_box_center"/>
    </body>
    <body name="large_box" pos="2.2 1.0 1.0" gravcomp="1">
      <freejoint name="large_box_root"/>
      <geom name="large_box" class="object" type="box" size="0.065 0.04 0.04" mass="0.25" rgba="0.7 0.3 0.6 1"/>
      <site name="large_box_center"/>
    </body>
  </worldbody>

  <contact>
    <!-- box: 12 hand geoms -->
    <pair class="grip" geom1="box" geom2="th_proximal"/>
    <pair class="grip" geom1="box" geom2="th_distal"/>
    <pair class="grip" geom1="box" geom2="if_proximal"/>
    <pair class="grip" geom1="box" geom2="if_distal"/>
    <pair class="grip" geom1="box" geom2="mf_proximal"/>
    <pair class="grip" geom1="box" geom2="mf_distal"/>
    <pair class="grip" geom1="box" geom2="rf_proximal"/>
    <pair class="grip" geom1="box" geom2="rf_distal"/>
    <pair class="grip" geom1="box" geom2="lf_proximal"/>
    <pair class="grip" geom1="box" geom2="lf_distal"/>
    <pair class="grip" geom1="box" geom2="palm_front"/>
    <pair class="grip" geom1="box" geom2="palm_back"/>
    <!-- cylinder: 12 hand geoms -->
    <pair class="grip" geom1="cylinder" geom2="th_proximal"/>
    <pair class="grip" geom1="cylinder" geom2="th_distal"/>
    <pair class="grip" geom1="cylinder" geom2="if_proximal"/>
    <pair class="grip" geom1="cylinder" geom2="if_distal"/>
    <pair class="grip" geom1="cylinder" geom2="mf_proximal"/>
    <pair class="grip" geom1="cylinder" geom2="mf_distal"/>
    <pair class="grip" geom1="cylinder" geom2="rf_proximal"/>
    <pair class="grip" geom1="cylinder" geom2="rf_distal"/>
    <pair class="grip" geom1="cylinder" geom2="lf_proximal"/>
    <pair class="grip" geom1="cylinder" geom2="lf_distal"/>
    <pair class="grip" geom1="cylinder" geom2="palm_front"/>
    <pair class="grip" geom1="cylinder" geom2="palm_back"/>
    <!-- sphere: 12 hand geoms -->
    <pair class="grip" geom1="sphere" geom2="th_proximal"/>
    <pair class="grip" geom1="sphere" geom2="th_distal"/>
    <pair class="grip" geom1="sphere" geom2="if_proximal"/>
    <pair class="grip" geom1="sphere" geom2="if_distal"/>
    <pair class="grip" geom1="sphere" geom2="mf_proximal"/>
    <pair class="grip" geom1="sphere" geom2="mf_distal"/>
    <pair class="grip" geom1="sphere" geom2="rf_proximal"/>
    <pair class="grip" geom1="sphere" geom2="rf_distal"/>
    <pair class="grip" geom1="sphere" geom2="lf_proximal"/>
    <pair class="grip" geom1="sphere" geom2="lf_distal"/>
    <pair class="grip" geom1="sphere" geom2="palm_front"/>
    <pair class="grip" geom1="sphere" geom2="palm_back"/>
    <!-- thin_box: 12 hand geoms -->
    <pair class="grip" geom1="thin_box" geom2="th_proximal"/>
    <pair class="grip" geom1="thin_box" geom2="th_distal"/>
    <pair class="grip" geom1="thin_box" geom2="if_proximal"/>
    <pair class="grip" geom1="thin_box" geom2="if_distal"/>
    <pair class="grip" geom1="thin_box" geom2="mf_proximal"/>
    <pair class="grip" geom1="thin_box" geom2="mf_distal"/>
    <pair class="grip" geom1="thin_box" geom2="rf_proximal"/>
    <pair class="grip" geom1="thin_box" geom2="rf_distal"/>
    <pair class="grip" geom1="thin_box" geom2="lf_proximal"/>
    <pair class="grip" geom1="thin_box" geom2="lf_distal"/>
    <pair class="grip" geom1="thin_box" geom2="palm_front"/>
    <pair class="grip" geom1="thin_box" geom2="palm_back"/>
    <!-- large_box: 12 hand geoms -->
    <pair class="grip" geom1="large_box" geom2="th_proximal"/>
    <pair class="grip" geom1="large_box" geom2="th_distal"/>
    <pair class="grip" geom1="large_box" geom2="if_proximal"/>
    <pair class="grip" geom1="large_box" geom2="if_distal"/>
    <pair class="grip" geom1="large_box" geom2="mf_proximal"/>
    <pair class="grip" geom1="large_box" geom2="mf_distal"/>
    <pair class="grip" geom1="large_box" geom2="rf_proximal"/>
    <pair class="grip" geom1="large_box" geom2="rf_distal"/>
    <pair class="grip" geom1="large_box" geom2="lf_proximal"/>
    <pair class="grip" geom1="large_box" geom2="lf_distal"/>
    <pair class="grip" geom1="large_box" geom2="palm_front"/>
    <pair class="grip" geom1="large_box" geom2="palm_back"/>
    <!-- objects on the table -->
    <pair class="table" geom1="table" geom2="box"/>
    <pair class="table" geom1="table" geom2="cylinder_foot_a"/>
    <pair class="table" geom1="table" geom2="cylinder_foot_b"/>
    <pair class="table" geom1="table" geom2="cylinder_side"/>
    <pair class="table" geom1="table" geom2="sphere"/>
    <pair class="table" geom1="table" geom2="thin_box"/>
    <pair class="table" geom1="table" geom2="large_box"/>
    <!-- the hand against the table: fingertip links and palm -->
    <pair class="table" geom1="table" geom2="th_distal"/>
    <pair class="table" geom1="table" geom2="if_distal"/>
    <pair class="table" geom1="table" geom2="mf_distal"/>
    <pair class="table" geom1="table" geom2="rf_distal"/>
    <pair class="table" geom1="table" geom2="lf_distal"/>
    <pair class="table" geom1="table" geom2="palm_front"/>
    <pair class="table" geom1="table" geom2="palm_back"/>
  </contact>
</mujoco>
