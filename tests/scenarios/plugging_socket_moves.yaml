# The packaged plugging scenario (fmil_drake/scenarios/plugging.yaml: the default e-series
# sensing) with the socket moved 2 cm along the panel during the approach: perception tells
# the online skill the new socket at 2 s (its goal input; the real socket stands there), the
# goal dynamics take the approach there and the force layer's insertion seats the plug in it.
# docs/RESULTS.md, "Events".
task: plugging
plugging:
  socket_offset_m: [0.0, 0.0]
  reproduction_socket_offset_m: [0.05, 0.0]
  reproduction_socket_rotation_deg: 10.0
demonstration:
  n_demos: 2
  duration_s: 8.0
  obstacles: absent
board:
  center: [0.45, 0.10, 0.45]
  normal: [-1.0, 0.0, 0.0]
force:
  goal_N: 8.0
obstacles:
  - {center: [0.3035, -0.0368, 0.4836], radius: 0.01}
d_min_m: 0.02
seed: 0
events:
  - {at_s: 2.0, goal_moves: {shift_m: [0.0, 0.02, 0.0]}}
