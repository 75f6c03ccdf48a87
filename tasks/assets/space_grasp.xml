<!--
  Space grasping (li2025pirl, docs/papers.md): the 7-DoF arm and gripper of
  space_manipulator.xml on a fixed base, in zero gravity, and a free-floating 0.8 kg
  tool to be grasped by its handle. Units: metres, kilograms, radians, seconds.

  Tool (body `tool`, free joint `tool_root`, qpos[9:16], qvel[9:15]): a hammer-like
  tool, a handle (capsule r 15 mm, 160 mm between its cap centres, 0.3 kg) along the
  tool's x axis and a head (box 40 x 80 x 50 mm, 0.5 kg) at its +x end. The geoms are
  placed so that the centre of mass is the body origin (0.3 x 62.5 mm = 0.5 x 37.5 mm):
  the free joint's linear velocity is the centre of mass velocity, constant while
  nothing touches the tool. Site `handle_site` at the middle of the handle
  (x = -62.5 mm) with the tool's axes: the target pose of the gripper's grasp_site
  (approach along its z, fingers closing along its y, the handle along its x).
  The body's pose in this file is the task's nominal pose (handle_site at
  (0.42, 0, 0.25), its z pointing down, the handle along world y, the head at +y); the
  task moves it at every reset.

  Solver settings:
    gravity 0 (li2025pirl Table 4). timestep 0.01 s: the 20 Hz control step
    (ctrl_dt_s 0.05 s, the paper's dt) is 5 substeps (the task's sim_dt_s).
    Euler with implicit joint damping (MuJoCo's default eulerdamp: the servos'
    critical damping is joint damping), cone pyramidal, Newton, iterations 5,
    ls_iterations 8, jacobian sparse (one LAPACK Cholesky per step: jaxlib 0.10.2 on
    CPU deadlocks with two in flight, see hand_block.xml), as the other scenes.
  Contacts: every geom has contype = conaffinity = 0; only the 20 <pair>s below
  collide: the two finger pads against the handle and the head (condim 3, friction 1,
  the grip), the palm and the links 1-7 against the handle and the head (condim 1,
  frictionless: bumps that can knock the tool away; links 1-4, the shoulder and the
  elbow, for a tool that drifts or is knocked towards them). MJX allocates contacts per
  pair (capsule-box 2, box-box 4, capsule-capsule 1): 4 + 8 + 1 + 2 + 7 x (1 + 2) = 36
  contacts, 72 constraint rows when all are active. None touches at the nominal pose.
-->
<mujoco model="space_grasp">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" gravity="0 0 0" integrator="Euler" jacobian="sparse" cone="pyramidal"
          solver="Newton" iterations="5" ls_iterations="8"/>
  <statistic center="0.3 0 0.4" extent="1.0"/>

  <include file="space_manipulator.xml"/>

  <default>
    <default class="grip">
      <pair condim="3" friction="1 1 0.005 0.0001 0.0001"/>
    </default>
    <default class="bump">
      <pair condim="1"/>
    </default>
  </default>

  <worldbody>
    <light name="top" pos="0 0 2" dir="0 0 -1" directional="true"/>
    <body name="tool" pos="0.42 0.0625 0.25" quat="0 0.7071068 0.7071068 0">
      <freejoint name="tool_root"/>
      <geom name="handle" type="capsule" fromto="-0.1425 0 0 0.0175 0 0" size="0.015" mass="0.3"
            contype="0" conaffinity="0" rgba="0.85 0.55 0.2 1"/>
      <geom name="head" type="box" pos="0.0375 0 0" size="0.02 0.04 0.025" mass="0.5"
            contype="0" conaffinity="0" rgba="0.5 0.5 0.55 1"/>
      <site name="handle_site" pos="-0.0625 0 0" size="0.006" rgba="0.2 0.9 0.2 1" group="4"/>
    </body>
  </worldbody>

  <contact>
    <pair class="grip" geom1="handle" geom2="pad_left"/>
    <pair class="grip" geom1="handle" geom2="pad_right"/>
    <pair class="grip" geom1="head" geom2="pad_left"/>
    <pair class="grip" geom1="head" geom2="pad_right"/>
    <pair class="bump" geom1="handle" geom2="palm"/>
    <pair class="bump" geom1="head" geom2="palm"/>
    <pair class="bump" geom1="handle" geom2="link7"/>
    <pair class="bump" geom1="head" geom2="link7"/>
    <pair class="bump" geom1="handle" geom2="link6"/>
    <pair class="bump" geom1="head" geom2="link6"/>
    <pair class="bump" geom1="handle" geom2="link5"/>
    <pair class="bump" geom1="head" geom2="link5"/>
    <pair class="bump" geom1="handle" geom2="link4"/>
    <pair class="bump" geom1="head" geom2="link4"/>
    <pair class="bump" geom1="handle" geom2="link3"/>
    <pair class="bump" geom1="head" geom2="link3"/>
    <pair class="bump" geom1="handle" geom2="link2"/>
    <pair class="bump" geom1="head" geom2="link2"/>
    <pair class="bump" geom1="handle" geom2="link1"/>
    <pair class="bump" geom1="head" geom2="link1"/>
  </contact>
</mujoco>
