# Universal Robots UR5 (6 revolute joints), URDF from example-robot-data (ur_description).
# Assumptions where the URDF has no data (its <dynamics damping="0" friction="0"/>):
#   armature: 0.1 kg m^2 per joint (reflected rotor inertia G^2 Jm; the URDF has none). The order of
#             magnitude of geared arms (PUMA 560: 0.17-2.3); it also keeps the smoothed Coulomb
#             friction's stiffness / inertia within RK4's stability at h = 5 ms on light wrists.
#   friction: viscous 1% and Coulomb 1% of the joint's effort limit (per rad/s, N m), symmetric --
#             a generic small joint friction so that the `realistic` scenario has friction to reject;
#             not identified values.
name: ur5
source: urdf
urdf: ur_description/urdf/ur5_robot.urdf     # inside example-robot-data's robots/ folder
joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
end_effector: tool0                           # frame carrying the payload
gravity: [0.0, 0.0, -9.81]
armature: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]   # kg m^2, assumed (see above)
friction:
  viscous: [1.5, 1.5, 1.5, 0.28, 0.28, 0.28]            # N m s/rad
  coulomb_pos: [1.5, 1.5, 1.5, 0.28, 0.28, 0.28]        # N m
  coulomb_neg: [-1.5, -1.5, -1.5, -0.28, -0.28, -0.28]  # N m
torque_limits: from_urdf     # effort limits: [150, 150, 150, 28, 28, 28] N m
# torque_rate_limits (N m/s): none published for this arm's drives, so none is modelled.
rated_payload: 5.0           # kg (UR5 data sheet)
# Every joint moves 40-80 deg in 1 s (peak speed 1.875 D/tf <= 150 deg/s, under the UR5's 180 deg/s),
# inside the joint limits, from an elbow-up posture above the table.
trajectories:
  all_joints:              # every joint moves
    q_initial_deg: [-40.0, -110.0, 70.0, -60.0, -50.0, -40.0]
    q_final_deg: [30.0, -60.0, 120.0, -120.0, 30.0, 40.0]
    duration: 1.0
