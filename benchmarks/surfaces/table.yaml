# A table-top drawing (the pen pointing down, elbow up), no obstacles: the base of
# table_sweep.yaml, force control on a table nobody measured.
demonstration:
  shape: GShape
  n_demos: 1
  duration_s: 10.0
board:
  center: [0.45, 0.10, 0.05]
  normal: [0.0, 0.0, 1.0]
  drawing_width_m: 0.20
force:
  goal_N: 10.0
obstacles: []
robot:
  q0: [0.2, -1.0, 1.5, -2.07, -1.57, 0.0]
seed: 0
