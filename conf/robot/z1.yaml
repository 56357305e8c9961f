# Unitree Z1: 6 revolute arm joints; the gripper joint is locked at 0 (buildReducedModel).
# URDF from example-robot-data (z1_description). Data in the URDF: joint damping (viscous friction)
# and friction (Coulomb, symmetric) -- used as given. Assumed: armature 0.1 kg m^2 per joint (see ur5.yaml).
name: z1
source: urdf
urdf: z1_description/urdf/z1.urdf
joints: [joint1, joint2, joint3, joint4, joint5, joint6]
end_effector: link06
gravity: [0.0, 0.0, -9.81]
armature: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]   # kg m^2, assumed (see above)
friction:
  viscous: from_urdf          # <dynamics damping>: [1, 2, 1, 1, 1, 1] N m s/rad
  coulomb_pos: from_urdf      # <dynamics friction>: [1, 2, 1, 1, 1, 1] N m
  coulomb_neg: from_urdf      # the negative of it
torque_limits: from_urdf      # [30, 60, 30, 30, 30, 30] N m
# torque_rate_limits (N m/s): none published for this arm's drives, so none is modelled.
rated_payload: 2.0            # kg (Unitree Z1 data sheet)
# Each joint moves 30-60 deg in 1 s inside the limits (joint 2 in [0, 170] deg, joint 3 in [-165, 0]).
trajectories:
  all_joints:              # every joint moves
    q_initial_deg: [-30.0, 30.0, -60.0, -20.0, -30.0, -40.0]
    q_final_deg: [30.0, 80.0, -20.0, 30.0, 30.0, 20.0]
    duration: 1.0
