# The packaged default scenario with the controller's latency compensation on, its state
# prediction's mass matrix scheduled along the planned joint trajectory, and the force layer's
# admittance halved (docs/RESULTS.md, "Latency compensation with a scheduled mass matrix").
# The same as fmil_drake/scenarios/default.yaml otherwise.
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
sensing:
  profile: e-series
rbfnn:
  latency_compensation: true
  predictor_knot_spacing_s: 0.1
force_layer:
  admittance_gain: 5.0e-4
