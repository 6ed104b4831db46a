# Force control on a table the skill does not know: the real table up to 12 mm nearer or
# further than the assumed one and tilted 5 deg either way about either in-plane axis (two
# axes together: 7.1 deg, beyond the force layer's stated 5 deg).  The skill is learned once
# from one 10 s demonstration on the assumed table; e-series sensing; the defaults.
#   fmil-drake sweep benchmarks/surfaces/table_sweep.yaml --workers 2 --out DIR
description: "Table-top drawing: unknown offset -12..12 mm x tilt -5..5 deg about either in-plane axis, force control."
base: table.yaml
seed: 10
vary:
  reproduction.board_offset_m: {grid: [-0.012, -0.006, 0.0, 0.006, 0.012]}
  reproduction.board_tilt_deg: {grid: [-5.0, 0.0, 5.0]}
  reproduction.board_tilt_y_deg: {grid: [-5.0, 0.0, 5.0]}
