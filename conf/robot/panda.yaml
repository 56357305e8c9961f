# Franka Emika Panda: 7 revolute arm joints; the two finger joints (prismatic) are locked at 0 with
# Pinocchio's buildReducedModel. URDF from example-robot-data (panda_description).
# Data in the URDF: joint damping 0.003 N m s/rad (used as viscous friction). Assumed: armature 0.1 kg m^2
# per joint (see ur5.yaml); Coulomb friction 1% of each joint's effort limit (symmetric).
name: panda
source: urdf
urdf: panda_description/urdf/panda.urdf
joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
end_effector: panda_hand_tcp
gravity: [0.0, 0.0, -9.81]
armature: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]   # kg m^2, assumed (see above)
friction:
  viscous: from_urdf          # <dynamics damping>
  coulomb_pos: [0.87, 0.87, 0.87, 0.87, 0.12, 0.12, 0.12]
  coulomb_neg: [-0.87, -0.87, -0.87, -0.87, -0.12, -0.12, -0.12]
torque_limits: from_urdf      # [87, 87, 87, 87, 12, 12, 12] N m
# The drives' torque-rate limit, N m/s: libfranka's kMaxTorqueRate (include/franka/rate_limiting.h:
# 1000 per joint, less kLimitEps = 1e-3 as a tolerance), what the Franka Control Interface accepts;
# libfranka's limitRate clips each command's change to it. Applied per control period in the
# digital loop (a change of at most 1000 x dt = 10 N m per 10 ms period; the 1 kHz ramp inside the
# period is not modelled). Approximation: the FCI limits the user's command, which excludes the
# gravity torque the robot adds itself; here the limit acts on the whole computed torque (gravity
# changes smoothly along the trajectory, by < 10 N m per period on a stable loop).
# Without it, on this light arm (12 N m on a wrist of ~0.1 kg m^2) a nominally unstable loop
# chatters from limit to limit and tracks well, so the front would be made of chattering,
# chaotic loops whose IAE the RK4 step size governs (python -m puma_bench.validity, 2026-12-16:
# 5-8 % change with the substeps doubled, the whole front at spectral radius 1.5-1.8).
torque_rate_limits: [1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0]
rated_payload: 3.0            # kg (Franka data sheet)
# Each joint moves 0.6-1.0 rad in 1 s (peak <= 1.9 rad/s, under the 2.175 / 2.61 rad/s limits),
# inside the joint limits (joint 4 stays in [-3.07, -0.07], joint 6 in [-0.02, 3.75]).
trajectories:
  all_joints:              # every joint moves
    q_initial_deg: [-30.0, -20.0, -20.0, -130.0, -30.0, 80.0, 0.0]
    q_final_deg: [25.0, 30.0, 25.0, -80.0, 25.0, 130.0, 50.0]
    duration: 1.0
