demonstration: {shape: GShape, duration_s: 3.0, n_demos: 1}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 10}
