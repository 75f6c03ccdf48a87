"""Surgical needle lift and dual-arm handover: ``needle_lift`` and ``needle_handover``.

[surgical2024handover] (docs/papers.md) trains PSM instrument arms in ORBIT-Surgical
with PPO to approach, grasp and lift a curved suture needle and to hand it to a second
arm; Section III gives the 14-d observation (III-3.2), the 7-d delta-pose + grip action
(III-3.4), the subtask tests (III-3.1), the dense terms phi_1..phi_11 and the sparse set
(III-3.5), the action-rate curriculum (III-3.6) and the terminations (III-3.7). Both
tasks are this module's ``NeedleTask``; the registry names pick ``NeedleConfig.task``.

Scene (``assets/needle_psm.xml``, attached once or twice by ``assets/needle_lift.xml`` /
``assets/needle_handover.xml``; their headers give every number): dVRK-PSM-like arms
with remote-centre-of-motion kinematics (outer yaw and outer pitch hinges through the
fixed RCM, insertion along the shaft, instrument roll, wrist pitch, wrist yaw, two
hinged jaws tied by an equality, one grip servo; the RCM is fixed by construction and
the tests check it), a 3 g needle (6 capsules of radius 0.8 mm along a half circle of
radius 12 mm; sites ``needle_tail``, ``needle_tip``, ``needle_grasp`` on the tail half
for arm 1 and ``needle_grasp_2`` on the tip half for arm 2, whose frames are the target
pose of the end-effector site ``psmK_ee``), and a 160 x 120 mm table with its top at
z = 0 under the needle. Arm 1's RCM is at (-0.11, 0, 0.15) m, arm 2's at (0.11, 0, 0.15)
m facing it. Only explicit contact pairs collide: each jaw against each needle capsule
(condim 4, friction 1, torsional 2 mm), each capsule against the table (condim 3,
friction 0.5) and against each arm's shaft and wrist link, and in the handover each arm's
shaft, wrist link and jaws against the other arm's (condim 1, frictionless); 48 MJX
contacts for the lift scene, 93 for the handover.

Timestep and substeps: ``sim_dt_s`` 0.004 s, 5 substeps per 0.02 s control step (50 Hz,
ORBIT-Surgical's 1/200 s x 4 control period). Chosen in MuJoCo C with a scripted grasp
and lift to 9 cm held 7 s: at 2, 4 and 5 ms the grip holds (solref time constant 8 ms =
2 timesteps at 4 ms); at 5 ms the needle sat 1.8 mm off the jaw point after the grasp,
at 4 ms 0.6 mm and at 2 ms 0.05 mm; all creep by about 0.25 mm/s toward the jaw tips
under gravity (the soft friction of the default impedance, solimp 0.99..0.999 over
0.2 mm); 2 ms costs twice as much. Jaw faces sit 0.7 mm off the closing plane so that a
gripped 1.6 mm wire is pinched between nearly parallel faces: with faces meeting at the
pivot the wedge pushed the wire out of the tips within 1.5 s. Measured cost (bare
``mjx.step`` x 5 in a jitted ``lax.scan`` of control steps, 64 environments, this 2-core
CPU, jax 0.10.2, other processes sharing it): 38-61 ms per control step for the lift scene,
77-128 ms for the handover scene (about 0.6-1 ms, 1.2-2 ms per environment step). Newton
runs 10 iterations: with 5 the resting needle blew up in MJX's float32 within 0.3 s (MuJoCo
C, float64, was fine); 8 sufficed.

Action (per arm 7 values in [-1, 1], clipped; the handover's 14 are arm 1's then arm
2's): ``a[0:3]`` move the arm's end-effector target position along world x, y, z by
``max_delta_position_m`` per unit; ``a[3:6]`` turn its target orientation by the rotation
vector ``max_delta_rotation_rad`` x a[3:6] (world frame: R <- exp(theta) R); ``a[6]`` is
the absolute grip command c = (a6 + 1) / 2 (0 open, 1 closed): the jaw servo's target is
``JAW_OPEN_RAD`` (1 - c) + ``JAW_CLOSED_RAD`` c. The target position is kept in the
workspace box ``WORKSPACE_LOW_M``..``WORKSPACE_HIGH_M``. Cartesian controller, once per
control step and arm (as ``space_grasp``'s): e = [p_target - p_ee clipped to
``ik_position_clip_m``; the rotation vector of R_target R_ee^T clipped to
``ik_rotation_clip_rad``], dq = J^T (J J^T + lambda^2 I)^-1 e with J the 6 x 6 geometric
Jacobian of ``psmK_ee`` over the arm's six joints (hinge: [a x (p - anchor); a], slide:
[a; 0], from MJX's kinematics; equal to ``mj_jacSite``), the servo targets q + dq
clipped to the joint ranges.

Observation ``obs["state"]``: per acting arm the 14 values of [surgical2024handover]
Section III-3.2 (``ARM_FIELDS``): the grasp point minus the end effector (3, m, world;
"p_needle" read as the arm's designated grasp point, the point the approach and grasp
tests measure), the needle's linear (3, m/s, of its body origin) and angular (3, rad/s)
velocity, world frame, cos of the angle between the end effector's x axis and the
needle's z axis (1), the distances from the end effector to the needle tip and tail (2,
m), the needle's height above the table top (1, m, of its body origin, the arc's
centre), and the jaw angle (1, rad). ``needle_lift``: 14. ``needle_handover``: arm 1's 14
(to ``needle_grasp``), arm 2's 14 (to ``needle_grasp_2``) and the phase code phase / 3
(1): 29. With ``grasp_frame_observation`` each arm's rotation vector to its nearer grasp
frame follows (3 per arm, end-effector frame; 17 and 35). ``obs["privileged_state"]`` (critic): ``state``, the needle's position (3) and
quaternion (4), then per arm its 8 joint positions and 8 velocities (jaws included),
the jaw contact flags (2), the grasp test (1), then the lift and success hold progress
(2; the handover adds its target-hold progress, 1). ``STATE_SLICES`` and
``privileged_slices(n_arms, grasp_frame_observation)`` name the blocks.

Subtask tests (Section III-3.1), per arm, pure functions of the state:
- approach: end effector within ``approach_distance_m`` (5 mm) of the grasp point and the
  orientation error under ``approach_angle_rad`` (15 deg);
- grasp: within ``grasp_distance_m`` (2 mm) and ``grasp_angle_rad`` (10 deg), and both jaws
  in contact with the needle (an MJX contact of a jaw-needle pair with distance < 0);
- holding: both jaws in contact and no needle-table contact;
- lift: holding with the needle at least ``lift_height_m`` (6 cm) above the table for at
  least ``lift_hold_steps`` consecutive control steps (50 = 1 s).
The orientation error is the angle between the end-effector frame and the grasp frame,
the smaller of the two jaw-symmetric grasps (the frame or the frame turned by pi about
its x axis: the jaws are alike). Metrics ``approach``, ``grasp``, ``lift`` say whether
each was ever reached in the episode (``now/approach`` etc.: on this step).

Terminations (III-3.7): success when the needle has been held above
``success_height_m`` (0.08 m) for ``success_hold_steps`` (200) consecutive steps
(``needle_lift``; the handover's success is below); failure when the needle is below
``failure_height_m`` (-0.05 m) relative to the table top (it fell off the table). The
time-out belongs to the episode wrapper (``episode_length``). ``done`` = success or
failure; ``metrics["success"]``, ``metrics["failure"]``.

Rewards (``info["rewards"]``, ``metrics["reward/NAME"]``; ``reward`` = sum of
``reward_scales.NAME`` x term over the terms of ``reward_set``). Dense (III-3.5, phi_1..11,
``DENSE_TERMS``), in the paper's signs (the penalties phi_7, phi_10, phi_11 are <= 0,
their scales >= 0; the drop indicator phi_4 takes a scale <= 0):
  phi_1 ``approach`` 1 - tanh(d / ``approach_sigma_m``), d the end effector to the grasp point;
  phi_2 ``lift`` sigmoid(k (h - h_min)), h the needle height, h_min ``lift_height_m``,
        k ``lift_sigmoid_per_m`` (100 /m: the paper writes sigmoid(h - h_min), which in metres is
        0.5 +- 0.03 over the whole workspace; k = 1 gives the literal formula; ``lift_shape="ramp"``:
        clip((h - 0.02) / 0.05, 0, 1), the authors' handover code's, which slopes from 2 cm up);
  phi_3 ``hold`` 1[holding];
  phi_4 ``drop`` 1[the needle left the jaws in the air: holding on the previous step, not now,
        and not on the table];
  phi_5 ``align`` cos(x_ee, z_needle) (``align_reading="grasp_frame"``: cos of the orientation
        error the grasp test checks);
  phi_6 ``angular_stability`` exp(-|omega_needle|);
  phi_7 ``joint_velocity`` -|qdot|^2 over the arm's six joints (rad/s, m/s);
  phi_8 ``grasp_success`` 1[the grasp test];
  phi_9 ``tip_grip`` 1[both jaws in contact and the end effector nearer the tail than the
        tip] (our reading of "tip-based grasp bonus": the grip leaves the tip free);
  phi_10 ``action_rate`` -|a_t - a_{t-1}|^2, 0 before the curriculum step (below);
  phi_11 ``gripper_toggle`` -1[the grip command crossed c = 0.5 since the previous step].
Sparse (``SPARSE_TERMS``): ``lift_hold`` 1[the lift test] (needle above h_min, held tau =
1 s); ``grasp_time`` min(t_grasp / T, 1), t_grasp the consecutive steps with both jaws in
contact, T ``grasp_time_steps``; ``stability`` exp(-|omega_needle|) while holding (the paper
lists it among rewards "triggered upon completion of key subgoals", so it is gated on the
grip; ungated a needle lying still would pay it); ``pass_target`` -|p_needle - p_receiver|
(m), the distance from the needle's body origin to the receiving arm (handover: arm 2's
end effector; lift, which has one arm: the fixed point ``receiver_point_m``, where
arm 2 would take it); and the curriculum's ``action_rate`` as in the dense set.
Dense then sparse (``reward_set="dense_then_sparse"``, ``DENSE_THEN_SPARSE_TERMS``): the
paper's protocol, dense shaping first, then "once stable behaviors emerged" the sparse set,
for the same agent. The step computes both sets and selects with ``sparse_switch``:
"step", the curriculum clock below: the dense set's terms and reward while
``metrics["env_steps"]`` < ``sparse_from_step``, the sparse set's from it (the step that
brings the clock to ``sparse_from_step`` is the first sparse one); "rate", what the policy
does: the dense set's until ``metrics["curriculum/switched"]`` is 1, which the training
stack's ``mjx_dex.wrappers.RateSwitch`` latches once the training episodes pass a test
(``wrappers.switch_metric``, e.g. ``lift``) at ``wrappers.switch_rate`` (an evaluation
environment has no such wrapper, so its episodes pay the dense set). ``info["rewards"]`` holds every term of both
sets before and after the switch, the inactive set's as 0 (``action_rate`` is in both and
continues), so a trainer logs the same columns throughout and one compiled program trains
across the switch.

Curriculum (III-3.6): phi_10 is added only once the environment has taken
``action_rate_start_step`` steps. The clock is ``metrics["env_steps"]``: the
environment steps since the first reset, float32, +1 per ``step``. It lives in metrics
because ``mjx_dex.wrappers.AutoReset`` keeps the step's metrics (and replaces the info and
the pipeline state by the fresh episode's), so the count runs on through automatic
resets; a trainer that steps its environments advances it without doing anything. (It
counts per environment, as Isaac Lab's ``common_step_counter``, which ORBIT-Surgical's
reward curricula read; a trainer may set another clock with ``with_env_steps``.) A fresh
``reset`` (evaluation) starts it at 0, so evaluation returns exclude phi_10 until then (and
a "dense_then_sparse" task's evaluation episodes pay the dense set until ``sparse_from_step``).

Handover (``needle_handover``; ``HANDOVER_PHASES``, a pure function of the state): 0
``lift`` (arm 1 not yet presenting), 1 ``present`` (arm 1 holding the needle at least
``lift_height_m`` up), 2 ``exchange`` (both arms holding), 3 ``received`` (arm 2 holding,
arm 1's jaws off the needle). The lift terms above (dense or sparse) are computed for the
holder: arm 1 in phases 0-2 (with ``pass_target`` to arm 2's end effector), arm 2 in phase
3; the staged terms (``HANDOVER_TERMS``) add ``receive_approach`` (phi_1 of arm 2 to
``needle_grasp_2``, from phase 1), ``receive_grasp`` (arm 2's grasp test, from phase 1),
``release`` (1 in phase 3), ``target`` (1 - tanh(|p_needle - target| / sigma) in phase 3,
target ``handover_target_m``) and ``handover_success``. Success: phase 3 with the needle
within ``target_tolerance_m`` of the target for ``handover_hold_steps`` consecutive
steps; failure as above.

Reset: each arm at its home posture (``HOME_QPOS_RAD``: arm 1's end effector 25 mm above
the nominal grasp point in the grasp orientation, jaws open; arm 2's 60 mm above
``needle_grasp_2``), the needle flat on the table at its nominal pose shifted by
U(-``needle_position_noise_m``, +) in x and y and turned about the vertical by
U(-``needle_yaw_noise_rad``, +), at rest. The controller targets start at the end
effectors.

Scripted expert (``expert_action(state, key)``, ``needle_lift``; ``arm_expert_action`` for
any arm): aims at the point ``expert_hover_m`` above the grasp point in the (nearer) grasp
orientation, jaws open; within 1.5 mm laterally and 0.1 rad it descends to the grasp point;
within 1 mm it closes; once both jaws touch the needle with the grip closed it raises the
target straight up to ``expert_lift_height_m`` and holds, keeping the orientation target
(chasing the hanging needle's grasp frame would swing it further). N(0, ``expert_noise``^2) is added
before clipping.

Not modelled: the instrument does not collide with the table (no pairs), so the jaws may
dip below the table top by up to about 2 mm when gripping a needle lying on it; the
needle is rigid.
"""

import dataclasses
from importlib import resources
from typing import Literal

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_dex import math as qmath
from mjx_dex.config import check
from mjx_dex.domain import WrapperConfig
from mjx_dex.task import CURRICULUM_SWITCHED, MjxTask, add_touch_sensors, PhysicsConfig, State, carry_over, check_action_shape, observation_slices

ARM_JOINTS = ("outer_yaw", "outer_pitch", "insertion", "instrument_roll", "wrist_pitch", "wrist_yaw")
JAW_JOINTS = ("jaw_left", "jaw_right")
HOME_QPOS_RAD = (
    (-0.0684, 0.0393, 0.1471, -0.6529, -0.5234, 0.5386),
    (-0.2493, -0.0541, 0.1232, 0.5693, 0.6395, 0.7056),
)
"""Home postures of arm 1 and arm 2 (rad; the insertion, third, in m): module docstring."""
JAW_OPEN_RAD = 0.5236
"""Jaw servo target at grip command 0 (30 deg per jaw)."""
JAW_CLOSED_RAD = -0.1
"""Jaw servo target at grip command 1 (beyond closed, so that a gripped needle is squeezed)."""
CLOSED_COMMAND = 0.5
"""A grip command above this counts as closed (for toggles and the expert)."""
TABLE_TOP_Z_M = 0.0
WORKSPACE_LOW_M = (-0.08, -0.06, -0.002)
WORKSPACE_HIGH_M = (0.08, 0.06, 0.14)
"""The end-effector targets are kept in this box (m, world)."""
ARM_ACTION_SIZE = 7
NUM_NEEDLE_GEOMS = 6

DENSE_TERMS = ("approach", "lift", "hold", "drop", "align", "angular_stability", "joint_velocity", "grasp_success",
               "tip_grip", "action_rate", "gripper_toggle")  # fmt: skip
"""phi_1 .. phi_11 of [surgical2024handover] Section III-3.5, in order."""
SPARSE_TERMS = ("lift_hold", "grasp_time", "stability", "pass_target", "action_rate")
DENSE_THEN_SPARSE_TERMS = DENSE_TERMS + tuple(name for name in SPARSE_TERMS if name not in DENSE_TERMS)
"""Both sets' terms (``action_rate`` once): ``info["rewards"]`` of ``reward_set="dense_then_sparse"``."""
HANDOVER_TERMS = ("receive_approach", "receive_grasp", "release", "target", "handover_success")
HANDOVER_PHASES = ("lift", "present", "exchange", "received")

ARM_FIELDS = (("grasp_minus_ee", 3), ("needle_linear_velocity", 3), ("needle_angular_velocity", 3),
              ("alignment_cosine", 1), ("tip_distance", 1), ("tail_distance", 1), ("needle_height", 1),
              ("jaw_angle", 1))  # fmt: skip
"""The 14 observation values of one arm ([surgical2024handover] Section III-3.2)."""
ARM_STATE_SIZE = sum(size for _, size in ARM_FIELDS)




STATE_SLICES = observation_slices(ARM_FIELDS)
"""Blocks of one arm's 14 values; arm 2's (handover) start at ARM_STATE_SIZE, the phase code at 28."""


def state_size(n_arms: int, grasp_frame_observation: bool = False) -> int:
    """Size of ``obs["state"]``: the paper's 14 per arm, the handover's phase code, then the
    grasp-frame rotation vectors where ``grasp_frame_observation`` asks for them (3 per arm)."""
    return n_arms * ARM_STATE_SIZE + (1 if n_arms == 2 else 0) + (3 * n_arms if grasp_frame_observation else 0)


def privileged_fields(n_arms: int, grasp_frame_observation: bool = False) -> tuple[tuple[str, int], ...]:
    """The blocks of ``obs["privileged_state"]`` with their sizes."""
    state = state_size(n_arms, grasp_frame_observation)
    fields = [("state", state), ("needle_position", 3), ("needle_quat", 4)]
    for arm in range(1, n_arms + 1):
        fields += [(f"arm{arm}_qpos", 8), (f"arm{arm}_qvel", 8), (f"arm{arm}_jaw_contacts", 2), (f"arm{arm}_grasp", 1)]
    fields += [("lift_progress", 1), ("success_progress", 1)]
    if n_arms == 2:
        fields += [("target_progress", 1)]
    return tuple(fields)


def privileged_slices(n_arms: int, grasp_frame_observation: bool = False) -> dict[str, slice]:
    return observation_slices(privileged_fields(n_arms, grasp_frame_observation))


@dataclasses.dataclass(frozen=True)
class RewardScales:
    """Weight of each reward term (module docstring): ``reward = sum(scale * term)`` over the
    terms of the config's ``reward_set`` (``dense_then_sparse``: of the set active at the step)
    and, for the handover, ``HANDOVER_TERMS``."""

    approach: float = 1.0
    """phi_1, per step: 1 - tanh(distance to the grasp point / approach_sigma_m)."""
    lift: float = 1.0
    """phi_2, per step: sigmoid(lift_sigmoid_per_m (h - lift_height_m))."""
    hold: float = 2.0
    """phi_3, per held step."""
    drop: float = -10.0
    """phi_4, once per drop (a penalty: <= 0)."""
    align: float = 0.5
    """phi_5, per step: cos(x_ee, z_needle)."""
    angular_stability: float = 0.1
    """phi_6, per step: exp(-|omega_needle|)."""
    joint_velocity: float = 1e-4
    """phi_7 (<= 0 itself), per step: -|qdot|^2."""
    grasp_success: float = 2.0
    """phi_8, per step the grasp test passes."""
    tip_grip: float = 1.0
    """phi_9, per step gripped on the tail half."""
    action_rate: float = 0.1
    """phi_10 (<= 0 itself), per step after the curriculum starts: -|a_t - a_t-1|^2 (both reward sets)."""
    gripper_toggle: float = 0.1
    """phi_11 (<= 0 itself), per toggle of the grip command."""
    lift_hold: float = 10.0
    """Sparse: per step the lift test holds."""
    grasp_time: float = 1.0
    """Sparse: per step, min(t_grasp / grasp_time_steps, 1)."""
    stability: float = 0.5
    """Sparse: per held step, exp(-|omega_needle|)."""
    pass_target: float = 1.0
    """Sparse (<= 0 itself): per step, -distance from the needle to the receiving arm (m)."""
    receive_approach: float = 1.0
    """Handover, from phase 1: phi_1 of arm 2 to needle_grasp_2."""
    receive_grasp: float = 2.0
    """Handover, from phase 1: per step arm 2's grasp test passes."""
    release: float = 4.0
    """Handover: per step in phase 3 (arm 2 holds, arm 1 let go)."""
    target: float = 2.0
    """Handover, phase 3: 1 - tanh(|p_needle - handover_target_m| / approach_sigma_m)."""
    handover_success: float = 100.0
    """Handover: once, at success."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "drop":
                check(value <= 0, "reward_scales.drop", f"is a penalty scale, must be <= 0, got {value}")
            else:
                check(value >= 0, f"reward_scales.{f.name}", f"must be >= 0 (penalty terms carry their own sign), got {value}")


@dataclasses.dataclass(frozen=True)
class NeedleConfig(PhysicsConfig):
    """Configuration of ``needle_lift`` / ``needle_handover``. The thresholds are
    [surgical2024handover]'s (Section III-3.1, III-3.7); the rest is ours (module docstring)."""

    task: Literal["lift", "handover"] = "lift"
    """One arm lifts the needle, or arm 1 lifts and hands it to arm 2 (fixed by the registry name)."""
    ctrl_dt_s: float = 0.02
    """Control period, s (50 Hz, ORBIT-Surgical's)."""
    sim_dt_s: float = 0.004
    """Physics timestep, s; ctrl_dt_s must be a whole multiple of it (5 substeps)."""
    episode_length: int = 400
    """Control steps per episode before time-out (8 s; applied by the episode wrapper)."""
    reward_set: Literal["dense", "sparse", "dense_then_sparse"] = "dense"
    """phi_1..phi_11, the sparse set, or the dense set switched to the sparse one (sparse_switch; module docstring)."""
    reward_scales: RewardScales = RewardScales()
    """The weights of every reward term, in one place (``--task.reward_scales.hold 1``)."""
    action_rate_start_step: int = 10_000
    """phi_10 is added once metrics["env_steps"] reaches this (curriculum, per-environment steps)."""
    sparse_switch: Literal["step", "rate"] = "step"
    """reward_set "dense_then_sparse": switch to the sparse set at the clock's sparse_from_step
    ("step") or once the training stack's RateSwitch has latched metrics["curriculum/switched"]
    ("rate": needs wrappers.switch_metric; module docstring)."""
    sparse_from_step: int = 10_000
    """sparse_switch "step": the sparse set pays once metrics["env_steps"] reaches this
    (per-environment steps, the curriculum's clock)."""
    max_delta_position_m: float = 0.002
    """End-effector target move per control step for an action of 1, m (0.1 m/s)."""
    max_delta_rotation_rad: float = 0.05
    """End-effector target turn per control step for an action of 1, rad (2.5 rad/s)."""
    ik_damping: float = 0.01
    """lambda of the damped least squares inverse kinematics (m, rad)."""
    ik_position_clip_m: float = 0.02
    """Largest position error one inverse kinematics step corrects, m."""
    ik_rotation_clip_rad: float = 0.3
    """Largest orientation error one inverse kinematics step corrects, rad."""
    approach_distance_m: float = 0.005
    """Approach test: end effector within this of the grasp point (5 mm)."""
    approach_angle_rad: float = float(np.deg2rad(15.0))
    """Approach test: orientation error below this (15 deg)."""
    grasp_distance_m: float = 0.002
    """Grasp test: jaw point within this of the grasp point (2 mm)."""
    grasp_angle_rad: float = float(np.deg2rad(10.0))
    """Grasp test: orientation error below this (10 deg)."""
    lift_height_m: float = 0.06
    """h_min: lift test and phi_2 (6 cm above the table)."""
    lift_hold_steps: int = 50
    """Lift test: consecutive held steps above lift_height_m (1 s at 50 Hz)."""
    success_height_m: float = 0.08
    """Success: the needle held above this (m above the table)."""
    success_hold_steps: int = 200
    """Success: for this many consecutive steps."""
    failure_height_m: float = -0.05
    """Failure: the needle below this relative to the table top (fell off), m."""
    approach_sigma_m: float = 0.02
    """sigma of phi_1 (and of the handover's target term), m."""
    lift_sigmoid_per_m: float = 100.0
    """k of phi_2 = sigmoid(k (h - h_min)); 1 is the paper's literal formula."""
    grasp_time_steps: int = 50
    """T of the sparse grasp_time term, control steps."""
    receiver_point_m: tuple[float, float, float] = (0.0, 0.0, 0.09)
    """needle_lift's stand-in for the receiving arm (sparse pass_target), m."""
    handover_target_m: tuple[float, float, float] = (0.03, 0.0, 0.09)
    """Handover: where arm 2 must hold the needle's body origin, m."""
    target_tolerance_m: float = 0.01
    """Handover success: within this of handover_target_m, m."""
    handover_hold_steps: int = 50
    """Handover success: for this many consecutive steps in phase 3."""
    needle_position_noise_m: float = 0.005
    """The needle's x and y at reset are perturbed uniformly within +- this, m."""
    needle_yaw_noise_rad: float = 0.3
    """The needle is turned about the vertical uniformly within +- this at reset, rad."""
    expert_hover_m: float = 0.01
    """The scripted expert first aims this far above the grasp point, m."""
    expert_lift_height_m: float = 0.1
    """The scripted expert lifts the end effector to this height, m."""
    expert_noise: float = 0.0
    """Standard deviation of the Gaussian noise on the scripted expert's action (before clipping)."""
    grasp_frame_observation: bool = False
    """Append to ``obs["state"]`` each arm's rotation vector (3, rad, in its end-effector frame) to
    the nearer of its two jaw-symmetric grasp frames: the orientation the grasp and approach
    tests check, which the 14 values of Section III-3.2 do not hold (their alignment cosine is
    blind to the turn about the needle's normal that the reset's yaw noise draws). After the
    paper's values (and the handover's phase code), so their offsets stay."""
    align_reading: Literal["axis_cosine", "grasp_frame"] = "axis_cosine"
    """phi_5: the paper's cos(x_ee, z_needle), or cos of the orientation error the grasp test
    checks (1 only in one of the two jaw-symmetric grasp orientations, roll included)."""
    lift_shape: Literal["sigmoid", "ramp"] = "sigmoid"
    """phi_2: sigmoid(lift_sigmoid_per_m (h - lift_height_m)), or the authors' handover code's
    ramp clip((h - lift_ramp_start_m) / lift_ramp_span_m, 0, 1), which pays from 2 cm up."""
    lift_ramp_start_m: float = 0.02
    """Needle height where the ramp of ``lift_shape="ramp"`` starts paying, m."""
    lift_ramp_span_m: float = 0.05
    """Height over which the ramp rises from 0 to 1, m."""

    wrappers: WrapperConfig = WrapperConfig()
    """Domain randomisation, action EMA, observation history, staggered starts and the rate
    switch that ``sparse_switch="rate"`` reads (``mjx_dex.domain``)."""

    def __post_init__(self):
        super().__post_init__()
        check(self.task in ("lift", "handover"), "task", f"must be 'lift' or 'handover', got {self.task!r}")
        check(self.reward_set in ("dense", "sparse", "dense_then_sparse"), "reward_set",
              f"must be 'dense', 'sparse' or 'dense_then_sparse', got {self.reward_set!r}")  # fmt: skip
        for name in ("ctrl_dt_s", "sim_dt_s", "max_delta_position_m", "max_delta_rotation_rad", "ik_damping",
                     "ik_position_clip_m", "ik_rotation_clip_rad", "approach_distance_m", "approach_angle_rad",
                     "grasp_distance_m", "grasp_angle_rad", "lift_height_m", "success_height_m", "approach_sigma_m",
                     "lift_sigmoid_per_m", "target_tolerance_m", "expert_hover_m", "expert_lift_height_m",
                     "lift_ramp_span_m"):  # fmt: skip
            check(getattr(self, name) > 0, name, f"must be > 0, got {getattr(self, name)}")
        check(self.align_reading in ("axis_cosine", "grasp_frame"), "align_reading",
              f"must be 'axis_cosine' or 'grasp_frame', got {self.align_reading!r}")  # fmt: skip
        check(self.lift_shape in ("sigmoid", "ramp"), "lift_shape", f"must be 'sigmoid' or 'ramp', got {self.lift_shape!r}")
        for name in ("needle_position_noise_m", "needle_yaw_noise_rad", "expert_noise"):
            check(getattr(self, name) >= 0, name, f"must be >= 0, got {getattr(self, name)}")
        substeps = self.ctrl_dt_s / self.sim_dt_s
        check(abs(substeps - round(substeps)) < 1e-6, "ctrl_dt_s", f"{self.ctrl_dt_s} is not a multiple of sim_dt_s={self.sim_dt_s}")
        for name in ("episode_length", "lift_hold_steps", "success_hold_steps", "grasp_time_steps", "handover_hold_steps"):
            check(isinstance(getattr(self, name), int) and getattr(self, name) >= 1, name, f"must be an integer >= 1, got {getattr(self, name)!r}")
        check(self.action_rate_start_step >= 0, "action_rate_start_step", f"must be >= 0, got {self.action_rate_start_step}")
        check(self.sparse_switch in ("step", "rate"), "sparse_switch", f"must be 'step' or 'rate', got {self.sparse_switch!r}")
        check(self.sparse_switch != "rate" or bool(self.wrappers.switch_metric), "sparse_switch",
              "'rate' needs a training rate switch: set wrappers.switch_metric (e.g. lift)")  # fmt: skip
        check(isinstance(self.sparse_from_step, int) and self.sparse_from_step >= 1, "sparse_from_step",
              f"must be an integer >= 1 (an environment's first step is 1), got {self.sparse_from_step!r}")  # fmt: skip
        check(self.failure_height_m < 0, "failure_height_m", f"must be below the table top (< 0), got {self.failure_height_m}")
        check(self.grasp_distance_m <= self.approach_distance_m, "grasp_distance_m",
              f"{self.grasp_distance_m} exceeds approach_distance_m={self.approach_distance_m}")  # fmt: skip
        check(self.needle_position_noise_m <= 0.03, "needle_position_noise_m", f"must be <= 0.03 (the needle stays on the table), got {self.needle_position_noise_m}")
        for name in ("receiver_point_m", "handover_target_m"):
            check(len(getattr(self, name)) == 3, name, f"needs (x, y, z), got {getattr(self, name)!r}")
        check(isinstance(self.reward_scales, RewardScales), "reward_scales", f"needs a RewardScales, got {self.reward_scales!r}")

    @property
    def n_substeps(self) -> int:
        return round(self.ctrl_dt_s / self.sim_dt_s)

    @property
    def n_arms(self) -> int:
        return 2 if self.task == "handover" else 1

    @property
    def reward_terms(self) -> tuple[str, ...]:
        """The names in ``info["rewards"]``."""
        terms = {"dense": DENSE_TERMS, "sparse": SPARSE_TERMS, "dense_then_sparse": DENSE_THEN_SPARSE_TERMS}[self.reward_set]
        return terms + (HANDOVER_TERMS if self.task == "handover" else ())

    @property
    def reward_weights(self) -> dict[str, float]:
        scales = dataclasses.asdict(self.reward_scales)
        return {name: scales[name] for name in self.reward_terms}


# -- the reward terms: small pure functions of arrays -----------------------------------


def approach_reward(distance_m, sigma_m):
    """phi_1 = 1 - tanh(d / sigma)."""
    return 1.0 - jnp.tanh(distance_m / sigma_m)


def lift_reward(height_m, min_height_m, per_m):
    """phi_2 = sigmoid(k (h - h_min))."""
    return jax.nn.sigmoid(per_m * (height_m - min_height_m))


def lift_ramp_reward(height_m, start_m, span_m):
    """phi_2, ``lift_shape="ramp"``: clip((h - start) / span, 0, 1)."""
    return jnp.clip((height_m - start_m) / span_m, 0.0, 1.0)


def alignment_cosine(ee_x_axis, needle_z_axis):
    """phi_5 = cos of the angle between two axes (unit vectors)."""
    return jnp.dot(ee_x_axis, needle_z_axis) / jnp.maximum(jnp.linalg.norm(ee_x_axis) * jnp.linalg.norm(needle_z_axis), 1e-12)


def angular_stability(angular_velocity):
    """phi_6 = exp(-|omega|)."""
    return jnp.exp(-jnp.linalg.norm(angular_velocity))


def joint_velocity_penalty(qvel):
    """phi_7 = -|qdot|^2."""
    return -jnp.sum(jnp.square(qvel))


def action_rate_penalty(action, last_action, env_steps, start_step):
    """phi_10 = -|a_t - a_t-1|^2 once env_steps >= start_step (curriculum), else 0."""
    return jnp.where(env_steps >= start_step, -jnp.sum(jnp.square(action - last_action)), 0.0)


def gripper_toggle_penalty(grip_command, last_grip_command):
    """phi_11 = -1[the grip command crossed CLOSED_COMMAND]."""
    return -((grip_command > CLOSED_COMMAND) != (last_grip_command > CLOSED_COMMAND)).astype(jnp.float32)


def grasp_time_reward(grasp_steps, horizon_steps):
    """Sparse: min(t_grasp / T, 1)."""
    return jnp.minimum(grasp_steps / horizon_steps, 1.0)


def dense_reward_terms(m: dict, cfg: NeedleConfig) -> dict[str, jax.Array]:
    """phi_1..phi_11 from the measures ``m`` (keys below) of the arm that should hold the needle."""
    f32 = lambda x: jnp.asarray(x, jnp.float32)
    return {
        "approach": f32(approach_reward(m["ee_to_grasp_m"], cfg.approach_sigma_m)),
        "lift": f32(lift_ramp_reward(m["height_m"], cfg.lift_ramp_start_m, cfg.lift_ramp_span_m) if cfg.lift_shape == "ramp"
                    else lift_reward(m["height_m"], cfg.lift_height_m, cfg.lift_sigmoid_per_m)),
        "hold": f32(m["holding"]),
        "drop": f32(m["dropped"]),
        "align": f32(jnp.cos(m["orientation_error_rad"]) if cfg.align_reading == "grasp_frame"
                     else alignment_cosine(m["ee_x_axis"], m["needle_z_axis"])),
        "angular_stability": f32(angular_stability(m["needle_angular_velocity"])),
        "joint_velocity": f32(joint_velocity_penalty(m["arm_qvel"])),
        "grasp_success": f32(m["grasp"]),
        "tip_grip": f32(m["both_jaws"] * (m["tail_distance_m"] < m["tip_distance_m"])),
        "action_rate": f32(action_rate_penalty(m["action"], m["last_action"], m["env_steps"], cfg.action_rate_start_step)),
        "gripper_toggle": f32(gripper_toggle_penalty(m["grip_command"], m["last_grip_command"])),
    }


def sparse_reward_terms(m: dict, cfg: NeedleConfig) -> dict[str, jax.Array]:
    """The sparse set from the same measures (plus ``lifted``, ``grasp_steps``, ``receiver_distance_m``)."""
    f32 = lambda x: jnp.asarray(x, jnp.float32)
    return {
        "lift_hold": f32(m["lifted"]),
        "grasp_time": f32(grasp_time_reward(m["grasp_steps"], cfg.grasp_time_steps)),
        "stability": f32(m["holding"] * angular_stability(m["needle_angular_velocity"])),
        "pass_target": f32(-m["receiver_distance_m"]),
        "action_rate": f32(action_rate_penalty(m["action"], m["last_action"], m["env_steps"], cfg.action_rate_start_step)),
    }


def weighted_sum(terms: dict[str, jax.Array], cfg: NeedleConfig) -> jax.Array:
    """sum(reward_scales.NAME x term) over ``terms``, in their order."""
    weights = cfg.reward_weights
    return sum(weights[name] * value for name, value in terms.items())


def holder_rewards(m: dict, cfg: NeedleConfig) -> tuple[dict[str, jax.Array], jax.Array]:
    """(terms, reward) of ``cfg.reward_set`` from the holder's measures ``m``. "dense_then_sparse":
    the dense set's reward until the switch (``m["env_steps"]`` reaching ``sparse_from_step``, or
    ``m["curriculum_switched"]`` for ``sparse_switch="rate"``), the sparse set's from it, and
    every term of both sets, the inactive set's 0 (module docstring)."""
    if cfg.reward_set != "dense_then_sparse":
        terms = (dense_reward_terms if cfg.reward_set == "dense" else sparse_reward_terms)(m, cfg)
        return terms, weighted_sum(terms, cfg)
    dense, sparse = dense_reward_terms(m, cfg), sparse_reward_terms(m, cfg)
    sparse_on = m["env_steps"] >= cfg.sparse_from_step if cfg.sparse_switch == "step" else m["curriculum_switched"] > 0
    zero = jnp.zeros((), jnp.float32)
    terms = {name: jnp.where(sparse_on, sparse.get(name, zero), dense.get(name, zero)) for name in DENSE_THEN_SPARSE_TERMS}
    return terms, jnp.where(sparse_on, weighted_sum(sparse, cfg), weighted_sum(dense, cfg))


def handover_reward_terms(h: dict, cfg: NeedleConfig) -> dict[str, jax.Array]:
    """The staged handover terms from ``phase``, arm 2's ``receiver_ee_to_grasp_m`` and
    ``receiver_grasp``, ``target_distance_m`` and ``success``."""
    f32 = lambda x: jnp.asarray(x, jnp.float32)
    presenting = h["phase"] >= 1
    received = h["phase"] == 3
    return {
        "receive_approach": f32(presenting * approach_reward(h["receiver_ee_to_grasp_m"], cfg.approach_sigma_m)),
        "receive_grasp": f32(presenting * h["receiver_grasp"]),
        "release": f32(received),
        "target": f32(received * approach_reward(h["target_distance_m"], cfg.approach_sigma_m)),
        "handover_success": f32(h["success"]),
    }


def handover_phase(arm1_holding, arm1_touching, arm2_holding, height_m, lift_height_m):
    """HANDOVER_PHASES index: 3 arm 2 holds and arm 1's jaws are off, 2 both hold,
    1 arm 1 holds at least lift_height_m up, else 0."""
    return jnp.where(arm2_holding & ~arm1_touching, 3,
                     jnp.where(arm1_holding & arm2_holding, 2, jnp.where(arm1_holding & (height_m >= lift_height_m), 1, 0)))  # fmt: skip


class NeedleTask(MjxTask):
    """Needle approach, grasp and lift with one PSM-like arm, or the two-arm handover (module docstring)."""

    def __init__(self, config: NeedleConfig = NeedleConfig()):
        self.config = config
        self.name = "needle_handover" if config.task == "handover" else "needle_lift"
        xml = resources.files("mjx_dex.tasks") / "assets" / f"{self.name}.xml"
        n = config.n_arms
        jaws = [[f"psm{a}_{j}" for j in JAW_JOINTS] for a in range(1, n + 1)]
        needle = [f"needle_{k}" for k in range(NUM_NEEDLE_GEOMS)]
        touches = [(jaw, part) for arm in jaws for jaw in arm for part in needle] + [("table", part) for part in needle]
        with resources.as_file(xml) as path:
            spec = mujoco.MjSpec.from_file(str(path))
        add_touch_sensors(spec, touches)
        mj_model = spec.compile()
        mj_model.opt.timestep = config.sim_dt_s
        self._load_model(mj_model)
        obj = mujoco.mjtObj

        joints = [[self.name_to_id(obj.mjOBJ_JOINT, f"psm{a}_{j}") for j in ARM_JOINTS + JAW_JOINTS] for a in range(1, n + 1)]
        if [int(mj_model.jnt_qposadr[j]) for arm in joints for j in arm] != list(range(8 * n)):
            raise ValueError(f"{self.name}: expected qpos = each arm's 6 joints and 2 jaws, then the needle's free joint")
        needle_joint = self.name_to_id(obj.mjOBJ_JOINT, "needle_root")
        if mj_model.jnt_qposadr[needle_joint] != 8 * n or mj_model.jnt_dofadr[needle_joint] != 8 * n:
            raise ValueError(f"{self.name}: the needle's free joint must follow the arms")
        if mj_model.nu != 7 * n:
            raise ValueError(f"{self.name}: expected 7 actuators per arm")
        self._arm_joints = jnp.array([arm[:6] for arm in joints])
        self._is_slide = jnp.array(mj_model.jnt_type[np.array(joints)[:, :6]] == mujoco.mjtJoint.mjJNT_SLIDE)
        self._joint_low = jnp.array(mj_model.jnt_range[np.array(joints)[:, :6], 0], jnp.float32)
        self._joint_high = jnp.array(mj_model.jnt_range[np.array(joints)[:, :6], 1], jnp.float32)
        self._ee_sites = [self.name_to_id(obj.mjOBJ_SITE, f"psm{a}_ee") for a in range(1, n + 1)]
        self._rcm_sites = [self.name_to_id(obj.mjOBJ_SITE, f"psm{a}_rcm") for a in range(1, n + 1)]
        self._grasp_sites = [self.name_to_id(obj.mjOBJ_SITE, name) for name in ("needle_grasp", "needle_grasp_2")[:n]]
        self._tip_site = self.name_to_id(obj.mjOBJ_SITE, "needle_tip")
        self._tail_site = self.name_to_id(obj.mjOBJ_SITE, "needle_tail")
        self._needle_body = self.name_to_id(obj.mjOBJ_BODY, "needle")
        self._jaw_touch = [[self.touch_sensors([(jaw, part) for part in needle]) for jaw in arm] for arm in jaws]
        self._table_touch = self.touch_sensors([("table", part) for part in needle])

        home = np.zeros(mj_model.nq, np.float32)
        for a in range(n):
            home[8 * a: 8 * a + 6] = HOME_QPOS_RAD[a]
            home[8 * a + 6: 8 * a + 8] = JAW_OPEN_RAD
        home[8 * n:] = mj_model.qpos0[8 * n:]
        self._home_qpos = jnp.array(home)
        self._home_ctrl = jnp.array(np.concatenate([[*HOME_QPOS_RAD[a], JAW_OPEN_RAD] for a in range(n)]), jnp.float32)
        self._workspace_low = jnp.array(WORKSPACE_LOW_M, jnp.float32)
        self._workspace_high = jnp.array(WORKSPACE_HIGH_M, jnp.float32)
        self._init_data = self.make_data()

    # -- the protocol -------------------------------------------------------------

    @property
    def action_size(self) -> int:
        return ARM_ACTION_SIZE * self.config.n_arms

    @property
    def state_size(self) -> int:
        return state_size(self.config.n_arms, self.config.grasp_frame_observation)

    @property
    def observation_size(self) -> dict[str, tuple[int, ...]]:
        return {"state": (self.state_size,), "privileged_state": (sum(s for _, s in privileged_fields(self.config.n_arms, self.config.grasp_frame_observation)),)}

    @property
    def reward_weights(self) -> dict[str, float]:
        """``reward = sum(w[k] * info["rewards"][k])`` exactly (the episode wrapper logs each part)."""
        return self.config.reward_weights

    def reset(self, rng: jax.Array) -> State:
        cfg, n = self.config, self.config.n_arms
        position_rng, yaw_rng = jax.random.split(rng)
        qpos = self._home_qpos
        offset = cfg.needle_position_noise_m * jax.random.uniform(position_rng, (2,), minval=-1.0, maxval=1.0)
        yaw = cfg.needle_yaw_noise_rad * jax.random.uniform(yaw_rng, (), minval=-1.0, maxval=1.0)
        needle = 8 * n
        turn = qmath.quat_from_axis_angle(jnp.array([0.0, 0.0, 1.0]), yaw)
        qpos = qpos.at[needle: needle + 2].add(offset)
        qpos = qpos.at[needle + 3: needle + 7].set(qmath.quat_mul(turn, qpos[needle + 3: needle + 7]))
        # no physics step yet, so the touch sensors read 0; the arms start clear of the needle
        # (jaws open, at home), so nothing the reset state reports depends on them
        data = mjx.kinematics(self.mjx_model, self._init_data.replace(qpos=qpos, ctrl=self._home_ctrl))
        zero = jnp.zeros((), jnp.float32)
        targets = [self._site_pose(data, site) for site in self._ee_sites]
        info = {
            "ee_target_position": jnp.stack([p for p, _ in targets]),
            "ee_target_quat": jnp.stack([q for _, q in targets]),
            "last_action": jnp.zeros(self.action_size, jnp.float32),
            "holding": jnp.zeros(n, jnp.float32),
            "grasp_steps": jnp.zeros(n, jnp.float32),
            "lift_steps": zero,
            "success_steps": zero,
            "target_steps": zero,
            "ever": {name: zero for name in ("approach", "grasp", "lift")},
            "rewards": {name: zero for name in cfg.reward_terms},
        }
        measures = self._measures(data, info)
        info = {**info, "holding": measures["holding"]}
        metrics = self._metrics(measures, info, zero, zero, zero, zero)
        return State(data, self._observations(data, measures, info), zero, zero, metrics, info)

    def step(self, state: State, action: jax.Array) -> State:
        check_action_shape(action, self.action_size, self.name)
        cfg, info, n = self.config, state.info, self.config.n_arms
        action = jnp.clip(action, -1.0, 1.0).astype(jnp.float32)
        arm_actions = action.reshape(n, ARM_ACTION_SIZE)
        target_position = jnp.clip(info["ee_target_position"] + cfg.max_delta_position_m * arm_actions[:, :3],
                                   self._workspace_low, self._workspace_high)  # fmt: skip
        turns = jax.vmap(qmath.quat_from_rotation_vector)(cfg.max_delta_rotation_rad * arm_actions[:, 3:6])
        target_quat = jax.vmap(lambda t, q: qmath.canonical_quat(qmath.quat_mul(t, q)))(turns, info["ee_target_quat"])
        grip = (arm_actions[:, 6] + 1.0) / 2.0
        data = state.pipeline_state
        ctrl = jnp.concatenate([
            jnp.concatenate([self.joint_targets(data, a, target_position[a], target_quat[a]),
                             (JAW_OPEN_RAD * (1.0 - grip[a]) + JAW_CLOSED_RAD * grip[a])[None]])
            for a in range(n)
        ])  # fmt: skip
        data = mjx.kinematics(self.mjx_model, self.simulate(data, ctrl, cfg.n_substeps))
        env_steps = state.metrics["env_steps"] + 1.0
        info = {**info, "ee_target_position": target_position, "ee_target_quat": target_quat}
        measures = self._measures(data, info)

        height = measures["height_m"]
        grasp_steps = jnp.where(measures["both_jaws"] > 0, info["grasp_steps"] + 1.0, 0.0)
        holder_holding = measures["holding"][0]
        lift_steps = jnp.where((holder_holding > 0) & (height >= cfg.lift_height_m), info["lift_steps"] + 1.0, 0.0)
        success_steps = jnp.where((holder_holding > 0) & (height > cfg.success_height_m), info["success_steps"] + 1.0, 0.0)
        lifted = lift_steps >= cfg.lift_hold_steps
        failure = (height < cfg.failure_height_m).astype(jnp.float32)
        if n == 1:
            phase = jnp.zeros((), jnp.int32)
            target_steps = info["target_steps"]
            success = (success_steps >= cfg.success_hold_steps).astype(jnp.float32)
            holder = 0
        else:
            phase = measures["phase"]
            at_target = (phase == 3) & (measures["target_distance_m"] < cfg.target_tolerance_m)
            target_steps = jnp.where(at_target, info["target_steps"] + 1.0, 0.0)
            success = (target_steps >= cfg.handover_hold_steps).astype(jnp.float32)
            holder = jnp.where(phase == 3, 1, 0)
        dropped = (info["holding"] > 0) & (measures["holding"] == 0) & (measures["on_table"] == 0)

        pick = lambda x: x[holder] if n == 2 else x[0]
        last_actions = info["last_action"].reshape(n, ARM_ACTION_SIZE)
        arm_measures = {
            "ee_to_grasp_m": pick(measures["ee_to_grasp_m"]),
            "height_m": height,
            "holding": pick(measures["holding"]),
            "dropped": pick(dropped),
            "ee_x_axis": pick(measures["ee_x_axis"]),
            "orientation_error_rad": pick(measures["orientation_error_rad"]),
            "needle_z_axis": measures["needle_z_axis"],
            "needle_angular_velocity": measures["needle_angular_velocity"],
            "arm_qvel": pick(measures["arm_qvel"]),
            "grasp": pick(measures["grasp"]),
            "both_jaws": pick(measures["both_jaws"]),
            "tip_distance_m": pick(measures["tip_distance_m"]),
            "tail_distance_m": pick(measures["tail_distance_m"]),
            "action": action,
            "last_action": info["last_action"],
            "env_steps": env_steps,
            "curriculum_switched": state.metrics.get(CURRICULUM_SWITCHED, jnp.zeros((), jnp.float32)),
            "grip_command": pick(grip),
            "last_grip_command": pick((last_actions[:, 6] + 1.0) / 2.0),
            "lifted": lifted.astype(jnp.float32),
            "grasp_steps": pick(grasp_steps),
            "receiver_distance_m": measures["receiver_distance_m"],
        }
        terms, reward = holder_rewards(arm_measures, cfg)
        if n == 2:
            staged = handover_reward_terms({
                "phase": phase,
                "receiver_ee_to_grasp_m": measures["ee_to_grasp_m"][1],
                "receiver_grasp": measures["grasp"][1],
                "target_distance_m": measures["target_distance_m"],
                "success": success,
            }, cfg)  # fmt: skip
            terms, reward = {**terms, **staged}, reward + weighted_sum(staged, cfg)
        ever = {
            "approach": jnp.maximum(info["ever"]["approach"], measures["approach"][0]),
            "grasp": jnp.maximum(info["ever"]["grasp"], measures["grasp"][0]),
            "lift": jnp.maximum(info["ever"]["lift"], lifted.astype(jnp.float32)),
        }
        info = {
            **info,
            "last_action": action,
            "holding": measures["holding"],
            "grasp_steps": grasp_steps,
            "lift_steps": lift_steps,
            "success_steps": success_steps,
            "target_steps": target_steps,
            "ever": ever,
            "rewards": terms,
        }
        return State(
            data,
            self._observations(data, measures, info),
            jnp.asarray(reward, jnp.float32),
            jnp.maximum(success, failure),
            carry_over(state.metrics, self._metrics(measures, info, success, failure, dropped.any().astype(jnp.float32), env_steps)),
            info,
        )

    def with_env_steps(self, state: State, env_steps) -> State:
        """``state`` with the curriculum clock ``metrics["env_steps"]`` set (module docstring)."""
        value = jnp.broadcast_to(jnp.asarray(env_steps, jnp.float32), state.metrics["env_steps"].shape)
        return state.replace(metrics={**state.metrics, "env_steps": value})

    # -- the Cartesian controller -------------------------------------------------

    def ee_jacobian(self, data: mjx.Data, arm: int) -> jax.Array:
        """(6, 6) geometric Jacobian of psm{arm+1}_ee over the arm's joints: rows 0-2 linear,
        3-5 angular (world frame); hinge [a x (p - anchor); a], slide [a; 0]."""
        joints = self._arm_joints[arm]
        axes = data.xaxis[joints]
        lever = data.site_xpos[self._ee_sites[arm]] - data.xanchor[joints]
        slide = self._is_slide[arm][:, None]
        linear = jnp.where(slide, axes, jnp.cross(axes, lever))
        angular = jnp.where(slide, 0.0, axes)
        return jnp.concatenate([linear.T, angular.T])

    def joint_targets(self, data: mjx.Data, arm: int, target_position: jax.Array, target_quat: jax.Array) -> jax.Array:
        """The arm's six servo targets q + dq: one damped least squares step toward the target pose."""
        cfg = self.config
        ee_position, ee_quat = self._site_pose(data, self._ee_sites[arm])
        error = jnp.concatenate([
            qmath.clip_norm(target_position - ee_position, cfg.ik_position_clip_m),
            qmath.clip_norm(qmath.quat_to_rotation_vector(qmath.quat_mul(target_quat, qmath.quat_conjugate(ee_quat))), cfg.ik_rotation_clip_rad),
        ])  # fmt: skip
        jacobian = self.ee_jacobian(data, arm)
        gram = jacobian @ jacobian.T + cfg.ik_damping**2 * jnp.eye(6, dtype=jacobian.dtype)
        dq = jacobian.T @ qmath.solve_positive_definite(gram, error)
        q = data.qpos[self._arm_joints[arm]]
        return jnp.clip(q + dq, self._joint_low[arm], self._joint_high[arm])

    # -- the scripted expert ------------------------------------------------------

    def arm_expert_action(self, state: State, arm: int, lift_height_m: float | None = None) -> jax.Array:
        """(7,) noiseless scripted action of one arm toward its grasp point (module docstring)."""
        cfg, data, info = self.config, state.pipeline_state, state.info
        lift_height_m = cfg.expert_lift_height_m if lift_height_m is None else lift_height_m
        ee_position, _ = self._site_pose(data, self._ee_sites[arm])
        grasp_position = data.site_xpos[self._grasp_sites[arm]]
        goal_quat = self._nearest_grasp_quat(data, arm)
        relative = ee_position - grasp_position
        lateral = jnp.linalg.norm(relative[:2])
        angle = self.orientation_error(data, arm)
        contacts = self.jaw_contacts(data, arm)
        closed = ((info["last_action"][ARM_ACTION_SIZE * arm + 6] + 1.0) / 2.0) > CLOSED_COMMAND
        gripped = closed & (contacts.sum() == 2.0)
        close = (jnp.linalg.norm(relative) < 0.001) | (closed & (jnp.linalg.norm(relative) < 0.004))
        above = (lateral < 0.0015) & (angle < 0.1)
        goal = jnp.where(above | close, grasp_position, grasp_position + jnp.array([0.0, 0.0, cfg.expert_hover_m]))
        goal = jnp.where(gripped, jnp.array([ee_position[0], ee_position[1], lift_height_m]), goal)
        move = qmath.scale_to_unit_box((goal - info["ee_target_position"][arm]) / cfg.max_delta_position_m)
        turn = qmath.quat_to_rotation_vector(qmath.quat_mul(goal_quat, qmath.quat_conjugate(info["ee_target_quat"][arm])))
        turn = jnp.where(gripped, 0.0, qmath.scale_to_unit_box(turn / cfg.max_delta_rotation_rad))
        return jnp.concatenate([move, turn, jnp.where(close | gripped, 1.0, -1.0)[None]])

    def expert_action(self, state: State, key: jax.Array) -> jax.Array:
        """(7,) scripted approach, descent, grip and lift of arm 1 (``needle_lift``), N(0, expert_noise^2) added, clipped."""
        if self.config.n_arms != 1:
            raise ValueError("expert_action scripts needle_lift; for the handover compose arm_expert_action per arm")
        action = self.arm_expert_action(state, 0)
        return jnp.clip(action + self.config.expert_noise * jax.random.normal(key, (ARM_ACTION_SIZE,)), -1.0, 1.0)

    # -- pieces -------------------------------------------------------------------

    @staticmethod
    def _site_pose(data: mjx.Data, site: int) -> tuple[jax.Array, jax.Array]:
        return data.site_xpos[site], qmath.quat_from_matrix(data.site_xmat[site])

    def orientation_error(self, data: mjx.Data, arm: int) -> jax.Array:
        """Angle (rad) between the arm's end-effector frame and the nearer of its two jaw-symmetric grasp frames."""
        m = data.site_xmat[self._grasp_sites[arm]].T @ data.site_xmat[self._ee_sites[arm]]
        trace = jnp.maximum(m[0, 0] + m[1, 1] + m[2, 2], m[0, 0] - m[1, 1] - m[2, 2])
        return jnp.arccos(jnp.clip((trace - 1.0) / 2.0, -1.0, 1.0))

    def _nearest_grasp_quat(self, data: mjx.Data, arm: int) -> jax.Array:
        grasp = data.site_xmat[self._grasp_sites[arm]]
        m = grasp.T @ data.site_xmat[self._ee_sites[arm]]
        flipped = (m[0, 0] - m[1, 1] - m[2, 2]) > (m[0, 0] + m[1, 1] + m[2, 2])
        grasp = jnp.where(flipped, grasp * jnp.array([1.0, -1.0, -1.0]), grasp)
        return qmath.quat_from_matrix(grasp)

    def grasp_rotation_vector(self, data: mjx.Data, arm: int) -> jax.Array:
        """(3,) rotation vector (rad, end-effector frame) from the arm's end-effector frame to the
        nearer of its grasp frames; its norm is ``orientation_error``."""
        ee = qmath.quat_from_matrix(data.site_xmat[self._ee_sites[arm]])
        return qmath.quat_to_rotation_vector(qmath.relative_rotation(ee, self._nearest_grasp_quat(data, arm)))

    def jaw_contacts(self, data: mjx.Data, arm: int) -> jax.Array:
        """(2,) 1.0 where the arm's left / right jaw touches the needle (a penetrating contact of the last substep)."""
        return jnp.stack([jnp.any(self.touching(data, jaw)) for jaw in self._jaw_touch[arm]]).astype(jnp.float32)

    def needle_on_table(self, data: mjx.Data) -> jax.Array:
        return jnp.any(self.touching(data, self._table_touch)).astype(jnp.float32)

    def _measures(self, data: mjx.Data, info) -> dict[str, jax.Array]:
        cfg, n = self.config, self.config.n_arms
        needle = 8 * n
        needle_position = data.xpos[self._needle_body]
        needle_quat = qmath.quat_normalize(data.qpos[needle + 3: needle + 7])
        height = needle_position[2] - TABLE_TOP_Z_M
        on_table = self.needle_on_table(data)
        tip, tail = data.site_xpos[self._tip_site], data.site_xpos[self._tail_site]
        arms = []
        for a in range(n):
            ee = data.site_xpos[self._ee_sites[a]]
            grasp_point = data.site_xpos[self._grasp_sites[a]]
            distance = jnp.linalg.norm(ee - grasp_point)
            angle = self.orientation_error(data, a)
            jaws = self.jaw_contacts(data, a)
            both = (jaws.sum() == 2.0).astype(jnp.float32)
            arms.append({
                "grasp_minus_ee": grasp_point - ee,
                "ee_to_grasp_m": distance,
                "orientation_error_rad": angle,
                "ee_x_axis": data.site_xmat[self._ee_sites[a]][:, 0],
                "tip_distance_m": jnp.linalg.norm(ee - tip),
                "tail_distance_m": jnp.linalg.norm(ee - tail),
                "jaw_contacts": jaws,
                "both_jaws": both,
                "touching": (jaws.sum() > 0).astype(jnp.float32),
                "holding": both * (1.0 - on_table),
                "approach": ((distance < cfg.approach_distance_m) & (angle < cfg.approach_angle_rad)).astype(jnp.float32),
                "grasp": ((distance < cfg.grasp_distance_m) & (angle < cfg.grasp_angle_rad)).astype(jnp.float32) * both,
                "arm_qpos": data.qpos[8 * a: 8 * a + 8],
                "arm_qvel": data.qvel[8 * a: 8 * a + 6],
                "arm_qvel_all": data.qvel[8 * a: 8 * a + 8],
                "jaw_angle": data.qpos[8 * a + 6],
            })
        stacked = {k: jnp.stack([arm[k] for arm in arms]) for k in arms[0]}
        if n == 2:
            receiver = data.site_xpos[self._ee_sites[1]]
            phase = handover_phase(stacked["holding"][0] > 0, stacked["touching"][0] > 0, stacked["holding"][1] > 0,
                                   height, cfg.lift_height_m)  # fmt: skip
            target_distance = jnp.linalg.norm(needle_position - jnp.array(cfg.handover_target_m, jnp.float32))
        else:
            receiver = jnp.array(cfg.receiver_point_m, jnp.float32)
            phase = jnp.zeros((), jnp.int32)
            target_distance = jnp.zeros((), jnp.float32)
        return {
            **stacked,
            "needle_position": needle_position,
            "needle_quat": jnp.where(needle_quat[0] < 0, -needle_quat, needle_quat),
            "needle_z_axis": data.xmat[self._needle_body][:, 2],
            "needle_linear_velocity": data.qvel[needle: needle + 3],
            "needle_angular_velocity": qmath.quat_rotate(needle_quat, data.qvel[needle + 3: needle + 6]),
            "height_m": height,
            "on_table": on_table,
            "receiver_distance_m": jnp.linalg.norm(needle_position - receiver),
            "phase": phase,
            "target_distance_m": target_distance,
        }

    def _metrics(self, measures, info, success, failure, dropped, env_steps) -> dict[str, jax.Array]:
        f32 = lambda x: jnp.asarray(x, jnp.float32)
        metrics = {
            "success": f32(success),
            "failure": f32(failure),
            "approach": info["ever"]["approach"],
            "grasp": info["ever"]["grasp"],
            "lift": info["ever"]["lift"],
            "now/approach": measures["approach"][0],
            "now/grasp": measures["grasp"][0],
            "now/holding": measures["holding"][0],
            "dropped": f32(dropped),
            "needle_height_m": f32(measures["height_m"]),
            "position_error_m": f32(measures["ee_to_grasp_m"][0]),
            "orientation_error_rad": f32(measures["orientation_error_rad"][0]),
            "needle_angular_speed_rad_s": f32(jnp.linalg.norm(measures["needle_angular_velocity"])),
            "lift_steps": info["lift_steps"],
            "success_steps": info["success_steps"],
            "env_steps": f32(env_steps),
        }
        if self.config.n_arms == 2:
            metrics.update({
                "phase": f32(measures["phase"]),
                "receiver/grasp": measures["grasp"][1],
                "receiver/holding": measures["holding"][1],
                "target_distance_m": f32(measures["target_distance_m"]),
                "target_steps": info["target_steps"],
            })  # fmt: skip
        return {**metrics, **{f"reward/{k}": v for k, v in info["rewards"].items()}}

    def _observations(self, data: mjx.Data, measures, info) -> dict[str, jax.Array]:
        cfg, n = self.config, self.config.n_arms
        per_arm = [
            jnp.concatenate([
                measures["grasp_minus_ee"][a],
                measures["needle_linear_velocity"],
                measures["needle_angular_velocity"],
                alignment_cosine(measures["ee_x_axis"][a], measures["needle_z_axis"])[None],
                measures["tip_distance_m"][a][None],
                measures["tail_distance_m"][a][None],
                measures["height_m"][None],
                measures["jaw_angle"][a][None],
            ])  # fmt: skip
            for a in range(n)
        ]
        if n == 2:
            per_arm.append((measures["phase"].astype(jnp.float32) / 3.0)[None])
        if cfg.grasp_frame_observation:
            per_arm += [self.grasp_rotation_vector(data, a) for a in range(n)]
        state = jnp.concatenate(per_arm)
        privileged = [state, measures["needle_position"], measures["needle_quat"]]
        for a in range(n):
            privileged += [measures["arm_qpos"][a], measures["arm_qvel_all"][a], measures["jaw_contacts"][a], measures["grasp"][a][None]]
        privileged += [(info["lift_steps"] / cfg.lift_hold_steps)[None], (info["success_steps"] / cfg.success_hold_steps)[None]]
        if n == 2:
            privileged.append((info["target_steps"] / cfg.handover_hold_steps)[None])
        privileged = jnp.concatenate(privileged)
        return {"state": state.astype(jnp.float32), "privileged_state": privileged.astype(jnp.float32)}
