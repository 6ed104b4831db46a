task: cleaning
board: {center: [0.55, 0.10, 0.0], normal: [0, 0, 1]}
force: {goal_N: 10}
demonstration: {obstacles: absent}
obstacles: [{center: [0.55, 0.25, 0.05], radius: 0.02}]
d_min_m: 0.02
