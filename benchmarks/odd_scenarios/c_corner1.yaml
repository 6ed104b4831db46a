task: cleaning
board: {center: [0.35, -0.30, 0.0], normal: [0, 0, 1]}
force: {goal_N: 10}
