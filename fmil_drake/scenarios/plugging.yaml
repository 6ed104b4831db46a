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
# The detour stays local: the nodes are added until the refined path moves by at most 0.05 mm
# on average where the detour's target leaves it in place (the default 1 mm lets the fit's
# ripple reach the insertion, where the hole's clearance is 0.4 mm: the plug then hits the
# hole's wall).
skill:
  detour:
    shape_tolerance_m: 0.00005
seed: 0
# The teacher feels the board, not the socket (a fixture): its push is its impedance's.  Its
# posture spring is weak: the approach moves the arm far from its start pose, where the
# drawing's 2 N m/rad would push the plug sideways against the hole's wall and hold it back.
# Along the axis the hand is stiffer and well damped (the drawing's 400 N/m, 15 N s/m ring at
# about 0.2 damping ratio over the 15 cm approach, and the plug would hit the seat).
teacher:
  force_feel_rate: 0.0
  posture_stiffness: 0.2
  normal_stiffness: 1000.0
  normal_damping: 60.0
# No touch-down: the plug moves in free space (held 1 mm back along the socket's axis) until
# the push; then the layer searches along the axis for the seat (at most 10 mm beyond the
# learned one) and regulates the axial push; after the skill it backs off the 1 mm (the push
# released, the plug stays in).
force_layer:
  touch_force_N: 0.0
  standoff_m: 0.001
  max_offset_m: 0.01
reproduction:
  approach_s: 0.5
  retreat_s: 0.5
# The ideal sensing at 2 ms: under the e-series profile's joint friction this teacher's
# impedance lags 4 cm behind its path and never seats the plug.  tests/scenarios/
# plugging_e_series.yaml has a stiffer teacher that does, and plugs in under e-series, but
# fails force_tracking (1.45 N RMS, limit 1 N): docs/RESULTS.md, "Plugging (issue 15)".
sensing:
  profile: ideal
control:
  period_s: 0.002
