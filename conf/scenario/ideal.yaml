# Controller model = plant model, continuous-time control law (evaluated at every integrator
# stage), robot at rest on the trajectory at t = 0. Theory: the tracking error is identically zero
# for any gains (feedback linearisation is exact). A check of the simulator, not a tuning problem.
name: ideal
control: continuous          # continuous | zoh (zero-order hold at the sample period)
initial_state: trajectory    # trajectory (at rest at qi) | zero (at rest at q = 0)
trajectory: all_joints       # a trajectory of the robot file's `trajectories:`
dt: 0.01                     # s, sample period of the IAE (paper section 5.1) and of a digital controller
n_samples: 100               # l in eq. (8): samples t_k = k dt, k = 1..l (1 s)
substeps: 8                  # fixed-step RK4 steps per sample period (8 keep the O(h^4) RK4 error of the
                             # quintic below 1e-7 rad of IAE for gains up to 100; 2 give ~4e-6)
# Continuous-time control law (the paper's Simulink model): no sampling, no delay, no quantisation.
delay_periods: 0
velocity: measured
encoder_resolution: 0.0
plant:
  payload: 0.0               # kg at the flange, unknown to the controller's model
  friction: false            # the robot's motor friction on the plant (never compensated)
  coulomb_smoothing: 0.05    # rad/s, eps in tanh(qd/eps) (unused without friction)
  torque_saturation: false   # the drives' limits: clip to the robot's torque_limits (and, in a digital loop, its torque_rate_limits)
controller:
  payload: 0.0               # kg the controller's model assumes at the flange
gains:
  box: fixed                       # search box of each of the 12 gains [kp1..kp6, kd1..kd6] (section 4.2)
  lower: 0.0                 # 1/s^2 for kp, 1/s for kd
  upper: 100.0
divergence:
  q_max: 10.0                # rad; |q_j| beyond this (or a non-finite state) marks an individual diverged
  penalty: 2000.0            # rad: the IAE given to every joint of a diverged individual (must exceed n_samples * (q_max + max|q_des|))
# Hypervolume reference point, rad, one per joint. auto: 1.1 x the per-joint maximum IAE over the
# non-diverged of 1000 gain vectors drawn uniformly in the search box (numpy default_rng(0)), rounded
# up to 3 significant digits, at least 1e-6 (puma_bench.problem.problem.derived_reference), so that
# practically every non-diverged solution dominates it; or a list of n numbers.
hv_reference: auto
