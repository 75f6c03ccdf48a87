<!--
  Five-finger anthropomorphic right hand (Shadow-Dexterous-Hand-like), written for
  MJX (impl="jax") from primitive geoms. Facts (joint ranges, link lengths, masses,
  gains, force limits) from docs/ROBOTS.md, section "Five-finger hand".

  Include this file inside <mujoco> BEFORE the scene's own <worldbody>, so the 24 hand
  joints come first in qpos. The scene must set <compiler angle="radian"/>.

  Units: metres, kilograms, radians, newton-metres.

  Frames. The fixed `forearm` body turns the hand frame so that in the world the palm
  faces up (+z is the normal of the inner palm surface) and the fingers point along +y;
  the thumb is on +x (right hand). Inside the hand (forearm and below) the frame is the
  usual hand frame: x towards the thumb, z along the fingers, -y out of the inner palm.
  Sign conventions, as on the Shadow hand:
    J2, J1, J0 and WRJ0 > 0 flex towards the palm;
    J3 > 0 moves FF and MF towards the little finger, RF and LF towards the thumb;
    WRJ1 > 0 is radial deviation (towards the thumb);
    LFJ4 > 0 cups the little-finger metacarpal towards the palm;
    THJ3 > 0 lifts the thumb out of the palm plane, THJ4 > 0 swings that lift towards
    the fingers (opposition), THJ0 < 0 curls the thumb tip.

  Collisions: every geom has contype=conaffinity=0. Contacts come only from <pair>
  elements: the scene's (object against the 15 phalanges, the 5 palm capsules named
  palm_collision_* and the 4 knuckle capsules <f>knuckle_collision) and this file's 15
  finger-finger pairs (below, frictionless). The palm is made of capsules because MJX has
  no box-ellipsoid collision function. palm_collision_thumb_base runs along the palm's
  radial edge past the thumb base (the thumb's own base, a 13 mm sphere about thbase's
  origin on the Shadow hand, is thproximal's end cap here). The knuckle capsules (r 9 mm,
  30 mm long across the MCP joints, turning with J3) close the gaps that the phalanges'
  end caps leave between the finger bases: a cube edge pressed between two knuckles of a
  fist stops on them instead of sinking between the fingers.

  Coupling: in each finger the distal joint J0 follows the middle joint J1 through a
  joint equality J0 = 1.14 J1 - 0.03611 J1^4 (ROBOTS.md's tendon gives J0 = 1.14 J1; the
  quartic term, 0.036 rad at J1 = 1, makes J0 reach exactly its upper limit 1.571 when
  J1 is at 1.571, so the coupling never fights J0's joint limit).
-->
<mujocoinclude>
  <default>
    <default class="hand">
      <geom contype="0" conaffinity="0" condim="3" rgba="0.75 0.75 0.78 1"/>
      <joint type="hinge" limited="true" damping="0.1" armature="0.001"/>
      <position ctrllimited="true" forcelimited="true" kp="1"/>
      <site type="sphere" size="0.004" rgba="1 0.3 0.3 1" group="4"/>
      <default class="wrist">
        <joint damping="0.5"/>
        <position kp="5"/>
      </default>
      <!-- visual-only shapes: carry the body masses, never in a contact pair -->
      <default class="hand_visual">
        <geom group="1" rgba="0.25 0.25 0.28 1"/>
      </default>
      <!-- palm collision capsules: massless, hidden (group 3) -->
      <default class="palm_collision">
        <geom type="capsule" size="0.02" mass="0" group="3" rgba="0.2 0.6 0.9 0.5"/>
      </default>
      <!-- knuckle collision capsules across the MCP joints (the Shadow hand's 9 mm knuckle
           housings): massless, hidden -->
      <default class="knuckle_collision">
        <geom type="capsule" size="0.009" fromto="-0.006 0 0 0.006 0 0" mass="0" group="3" rgba="0.2 0.6 0.9 0.5"/>
      </default>
      <!-- phalanges: one capsule each, both visual and collision -->
      <default class="phalanx">
        <geom type="capsule" group="0"/>
      </default>
    </default>
    <!-- finger against finger: frictionless (condim 1, one constraint row per contact);
         they only keep the phalanges from passing through each other -->
    <default class="finger_finger">
      <pair condim="1"/>
    </default>
  </default>

  <worldbody>
    <!-- Fixed mount: hand frame -> world, turned -90 deg about x (fingers to +y, palm up),
         then tilted by a further 0.1 rad so the fingertips sit lower than the wrist
         and a resting object leans into the finger cup (as in Gymnasium-Robotics). -->
    <body name="forearm" childclass="hand" pos="0 -0.074 0.1" euler="-1.6708 0 0">
      <geom name="forearm_visual" class="hand_visual" type="capsule" fromto="0 0 -0.2 0 0 -0.03"
            size="0.03" mass="1.0"/>
      <body name="wrist" pos="0 0 0">
        <joint name="WRJ1" class="wrist" axis="0 1 0" range="-0.489 0.14"/>
        <geom name="wrist_visual" class="hand_visual" type="capsule" fromto="-0.015 0 0.0 0.015 0 0.0"
              size="0.016" mass="0.1"/>
        <body name="palm" pos="0 0 0.034">
          <joint name="WRJ0" class="wrist" axis="1 0 0" range="-0.698 0.489"/>
          <!-- palm box, 64 x 22.2 x 98 mm (+ 22 x 22.2 x 50 mm little-finger side), 0.3 kg -->
          <geom name="palm_visual" class="hand_visual" type="box" pos="0.011 0 0.038"
                size="0.032 0.0111 0.049" mass="0.27"/>
          <geom name="palm_visual_ulnar" class="hand_visual" type="box" pos="-0.032 0 0.014"
                size="0.011 0.0111 0.025" mass="0.03"/>
          <!-- palm collision: r 20 mm capsules along the fingers whose tops lie in the
               inner palm surface (y = -0.0111) -->
          <geom name="palm_collision_radial" class="palm_collision" fromto="0.023 0.0089 0 0.023 0.0089 0.075"/>
          <geom name="palm_collision_central" class="palm_collision" fromto="0 0.0089 0 0 0.0089 0.075"/>
          <geom name="palm_collision_ulnar" class="palm_collision" fromto="-0.023 0.0089 0 -0.023 0.0089 0.035"/>
          <!-- the thumb base: r 11 mm along the palm's radial edge, from the heel past the thumb
               base to the index knuckle, its top in the inner palm surface (the 20 mm capsules
               leave the edge 3-8 mm under the palm box there) -->
          <geom name="palm_collision_thumb_base" class="palm_collision" size="0.011" fromto="0.033 -0.0001 -0.004 0.033 -0.0001 0.08"/>
          <site name="palm_center" pos="0 -0.0111 0.04"/>

          <!-- first finger (index): knuckle at (33, 0, 95) mm -->
          <body name="ffknuckle" pos="0.033 0 0.095">
            <inertial pos="0 0 0" mass="0.008" diaginertia="1e-6 1e-6 1e-6"/>
            <joint name="FFJ3" axis="0 -1 0" range="-0.349 0.349"/>
            <geom name="ffknuckle_collision" class="knuckle_collision"/>
            <body name="ffproximal">
              <joint name="FFJ2" axis="1 0 0" range="0 1.571"/>
              <geom name="ffproximal" class="phalanx" fromto="0 0 0 0 0 0.045" size="0.01" mass="0.014"/>
              <body name="ffmiddle" pos="0 0 0.045">
                <joint name="FFJ1" axis="1 0 0" range="0 1.571"/>
                <geom name="ffmiddle" class="phalanx" fromto="0 0 0 0 0 0.025" size="0.00805" mass="0.012"/>
                <body name="ffdistal" pos="0 0 0.025">
                  <joint name="FFJ0" axis="1 0 0" range="0 1.571"/>
                  <geom name="ffdistal" class="phalanx" fromto="0 0 0 0 0 0.01895" size="0.00705" mass="0.01"/>
                  <site name="ffdistal_tip" pos="0 0 0.026"/>
                </body>
              </body>
            </body>
          </body>

          <!-- middle finger: knuckle at (11, 0, 99) mm -->
          <body name="mfknuckle" pos="0.011 0 0.099">
            <inertial pos="0 0 0" mass="0.008" diaginertia="1e-6 1e-6 1e-6"/>
            <joint name="MFJ3" axis="0 -1 0" range="-0.349 0.349"/>
            <geom name="mfknuckle_collision" class="knuckle_collision"/>
            <body name="mfproximal">
              <joint name="MFJ2" axis="1 0 0" range="0 1.571"/>
              <geom name="mfproximal" class="phalanx" fromto="0 0 0 0 0 0.045" size="0.01" mass="0.014"/>
              <body name="mfmiddle" pos="0 0 0.045">
                <joint name="MFJ1" axis="1 0 0" range="0 1.571"/>
                <geom name="mfmiddle" class="phalanx" fromto="0 0 0 0 0 0.025" size="0.00805" mass="0.012"/>
                <body name="mfdistal" pos="0 0 0.025">
                  <joint name="MFJ0" axis="1 0 0" range="0 1.571"/>
                  <geom name="mfdistal" class="phalanx" fromto="0 0 0 0 0 0.01895" size="0.00705" mass="0.01"/>
                  <site name="mfdistal_tip" pos="0 0 0.026"/>
                </body>
              </body>
            </body>
          </body>

          <!-- ring finger: knuckle at (-11, 0, 95) mm -->
          <body name="rfknuckle" pos="-0.011 0 0.095">
            <inertial pos="0 0 0" mass="0.008" diaginertia="1e-6 1e-6 1e-6"/>
            <joint name="RFJ3" axis="0 1 0" range="-0.349 0.349"/>
            <geom name="rfknuckle_collision" class="knuckle_collision"/>
            <body name="rfproximal">
              <joint name="RFJ2" axis="1 0 0" range="0 1.571"/>
              <geom name="rfproximal" class="phalanx" fromto="0 0 0 0 0 0.045" size="0.01" mass="0.014"/>
              <body name="rfmiddle" pos="0 0 0.045">
                <joint name="RFJ1" axis="1 0 0" range="0 1.571"/>
                <geom name="rfmiddle" class="phalanx" fromto="0 0 0 0 0 0.025" size="0.00805" mass="0.012"/>
                <body name="rfdistal" pos="0 0 0.025">
                  <joint name="RFJ0" axis="1 0 0" range="0 1.571"/>
                  <geom name="rfdistal" class="phalanx" fromto="0 0 0 0 0 0.01895" size="0.00705" mass="0.01"/>
                  <site name="rfdistal_tip" pos="0 0 0.026"/>
                </body>
              </body>
            </body>
          </body>

          <!-- little finger: metacarpal at (-17, 0, 44) mm, knuckle 17 mm / 44 mm further -->
          <body name="lfmetacarpal" pos="-0.017 0 0.044">
            <joint name="LFJ4" axis="0.573576 0 0.819152" range="0 0.785"/>
            <geom name="lfmetacarpal_visual" class="hand_visual" type="box" pos="-0.015 0 0.019"
                  size="0.011 0.0111 0.025" mass="0.03"/>
            <geom name="palm_collision_lfmetacarpal" class="palm_collision"
                  fromto="-0.006 0.0089 0.006 -0.006 0.0089 0.031"/>
            <body name="lfknuckle" pos="-0.017 0 0.044">
              <inertial pos="0 0 0" mass="0.008" diaginertia="1e-6 1e-6 1e-6"/>
              <joint name="LFJ3" axis="0 1 0" range="-0.349 0.349"/>
              <geom name="lfknuckle_collision" class="knuckle_collision"/>
              <body name="lfproximal">
                <joint name="LFJ2" axis="1 0 0" range="0 1.571"/>
                <geom name="lfproximal" class="phalanx" fromto="0 0 0 0 0 0.045" size="0.01" mass="0.014"/>
                <body name="lfmiddle" pos="0 0 0.045">
                  <joint name="LFJ1" axis="1 0 0" range="0 1.571"/>
                  <geom name="lfmiddle" class="phalanx" fromto="0 0 0 0 0 0.025" size="0.00805" mass="0.012"/>
                  <body name="lfdistal" pos="0 0 0.025">
                    <joint name="LFJ0" axis="1 0 0" range="0 1.571"/>
                    <geom name="lfdistal" class="phalanx" fromto="0 0 0 0 0 0.01895" size="0.00705" mass="0.01"/>
                    <site name="lfdistal_tip" pos="0 0 0.026"/>
                  </body>
                </body>
              </body>
            </body>
          </body>

          <!-- thumb: base at (34, -9, 29) mm turned 0.785 rad about y; segments 38 / 32 mm,
               tip 27.5 mm past the last joint; capsule radii 13 / 11 / 9.18 mm.
               In the thumb frames z runs along the thumb. -->
          <body name="thbase" pos="0.034 -0.009 0.029" axisangle="0 1 0 0.785">
            <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
            <joint name="THJ4" axis="0 0 -1" range="-1.047 1.047"/>
            <body name="thproximal">
              <joint name="THJ3" axis="1 0 0" range="0 1.222"/>
              <geom name="thproximal" class="phalanx" fromto="0 0 0 0 0 0.038" size="0.013" mass="0.016"/>
              <body name="thhub" pos="0 0 0.038">
                <inertial pos="0 0 0" mass="0.002" diaginertia="1e-7 1e-7 1e-7"/>
                <joint name="THJ2" axis="1 0 0" range="-0.209 0.209"/>
                <body name="thmiddle">
                  <joint name="THJ1" axis="0 1 0" range="-0.524 0.524"/>
                  <geom name="thmiddle" class="phalanx" fromto="0 0 0 0 0 0.032" size="0.011" mass="0.014"/>
                  <body name="thdistal" pos="0 0 0.032">
                    <joint name="THJ0" axis="0 1 0" range="-1.571 0"/>
                    <geom name="thdistal" class="phalanx" fromto="0 0 0 0 0 0.01832" size="0.00918" mass="0.012"/>
                    <site name="thdistal_tip" pos="0 0 0.0275"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- finger against finger (class finger_finger), the segment pairs that random held joint
       targets drove deepest into each other (MuJoCo C, 200 s): next to the proximal-proximal
       pair, which stops converging knuckles, the crossed middle-distal pairs of curled fingers;
       the little finger, which LFJ4 cups under the ring finger, also against the ring
       finger's proximal pair; the thumb against the index finger -->
  <contact>
    <pair name="ffproximal_mfproximal" class="finger_finger" geom1="ffproximal" geom2="mfproximal"/>
    <pair name="ffmiddle_mfdistal" class="finger_finger" geom1="ffmiddle" geom2="mfdistal"/>
    <pair name="ffdistal_mfmiddle" class="finger_finger" geom1="ffdistal" geom2="mfmiddle"/>
    <pair name="mfproximal_rfproximal" class="finger_finger" geom1="mfproximal" geom2="rfproximal"/>
    <pair name="mfmiddle_rfdistal" class="finger_finger" geom1="mfmiddle" geom2="rfdistal"/>
    <pair name="mfdistal_rfmiddle" class="finger_finger" geom1="mfdistal" geom2="rfmiddle"/>
    <pair name="rfproximal_lfproximal" class="finger_finger" geom1="rfproximal" geom2="lfproximal"/>
    <pair name="rfmiddle_lfdistal" class="finger_finger" geom1="rfmiddle" geom2="lfdistal"/>
    <pair name="rfdistal_lfmiddle" class="finger_finger" geom1="rfdistal" geom2="lfmiddle"/>
    <pair name="rfmiddle_lfproximal" class="finger_finger" geom1="rfmiddle" geom2="lfproximal"/>
    <pair name="rfdistal_lfproximal" class="finger_finger" geom1="rfdistal" geom2="lfproximal"/>
    <pair name="thdistal_ffproximal" class="finger_finger" geom1="thdistal" geom2="ffproximal"/>
    <pair name="thdistal_ffmiddle" class="finger_finger" geom1="thdistal" geom2="ffmiddle"/>
    <pair name="thdistal_ffdistal" class="finger_finger" geom1="thdistal" geom2="ffdistal"/>
    <pair name="thmiddle_ffdistal" class="finger_finger" geom1="thmiddle" geom2="ffdistal"/>
  </contact>

  <!-- distal joints follow the middle joints: J0 = 1.14 J1 - 0.03611 J1^4 (rad) -->
  <equality>
    <joint name="FF_distal_coupling" joint1="FFJ0" joint2="FFJ1" polycoef="0 1.14 0 0 -0.03611"/>
    <joint name="MF_distal_coupling" joint1="MFJ0" joint2="MFJ1" polycoef="0 1.14 0 0 -0.03611"/>
    <joint name="RF_distal_coupling" joint1="RFJ0" joint2="RFJ1" polycoef="0 1.14 0 0 -0.03611"/>
    <joint name="LF_distal_coupling" joint1="LFJ0" joint2="LFJ1" polycoef="0 1.14 0 0 -0.03611"/>
  </equality>

  <!-- 20 position actuators; ctrlrange = joint range (rad), forcerange in N m -->
  <actuator>
    <position name="A_WRJ1" class="wrist" joint="WRJ1" ctrlrange="-0.489 0.14" forcerange="-4.785 4.785"/>
    <position name="A_WRJ0" class="wrist" joint="WRJ0" ctrlrange="-0.698 0.489" forcerange="-2.175 2.175"/>
    <position name="A_FFJ3" class="hand" joint="FFJ3" ctrlrange="-0.349 0.349" forcerange="-0.9 0.9"/>
    <position name="A_FFJ2" class="hand" joint="FFJ2" ctrlrange="0 1.571" forcerange="-0.9 0.9"/>
    <position name="A_FFJ1" class="hand" joint="FFJ1" ctrlrange="0 1.571" forcerange="-0.7245 0.7245"/>
    <position name="A_MFJ3" class="hand" joint="MFJ3" ctrlrange="-0.349 0.349" forcerange="-0.9 0.9"/>
    <position name="A_MFJ2" class="hand" joint="MFJ2" ctrlrange="0 1.571" forcerange="-0.9 0.9"/>
    <position name="A_MFJ1" class="hand" joint="MFJ1" ctrlrange="0 1.571" forcerange="-0.7245 0.7245"/>
    <position name="A_RFJ3" class="hand" joint="RFJ3" ctrlrange="-0.349 0.349" forcerange="-0.9 0.9"/>
    <position name="A_RFJ2" class="hand" joint="RFJ2" ctrlrange="0 1.571" forcerange="-0.9 0.9"/>
    <position name="A_RFJ1" class="hand" joint="RFJ1" ctrlrange="0 1.571" forcerange="-0.7245 0.7245"/>
    <!-- LFJ4's force limit is not in ROBOTS.md: 0.9 N m like the other knuckle joints -->
    <position name="A_LFJ4" class="hand" joint="LFJ4" ctrlrange="0 0.785" forcerange="-0.9 0.9"/>
    <position name="A_LFJ3" class="hand" joint="LFJ3" ctrlrange="-0.349 0.349" forcerange="-0.9 0.9"/>
    <position name="A_LFJ2" class="hand" joint="LFJ2" ctrlrange="0 1.571" forcerange="-0.9 0.9"/>
    <position name="A_LFJ1" class="hand" joint="LFJ1" ctrlrange="0 1.571" forcerange="-0.7245 0.7245"/>
    <position name="A_THJ4" class="hand" joint="THJ4" ctrlrange="-1.047 1.047" forcerange="-2.372 2.372"/>
    <position name="A_THJ3" class="hand" joint="THJ3" ctrlrange="0 1.222" forcerange="-1.45 1.45"/>
    <position name="A_THJ2" class="hand" joint="THJ2" ctrlrange="-0.209 0.209" forcerange="-0.99 0.99"/>
    <position name="A_THJ1" class="hand" joint="THJ1" ctrlrange="-0.524 0.524" forcerange="-0.99 0.99"/>
    <position name="A_THJ0" class="hand" joint="THJ0" ctrlrange="-1.571 0" forcerange="-0.81 0.81"/>
  </actuator>
</mujocoinclude>
