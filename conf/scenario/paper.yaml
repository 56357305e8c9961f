# The paper's reading (sections 3, 5.1): continuous computed-torque control with a perfect model,
# but the Simulink integrators start at rest at q = 0 while the reference starts at qi. The closed
# loop per joint is then exactly  e'' + kd e' + kp e = 0,  e(0) = qi, e'(0) = 0, so every IAE has a
# closed form. Joints 4 and 6 have qi = 0 and a zero move (qi = qf = 0): they start on their
# trajectory and never leave it, so IAE_4 = IAE_6 = 0 for all gains -- a property of the paper's
# problem (two of its six objectives are constant), not a simulator bug.
name: paper
control: continuous
initial_state: zero
trajectory: paper              # the robot's `paper` trajectory (conf/robot/puma560.yaml)
dt: 0.01
n_samples: 100
# Gains up to 100 put closed-loop poles at up to -100 1/s; 4 RK4 steps per 10 ms (h*|lambda| <= 0.25)
# keep every IAE within 1e-8 relative of the closed form (measured: 2 substeps 1e-7, 8 substeps 3e-10).
substeps: 4
# Continuous-time control law (the paper's Simulink model): no sampling, no delay, no quantisation.
delay_periods: 0
velocity: measured
encoder_resolution: 0.0
plant:
  payload: 0.0
  friction: false
  coulomb_smoothing: 0.05
  torque_saturation: false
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
# PUMA 560 here: [38.4, 116.0, 231.0, 1e-6, 57.6, 1e-6] (IAE_4 = IAE_6 = 0: floor).
hv_reference: auto
