# Surface cleaning (paper Sec. 5.5, Fig. 10): a sponge wipes a 16 x 10 cm region of a table
# top.  The teacher wipes it 3 times in zig-zag strokes, pressing about 10 N, each time with a
# person's variability (row spacing, speed, pressure); the robot learns the stroke and its
# pressing profile and wipes again on a surface 8 mm lower than assumed and tilted 4 deg,
# neither of which the skill knows (the force layer finds the surface).
task: cleaning
cleaning:
  pattern: zigzag
  region_m: [0.16, 0.10]
demonstration:
  n_demos: 3
  duration_s: 24.0
board:
  center: [0.55, 0.10, 0.0]
  normal: [0.0, 0.0, 1.0]
force:
  goal_N: 10.0
seed: 0
# The demonstrations are re-timed onto their mean pace before the skill averages them
# (equal normalized times are equal shares of each one's stroke): averaged at equal times,
# the three jittered demonstrations cut one turn short (coverage 0.955 against 1.000,
# docs/RESULTS.md).
skill:
  time_alignment: progress
reproduction:
  board_offset_m: -0.008
  board_tilt_deg: 4.0
sensing:
  profile: e-series
