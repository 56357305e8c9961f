# Universal Robots UR10 (6 revolute joints), URDF from example-robot-data (ur_description).
# Assumptions as for ur5.yaml (no rotor or friction data in the URDF): armature 0.1 kg m^2 per joint (see ur5.yaml); viscous and
# Coulomb friction 1% of each joint's effort limit.
name: ur10
source: urdf
urdf: ur_description/urdf/ur10_robot.urdf
joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
end_effector: tool0
gravity: [0.0, 0.0, -9.81]
armature: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]   # kg m^2, assumed (see above)
friction:
  viscous: [3.3, 3.3, 1.5, 0.54, 0.54, 0.54]
  coulomb_pos: [3.3, 3.3, 1.5, 0.54, 0.54, 0.54]
  coulomb_neg: [-3.3, -3.3, -1.5, -0.54, -0.54, -0.54]
torque_limits: from_urdf     # [330, 330, 150, 54, 54, 54] N m
# torque_rate_limits (N m/s): none published for this arm's drives, so none is modelled.
rated_payload: 10.0          # kg (UR10 data sheet)
# Base and shoulder move 50 deg (peak 94 deg/s, under the UR10's 120 deg/s), the others 60-80 deg.
trajectories:
  all_joints:              # every joint moves
    q_initial_deg: [-25.0, -100.0, 60.0, -50.0, -45.0, -30.0]
    q_final_deg: [25.0, -50.0, 120.0, -120.0, 35.0, 40.0]
    duration: 1.0
