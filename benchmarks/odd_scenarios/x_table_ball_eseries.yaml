# A table-top drawing with a ball lying on its path: the ball appears after teaching
# (demonstration.obstacles: absent), 10 mm above the table on 15 mm on the robot side of the recording-0 path at 60 % of
# the drawing.  The BLS nodes must bend the drawing around it locally (shape_preservation_m
# under 2 mm away from it), keep d_min_m with the whole arm and still press as taught.
demonstration:
  shape: GShape
  n_demos: 1
  duration_s: 10.0
  obstacles: absent
board:
  center: [0.45, 0.10, 0.05]
  normal: [0.0, 0.0, 1.0]
  drawing_width_m: 0.20
force:
  goal_N: 10.0
obstacles:
  - {center: [0.336, 0.056, 0.06], radius: 0.03}
d_min_m: 0.06
robot:
  q0: [0.2, -1.0, 1.5, -2.07, -1.57, 0.0]   # elbow up, the pen pointing down at the table
seed: 0
# The avoidance is what this case tests: the ideal sensing at the 2 ms control period (a real
# profile's identification and slower loop add nothing here; tests/test_sensing.py has them).
sensing:
  profile: e-series
control:
  period_s: null
# The table is where it is assumed (this case tests the detour, not the touch-down): a small
# stated uncertainty keeps the approach's search short.
force_layer:
  surface_offset_uncertainty_m: 0.002
  surface_tilt_uncertainty_deg: 0.5
