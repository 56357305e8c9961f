# The benchmark problem: a digital computed-torque controller as on the real arm, tuned on a
# trajectory that moves every joint.
#
# The loop. 100 Hz sampling; the controller measures the joint angles and velocities at t_k and
# the torque it computes from them is applied through a zero-order hold one period later (its
# computation delay: the torque of sample k acts over [t_(k+1), t_(k+2))). The plant carries the
# 2.5 kg rated payload the controller's model does not know, the motor friction of the robot file
# (not compensated) and joint torque saturation; the arm rests at q_i before the start.
#
# Why the delay matters: it is the element of a real digital loop that limits useful gain. Without it
# (scenario realistic_boxbound) the IAE falls monotonically as the gains grow, so any search box
# makes the front; with it, uniform gains kd = 2 sqrt(kp) give an IAE sum with an interior minimum
# (tests/test_problem_validity.py), and the stability region of the nominal loop is bounded.
name: realistic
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
  friction: true
  # Coulomb friction |G| Tc sign(qd) is smoothed to |G| (a tanh + b tanh^2), tanh = tanh(qd/eps),
  # a = (Tc+ - Tc-)/2, b = (Tc+ + Tc-)/2: exact Tc+/Tc- away from rest, zero at rest, C-infinity.
  # eps = 0.05 rad/s (about 1% of the peak joint speed) keeps the friction slope / inertia below
  # 150 1/s, i.e. h*|lambda| < 0.75 for RK4 at h = 5 ms. Numerical: halving it changes every IAE on
  # a found front by < 5 % (python -m puma_bench.validity).
  coulomb_smoothing: 0.05    # rad/s
  torque_saturation: true    # +-torque_limits of the robot file
controller:
  payload: 0.0
# The search box from physics, one rule for every robot: the bounding box of the stability region
# of the nominal loop (the feedback-linearised double integrator per joint, ZOH at dt, the delay,
# the velocity estimate above), from the roots of its characteristic polynomial
# (puma_bench.stability.stability_box). Here (dt = 0.01 s, 1 period, measured velocity):
# kp in [0, 2490] 1/s^2, kd in [0, 99.9] 1/s; the region fills about 2/3 of that box.
gains:
  box: stability
divergence:
  q_max: 10.0
  penalty: 2000.0
# Hypervolume reference point, rad, one per joint. auto: 1.1 x the per-joint maximum IAE over the
# non-diverged of 1000 gain vectors drawn uniformly in the search box (numpy default_rng(0)), rounded
# up to 3 significant digits, at least 1e-6 (puma_bench.problem.derived_reference; resolved when a
# run needs it, never when a config is loaded), so that practically every non-diverged solution
# dominates it; or a list of n numbers.
hv_reference: auto
