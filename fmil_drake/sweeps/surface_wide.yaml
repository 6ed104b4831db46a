# Force control on boards the skill does not know, beyond paper Fig. 10: the real board up to
# 12 mm nearer or further than the assumed one, tilted 5 deg either way about its horizontal
# axis (reproduction.board_tilt_deg) and 0 or 5 deg either way about its vertical one
# (reproduction.board_tilt_y_deg).  The skill is learned once from one 10 s demonstration on
# the assumed board; the force layer states the uncertainty it must cover (15 mm, 5 deg) and
# derives its touch-down from it, as in the `surface` sweep.
description: "Unknown board offset -12..12 mm x tilt -5..5 deg about either in-plane axis, force control."
base: default
seed: 10
set:
  obstacles: []
  demonstration.n_demos: 1
  demonstration.duration_s: 10.0
vary:
  reproduction.board_offset_m: {grid: [-0.012, -0.006, 0.0, 0.006, 0.012]}
  reproduction.board_tilt_deg: {grid: [-5.0, 5.0]}
  reproduction.board_tilt_y_deg: {grid: [-5.0, 0.0, 5.0]}
