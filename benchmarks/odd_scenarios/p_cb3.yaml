task: plugging
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 8}
sensing: {profile: cb3}
