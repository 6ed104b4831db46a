# The packaged cleaning scenario (fmil_drake/scenarios/cleaning.yaml) with one demonstration and
# a light force (force.goal_N 4).  docs/RESULTS.md, "Cleaning (issue 15)"; add rbfnn: {latency_compensation: false}
# for the rows without the controller's latency compensation.
board:
  center:
  - 0.55
  - 0.1
  - 0.0
  normal:
  - 0.0
  - 0.0
  - 1.0
checks:
  force_rmse_fraction: 0.0
  min_contact_fraction: 0.98
cleaning:
  pattern: zigzag
  region_m:
  - 0.16
  - 0.1
demonstration:
  duration_s: 24.0
  n_demos: 1
force:
  goal_N: 4.0
force_layer:
  admittance_gain: 0.004
  max_offset_m: 0.03
  max_speed: 0.02
  nominal_stiffness_N_per_m: 2500.0
  search_speed: 0.02
  standoff_m: 0.015
identification:
  press_depth_m: 0.006
  press_standoff_m: 0.005
rbfnn:
  latency_compensation: true
reproduction:
  board_offset_m: -0.008
  board_tilt_deg: 4.0
robot:
  q0:
  - 0.458
  - -1.61
  - -2.071
  - -1.031
  - 1.571
  - 0.0
seed: 0
sensing:
  profile: e-series
task: cleaning
