# Random cleaning scenarios within the UR5's reach (issue 24): each trial draws its own
# surface (a wall, a table top or a surface tilted 30-60 deg, placed and turned at random;
# vary board: {surface}, fmil_drake/trials/surfaces.py: redrawn until the pre-flight checks
# pass; the board's centre is the region's), region size, wiping time (zig-zag strokes) and
# pressing force (3-30 N).  Each trial's skill is learned from its own single demonstration;
# the start posture is found by inverse kinematics (robot.q0 null).  The real surface is where
# it is assumed (the packaged scenario's offset and tilt are the `surface` sweeps' subject).
description: "Random cleaning: wall, table or tilted surface, region, 3-30 N, 7-10 s."
base: cleaning
trials: 10
seed: 24
success_goal: 0.9
set:
  robot.q0: null
  demonstration.n_demos: 1
  reproduction.board_offset_m: 0.0
  reproduction.board_tilt_deg: 0.0
vary:
  board: {surface: {}}
  cleaning.region_m: {uniform: [[0.08, 0.06], [0.11, 0.08]]}
  demonstration.duration_s: {uniform: [7.0, 10.0]}
  force.goal_N: {uniform: [3.0, 30.0]}
