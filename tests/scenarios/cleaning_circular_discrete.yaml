# The packaged circular cleaning (fmil_drake/scenarios/cleaning_circular.yaml) with the rhythm
# off (skill.rhythm.enabled: false, no loop changes): the discrete DMPs learn the whole circular
# stroke, and 36 s of wiping stretches it.  docs/RESULTS.md, "Continuous wiping with a rhythm".
baseline:
  approach_standoff_m: 0.02
  approach_time_s: 2.0
  damping_ratio: 1.0
  hold_time_s: 5.0
  kp:
  - 400.0
  - 400.0
  - 300.0
  - 60.0
  - 60.0
  - 10.0
  ramp_time_s: 1.0
  touch_time_s: 1.0
board:
  center:
  - 0.55
  - 0.1
  - 0.0
  drawing_width_m: 0.2
  normal:
  - 0.0
  - 0.0
  - 1.0
checks:
  force_rmse_floor_N: 1.0
  force_rmse_fraction: 0.0
  max_estimate_rmse_N: 1.0
  max_joint_error_rad: 0.01
  max_saturated_fraction: 0.01
  max_shape_deviation_m: 0.01
  max_tip_path_error_m: 0.005
  min_contact_fraction: 0.98
  min_demo_contact_fraction: 0.95
  path_stride_s: 0.01
  saturation_ratio: 0.999
  surface_clearance_m: 0.0
  torque_fraction: 0.9
cleaning:
  circle_radius_m: 0.02
  coverage_cell_m: 0.002
  coverage_force_N: 3.0
  edge_inset_fraction: 0.6
  min_coverage_fraction: 0.95
  pad_diameter_m: 0.05
  pattern: circular
  region_m:
  - 0.16
  - 0.1
  spacing_jitter: 0.15
  speed_jitter: 0.2
  stroke_spacing_m: 0.025
  turn_slowdown_m: 0.01
control:
  period_s: null
d_min_m: 0.06
demonstration:
  duration_s: 24.0
  n_demos: 3
  obstacles: avoid
  shape: GShape
force:
  goal_N: 10.0
force_layer:
  admittance_gain: 0.004
  contact_threshold_N: 0.3
  force_feedback: true
  identified_stiffness: true
  lift_time_s: 0.1
  max_offset_m: 0.03
  max_speed: 0.02
  nominal_stiffness_N_per_m: 2500.0
  search_delay_s: 0.05
  search_speed: 0.02
  standoff_m: 0.015
  touch_force_N: 1.0
force_profile:
  harmonics: 3
  level_spread: 0.05
  lift_off_m: 0.002
  ramp_in_fraction: 0.08
  ramp_out_fraction: 0.08
  speed_ramp_fraction: 0.02
  variation: 0.12
identification:
  amplitude_rad:
  - 0.15
  - 0.15
  - 0.15
  - 0.2
  - 0.2
  - 0.3
  board_clearance_m: 0.5
  damping_ratio: 1.0
  duration_s: 20.0
  fit_offset: false
  frequencies_hz:
  - 0.11
  - 0.23
  - 0.41
  kp:
  - 800.0
  - 800.0
  - 600.0
  - 120.0
  - 60.0
  - 10.0
  payload: true
  press: true
  press_bins: 40
  press_depth_m: 0.006
  press_duration_s: 3.0
  press_min_force_N: 2.0
  press_standoff_m: 0.005
  settle_s: 1.0
  work_area_fraction: 1.0
  work_points: 25
kalman:
  derive_from_sensing: true
  jerk_psd: 1000.0
  measurement_std_N: 0.4
  observer_lag_rate: null
observer:
  gains:
  - 150.0
  - 150.0
  - 150.0
  - 150.0
  - 150.0
  - 150.0
  integration: trapezoidal
  max_damping: 0.02
  singular_threshold: 0.05
obstacles: []
rbfnn:
  adaptation_bandwidth: 100.0
  barrier_clip: 0.99
  bias_node: true
  compensated_delay_cycles: 0.0
  effort_limits:
  - 150.0
  - 150.0
  - 150.0
  - 28.0
  - 28.0
  - 28.0
  iota:
  - 0.02
  - 0.02
  - 0.02
  - 0.02
  - 0.02
  - 0.02
  latency_compensation: true
  leak_rate: 10.0
  max_adaptation_per_period: 0.4
  min_half_range:
  - 0.05
  - 0.05
  - 0.2
  min_width: 0.5
  n_centres: 48
  p1: null
  p1_ratio: 0.15
  p2: null
  p2_ratio: 0.6
  placement_samples: 4000
  predictor_knot_spacing_s: null
  w_bar: null
  w_bar_ratio: 1.25
  width_factor: 2.0
reproduction:
  approach_s: 1.5
  board_offset_m: -0.008
  board_tilt_deg: 4.0
  clearance_margin_m: 0.005
  controller: adaptive
  duration_s: 36.0
  force_control: true
  force_goal_N: null
  obstacle_refinement: true
  retreat_s: 0.5
  rhythm:
    amplitude: 1.0
    change_s: 1.0
    changes: []
    frequency_scale: 1.0
  scale: 1.0
  shift_m:
  - 0.0
  - 0.0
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
  com_error_m: null
  coulomb_friction: null
  coulomb_zone_rad_s: null
  current_noise_A: null
  current_resolution_A: null
  encoder_resolution_rad: null
  friction_compensation: null
  friction_feedforward: null
  friction_model_error: null
  friction_model_file: null
  friction_offset: null
  latency_cycles: null
  mass_error: null
  profile: e-series
  stribeck_ratio: null
  stribeck_velocity_rad_s: null
  tare_s: null
  torque_constant: null
  velocity_noise_rad_s: null
  viscous_friction: null
sensor_noise:
  q_std: 0.0
  v_std: 0.0
simulation:
  contact_model: point
  discrete_contact_approximation: sap
  time_step: 0.001
skill:
  alpha: 60.0
  avoidance:
    activation: tanh
    anchored: false
    enhancement_scale: 2.0
    feature_width: 1.0
    include_features: true
    initial_nodes: 1
    max_nodes: 60
    n_features: 20
    nodes_per_step: 1
    regularization: 1.0e-12
    seed: 0
  basis_width: 1.0
  beta: 15.0
  d_min: 0.06
  detour:
    check_stride: 20
    feature_density: 40.0
    feature_width: 1.5
    gradient_step_m: 0.0001
    margin_doublings: 3
    max_iterations: 60
    max_push_gain: 3.0
    min_features_per_window: 24
    patience_gain_m: 0.0005
    patience_nodes: 15
    shape_tolerance_m: 0.001
    smoothing_m: 0.02
    step_fraction: 0.7
    target: detour
    target_margin_m: 0.003
    window_padding: 0.01
    window_threshold_m: 0.0001
  force_alpha: 60.0
  force_beta: 15.0
  n_basis: 200
  regularization: 1.0e-09
  reproduction:
    activation: tanh
    anchored: false
    enhancement_scale: 4.0
    feature_width: 1.0
    include_features: true
    initial_nodes: 1
    max_nodes: 15
    n_features: 20
    nodes_per_step: 1
    regularization: 1.0e-06
    seed: 0
  reproduction_nodes: 15
  require_clearance: true
  rhythm:
    alpha: 25.0
    beta: 6.25
    enabled: false
    fade_periods: 1.0
    max_period_s: 10.0
    min_period_s: 0.2
    n_basis: 50
    phase_bins: 200
    width: 2.5
  s_end: 0.01
  samples_per_basis: 10
  seed: 0
  spatial_scaling: uniform
  steering:
    beta: 6.366197723675814
    gamma: 1000.0
    influence_m: 0.05
    margin_m: 0.01
    max_gain_doublings: 8
    n_steps: 3000
    phi_min: 0.001
    repulsion: 1.0
    repulsion_range_m: 0.05
  style:
    energy: 0.999
    max_components: null
    regularization: 1.0e-09
  table_per_basis: 32
  time_alignment: none
task: cleaning
teacher:
  axial_damping: 0.05
  force_feel_rate: 20.0
  joint_damping:
  - 1.0
  - 1.0
  - 0.5
  - 0.1
  - 0.1
  - 0.01
  max_period_s: 0.002
  normal_damping: 15.0
  normal_stiffness: 400.0
  obstacle_clearance_m: 0.005
  orientation_damping: 0.5
  orientation_stiffness: 40.0
  posture_stiffness: 2.0
  tangential_damping: 30.0
  tangential_stiffness: 4000.0
