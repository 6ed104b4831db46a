# Random drawing scenarios within the UR5's reach (issue 24): each trial draws its own
# surface (a wall, a table top or a surface tilted 30-60 deg, placed and turned at random;
# vary board: {surface}, fmil_drake/trials/surfaces.py: redrawn until the pre-flight checks
# pass), LASA shape, drawing time, pressing force (3-30 N, the teacher's: force.goal_N) and
# 1-2 spheres near the drawing's path that appear only for the reproduction.  Each trial's
# skill is learned from its own single demonstration; the start posture is found by inverse
# kinematics (robot.q0 null).  Everything else is the task's defaults.
description: "Random drawings: wall, table or tilted surface, shape, 3-30 N, 5-8 s, 1-2 obstacles."
base: default
trials: 12
seed: 24
success_goal: 0.9
set:
  obstacles: []          # learned on a clear surface; the obstacles appear for the reproduction
  demonstration.obstacles: absent   # (so the reproduction starts from the taught posture)
  robot.q0: null
  demonstration.n_demos: 1
vary:
  board: {surface: {}}
  demonstration.shape: {choice: [GShape, Angle, CShape, JShape, LShape, NShape, Sshape, Sine,
                                 WShape, Zshape, Trapezoid, Worm]}
  demonstration.duration_s: {uniform: [5.0, 8.0]}
  force.goal_N: {uniform: [3.0, 30.0]}
  obstacles: {random: {count: [1, 2], radius: [0.02, 0.04]}}
