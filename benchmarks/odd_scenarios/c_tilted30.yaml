task: cleaning
board: {center: [0.45, 0.05, 0.2], normal: [-0.5, 0, 0.866]}
force: {goal_N: 10}
