# Random plugging scenarios within the UR5's reach (issue 24): each trial draws its own panel
# (a wall, a table top or a panel tilted 30-60 deg, placed and turned at random; vary board:
# {surface}, fmil_drake/trials/surfaces.py: redrawn until the pre-flight checks pass, the
# told socket's seat among them), where the socket is told to be in the reproduction (up to
# 4 cm along the panel, 15 deg about its normal, as the paper's camera would), the camera's
# error (the socket really up to 2 mm off in the panel plane, plugging.socket_position_error_m,
# turned up to 3 deg about its axis and its axis tilted up to 3 deg: socket_rotation_error_deg,
# socket_tilt_error_deg), the demonstration's time and the push (3-30 N).  Each trial's skill
# is learned from its own single demonstration; the start posture is found by inverse
# kinematics (robot.q0 null).  No obstacle (the packaged scenario's ball belongs to its wall
# panel); everything else is the packaged plugging scenario's (the default e-series sensing
# among it).
description: "Random plugging: wall, table or tilted panel, socket told +-4 cm / 15 deg, camera error +-2 mm / +-3 deg, 3-30 N."
base: plugging
trials: 10
seed: 24
success_goal: 0.9
set:
  obstacles: []
  robot.q0: null
  demonstration.n_demos: 1
vary:
  board: {surface: {arm_clearance_m: 0.05}}   # the arm's links 5 cm clear at the start
  plugging.reproduction_socket_offset_m: {uniform: [[-0.04, -0.04], [0.04, 0.04]]}
  plugging.reproduction_socket_rotation_deg: {uniform: [-15.0, 15.0]}
  plugging.socket_position_error_m: {uniform: [[-0.002, -0.002], [0.002, 0.002]]}
  plugging.socket_rotation_error_deg: {uniform: [-3.0, 3.0]}
  plugging.socket_tilt_error_deg: {uniform: [-3.0, 3.0]}
  demonstration.duration_s: {uniform: [6.0, 10.0]}
  force.goal_N: {uniform: [3.0, 30.0]}
