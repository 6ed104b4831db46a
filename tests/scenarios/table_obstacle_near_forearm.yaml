# A table-top drawing (the pen pointing down) with a ball beside the forearm of the arm's
# start posture from robot.q0 (elbow up, wrist 1 outboard): that posture puts the forearm
# about 10 mm from the ball, inside d_min_m.  The other wrist branch (wrist 1 inboard, the
# elbow higher) keeps the whole arm over 100 mm from it along the whole drawing: the start
# posture must be found, not given (issue 24, item 2).
demonstration:
  shape: GShape
  n_demos: 1
  duration_s: 6.0
board:
  center: [0.45, 0.10, 0.05]
  normal: [0.0, 0.0, 1.0]
  drawing_width_m: 0.20
force:
  goal_N: 10.0
obstacles:
  - {center: [0.64, -0.19, 0.27], radius: 0.03}
d_min_m: 0.06
robot:
  q0: [0.2, -1.0, 1.5, -2.07, -1.57, 0.0]   # elbow up, the pen pointing down at the table
seed: 0
