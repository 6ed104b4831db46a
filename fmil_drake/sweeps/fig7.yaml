# Paper Fig. 7 (Sec. 5.1, rules (1)-(4)): the default drawing reproduced among randomly
# generated spherical obstacles.  The skill is learned once, on a clear board, from the default
# scenario's three 30 s demonstrations; each trial draws a layout of 1-3 spheres (radius 30-60
# mm) that is reachable, spaced, off the drawing's start and goal and near enough to the
# demonstrated path that the BLS refinement must bend it.
description: "Paper Fig. 7: the default drawing among 20 random layouts of 1-3 spheres."
base: default
trials: 20
seed: 7
success_goal: 0.95
set:
  obstacles: []          # learned on a clear board; the obstacles appear for the reproduction
vary:
  obstacles: {random: {count: [1, 3], radius: [0.03, 0.06]}}
