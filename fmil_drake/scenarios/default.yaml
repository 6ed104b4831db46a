# The default scenario: the paper's whiteboard drawing (Sec. 5.1) with its two obstacles.
# The teacher draws 3 human recordings of the LASA "GShape" on the board, pressing about
# 10 N; the robot learns the skill and draws it again around the obstacles.
demonstration:
  shape: GShape
  n_demos: 3
  duration_s: 30.0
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
# A real controller's sensing (fmil_drake/world/sensing.py): joint friction, current-based torque,
# encoders, noise, 2-cycle latency at 500 Hz, an observer model a few % off.
sensing:
  profile: e-series
