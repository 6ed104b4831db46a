task: cleaning
cleaning: {region_m: [0.06, 0.06]}
board: {center: [0.55, 0.10, 0.0], normal: [0, 0, 1]}
force: {goal_N: 10}
