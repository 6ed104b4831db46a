demonstration: {shape: GShape}
board: {center: [0.4, 0.1, 0.7], normal: [0, 0, -1]}
force: {goal_N: 10}
