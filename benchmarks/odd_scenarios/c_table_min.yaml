task: cleaning
board: {center: [0.55, 0.10, 0.0], normal: [0, 0, 1]}
force: {goal_N: 10}
