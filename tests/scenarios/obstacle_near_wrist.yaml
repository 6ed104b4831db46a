# An obstacle beside the wrist's path, 185 mm from the pen tip's path: only whole-arm
# clearance sees it.  Taught without it (demonstration.obstacles: absent: it appears for the
# reproduction), so the learned path would drive the wrist 8 mm into it; the BLS nodes must
# bend the drawing until the whole arm keeps d_min_m (tests/test_avoidance.py).
demonstration:
  shape: GShape
  n_demos: 1
  duration_s: 12.0
  obstacles: absent
board:
  center: [0.45, 0.10, 0.45]
  normal: [-1.0, 0.0, 0.0]
  drawing_width_m: 0.20
force:
  goal_N: 10.0
obstacles:
  - {center: [0.30, 0.27, 0.22], radius: 0.04}
d_min_m: 0.06
seed: 0
# The avoidance is what this case tests: the ideal sensing at the 2 ms control period (a real
# profile's identification and slower loop add nothing here; tests/test_sensing.py has them).
sensing:
  profile: ideal
control:
  period_s: 0.002
# The board is where it is assumed (this case tests the path, not the touch-down): a small
# stated uncertainty keeps the approach's search short.
force_layer:
  surface_offset_uncertainty_m: 0.002
  surface_tilt_uncertainty_deg: 0.5
