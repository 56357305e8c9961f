# FOR THE RECORD: the `realistic` setting of puma_bench <= 0.1 (reports of 2026-12-13), kept under its
# own name. It is box-bound: without a computation delay nothing limits useful gain, the IAE keeps
# falling as gains grow far past the [0, 100] box, so the front is made by the box (uniform kp = 3000
# dominates every point of it), and on the paper's trajectory joints 4 and 6 never move (their IAE is
# sub-milliradian coupling residue governed by the Coulomb smoothing eps). `python -m
# puma_bench.checks.validity scenario=realistic_boxbound` fails, with these reasons. Use `realistic`.
#
# A digital computed-torque controller: control at 100 Hz with zero-order hold,
# a 2.5 kg payload (the PUMA 560's rated payload) the controller's model does not know, the motor
# friction of conf/robot/puma560.yaml on the plant and not compensated, joint torque saturation,
# robot at rest at qi. All six IAE objectives are non-zero and coupled through the dynamics.
name: realistic_boxbound
control: zoh
delay_periods: 0
velocity: measured
encoder_resolution: 0.0
trajectory: paper
initial_state: trajectory
dt: 0.01                     # s: 100 Hz controller and IAE sampling
n_samples: 100
substeps: 2                  # RK4 steps per control period (h = 5 ms)
plant:
  payload: rated             # kg at the end effector, or rated (the robot's rated_payload: PUMA 560 2.5 kg); unknown to the controller
  friction: true
  # Coulomb friction |G| Tc sign(qd) is smoothed to |G| (a tanh + b tanh^2), tanh = tanh(qd/eps),
  # a = (Tc+ - Tc-)/2, b = (Tc+ + Tc-)/2: exact Tc+/Tc- away from rest, zero at rest, C-infinity.
  # eps = 0.05 rad/s (about 1% of the peak joint speed) keeps the friction slope / inertia below
  # 150 1/s, i.e. h*|lambda| < 0.75 for RK4 at h = 5 ms (stable and accurate through reversals).
  coulomb_smoothing: 0.05    # rad/s
  torque_saturation: true    # +-torque_limits of the robot file (and the Panda's torque-rate limit, since 2026-12-16)
controller:
  payload: 0.0
gains:
  box: fixed
  lower: 0.0
  upper: 100.0
divergence:
  q_max: 10.0
  penalty: 2000.0
# Hypervolume reference point, rad, one per joint. auto: 1.1 x the per-joint maximum IAE over the
# non-diverged of 1000 gain vectors drawn uniformly in the search box (numpy default_rng(0)), rounded
# up to 3 significant digits, at least 1e-6 (puma_bench.problem.problem.derived_reference), so that
# practically every non-diverged solution dominates it; or a list of n numbers.
# PUMA 560 here: [35.0, 43.2, 64.2, 0.0159, 47.0, 0.000303].
hv_reference: auto
