# Reproduces: a table-top board (normal +z) whose near edge cuts through the UR5's shoulder at
# the start pose, while the drawing itself is reachable.
# Board collision box 0.9 x 0.7 x 0.02 m (models/whiteboard/whiteboard.sdf): on a table its
# surface-y (0.7 m) runs along world x, so the near edge is at x = 0.403 - 0.35 = 0.053 m, inside
# the shoulder's vertical cylinder (shoulder_link_collision_0, r = 0.06 m, z 0..0.094 m).
# Measured (Drake, SceneGraph ComputePointPairPenetration at the demonstration's q_start =
# [0.0438, -1.8607, -2.0547, -0.7971, 1.5708, 0.0], pen tip at [0.501, -0.087, 0.020]):
#   shoulder_link/shoulder_link_collision_0 vs whiteboard::writing_surface: 7.0 mm penetration,
#   the same all along the demonstration (the cylinder is pan-invariant); no other unfiltered pair.
#   (base_link also overlaps the box by 20 mm, but base_link and the board are both welded to the
#   world, so Drake filters that pair; a signed-distance query that ignores filters reports -20 mm.)
#   Next nearest: upper_arm_link_collision_1 +22.8 mm, shoulder_link_collision_1 +23.8 mm.
# robot.q0 is an elbow-up, pen-down guess for a table board (READY_Q0 suits the wall board).
# Run (fmil-drake run, before the pre-flight checks landed): exit 0 in 17.5 s; observer_force_rmse
#   10.8 N, force_tracking_rmse 15.6 N, contact_fraction 0.35, max_torque_ratio 1.0 (saturated),
#   demo tip off the teacher's path by up to 42 mm, true force up to 47 N in the reproduction.
#   The same table board moved to x = 0.42 (no cut): rmse 0.11 N / 0.44 N, contact 1.0, torque 0.23.
#   With the checks now in the working tree: exit 2, "board.center: the work surface cuts ur5
#   shoulder_link by 7.0 mm at the start pose".
demonstration:
  shape: GShape
  n_demos: 1
  duration_s: 6.0
board:
  center: [0.403, 0.0, 0.02]
  normal: [0.0, 0.0, 1.0]
  drawing_width_m: 0.20
force:
  goal_N: 10.0
robot:
  q0: [0.0, -1.0, -1.8, -1.9, 1.5708, 0.0]
obstacles: []
d_min_m: 0.06
seed: 0
