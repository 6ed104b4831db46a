demonstration: {shape: GShape, obstacles: absent}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 10}
obstacles: [{center: [0.2, 0.0, 0.4], radius: 0.25}]
