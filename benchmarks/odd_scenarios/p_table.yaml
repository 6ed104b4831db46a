task: plugging
board: {center: [0.5, 0.0, 0.05], normal: [0, 0, 1]}
force: {goal_N: 8}
