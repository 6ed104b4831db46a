demonstration: {shape: GShape, n_demos: 1, duration_s: 4}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 10}
reproduction: {scale: 0.01}
sensing: {profile: ideal}
