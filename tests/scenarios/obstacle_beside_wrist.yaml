# Reproduces: an obstacle the pen-tip path clears by far more than d_min_m, but that the arm's
# forearm and wrist pass through during the demonstration (the product only checks the tip path).
# Default board and drawing; sphere 0.18 m in front of the board, below-left of the drawing,
# where the wrist hangs (the wrist is ~0.095 m below and ~0.2 m behind the pen tip).
# Measured (Drake signed distances along the demonstration's joint path: teacher path ->
# tip_path_to_joint_trajectory from the demonstration's q_start; 6 s drawing, recording 0):
#   tip POINT path to the sphere: min 168.6 mm (t = 2.89 s); start 345.5 mm, goal 254.1 mm
#   pen/holder +73.6 mm (t = 2.89 s), pen/tip > 160 mm          -> the pen clears d_min (60 mm)
#   forearm_link_collision_1  -44.0 mm (t = 2.69 s)   <- penetration
#   wrist_1_link_collision_0  -43.8 mm (t = 2.70 s)   <- penetration
#   wrist_2_link_collision_0  -11.2 mm (t = 2.90 s)   <- penetration
#   wrist_3_link_collision_0  +36.7 mm (t = 2.89 s)   <- inside d_min
#   upper_arm_link +251 mm, shoulder/base > 250 mm
# Run (before the checks): exit 0 in 11.2 s; path_min_obstacle_distance 0.170 m (tip path only),
#   min_obstacle_distance -0.0021 m, joint_tracking_error_max 6.11 rad, tip_path_error 0.121 m,
#   force_tracking_rmse 565 N (true force up to 22 kN), max_torque_ratio 1.0 on every joint.
#   Simulated demo: forearm/wrist_1 pressed against the sphere (0.0 mm) around t = 2.3 s.
#   With the checks: exit 2, "ur5 forearm_link goes 44.2 mm into obstacles[0] ... t = 2.70 s"
#   (the teacher's stroke is now eased in and out: times and depths moved slightly).
demonstration:
  shape: GShape
  n_demos: 1
  duration_s: 6.0
board:
  center: [0.45, 0.10, 0.45]
  normal: [-1.0, 0.0, 0.0]
  drawing_width_m: 0.20
force:
  goal_N: 10.0
obstacles:
  - {center: [0.27, 0.21, 0.27], radius: 0.04}
d_min_m: 0.06
seed: 0
