# PUMA 560: kinematics and dynamics as data; puma_bench.model.robots builds the pinocchio.Model from it.
#
# Sources
#   [AKB86] B. Armstrong, O. Khatib, J. Burdick, "The explicit dynamic model and inertial parameters
#           of the PUMA 560 arm", Proc. IEEE ICRA 1986, pp. 510-518.
#   [CA94]  P. I. Corke, B. Armstrong-Helouvry, "A search for consensus among model parameters
#           reported for the PUMA 560 robot", Proc. IEEE ICRA 1994, pp. 1608-1613.
#   [RTB]   P. Corke, Robotics Toolbox: mdl_puma560.m (MATLAB) / roboticstoolbox.models.DH.Puma560
#           (Python) -- the set below, copied value by value (standard DH, SI units).
# Conventions: standard (distal) Denavit-Hartenberg, link i frame = frame(i-1) . Rz(theta_i) Tz(d_i)
# Tx(a_i) Rx(alpha_i). Centres of mass and inertias are expressed in the link's own DH frame i; the
# inertia tensor is about the centre of mass. Motor data are on the motor side; the model uses
#   armature           = G^2 Jm               (kg m^2, reflected rotor inertia)
#   viscous friction   = G^2 B                (N m s/rad, link side)
#   Coulomb friction   = |G| Tc+ , |G| Tc-    (N m, link side; Tc- < 0 acts for negative velocity)
# exactly as the toolbox's Link.friction does.
name: puma560
source: dh            # built from the table below (not a URDF)
end_effector: flange  # frame added at DH frame 6's origin; carries the payload
gravity: [0.0, 0.0, -9.81]   # m/s^2, world z up (RTB: gravity = [0 0 9.81] as an acceleration of the base)
dh:                   # one row per joint, all revolute
  d:     [0.0, 0.0, 0.15005, 0.4318, 0.0, 0.0]              # m
  a:     [0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0]               # m
  alpha: [1.5707963267948966, 0.0, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966, 0.0]  # rad
  offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]                   # rad
mass: [0.0, 17.4, 4.8, 0.82, 0.34, 0.09]                     # kg [AKB86]/[CA94]
com:                                                         # m, in link frame i [RTB]
  - [0.0, 0.0, 0.0]
  - [-0.3638, 0.006, 0.2275]
  - [-0.0203, -0.0141, 0.070]
  - [0.0, 0.019, 0.0]
  - [0.0, 0.0, 0.0]
  - [0.0, 0.0, 0.032]
inertia:                                                     # kg m^2 about the COM: [Ixx, Iyy, Izz, Ixy, Iyz, Ixz]
  - [0.0, 0.35, 0.0, 0.0, 0.0, 0.0]
  - [0.13, 0.524, 0.539, 0.0, 0.0, 0.0]
  - [0.066, 0.086, 0.0125, 0.0, 0.0, 0.0]
  - [1.8e-3, 1.3e-3, 1.8e-3, 0.0, 0.0, 0.0]
  - [0.3e-3, 0.4e-3, 0.3e-3, 0.0, 0.0, 0.0]
  - [0.15e-3, 0.15e-3, 0.04e-3, 0.0, 0.0, 0.0]
# Published inertias that no rigid body has, kept as published so that the model is the literature's
# (and [RTB]'s, which the tests compare against): the robot file check (puma_bench.core.robot_schema)
# refuses a link's inertia that is not positive definite (the zero tensor for a massless link) or whose
# principal moments break the triangle inequality I1 + I2 >= I3, unless the link is listed here with the
# rules it waives and why. A negative principal moment is never waived. Links are numbered from 1.
inertia_exceptions:
  - link: 1
    waive: [positive_definite, triangle_inequality]
    reason: >-
      [AKB86]/[CA94] give link 1 only its moment about joint 1's axis (Iyy of DH frame 1, 0.35 kg m^2);
      its mass and other moments are unpublished (0 in [RTB]). Joint 1 turns about the fixed vertical
      axis and the centre of mass is on it, so no other component of link 1 enters any joint torque:
      the body is that one moment, a rotor inertia.
  - link: 3
    waive: [triangle_inequality]
    reason: >-
      Link 3's moments as published in [AKB86] and kept in [CA94]'s consensus set and [RTB] (Ixx 0.066,
      Iyy 0.086, Izz 0.0125 kg m^2, principal in DH frame 3): 0.0125 + 0.066 < 0.086, which no rigid
      body has. Kept so that the model is the published one that results are compared with; a simulator
      that checks rigid bodies refuses it (MuJoCo's compiler: "inertia must satisfy A + B >= C").
motor_inertia: [200.0e-6, 200.0e-6, 200.0e-6, 33.0e-6, 33.0e-6, 33.0e-6]   # Jm, kg m^2 [CA94]
gear_ratio: [-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686]  # G [CA94]
viscous_friction: [1.48e-3, 0.817e-3, 1.38e-3, 71.2e-6, 82.6e-6, 36.7e-6]  # B, N m s/rad motor side [CA94]
coulomb_friction_pos: [0.395, 0.126, 0.132, 11.2e-3, 9.26e-3, 3.96e-3]     # Tc+, N m motor side [CA94]
coulomb_friction_neg: [-0.435, -0.071, -0.105, -16.9e-3, -14.5e-3, -10.5e-3]  # Tc-, N m motor side [CA94]
joint_limits_deg:                                           # [RTB] qlim
  lower: [-160.0, -45.0, -225.0, -110.0, -100.0, -266.0]
  upper: [160.0, 225.0, 45.0, 170.0, 100.0, 266.0]
# Joint torque limits (link side), N m: the values commonly cited for the PUMA 560 (e.g. in
# computed-torque benchmark studies derived from [AKB86] motor peak torques x gear ratio).
torque_limits: [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]
# torque_rate_limits (N m/s): none published for this arm's drives, so none is modelled.
rated_payload: 2.5    # kg, Unimation PUMA 560 rated payload (used by the `realistic` scenario)
# Reference trajectories (quintic from qi to qf in `duration` s); a scenario names one.
trajectories:
  # The paper's (Benzater & Chouraqui, section 5.1). Joints 4 and 6 do not move (qi = qf = 0), and
  # qf of joint 2 (-60 deg) lies beyond the PUMA 560's -45 deg limit (joint_limits_deg above).
  paper:
    q_initial_deg: [-20.0, 60.0, -120.0, 0.0, -30.0, 0.0]
    q_final_deg: [20.0, -60.0, -60.0, 0.0, 30.0, 0.0]
    duration: 1.0     # s (tf)
  # Every joint moves, within its limits with >= 15 deg to spare: the paper's moves of joints 1, 3
  # and 5 (40, 60, 60 deg), joint 2 from 60 to -30 deg (90 deg, the paper's direction, stopping
  # 15 deg short of the -45 deg limit), and the wrist joints 4 and 6 by 80 and 90 deg (a wrist
  # re-orientation, so that their IAE objectives measure tracking, not coupling residue).
  all_joints:
    q_initial_deg: [-20.0, 60.0, -120.0, -40.0, -30.0, -45.0]
    q_final_deg: [20.0, -30.0, -60.0, 40.0, 30.0, 45.0]
    duration: 1.0     # s
# The paper's hand-tuned gains (Table 1, from its ref. [16]); outside the [0, 100] search box.
reference_gains:
  paper_table1:
    kp: [700.0, 1100.0, 400.0, 40.0, 30.0, 40.0]
    kd: [20.0, 20.0, 20.0, 5.0, 5.0, 5.0]
