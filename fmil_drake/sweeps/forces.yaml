# Force goals from 3 to 20 N with one skill (learned at the default 10 N): the goal is
# reproduction.force_goal_N, which changes the reproduction only (force.goal_N is the teacher's
# and would relearn).  The default drawing without obstacles.
description: "Force goals from 3 to 20 N, one skill learned at 10 N."
base: default
seed: 3
set:
  obstacles: []
vary:
  reproduction.force_goal_N: {grid: [3.0, 5.0, 7.5, 10.0, 12.5, 15.0, 17.5, 20.0]}
