# The former `realistic` problem, kept for the record (python -m puma_bench.validity fails it, naming
# why): the gain box of twice the nominal stability bound, the IAE window ending with the motion, one
# payload. Its fronts are nominally unstable loops held by torque saturation, which oscillate after
# the motion, where the window no longer looks; and it is tuned for the rated payload only. The
# engineer-grade problem is `realistic` (conf/scenario/realistic.yaml).
#
# The loop. 100 Hz sampling; the controller measures the joint angles and velocities at t_k and
# the torque it computes from them is applied through a zero-order hold one period later (its
# computation delay: the torque of sample k acts over [t_(k+1), t_(k+2))). The plant carries the
# 2.5 kg rated payload the controller's model does not know, the motors' viscous friction (not
# compensated) and joint torque saturation; the arm rests at q_i before the start.
#
# Why the delay matters: it is the element of a real digital loop that limits useful gain. Without it
# (scenario realistic_boxbound) the IAE falls monotonically as the gains grow, so any search box
# makes the front; with it, uniform gains kd = 2 sqrt(kp) give an IAE sum with an interior minimum
# (tests/problem/test_problem_validity.py), and the stability region of the loop is bounded.
name: realistic_saturating
control: zoh
initial_state: trajectory
trajectory: all_joints       # every joint moves within its limits (conf/robot/<robot>.yaml)
dt: 0.01                     # s: 100 Hz controller and IAE sampling (the paper's sample period)
n_samples: 100               # samples t_k = k dt, k = 1..100: the 1 s motion
# RK4 steps per control period (h = 5 ms). Numerical, so it must not govern any objective: doubling
# it changes every IAE on a found front by < 5 % (python -m puma_bench.validity measures it).
substeps: 2
delay_periods: 1             # control periods from a sample to the torque it yields (computation delay)
# The velocity the controller uses: `measured` (the joint velocity at the sample, as from a
# tachometer or the drive's velocity estimate) or `difference` ((q_k - q_(k-1)) / dt of the measured
# angle, which adds half a period of lag: the stable box shrinks to kp <= 1440, kd <= 82.8).
# Measured keeps the computation delay the one gain-limiting element, the one this problem is about.
velocity: measured
encoder_resolution: 0.0      # rad per count of angle quantisation; 0 = none (an option, off here)
plant:
  payload: rated             # kg at the end effector, or rated (the robot's rated_payload: PUMA 560 2.5 kg); unknown to the controller
  # The motor friction of the robot file, viscous part only (link side G^2 B, N m s/rad). Coulomb
  # friction is left out of the benchmark: the simulators smooth it (tanh(qd/eps), a numerical eps),
  # and near zero velocity that smoothed slope |G| Tc / eps acts as a large damper that holds loops
  # the rest of the physics would not; measured with it on (eps = 0.05 rad/s): halving eps changes
  # IAE_2 on a found front by 12 % on the PUMA 560 (5-87 % on the other arms), i.e. a numerical
  # parameter would govern the objectives. An exact, non-smooth Coulomb model needs an event-driven
  # integrator; `friction: true` keeps the smoothed one available (scenario realistic_boxbound).
  friction: viscous
  coulomb_smoothing: 0.05    # rad/s (unused with friction: viscous)
  # The drives' limits of the robot file: +-torque_limits and, where the file gives them (the
  # Panda: libfranka's 1000 N m/s), torque_rate_limits: the applied torque moves by at most
  # rate x dt per period. The PUMA 560, UR5, UR10 and Z1 files give no rate limit (none published).
  torque_saturation: true
controller:
  payload: 0.0
# The search box from physics, one rule for every robot (puma_bench.model.scenario._gain_box). Per joint j:
#   kp_j in [0, margin kp_max / alpha_j],  kd_j in [0, margin kd_max / alpha_j]
# - (kp_max, kd_max): the bounding box of the stability region of the nominal loop (the
#   feedback-linearised double integrator per joint, ZOH at dt, the delay, the velocity estimate),
#   from the roots of its characteristic polynomial (puma_bench.model.stability.stability_box); here
#   (dt = 0.01 s, one period, measured velocity) kp_max = 2490 1/s^2, kd_max = 99.9 1/s.
# - alpha_j = min over the trajectory of M_controller,jj / M_plant,jj (CRBA of both models): the
#   payload the controller does not know makes the plant heavier, the loop gain is alpha kp, so gains
#   up to kp_max / alpha can be stable (PUMA 560: alpha = 0.72, 0.74, 0.67, 1, 1, 1).
# - margin = 2: a safety factor on a model, so that the box is never what stops the search. The
#   real optima sit at the model's stability limit: measured per joint (coordinate scans, the other
#   gains mid-box), the IAE_j minimisers lie at 0.9-1.0 x kp_max / alpha_j, so the nominal bound
#   itself would bind; the real loop's limit lies a little beyond it (viscous friction, coupling,
#   torque saturation bounding the growth). Twice the bound holds every minimiser at about half the
#   box, and gains beyond it are worse (python -m puma_bench.validity: no minimiser on the box, no
#   out-of-box probe dominating the front).
# PUMA 560 (rounded up to 3 digits): kp <= [6880, 6770, 7460, 4980, 4980, 4980] 1/s^2,
# kd <= [276, 272, 300, 200, 200, 200] 1/s. The paper's Table 1 gains lie inside.
gains:
  box: stability
  margin: 2.0
divergence:
  q_max: 10.0
  penalty: 2000.0
# Hypervolume reference point, rad, one per joint. auto: 1.1 x the per-joint maximum IAE over the
# non-diverged of 1000 gain vectors drawn uniformly in the search box (numpy default_rng(0)), rounded
# up to 3 significant digits, at least 1e-6 (puma_bench.problem.problem.derived_reference; resolved when a
# run needs it, never when a config is loaded), so that practically every non-diverged solution
# dominates it; or a list of n numbers.
hv_reference: auto
