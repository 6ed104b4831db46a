# Paper Fig. 10: the skill on a board that is not where it was assumed, with the sensorless
# force control against plain position control.  The real board sits -10..10 mm off the
# assumed one along its normal (reproduction.board_offset_m, positive: nearer the robot); the
# board is tilted 0, 2.5 or 5 deg back about its horizontal axis (board.normal: the teacher
# draws on the tilted board, so each tilt is learned once: 3 skills).  One 10 s demonstration
# per skill keeps the sweep to a few minutes.
description: "Paper Fig. 10: board offset -10..10 mm x tilt 0..5 deg, force control vs position control."
base: default
seed: 10
set:
  obstacles: []
  demonstration.n_demos: 1
  demonstration.duration_s: 10.0
vary:
  reproduction.board_offset_m: {grid: [-0.010, -0.005, 0.0, 0.005, 0.010]}
  board.normal:              # tilt 0, 2.5, 5 deg: [-cos(t), 0, sin(t)]
    grid: [[-1.0, 0.0, 0.0], [-0.9990482, 0.0, 0.0436194], [-0.9961947, 0.0, 0.0871557]]
  reproduction.force_control: {grid: [true, false]}
