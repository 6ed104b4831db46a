# Reproduces: a pressing-force goal of 300 N, at the edge of the UR5's effort limits
# (150, 150, 150, 28, 28, 28 N m; plant.GetEffortUpperLimits()).
# Measured (static: -gravity torque - J_tip^T (F n), F = the teacher's force profile, along the
# demonstration's joint path):
#   recording 0 (this file, n_demos 1): worst wrist_1_joint, |tau|/limit = 0.96 (26.8 of 28 N m,
#   F = 328.5 N: the profile peaks at 1.114 x goal); recording 1 (n_demos >= 2): 1.015 (over).
#   Largest goal under the limits along the path: 313 N (rec 0), 296 N (rec 1), 380 N (rec 2);
#   constant force at the drawing's start pose: 343 N (wrist_1); at READY_Q0: 954 N (wrist_1).
#   At the default 10 N the static ratio is 0.107.
# Run (before the checks): exit 0 in 10.9 s; force_tracking_rmse 38.5 N (true force up to 434 N),
#   max_torque_ratio 1.0 (wrist_1 saturated in the reproduction; 0.92 in the demo),
#   joint_tracking_error_max 0.175 rad, observer_force_rmse 2.29 N, min_obstacle_distance 0.0606 m.
#   With the checks: exit 2, "needs 27 N m at wrist_1_joint at t = 4.79 s (95 % ...; at most 90 %)"
#   (95 %, not 96 %: the teacher's stroke is now eased in and out, docs/DESIGN.md).
demonstration:
  shape: GShape
  n_demos: 1
  duration_s: 6.0
board:
  center: [0.45, 0.10, 0.45]
  normal: [-1.0, 0.0, 0.0]
  drawing_width_m: 0.20
force:
  goal_N: 300.0
obstacles:
  - {center: [0.45, 0.175, 0.6], radius: 0.05}
  - {center: [0.425, 0.275, 0.275], radius: 0.05}
d_min_m: 0.06
seed: 0
