# Power-plugging (paper Sec. 5.5, Figs. 8-9): a round plug held at the flange goes into a socket
# on the wall panel (0.8 mm diametral clearance, 45 deg chamfer).  The teacher approaches from
# in front of the socket and pushes the plug home with about 8 N, twice, each time a little
# differently; the robot learns the approach and the push and plugs into the socket moved 5 cm
# along the panel and rotated 10 deg (told, as the paper's camera would), past an obstacle that
# was not there while teaching.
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
# An obstacle that was not there while teaching (demonstration.obstacles: absent), a 10 mm ball
# just outside the approach's sideways bow, 30 mm from the plug's nose path: unrefined, the plug
# body passes within about 10 mm of it (under d_min_m) at t = 1.3 s; the seated pose keeps
# 34 mm and the start 40 mm (both > d_min_m + reproduction.clearance_margin_m, which no detour
# can change).  The BLS enhancement nodes bend the approach around it (docs/RESULTS.md,
# "Plugging (issue 15)").
obstacles:
  - {center: [0.3035, -0.0368, 0.4836], radius: 0.01}
d_min_m: 0.02
seed: 0
# The default e-series sensing: the teacher's hand stiffens against the joints' friction,
# and the force layer's insertion settings (contact threshold, guarded entry, lateral
# compliance, spiral search, jam back-out) are the plugging task's defaults
# (fmil_drake/tasks/plugging.py).
