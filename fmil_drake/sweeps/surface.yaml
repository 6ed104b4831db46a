# Paper Fig. 10: the skill on a board that is not where it was assumed, with the sensorless
# force control against plain position control.  The real board sits -10..10 mm off the
# assumed one along its normal (reproduction.board_offset_m, positive: nearer the robot) and
# is tilted 0, 2.5 or 5 deg about its horizontal axis (reproduction.board_tilt_deg): both
# unknown to the skill, which is learned once from one 10 s demonstration on the assumed
# board.
description: "Paper Fig. 10: unknown board offset -10..10 mm x unknown tilt 0..5 deg, force control vs position control."
base: default
seed: 10
set:
  obstacles: []
  demonstration.n_demos: 1
  demonstration.duration_s: 10.0
vary:
  reproduction.board_offset_m: {grid: [-0.010, -0.005, 0.0, 0.005, 0.010]}
  reproduction.board_tilt_deg: {grid: [0.0, 2.5, 5.0]}
  reproduction.force_control: {grid: [true, false]}
