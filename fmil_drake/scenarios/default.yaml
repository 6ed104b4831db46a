# The default scenario: the paper's whiteboard drawing (see docs/DESIGN.md).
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
obstacles: []
d_min_m: 0.06
seed: 0
