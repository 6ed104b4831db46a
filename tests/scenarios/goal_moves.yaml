# The default drawing whose place perception reports moved 2 cm along the board mid-drawing
# (docs/RESULTS.md, "Events").
demonstration:
  n_demos: 1
  duration_s: 10.0
obstacles: []
events:
  - {at_s: 14.0, goal_moves: {shift_m: [0.0, 0.02, 0.0]}}
