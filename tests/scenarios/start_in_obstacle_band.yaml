# Reproduces: the drawing's start point lies within d_min_m (0.06 m) of a sphere obstacle (no
# path refinement can move the start; the obstacle is otherwise off the drawing).
# Sphere centre = the recording-0 start point [0.45, 0.013, 0.548] + [-0.03, -0.07, 0.0].
# Measured (Drake signed distances along the demonstration's joint path, 6 s, recording 0):
#   start point to the sphere surface: 35.9 mm (< 60 mm), at t = 0; this is also the minimum of
#   the whole tip path; goal point 125.5 mm
#   pen/holder +20.7 mm, wrist_3_link +54.8 mm, wrist_2_link +55.5 mm (all at t = 0)
# Run (before the checks): exit 1 in 6.4 s with a Python traceback after the demonstration
#   (uncaught ObstacleAvoidanceError: "the start ... is closer than d_min=0.075 m").
#   With the checks: exit 2, "the drawing's start [0.45, 0.013, 0.548] m is 36 mm from the
#   obstacle's surface; the tool tip must keep ... 75 mm".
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
  - {center: [0.42, -0.057, 0.548], radius: 0.04}
d_min_m: 0.06
seed: 0
