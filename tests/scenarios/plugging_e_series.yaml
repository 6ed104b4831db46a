# The packaged plugging scenario (fmil_drake/scenarios/plugging.yaml: the default e-series
# sensing) with the socket really 2 mm off where the skill is told (a camera error beyond the
# chamfer's 1.5 mm): the force layer's guarded entry, lateral compliance and search seat the
# plug (the task's defaults; nothing here is tuning).  docs/RESULTS.md, "Plugging".
task: plugging
plugging:
  socket_offset_m: [0.0, 0.0]
  reproduction_socket_offset_m: [0.05, 0.0]
  reproduction_socket_rotation_deg: 10.0
  socket_position_error_m: [0.002, 0.0]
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
