task: cleaning
board: {center: [0.65, 0.35, 0.0], normal: [0, 0, 1]}
force: {goal_N: 10}
