task: plugging
demonstration: {n_demos: 1, duration_s: 6}
board: {center: [0.4, 0.1, 0.7], normal: [0, 0, -1]}
force: {goal_N: 8}
sensing: {profile: ideal}
