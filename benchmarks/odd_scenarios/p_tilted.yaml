task: plugging
board: {center: [0.45, 0.10, 0.4], normal: [-0.866, 0, 0.5]}
force: {goal_N: 8}
