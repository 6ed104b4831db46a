# Should pass: the default scenario (board, drawing, force, both obstacles unchanged), shortened
# to one 6 s demonstration.
# Run: exit 0 (10.5 s before the checks, 15.4 s with them; status ok, failures []):
#   observer_force_rmse 0.104 N, force_tracking_rmse 0.37 N, contact_fraction 0.989,
#   tip_path_error 0.1 mm, joint_tracking_error_max 0.0004 rad, max_torque_ratio 0.130,
#   min_obstacle_distance 0.0699 m, path_min_obstacle_distance 0.078 m.
# Note: its demonstration (like the default's) takes the pen holder 9.1 mm from obstacles[0]
#   (tip point 16.2 mm, t = 1.29 s); only the reproduction keeps d_min_m.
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
  - {center: [0.45, 0.175, 0.6], radius: 0.05}
  - {center: [0.425, 0.275, 0.275], radius: 0.05}
d_min_m: 0.06
seed: 0
